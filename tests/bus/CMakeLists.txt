binpick_add_executable(binpick-bus-peer SOURCES peer.cpp DIR tests)
binpick_add_test(bus_interop SOURCES interop_test.cpp LIBS binpick_test_support
  LABELS integration DOMAINS 5 CROSS)
# Exclusive ownership, hot standby (DESIGN §5): SIGKILLs the owner.
binpick_add_test(bus_ownership SOURCES ownership_test.cpp LIBS binpick_test_support
  LABELS fault DOMAINS 2 CROSS TIMEOUT 120)
# Each flavour's test may start the peer of any built flavour.
foreach(test IN ITEMS bus_interop bus_ownership)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    foreach(peer IN LISTS BINPICK_VENDORS)
      add_dependencies(${test}.${vendor} binpick-bus-peer.${peer})
    endforeach()
  endforeach()
endforeach()
