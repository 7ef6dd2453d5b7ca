binpick_add_executable(binpick-bus-peer SOURCES peer.cpp DIR tests)
binpick_add_test(bus_interop SOURCES interop_test.cpp LIBS binpick_test_support
  LABELS integration DOMAINS 5 CROSS)
# Each flavour's test may start the peer of any built flavour.
foreach(vendor IN LISTS BINPICK_VENDORS)
  foreach(peer IN LISTS BINPICK_VENDORS)
    add_dependencies(bus_interop.${vendor} binpick-bus-peer.${peer})
  endforeach()
endforeach()
