# binpick-sim: the simulated robot controller (DESIGN §7). The controller logic has no I/O and
# is tested on its own; the server is its TCP edge.
find_package(Eigen3 REQUIRED)

binpick_add_library(binpick_sim_controller
  SOURCES controller.cpp server.cpp
  PUBLIC_LIBS binpick_protocol binpick_log Eigen3::Eigen)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_sim_controller PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

binpick_add_executable(binpick-sim SOURCES main.cpp LIBS binpick_sim_controller binpick_config)
target_compile_definitions(binpick-sim_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(sim_controller_test SOURCES tests/controller_test.cpp
    LIBS binpick_sim_controller LABELS unit NEUTRAL)
  binpick_add_test(sim_server_test SOURCES tests/server_test.cpp
    LIBS binpick_sim_controller Threads::Threads LABELS integration NEUTRAL)
endif()
