# binpick-sim: the simulated robot controller (DESIGN §7). The controller logic and the world
# have no I/O and are tested on their own; the server is the TCP edge, the world publisher the
# bus edge.
find_package(Eigen3 REQUIRED)

binpick_add_library(binpick_sim_controller
  SOURCES controller.cpp server.cpp
  PUBLIC_LIBS binpick_protocol binpick_log Eigen3::Eigen)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_sim_controller PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

binpick_add_library(binpick_sim_world
  SOURCES world.cpp collision.cpp
  PUBLIC_LIBS binpick_sim_controller binpick_sim binpick_collision binpick_msg
  PRIVATE_LIBS binpick_geometry)
# The bus backend comes with each executable (binpick_add_executable).
binpick_add_library(binpick_sim_world_publisher
  SOURCES world_publisher.cpp
  PUBLIC_LIBS binpick_sim_world binpick_bus_api)

binpick_add_executable(binpick-sim SOURCES main.cpp
  LIBS binpick_sim_world_publisher binpick_cell binpick_config)
target_compile_definitions(binpick-sim_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(sim_controller_test SOURCES tests/controller_test.cpp
    LIBS binpick_sim_controller LABELS unit NEUTRAL)
  binpick_add_test(sim_server_test SOURCES tests/server_test.cpp
    LIBS binpick_sim_controller Threads::Threads LABELS integration NEUTRAL)
  binpick_add_test(sim_world_test SOURCES tests/world_test.cpp
    LIBS binpick_sim_world binpick_test_headers LABELS unit NEUTRAL)
  binpick_add_test(sim_world_topic_test SOURCES tests/world_topic_test.cpp
    LIBS binpick_sim_world_publisher binpick_geometry binpick_test_support
    LABELS integration DOMAINS 1)
  # The real executable, driven over TCP and watched on the bus.
  binpick_add_test(sim_process_test SOURCES tests/sim_process_test.cpp
    LIBS binpick_sim_world binpick_cell binpick_geometry binpick_process binpick_test_support
    LABELS integration DOMAINS 2)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(sim_process_test.${vendor} binpick-sim.${vendor})
  endforeach()
endif()
