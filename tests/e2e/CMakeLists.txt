# End to end (issue 6): prepare the simulated cell once (a ctest fixture), then empty a 5-part
# bin with all services of one flavour, per built flavour, and split across flavours.
find_package(nlohmann_json REQUIRED)
add_executable(cell_e2e_test cell_e2e_test.cpp)
target_link_libraries(cell_e2e_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
binpick_warnings(cell_e2e_test)
set_target_properties(cell_e2e_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

list(GET BINPICK_VENDORS 0 first_vendor)
set(services binpick binpick-sim binpick-robot-gateway binpick-camera binpick-detector
  binpick-pose-estimator binpick-grasp-planner binpick-sequencer)
foreach(vendor IN LISTS BINPICK_VENDORS)
  foreach(s IN LISTS services)
    add_dependencies(cell_e2e_test ${s}.${vendor})
  endforeach()
endforeach()

set(data ${CMAKE_BINARY_DIR}/e2e/cell-data)
# `group` is the label the ctest presets select by: neutral, a vendor, or cross.
# EXECUTABLE and SUITE: another test program than cell_e2e_test; ENV: more variables; LABEL:
# fault instead of integration; CELL: runs on the fixture's prepared cell, one such test at a
# time.
function(e2e_test name filter vendor flavours group)
  cmake_parse_arguments(A "CELL" "EXECUTABLE;SUITE;LABEL" "ENV" ${ARGN})
  if(NOT A_LABEL)
    set(A_LABEL integration)
  endif()
  if(NOT A_EXECUTABLE)
    set(A_EXECUTABLE cell_e2e_test)
    set(A_SUITE CellEndToEnd)
  endif()
  add_test(NAME ${name} COMMAND ${A_EXECUTABLE} --gtest_filter=${A_SUITE}.${filter})
  binpick_take_domains(${name} 1)
  set(domain ${domain_base})
  if(A_CELL)
    set_property(TEST ${name} PROPERTY FIXTURES_REQUIRED e2e_cell)
    set_property(TEST ${name} APPEND PROPERTY RESOURCE_LOCK e2e_cell_data)
  endif()
  set_tests_properties(${name} PROPERTIES LABELS "${group};${A_LABEL};e2e" TIMEOUT 900
    ENVIRONMENT "BINPICK_SOURCE_DIR=${CMAKE_SOURCE_DIR};BINPICK_CONFIG_DIR=${CMAKE_SOURCE_DIR}/config;BINPICK_QOS_FILE=${CMAKE_SOURCE_DIR}/config/qos.yaml;BINPICK_INTERFACES=127.0.0.1;BINPICK_PEERS=127.0.0.1;BINPICK_E2E_TOOL=${CMAKE_BINARY_DIR}/${vendor}/bin/binpick;BINPICK_E2E_DATA=${data};BINPICK_E2E_DOMAIN=${domain};BINPICK_E2E_FLAVOURS=${flavours};${A_ENV}")
endfunction()

e2e_test(cell_e2e_prepare Prepare ${first_vendor} "" neutral)
set_tests_properties(cell_e2e_prepare PROPERTIES FIXTURES_SETUP e2e_cell)
foreach(vendor IN LISTS BINPICK_VENDORS)
  e2e_test(cell_e2e_run.${vendor} FivePartBinEmptied ${vendor} "" ${vendor} CELL)
endforeach()
e2e_test(cell_e2e_eval_bins EvalBinsReportsEveryBinAndPick ${first_vendor} "" neutral CELL)
if("fastdds" IN_LIST BINPICK_VENDORS AND "cyclonedds" IN_LIST BINPICK_VENDORS)
  e2e_test(cell_e2e_run.split FivePartBinEmptied cyclonedds
    "camera=fastdds,pose-estimator=fastdds,robot-gateway=fastdds" cross CELL)
endif()

# Fault injection (issue 8): every service killed at every phase of a pick, per flavour; peers
# frozen and the controller link cut; one of a hot-standby pair killed. On the fixture's prepared cell, one test at a time.
add_executable(fault_test fault_test.cpp)
target_link_libraries(fault_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
binpick_warnings(fault_test)
set_target_properties(fault_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(fault_test cell_e2e_test)
foreach(vendor IN LISTS BINPICK_VENDORS)
  foreach(service sequencer robot-gateway camera detector pose-estimator grasp-planner)
    e2e_test(fault_kill.${service}.${vendor} KillAtEveryPhase ${vendor} "" ${vendor}
      EXECUTABLE fault_test SUITE FaultInjection LABEL fault CELL
      ENV BINPICK_FAULT_SERVICE=${service})
  endforeach()
  e2e_test(fault_freeze_cut.${vendor} PeersFrozenAndLinkCut ${vendor} "" ${vendor}
    EXECUTABLE fault_test SUITE FaultInjection LABEL fault CELL)
  e2e_test(fault_standby.${vendor} AStandbyPairLosesItsFirstInstanceMidRequest ${vendor} ""
    ${vendor} EXECUTABLE fault_test SUITE FaultInjection LABEL fault CELL)
endforeach()

# Two hosts (issue 9): the cell over two network namespaces joined by a veth pair (root; skips
# where namespaces cannot be made), discovery as a two-host site sets it: multicast on the
# link (Fast DDS), unicast peer lists (Cyclone DDS).
add_executable(two_hosts_test two_hosts_test.cpp)
target_link_libraries(two_hosts_test PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json)
binpick_warnings(two_hosts_test)
set_target_properties(two_hosts_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(two_hosts_test cell_e2e_test)
set(two_hosts_discovery_fastdds multicast)
set(two_hosts_discovery_cyclonedds unicast)
foreach(vendor IN LISTS BINPICK_VENDORS)
  e2e_test(two_hosts.${vendor} FivePartBinEmptiedAcrossTheLink ${vendor} "" ${vendor}
    EXECUTABLE two_hosts_test SUITE TwoHosts
    CELL ENV BINPICK_TWO_HOSTS_DISCOVERY=${two_hosts_discovery_${vendor}})
  set_tests_properties(two_hosts.${vendor} PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endforeach()
