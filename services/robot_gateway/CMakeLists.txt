# binpick-robot-gateway: the protocol client to the robot controller (DESIGN §2, §6). The
# limits, the journal and the Gateway state machine have no bus and are tested on their own;
# the link is the TCP/serial edge, the node the bus edge.
find_package(Eigen3 REQUIRED)

binpick_add_library(binpick_robot_gateway
  SOURCES limits.cpp command_journal.cpp gateway.cpp link.cpp
  PUBLIC_LIBS binpick_protocol binpick_msg binpick_log Eigen3::Eigen PRIVATE_LIBS binpick_process)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_robot_gateway PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
binpick_add_library(binpick_robot_gateway_node SOURCES gateway_node.cpp
  PUBLIC_LIBS binpick_robot_gateway binpick_service)

binpick_add_executable(binpick-robot-gateway SOURCES main.cpp
  LIBS binpick_robot_gateway_node binpick_config)
target_compile_definitions(binpick-robot-gateway_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(robot_gateway_test SOURCES tests/gateway_test.cpp
    LIBS binpick_robot_gateway binpick_test_headers LABELS unit NEUTRAL)
  binpick_add_test(robot_gateway_process_test SOURCES tests/gateway_process_test.cpp
    LIBS binpick_test_support LABELS integration DOMAINS 5 TIMEOUT 120)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(robot_gateway_process_test.${vendor}
      binpick-robot-gateway.${vendor} binpick-sim.${vendor})
  endforeach()
endif()
