binpick_add_library(binpick_log SOURCES src/log.cpp)
if(BINPICK_TESTS)
  add_subdirectory(tests)
endif()
