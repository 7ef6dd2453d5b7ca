# The libFuzzer harnesses: a project of its own, because they need clang with
# -fsanitize=fuzzer,address,undefined while the cell is built with g++. The main build runs
# it as an external project when BINPICK_FUZZ is on (fuzz/fuzzers.cmake) and tests the
# harnesses; it can also be built alone:
#   cmake -S fuzz -B build/fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ && ninja -C build/fuzz
cmake_minimum_required(VERSION 3.25)
project(binpick_fuzz LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
option(BINPICK_WERROR "Treat compiler warnings as errors" OFF)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "fuzz/: libFuzzer needs clang (-DCMAKE_CXX_COMPILER=clang++), "
    "got ${CMAKE_CXX_COMPILER_ID}")
endif()
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=fuzzer,address,undefined)
check_cxx_source_compiles([[
  #include <cstddef>
  #include <cstdint>
  extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }
]] BINPICK_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_LINK_OPTIONS)
if(NOT BINPICK_HAVE_LIBFUZZER)
  message(FATAL_ERROR "fuzz/: clang cannot link -fsanitize=fuzzer,address,undefined "
    "(Debian 12: apt-get install clang libclang-rt-14-dev libfuzzer-14-dev)")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

# Everything, the product libraries included, is instrumented for coverage and sanitizers.
# -O1 without NDEBUG: Eigen's and the code's own assertions stay on. UB aborts (no recovery),
# so that libFuzzer sees it as a crash.
add_compile_options(-O1 -g -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
  -fno-sanitize-recover=all)
add_link_options(-fsanitize=address,undefined)

# No DDS backend, no tests: only the vendor-neutral libraries the harnesses link are built.
set(BINPICK_VENDORS "")
set(BINPICK_TESTS OFF)
include(${CMAKE_CURRENT_SOURCE_DIR}/../cmake/Binpick.cmake)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../common ${CMAKE_BINARY_DIR}/common EXCLUDE_FROM_ALL)

# binpick_add_fuzzer(name SOURCES ... LIBS ...): bin/<name>.
function(binpick_add_fuzzer name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  binpick_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endfunction()

binpick_add_fuzzer(protocol_fuzzer SOURCES protocol_fuzzer.cpp LIBS binpick_protocol)
binpick_add_fuzzer(config_fuzzer SOURCES config_fuzzer.cpp LIBS binpick_config binpick_sim)
