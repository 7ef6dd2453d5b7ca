# Header-only helpers that need no DDS (vendor-neutral tests use these alone).
add_library(binpick_test_headers INTERFACE)
target_include_directories(binpick_test_headers INTERFACE support/include)

binpick_add_library(binpick_test_support
  SOURCES support/src/samples.cpp support/src/env.cpp
  PUBLIC_LIBS binpick_test_headers binpick_msg binpick_bus_api binpick_process GTest::gtest)

add_subdirectory(bus)
add_subdirectory(e2e)
add_subdirectory(deploy)
