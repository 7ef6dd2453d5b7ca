# The vendor-neutral API (bus.hpp, QoS loading) and one backend library per vendor.
binpick_add_library(binpick_bus_core
  SOURCES src/ports.cpp src/qos_config.cpp src/signal.cpp src/system_limits.cpp
  PUBLIC_LIBS binpick_msg binpick_config binpick_log binpick_process Threads::Threads)
target_include_directories(binpick_bus_core PRIVATE src)

# What vendor-neutral code compiles against; a backend is linked into each executable.
add_library(binpick_bus_api INTERFACE)
target_link_libraries(binpick_bus_api INTERFACE binpick_bus_core)

set(BINPICK_IDL_DIR ${CMAKE_SOURCE_DIR}/idl)
foreach(vendor IN LISTS BINPICK_VENDORS)
  add_subdirectory(${vendor})
endforeach()

if(BINPICK_TESTS)
  add_subdirectory(tests)
endif()
