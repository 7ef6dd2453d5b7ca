binpick_add_library(binpick_cell SOURCES src/cell_config.cpp
  PUBLIC_LIBS binpick_config binpick_geometry binpick_sim)
if(BINPICK_TESTS)
  binpick_add_test(cell_config_test SOURCES tests/cell_config_test.cpp
    LIBS binpick_cell binpick_test_headers LABELS unit NEUTRAL)
endif()
