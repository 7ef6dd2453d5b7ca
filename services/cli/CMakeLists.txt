find_package(nlohmann_json REQUIRED)
find_package(Eigen3 REQUIRED)
binpick_find_opencv(imgcodecs)
binpick_find_opencv(imgproc)
binpick_find_opencv(calib3d)
binpick_add_executable(binpick SOURCES main.cpp bench_transport.cpp sim_render.cpp bench_detector.cpp
  pattern_verbs.cpp calibrate_verbs.cpp cell_processes.cpp cell_prepare.cpp cell_run.cpp
  cell_control_verbs.cpp health_verb.cpp eval_accuracy.cpp eval_bins.cpp bins_totals.cpp eval_chaos.cpp fault_injection.cpp plot.cpp
  LIBS binpick_process binpick_cell binpick_render binpick_scenes binpick_vision binpick_calib
    binpick_pose opencv::imgproc opencv::imgcodecs opencv::calib3d
    nlohmann_json::nlohmann_json)
target_compile_definitions(binpick_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")
if(BINPICK_TESTS)
  binpick_add_test(cli_test SOURCES tests/cli_test.cpp
    LIBS binpick_test_support opencv::imgcodecs opencv::imgproc opencv::core Eigen3::Eigen nlohmann_json::nlohmann_json
    LABELS unit)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(cli_test.${vendor} binpick.${vendor})
  endforeach()
  # eval bins' totals from bin summaries.
  binpick_add_test(bins_totals_test NEUTRAL SOURCES tests/bins_totals_test.cpp bins_totals.cpp
    LIBS nlohmann_json::nlohmann_json LABELS unit)
  target_include_directories(bins_totals_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # The cell control verbs on their own, against a fake sequencer.
  binpick_add_test(cell_control_test SOURCES tests/cell_control_test.cpp cell_control_verbs.cpp
    LIBS binpick_test_support binpick_cell LABELS unit DOMAINS 2)
  target_include_directories(cell_control_test_objects PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # binpick health against the services' own scaffold (service::Runtime) on the real bus.
  binpick_add_test(health_test SOURCES tests/health_test.cpp health_verb.cpp
    LIBS binpick_test_support binpick_cell binpick_service LABELS unit DOMAINS 4)
  target_include_directories(health_test_objects PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  binpick_add_test(cell_prepare_cli_test SOURCES tests/cell_prepare_cli_test.cpp
    LIBS binpick_test_support LABELS unit DOMAINS 1)
  # The whole preparatory stage on the simulated cell: binpick starts this flavour's sim,
  # gateway and camera itself.
  binpick_add_test(cell_prepare_test SOURCES tests/cell_prepare_test.cpp
    LIBS binpick_test_support binpick_cell binpick_calib binpick_pose binpick_sim_world
      nlohmann_json::nlohmann_json
    LABELS integration DOMAINS 1 TIMEOUT 300)
  # binpick eval accuracy, a short run on the folder tests/e2e's fixture prepares.
  binpick_add_test(eval_accuracy_test SOURCES tests/eval_accuracy_test.cpp
    LIBS binpick_test_support opencv::imgcodecs opencv::core nlohmann_json::nlohmann_json
    LABELS integration TIMEOUT 180)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(eval_accuracy_test.${vendor} binpick.${vendor})
    set_tests_properties(eval_accuracy_test.${vendor} PROPERTIES FIXTURES_REQUIRED e2e_cell)
    set_property(TEST eval_accuracy_test.${vendor} APPEND PROPERTY ENVIRONMENT
      BINPICK_EVAL_DATA=${CMAKE_BINARY_DIR}/e2e/cell-data)
  endforeach()
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(cell_prepare_cli_test.${vendor} binpick.${vendor} binpick-sim.${vendor})
    add_dependencies(cell_prepare_test.${vendor} binpick.${vendor} binpick-sim.${vendor}
      binpick-robot-gateway.${vendor} binpick-camera.${vendor})
  endforeach()
endif()
