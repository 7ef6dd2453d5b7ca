# binpick-pose-estimator: fine StereoFrame -> PoseEstimate (DESIGN §2). The fine search is
# common/pose; the node is the bus edge, tested with fake peers on the real bus.
binpick_add_library(binpick_pose_estimator SOURCES pose_estimator_node.cpp
  PUBLIC_LIBS binpick_service binpick_pose
  PRIVATE_LIBS binpick_config binpick_geometry binpick_log)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_pose_estimator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

binpick_add_executable(binpick-pose-estimator SOURCES main.cpp
  LIBS binpick_pose_estimator binpick_config)
target_compile_definitions(binpick-pose-estimator_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(pose_estimator_node_test SOURCES tests/pose_estimator_node_test.cpp
    LIBS binpick_pose_estimator binpick_render binpick_calib binpick_test_support
    LABELS unit DOMAINS 1 TIMEOUT 300)
endif()
