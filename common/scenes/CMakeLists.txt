# common/scenes: seeded scenes of the reference cell with their truth (benchmarks and
# evaluations of the detector), and shape models taught from rendered parts.
binpick_find_opencv(core imgproc calib3d)
binpick_add_library(binpick_scenes SOURCES src/scenes.cpp src/pose_error.cpp
  PUBLIC_LIBS binpick_cell binpick_render binpick_sim binpick_vision opencv::core
  PRIVATE_LIBS opencv::imgproc opencv::calib3d)
if(BINPICK_TESTS)
  binpick_add_test(scenes_test SOURCES tests/scenes_test.cpp
    LIBS binpick_scenes binpick_test_headers opencv::imgproc LABELS unit NEUTRAL TIMEOUT 120)
  binpick_add_test(pose_error_test SOURCES tests/pose_error_test.cpp
    LIBS binpick_scenes binpick_test_headers LABELS unit NEUTRAL)
endif()
