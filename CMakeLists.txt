cmake_minimum_required(VERSION 3.25)
# C is enabled for idlc's generated .c files (skipped silently otherwise).
project(binpick VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Vendor-neutral code is compiled once; each executable is then linked once per DDS
# backend into build/<vendor>/bin/.
set(BINPICK_VENDORS "fastdds;cyclonedds" CACHE STRING "DDS backends to build (fastdds, cyclonedds)")
option(BINPICK_WERROR "Treat compiler warnings as errors" OFF)
option(BINPICK_TESTS "Build the tests" ON)
option(BINPICK_FUZZ "Build the libFuzzer harnesses (fuzz/, needs clang) and test them" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

include(cmake/Binpick.cmake)

find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
if(BINPICK_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()

add_subdirectory(common)
add_subdirectory(services)
if(BINPICK_TESTS)
  add_subdirectory(tests)
endif()
if(BINPICK_FUZZ)
  include(fuzz/fuzzers.cmake)
endif()
