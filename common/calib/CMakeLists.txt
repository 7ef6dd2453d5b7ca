# common/calib: camera, stereo and hand-eye calibration, and the calibration files.
binpick_find_opencv(core imgproc calib3d)
binpick_add_library(binpick_calib
  SOURCES src/calibration.cpp src/hand_eye.cpp src/calib_io.cpp src/exposure.cpp
  PUBLIC_LIBS binpick_geometry binpick_config opencv::core
  PRIVATE_LIBS opencv::imgproc opencv::calib3d)
if(BINPICK_TESTS)
  binpick_find_opencv(imgcodecs)
  binpick_add_test(calib_test
    SOURCES tests/stereo_test.cpp tests/hand_eye_test.cpp tests/calib_io_test.cpp
      tests/exposure_test.cpp
    LIBS binpick_calib binpick_cell binpick_render binpick_test_headers opencv::calib3d
      opencv::imgproc opencv::imgcodecs
    LABELS unit NEUTRAL TIMEOUT 180)
endif()
