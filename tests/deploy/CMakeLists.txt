# Deployment checks (issue 9), no Docker engine needed: the compose file against the build and
# the tree, docker-compose's own validation, shellcheck on the scripts, and the runtime
# image's package list.
find_package(yaml-cpp REQUIRED)
add_executable(compose_test compose_test.cpp)
target_link_libraries(compose_test PRIVATE yaml-cpp GTest::gtest_main)
binpick_warnings(compose_test)
set_target_properties(compose_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
foreach(vendor IN LISTS BINPICK_VENDORS)
  foreach(s binpick binpick-sim binpick-robot-gateway binpick-camera binpick-detector
      binpick-pose-estimator binpick-grasp-planner binpick-sequencer)
    add_dependencies(compose_test ${s}.${vendor})
  endforeach()
endforeach()
add_test(NAME compose_test COMMAND compose_test)
set_tests_properties(compose_test PROPERTIES LABELS "neutral;unit" TIMEOUT 120
  ENVIRONMENT "BINPICK_SOURCE_DIR=${CMAKE_SOURCE_DIR};BINPICK_BUILD_DIR=${CMAKE_BINARY_DIR};BINPICK_VENDORS=${BINPICK_VENDORS}")

# Exit 77: the tool is missing (deploy/cell deps installs both): skipped, not passed.
add_test(NAME compose_config COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/compose_config.sh)
add_test(NAME shellcheck COMMAND sh -c
  "command -v shellcheck >/dev/null || { echo 'shellcheck is not installed: skipped'; exit 77; }
   exec shellcheck deploy/cell deploy/chaos deploy/runtime-packages deploy/two-cells/up .ci/run tests/deploy/compose_config.sh"
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(compose_config shellcheck PROPERTIES LABELS "neutral;unit" TIMEOUT 120
  SKIP_RETURN_CODE 77)

# Every shared library of the flavour's executables belongs to a Debian package, so that the
# Dockerfile's runtime stage can install them (deploy/runtime-packages lists those).
foreach(vendor IN LISTS BINPICK_VENDORS)
  add_test(NAME runtime_packages.${vendor}
    COMMAND ${CMAKE_SOURCE_DIR}/deploy/runtime-packages ${CMAKE_BINARY_DIR}/${vendor}/bin)
  set_tests_properties(runtime_packages.${vendor} PROPERTIES LABELS "${vendor};unit" TIMEOUT 120)
endforeach()
