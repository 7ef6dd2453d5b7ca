binpick_add_test(config_test SOURCES config_test.cpp args_test.cpp LIBS binpick_config binpick_test_headers LABELS unit NEUTRAL)
