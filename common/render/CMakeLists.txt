find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
binpick_find_opencv(core imgproc calib3d)

# Only OSMesa provides GL here: with libGL first, GL calls bypass the OSMesa context.
binpick_add_library(binpick_render SOURCES src/renderer.cpp src/truth.cpp src/cell_scene.cpp
  PUBLIC_LIBS binpick_sim binpick_geometry binpick_cell opencv::core PRIVATE_LIBS binpick_process PkgConfig::OSMESA opencv::imgproc opencv::calib3d)
if(BINPICK_TESTS)
  binpick_add_test(render_test SOURCES tests/render_test.cpp
    LIBS binpick_render opencv::calib3d opencv::imgproc LABELS unit NEUTRAL)
endif()
