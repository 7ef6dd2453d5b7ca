add_subdirectory(cli)
add_subdirectory(sim)
add_subdirectory(robot_gateway)
add_subdirectory(camera)
