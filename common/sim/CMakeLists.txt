# common/sim: the simulation twin's parts (config/parts/*.yaml): meshes, features, collision
# boxes, mass and grasps; piles of them from Bullet physics.
find_package(Eigen3 REQUIRED)
# Bullet through pkg-config: its BulletConfig.cmake gives relative paths (DESIGN §7). Imported
# targets' headers are system headers, so Bullet's warnings stay out of ours.
find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet)
binpick_add_library(binpick_sim
  SOURCES src/part.cpp src/shape.cpp src/mesh.cpp src/model.cpp src/pile.cpp
  PUBLIC_LIBS binpick_config Eigen3::Eigen
  PRIVATE_LIBS PkgConfig::BULLET)
if(BINPICK_TESTS)
  binpick_add_test(part_test SOURCES tests/part_test.cpp LIBS binpick_sim binpick_test_headers
    LABELS unit NEUTRAL)
  binpick_add_test(pile_test SOURCES tests/pile_test.cpp LIBS binpick_sim binpick_test_headers
    LABELS unit NEUTRAL)
endif()
