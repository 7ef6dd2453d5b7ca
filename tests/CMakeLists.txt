binpick_add_library(binpick_test_support
  SOURCES support/src/samples.cpp support/src/env.cpp
  PUBLIC_LIBS binpick_msg binpick_bus_api binpick_process GTest::gtest)
target_include_directories(binpick_test_support PUBLIC support/include)

add_subdirectory(bus)
