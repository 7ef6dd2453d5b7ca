# binpick-grasp-planner: PoseEstimate -> GraspPlan (DESIGN §9). The planning is common/grasp's;
# the node is the bus edge (RobotState for the start, Candidates for the other parts) and the
# cell data folder's taught grasps, so its tests run it with fake peers on the real bus.
find_package(Eigen3 REQUIRED)

binpick_add_library(binpick_grasp_planner
  SOURCES grasp_planner_node.cpp
  PUBLIC_LIBS binpick_service binpick_grasp binpick_cell binpick_sim Eigen3::Eigen
  PRIVATE_LIBS binpick_config binpick_geometry binpick_log)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_grasp_planner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

binpick_add_executable(binpick-grasp-planner SOURCES main.cpp
  LIBS binpick_grasp_planner binpick_config binpick_geometry)
target_compile_definitions(binpick-grasp-planner_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(grasp_planner_node_test SOURCES tests/grasp_planner_node_test.cpp
    LIBS binpick_grasp_planner binpick_test_support binpick_geometry LABELS unit DOMAINS 5)
  binpick_add_test(grasp_planner_process_test SOURCES tests/grasp_planner_process_test.cpp
    LIBS binpick_test_support binpick_cell binpick_geometry LABELS unit DOMAINS 2)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(grasp_planner_process_test.${vendor} binpick-grasp-planner.${vendor})
  endforeach()
endif()
