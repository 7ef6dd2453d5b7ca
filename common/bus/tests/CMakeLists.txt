binpick_add_test(qos_config_test SOURCES qos_config_test.cpp LIBS binpick_bus_core binpick_test_headers LABELS unit NEUTRAL)
binpick_add_test(bus_test SOURCES bus_test.cpp LIBS binpick_test_support LABELS unit DOMAINS 6)
