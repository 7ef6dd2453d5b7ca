# The scaffold every service shares: flags, config errors, Heartbeat/ServiceStatus, shutdown.
# The bus backend comes with each executable (binpick_add_executable).
binpick_add_library(binpick_service SOURCES src/service.cpp
  PUBLIC_LIBS binpick_bus_api binpick_cell binpick_config binpick_log binpick_msg)
if(BINPICK_TESTS)
  binpick_add_test(service_test SOURCES tests/service_test.cpp
    LIBS binpick_service binpick_test_support LABELS unit)
endif()
