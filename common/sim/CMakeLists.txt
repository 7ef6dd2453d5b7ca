# common/sim: the simulation twin's parts (config/parts/*.yaml): meshes, features, collision
# boxes, mass and grasps.
find_package(Eigen3 REQUIRED)
binpick_add_library(binpick_sim
  SOURCES src/part.cpp src/shape.cpp src/mesh.cpp src/model.cpp
  PUBLIC_LIBS binpick_config Eigen3::Eigen)
if(BINPICK_TESTS)
  binpick_add_test(part_test SOURCES tests/part_test.cpp LIBS binpick_sim binpick_test_headers
    LABELS unit NEUTRAL)
endif()
