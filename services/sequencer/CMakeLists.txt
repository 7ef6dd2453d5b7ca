# binpick-sequencer: the strategy of the paper's Fig. 15 (DESIGN §1, §2, §6). The strategy, its
# settings and the pick journal have no bus and are tested on their own; the node is the bus
# and file edge, tested with fake peers on the real bus.
find_package(Eigen3 REQUIRED)
find_package(nlohmann_json REQUIRED)
binpick_find_opencv(core imgcodecs)

binpick_add_library(binpick_sequencer
  SOURCES settings.cpp journal.cpp strategy.cpp
  PUBLIC_LIBS binpick_msg binpick_geometry binpick_sim Eigen3::Eigen
  PRIVATE_LIBS binpick_config binpick_process nlohmann_json::nlohmann_json)
# The headers live next to main.cpp, so that the folder reads top to bottom.
target_include_directories(binpick_sequencer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
binpick_add_library(binpick_sequencer_node SOURCES sequencer_node.cpp
  PUBLIC_LIBS binpick_sequencer binpick_service binpick_cell
  PRIVATE_LIBS binpick_calib binpick_log opencv::core opencv::imgcodecs)

binpick_add_executable(binpick-sequencer SOURCES main.cpp LIBS binpick_sequencer_node)
target_compile_definitions(binpick-sequencer_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")

if(BINPICK_TESTS)
  binpick_add_test(sequencer_strategy_test SOURCES tests/strategy_test.cpp
    LIBS binpick_sequencer binpick_config binpick_test_headers LABELS unit NEUTRAL)
  binpick_add_test(sequencer_node_test SOURCES tests/sequencer_node_test.cpp
    LIBS binpick_sequencer_node binpick_calib binpick_test_support LABELS unit DOMAINS 8 TIMEOUT 180)
  binpick_add_test(sequencer_gateway_test SOURCES tests/sequencer_gateway_test.cpp
    LIBS binpick_sequencer_node binpick_calib binpick_test_support LABELS integration DOMAINS 1
    TIMEOUT 180)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_dependencies(sequencer_node_test.${vendor} binpick-sequencer.${vendor})
    add_dependencies(sequencer_gateway_test.${vendor} binpick-sim.${vendor}
      binpick-robot-gateway.${vendor})
  endforeach()
endif()
