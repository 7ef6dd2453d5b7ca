binpick_find_opencv(core imgproc calib3d)
find_package(Eigen3 REQUIRED)
binpick_add_library(binpick_vision SOURCES src/shape_model.cpp src/search.cpp src/model_io.cpp
  src/circle_feature.cpp src/triangulation.cpp src/object_frame.cpp src/stereo_surface.cpp
  PUBLIC_LIBS opencv::core binpick_geometry Eigen3::Eigen PRIVATE_LIBS opencv::imgproc opencv::calib3d)
if(BINPICK_TESTS)
  binpick_find_opencv(imgcodecs)
  binpick_add_test(vision_test
    SOURCES tests/matcher_test.cpp tests/model_io_test.cpp tests/real_images_test.cpp
    LIBS binpick_vision binpick_test_headers opencv::imgproc opencv::imgcodecs
    LABELS unit NEUTRAL)
endif()
if(BINPICK_TESTS)
  binpick_add_test(vision_geometry_test
    SOURCES tests/geometry/triangulation_test.cpp tests/geometry/object_frame_test.cpp
      tests/geometry/circle_feature_test.cpp tests/geometry/drawn_hub_test.cpp
    LIBS binpick_vision binpick_cell binpick_test_headers opencv::imgproc
    LABELS unit NEUTRAL)
endif()
