binpick_add_library(binpick_process SOURCES src/child.cpp src/memory.cpp src/supervisor.cpp src/durable_file.cpp)
if(BINPICK_TESTS)
  binpick_add_test(supervisor_test SOURCES tests/supervisor_test.cpp
    LIBS binpick_process binpick_test_headers LABELS unit NEUTRAL)
endif()
