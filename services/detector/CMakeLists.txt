# binpick-detector: overview StereoFrame -> Candidates (DESIGN §2). The detection is a class
# without I/O, so that its tests feed rendered scenes and models directly; the node is the bus
# edge, tested with fake peers on the real bus.
find_package(Eigen3 REQUIRED)
binpick_find_opencv(core imgproc)

binpick_add_library(binpick_detector SOURCES detector.cpp
  PUBLIC_LIBS binpick_cell binpick_vision binpick_sim binpick_geometry binpick_msg opencv::core
  PRIVATE_LIBS binpick_calib binpick_config)
binpick_add_library(binpick_detector_node SOURCES detector_node.cpp
  PUBLIC_LIBS binpick_detector binpick_service PRIVATE_LIBS opencv::imgproc)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_detector PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

binpick_add_executable(binpick-detector SOURCES main.cpp LIBS binpick_detector_node binpick_pose
  binpick_config)
target_compile_definitions(binpick-detector_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(detector_test SOURCES tests/detector_test.cpp
    LIBS binpick_detector binpick_scenes binpick_calib binpick_test_headers LABELS unit NEUTRAL
    TIMEOUT 180)
  binpick_add_test(detector_node_test SOURCES tests/detector_node_test.cpp
    LIBS binpick_detector_node binpick_scenes binpick_render binpick_test_support LABELS unit
    DOMAINS 2 TIMEOUT 180)
  binpick_add_test(detector_process_test SOURCES tests/detector_process_test.cpp
    LIBS binpick_test_support binpick_cell binpick_calib binpick_vision LABELS integration
    DOMAINS 1 TIMEOUT 120)
  # Hot standby: two detectors, one SIGKILLed mid-search.
  binpick_add_test(detector_standby_test SOURCES tests/detector_standby_test.cpp
    LIBS binpick_test_support binpick_cell binpick_calib binpick_vision LABELS fault
    DOMAINS 1 CROSS TIMEOUT 120)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(detector_process_test.${vendor} binpick-detector.${vendor})
    # The standby pair may be of any built vendor.
    foreach(peer IN LISTS BINPICK_VENDORS)
      add_dependencies(detector_standby_test.${vendor} binpick-detector.${peer})
    endforeach()
  endforeach()
endif()
