find_package(Eigen3 REQUIRED)
binpick_add_library(binpick_geometry SOURCES src/pose.cpp src/camera.cpp
  PUBLIC_LIBS binpick_msg Eigen3::Eigen)
if(BINPICK_TESTS)
  binpick_find_opencv(core calib3d)
  binpick_add_test(geometry_test SOURCES tests/geometry_test.cpp
    LIBS binpick_geometry opencv::calib3d opencv::core LABELS unit NEUTRAL)
endif()
