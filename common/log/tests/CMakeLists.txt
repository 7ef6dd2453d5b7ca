binpick_add_test(log_test SOURCES log_test.cpp LIBS binpick_log LABELS unit NEUTRAL)
