binpick_add_library(binpick_config SOURCES src/config.cpp src/args.cpp PUBLIC_LIBS yaml-cpp)
if(BINPICK_TESTS)
  add_subdirectory(tests)
endif()
