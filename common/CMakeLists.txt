add_subdirectory(msg)
add_subdirectory(log)
add_subdirectory(config)
add_subdirectory(bus)
