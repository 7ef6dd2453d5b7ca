# common/collision: the gripper and forearm proxies and the cell's obstacles (bin, parts) with
# FCL. One model for binpick-sim's on-line monitor and the grasp planner, so that a plan the
# planner accepts is one the monitor does not flag.
find_package(Eigen3 REQUIRED)
find_package(fcl REQUIRED)
binpick_add_library(binpick_collision SOURCES src/collision.cpp
  PUBLIC_LIBS binpick_sim Eigen3::Eigen
  PRIVATE_LIBS fcl)
if(BINPICK_TESTS)
  binpick_add_test(collision_test SOURCES tests/collision_test.cpp LIBS binpick_collision
    LABELS unit NEUTRAL)
endif()
