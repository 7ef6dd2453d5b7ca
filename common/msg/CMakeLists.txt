add_library(binpick_msg INTERFACE)
target_include_directories(binpick_msg INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
