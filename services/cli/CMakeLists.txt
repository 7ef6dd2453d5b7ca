find_package(nlohmann_json REQUIRED)
find_package(Eigen3 REQUIRED)
binpick_find_opencv(imgcodecs)
binpick_find_opencv(imgproc)
binpick_add_executable(binpick SOURCES main.cpp bench_transport.cpp sim_render.cpp bench_detector.cpp
  pattern_verbs.cpp calibrate_verbs.cpp
  LIBS binpick_process binpick_cell binpick_render binpick_scenes binpick_vision binpick_calib opencv::imgproc opencv::imgcodecs
    nlohmann_json::nlohmann_json)
target_compile_definitions(binpick_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")
if(BINPICK_TESTS)
  binpick_add_test(cli_test SOURCES tests/cli_test.cpp
    LIBS binpick_test_support opencv::imgcodecs opencv::imgproc opencv::core Eigen3::Eigen nlohmann_json::nlohmann_json
    LABELS unit)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(cli_test.${vendor} binpick.${vendor})
  endforeach()
endif()
