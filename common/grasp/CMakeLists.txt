# common/grasp: the grasp planner's logic (DESIGN §9), without I/O: taught grasps moved by the
# part's pose, symmetry, the bin-border rule, waypoints, FCL checks with common/collision's
# proxies, the best collision-free grasp or a refusal with its reason. binpick-grasp-planner's
# node calls it; the cell's evaluation tools can too.
find_package(Eigen3 REQUIRED)
binpick_add_library(binpick_grasp SOURCES src/planner.cpp
  PUBLIC_LIBS binpick_collision binpick_sim binpick_msg Eigen3::Eigen
  PRIVATE_LIBS binpick_geometry)
if(BINPICK_TESTS)
  binpick_add_test(grasp_planner_test SOURCES tests/planner_test.cpp
    LIBS binpick_grasp binpick_cell binpick_geometry binpick_test_headers LABELS unit NEUTRAL TIMEOUT 60)
endif()
