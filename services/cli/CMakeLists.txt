binpick_add_executable(binpick SOURCES main.cpp bench_transport.cpp LIBS binpick_process)
target_compile_definitions(binpick_objects PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")
