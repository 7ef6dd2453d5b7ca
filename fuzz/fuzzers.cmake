# Included by the top CMakeLists.txt when BINPICK_FUZZ is on (the `default` preset): builds the
# libFuzzer harnesses with clang as an external project into <build>/fuzz/bin and adds one
# ctest test per harness (labels `fault` and `neutral`) that fuzzes it for a bounded time.
# A crash, sanitizer finding, leak, timeout or out-of-memory fails the test and leaves the
# input in <build>/fuzz/runs/<harness>/artifacts/; a missing harness fails it too.
include(ExternalProject)

find_program(BINPICK_CLANGXX NAMES clang++ clang++-14)
if(NOT BINPICK_CLANGXX)
  message(FATAL_ERROR "BINPICK_FUZZ: clang not found (Debian 12: apt-get install clang "
    "libclang-rt-14-dev libfuzzer-14-dev), or configure with -DBINPICK_FUZZ=OFF")
endif()

set(BINPICK_FUZZ_SECONDS 60 CACHE STRING "How long each fuzz test fuzzes its harness")
set(fuzz_dir ${CMAKE_BINARY_DIR}/fuzz)
set(fuzzers protocol_fuzzer config_fuzzer)
list(TRANSFORM fuzzers PREPEND ${fuzz_dir}/bin/ OUTPUT_VARIABLE fuzzer_paths)

# One job: it runs alongside the main build's jobs, not on top of them.
ExternalProject_Add(binpick_fuzzers
  SOURCE_DIR ${CMAKE_CURRENT_LIST_DIR}
  BINARY_DIR ${fuzz_dir}
  CMAKE_ARGS -DCMAKE_CXX_COMPILER=${BINPICK_CLANGXX} -DBINPICK_WERROR=${BINPICK_WERROR}
  BUILD_COMMAND ${CMAKE_COMMAND} --build <BINARY_DIR> -j 1
  BUILD_ALWAYS ON
  BUILD_BYPRODUCTS ${fuzzer_paths}
  INSTALL_COMMAND "")

if(BINPICK_TESTS)
  # Seeds: fuzz/corpus/<harness>/, and for the config loader the shipped config files. New
  # inputs go to the first corpus folder, in the build tree.
  set(protocol_fuzzer_seeds ${CMAKE_CURRENT_LIST_DIR}/corpus/protocol)
  set(config_fuzzer_seeds ${CMAKE_CURRENT_LIST_DIR}/corpus/config ${CMAKE_SOURCE_DIR}/config)
  foreach(fuzzer IN LISTS fuzzers)
    string(REPLACE "_fuzzer" "" harness ${fuzzer})
    set(run ${fuzz_dir}/runs/${harness})
    file(MAKE_DIRECTORY ${run}/corpus ${run}/artifacts)
    add_test(NAME ${fuzzer} COMMAND ${fuzz_dir}/bin/${fuzzer}
      -max_total_time=${BINPICK_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048
      -print_final_stats=1 -dict=${CMAKE_CURRENT_LIST_DIR}/${harness}.dict
      -artifact_prefix=${run}/artifacts/ ${run}/corpus ${${fuzzer}_seeds})
    math(EXPR timeout "${BINPICK_FUZZ_SECONDS} + 120")
    set_tests_properties(${fuzzer} PROPERTIES LABELS "neutral;fault" TIMEOUT ${timeout})
  endforeach()
endif()
