binpick_add_library(binpick_process SOURCES src/child.cpp src/memory.cpp)
