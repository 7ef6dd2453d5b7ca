# binpick-camera: CaptureRequest -> StereoFrame (DESIGN §2). The backends (sim renderer, files,
# V4L2) are the image edge; the node is the bus edge and takes any backend, so its tests
# replay files with fake peers on the real bus.
find_package(Eigen3 REQUIRED)
binpick_find_opencv(core imgproc imgcodecs videoio)

binpick_add_library(binpick_camera
  SOURCES camera_node.cpp sim_backend.cpp files_backend.cpp v4l2_backend.cpp
  PUBLIC_LIBS binpick_service binpick_render binpick_sim binpick_geometry opencv::core
    opencv::videoio
  PRIVATE_LIBS binpick_config opencv::imgproc opencv::imgcodecs)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_camera PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

binpick_add_executable(binpick-camera SOURCES main.cpp LIBS binpick_camera binpick_config)
target_compile_definitions(binpick-camera_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(camera_node_test SOURCES tests/camera_node_test.cpp
    LIBS binpick_camera binpick_test_support opencv::imgcodecs LABELS unit DOMAINS 3)
  binpick_add_test(camera_process_test SOURCES tests/camera_process_test.cpp
    LIBS binpick_test_support binpick_cell binpick_geometry LABELS integration DOMAINS 1
    CROSS TIMEOUT 120)
  # Every flavour's processes: the cross-vendor variants start the other vendor's.
  foreach(vendor IN LISTS BINPICK_VENDORS)
    foreach(peer IN LISTS BINPICK_VENDORS)
      add_dependencies(camera_process_test.${vendor} binpick-camera.${peer}
        binpick-robot-gateway.${peer} binpick-sim.${peer})
    endforeach()
  endforeach()
endif()
