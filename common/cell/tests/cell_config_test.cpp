#include "binpick/cell/cell_config.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "binpick/config/config.hpp"
#include "binpick/testing/source_tree.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;

namespace {

std::string shipped() { return testkit::source_path("config/cell.yaml"); }
std::string brake_disc_cell() { return testkit::source_path("config/brake-disc-cell/cell.yaml"); }

std::string message_of(const std::string& text) {
  try {
    cell::parse_cell_config(config::load_string(text, "cell.yaml"));
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError>";
}

constexpr const char* minimal = R"(cell_id: c
bin: {inner_size_mm: [500, 380], wall_height_mm: 200, pose: {position_mm: [650, 0, 0], rpy_deg: [0, 0, 0]}}
camera: {width_px: 640, height_px: 480, focal_length_mm: 12, pixel_pitch_um: 7.4, baseline_mm: 100,
         hand_eye: {position_mm: [0, 0, 80], rpy_deg: [0, 0, 0]}}
)";

TEST(CellConfig, ShippedFileIsTheReferenceCell) {
  const auto cell = cell::load_cell_config(shipped());
  EXPECT_EQ(cell.cell_id, "cell-1");
  EXPECT_DOUBLE_EQ(cell.bin.inner_size_x, 0.5);
  EXPECT_DOUBLE_EQ(cell.bin.inner_size_y, 0.38);
  EXPECT_DOUBLE_EQ(cell.bin.wall_height, 0.2);
  EXPECT_NEAR(cell.nominal_rig.left.fx, 12 / 7.4e-3, 1e-9);  // ~1622 px
  EXPECT_DOUBLE_EQ(cell.nominal_rig.left.cx, 319.5);
  EXPECT_DOUBLE_EQ(cell.nominal_rig.left.distortion[0], -0.1);
  EXPECT_DOUBLE_EQ(cell.nominal_rig.right_in_left.translation().x(), 0.1);
  EXPECT_DOUBLE_EQ(cell.nominal_rig.left_in_flange.translation().z(), 0.08);
  EXPECT_DOUBLE_EQ(cell.poses.overview_height, 1.4);
  EXPECT_EQ(cell.sim.supersampling, 4);
  EXPECT_NEAR(cell.sim.robot_repeatability, 0.05e-3, 1e-12);
}

TEST(CellConfig, OverviewCameraLooksDownAtTheBinCentre) {
  for (const auto& [file, height] : {std::pair{shipped(), 1.4}, {brake_disc_cell(), 2.1}}) {
    SCOPED_TRACE(file);
    const auto cell = cell::load_cell_config(file);
    const auto camera = cell::overview_camera_pose(cell);
    const Eigen::Vector3d floor_centre = cell.bin.pose.translation();
    const Eigen::Vector3d in_camera = camera.inverse() * floor_centre;
    EXPECT_NEAR(in_camera.x(), 0, 1e-12);
    EXPECT_NEAR(in_camera.y(), 0, 1e-12);
    EXPECT_NEAR(in_camera.z(), height, 1e-12);
    const auto& c = cell.nominal_rig.left;
    // The whole bin is in view (DESIGN §7): its inner corners project inside the image.
    for (const double sx : {-1.0, 1.0}) {
      for (const double sy : {-1.0, 1.0}) {
        const Eigen::Vector3d corner =
            cell.bin.pose *
            Eigen::Vector3d(sx * cell.bin.inner_size_x / 2, sy * cell.bin.inner_size_y / 2, 0);
        const auto p = geometry::project(c, camera.inverse() * corner);
        EXPECT_GT(p.x(), 0);
        EXPECT_LT(p.x(), c.width - 1);
        EXPECT_GT(p.y(), 0);
        EXPECT_LT(p.y(), c.height - 1);
      }
    }
  }
}

// The disc cell's bin lies below the robot's base: the sim, the gateway and the planner beside
// its cell file share one workspace, which holds the overview pose and reaches the bin floor.
TEST(CellConfig, TheBrakeDiscCellsServicesShareAWorkspaceThatHoldsTheOverviewAndTheFloor) {
  const auto cell = cell::load_cell_config(brake_disc_cell());
  EXPECT_DOUBLE_EQ(cell.bin.inner_size_x, 0.8);
  EXPECT_DOUBLE_EQ(cell.bin.inner_size_y, 0.6);
  const auto dir = std::filesystem::path(brake_disc_cell()).parent_path();
  std::vector<double> workspace;
  for (const char* service : {"sim", "robot-gateway", "grasp-planner"}) {
    SCOPED_TRACE(service);
    const auto top = config::load_file((dir / (std::string(service) + ".yaml")).string())
                         .as_map({"workspace"})
                         .required("workspace")
                         .as_map({"min", "max"});
    auto both = top.required("min").as_numbers(3, -100, 100);
    const auto max = top.required("max").as_numbers(3, -100, 100);
    both.insert(both.end(), max.begin(), max.end());
    if (workspace.empty()) workspace = both;
    EXPECT_EQ(both, workspace);
  }
  const Eigen::Vector3d flange =
      (cell::overview_camera_pose(cell) * cell.nominal_rig.left_in_flange.inverse()).translation();
  for (int i = 0; i < 3; ++i) {
    EXPECT_GE(flange[i], workspace[i]);
    EXPECT_LE(flange[i], workspace[3 + i]);
  }
  // A part on the floor is taken with the flange 200 mm (the tool) above it.
  EXPECT_LT(workspace[2], cell.bin.pose.translation().z() + 0.2);
}

TEST(CellConfig, MinimalFileTakesDefaults) {
  const auto cell = cell::parse_cell_config(config::load_string(minimal, "cell.yaml"));
  EXPECT_DOUBLE_EQ(cell.poses.fine_distance, 0.5);
  EXPECT_EQ(cell.sim.seed, 1u);
  EXPECT_DOUBLE_EQ(cell.bin.wall_thickness, 0.01);
  EXPECT_TRUE(cell.controller.sim);
  EXPECT_EQ(cell.data_folder, "cell-data");
}

TEST(CellConfig, ControllerIsTheSimOrARealLink) {
  const auto tcp = cell::parse_cell_config(config::load_string(
      std::string(minimal) + "controller: {host: 10.0.0.7, port: 30800}\n", "cell.yaml"));
  EXPECT_FALSE(tcp.controller.sim);
  EXPECT_EQ(tcp.controller.host, "10.0.0.7");
  EXPECT_EQ(tcp.controller.port, 30800);
  const auto serial = cell::parse_cell_config(config::load_string(
      std::string(minimal) + "controller: {serial: /dev/ttyUSB0}\n", "cell.yaml"));
  EXPECT_EQ(serial.controller.serial, "/dev/ttyUSB0");
  EXPECT_EQ(
      message_of(std::string(minimal) + "controller: robot\n"),
      "cell.yaml:5: controller: expected sim, {host: H, port: P} or {serial: DEVICE, baud: B}");
}

TEST(CellConfig, BadValuesNameFileLineKeyAndProblem) {
  EXPECT_EQ(message_of(std::string(minimal) + "colour: red\n"),
            "cell.yaml:5: colour: unknown key (expected one of cell_id, data_folder, controller, "
            "bin, camera, poses, sim)");
  EXPECT_EQ(message_of(
                std::string(minimal).replace(std::string(minimal).find("[500, 380]"), 10, "[500]")),
            "cell.yaml:2: bin.inner_size_mm: expected a list of 2 numbers, got 1");
  EXPECT_EQ(message_of(std::string(minimal).replace(std::string(minimal).find("width_px: 640"), 13,
                                                    "width_px: -5")),
            "cell.yaml:3: camera.width_px: expected an integer in [16, 8192], got -5");
  EXPECT_EQ(message_of("cell_id: \"\"\n"), "cell.yaml:1: cell_id: expected a non-empty cell id");
  EXPECT_NE(message_of(std::string(minimal) + "sim: {supersampling: 9}\n")
                .find("sim.supersampling: expected an integer in [1, 8], got 9"),
            std::string::npos);
}

}  // namespace
