binpick_add_library(binpick_cell SOURCES src/cell_config.cpp src/cell_data.cpp
  PUBLIC_LIBS binpick_config binpick_geometry binpick_sim
  PRIVATE_LIBS binpick_calib)
if(BINPICK_TESTS)
  binpick_add_test(cell_config_test SOURCES tests/cell_config_test.cpp
    LIBS binpick_cell binpick_test_headers LABELS unit NEUTRAL)
  binpick_add_test(cell_data_test SOURCES tests/cell_data_test.cpp
    LIBS binpick_cell binpick_test_headers LABELS unit NEUTRAL)
endif()
