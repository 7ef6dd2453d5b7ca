# common/pose: fine search (the part's pose from the fine stereo pair) and the reference
# registration of the preparatory stage, on binpick_vision.
binpick_find_opencv(core imgproc calib3d imgcodecs)
find_package(Eigen3 REQUIRED)
binpick_add_library(binpick_pose
  SOURCES src/part_pose.cpp src/registration.cpp src/stereo_features.cpp src/surface_settings.cpp
    src/face_rim.cpp src/edge_stance.cpp
  PUBLIC_LIBS binpick_vision binpick_cell binpick_sim binpick_geometry binpick_config Eigen3::Eigen
    opencv::core
  PRIVATE_LIBS binpick_calib opencv::imgproc opencv::calib3d)
if(BINPICK_TESTS)
  binpick_add_test(pose_test SOURCES tests/part_pose_test.cpp tests/edge_stance_test.cpp
    LIBS binpick_pose binpick_render binpick_scenes binpick_test_headers opencv::imgcodecs
    LABELS unit NEUTRAL TIMEOUT 300)
endif()
