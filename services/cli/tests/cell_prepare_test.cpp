// `binpick cell prepare` end to end on a simulated cell: the real binpick-sim, robot gateway
// and camera (this flavour's), started by the tool itself. What it writes is scored against
// the simulation's truth here — which prepare itself never reads: the sim's true rig is the
// nominal one of config/cell.yaml perturbed by its seed, so only a real calibration gets
// close to it.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/calib/calib_io.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "world.hpp"

using namespace binpick;

namespace {

constexpr double kDeg = 180 / std::numbers::pi;

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * kDeg;
}

struct CameraError {
  double focal_px, principal_px;
};

CameraError error(const geometry::CameraModel& measured, const geometry::CameraModel& truth) {
  return {std::max(std::abs(measured.fx - truth.fx), std::abs(measured.fy - truth.fy)),
          std::hypot(measured.cx - truth.cx, measured.cy - truth.cy)};
}

TEST(CellPrepare, CalibratesAndRegistersTheSimulatedCellCloseToItsTrueRig) {
  // The processes read the source tree's config/ (a build tree outside it has none).
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
  const testkit::TempDir dir;
  const cell::CellData data(dir.path() + "/cell-data");
  const auto cell_file = testkit::source_dir() + "/config/cell.yaml";
  const auto tool = testkit::binary_path(bus::Participant::vendor(), "bin", "binpick");
  const auto command =
      tool + " cell prepare --config " + cell_file + " --parts wheel_hub,connecting_rod --data " +
      data.root().string() + " --domain " + std::to_string(testkit::next_domain()) +
      " --time-scale 50 --json " + dir.path() + "/prepare.json >" + dir.path() + "/out";
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::ifstream out(dir.path() + "/out");
  std::stringstream printed;
  printed << out.rdbuf();
  std::cout << printed.str() << "cell prepare took " << seconds << " s\n";
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << printed.str();

  ASSERT_TRUE(std::filesystem::is_regular_file(data.stereo_file()));
  ASSERT_TRUE(std::filesystem::is_regular_file(data.hand_eye_file()));
  EXPECT_TRUE(std::filesystem::is_regular_file(data.root() / "calibration" / "captures" /
                                               "station-33-right.png"));
  std::ifstream json_file(dir.path() + "/prepare.json");
  const auto report = nlohmann::json::parse(json_file);
  // 15 stereo stations (a steep one may lose the board in one image), 18 single-camera views.
  EXPECT_GE(report["calibration"]["pairs_used"], 15);
  EXPECT_GE(report["calibration"]["hand_eye"]["stations_used"], 24);

  // The simulation's truth, for scoring only.
  const auto cell = cell::load_cell_config(cell_file);
  const auto truth =
      geometry::perturbed_rig(cell.nominal_rig, cell.sim.rig_perturbation, cell.sim.seed);
  const auto rig = calib::read_stereo_file(data.stereo_file().string());
  const auto hand_eye = calib::read_hand_eye_file(data.hand_eye_file().string());

  for (const auto& [name, measured, true_one] :
       {std::tuple{"left", rig.left, truth.left}, {"right", rig.right, truth.right}}) {
    std::cout << name << " camera: fx " << measured.fx << " (true " << true_one.fx << ") fy "
              << measured.fy << " (" << true_one.fy << ") cx " << measured.cx << " (" << true_one.cx
              << ") cy " << measured.cy << " (" << true_one.cy << ") k1 " << measured.distortion[0]
              << " (" << true_one.distortion[0] << ")\n";
  }
  const auto left = error(rig.left, truth.left), right = error(rig.right, truth.right);
  const double baseline_mm =
      std::abs(rig.right_in_left.translation().norm() - truth.right_in_left.translation().norm()) *
      1e3;
  const double extrinsic_mm =
      (rig.right_in_left.translation() - truth.right_in_left.translation()).norm() * 1e3;
  const double extrinsic_deg = angle_deg(rig.right_in_left.linear(), truth.right_in_left.linear());
  const double hand_eye_mm =
      (hand_eye.translation() - truth.left_in_flange.translation()).norm() * 1e3;
  const double hand_eye_deg = angle_deg(hand_eye.linear(), truth.left_in_flange.linear());
  std::cout << "against the true rig: left focal " << left.focal_px << " px, principal point "
            << left.principal_px << " px; right " << right.focal_px << " px, " << right.principal_px
            << " px; baseline " << baseline_mm << " mm; right in left " << extrinsic_mm << " mm "
            << extrinsic_deg << " deg; hand-eye " << hand_eye_mm << " mm " << hand_eye_deg
            << " deg\n";
  const auto nominal_left = error(cell.nominal_rig.left, truth.left);
  const double nominal_hand_eye_mm =
      (cell.nominal_rig.left_in_flange.translation() - truth.left_in_flange.translation()).norm() *
      1e3;
  std::cout << "the nominal rig is off by: left focal " << nominal_left.focal_px
            << " px, principal point " << nominal_left.principal_px << " px; hand-eye "
            << nominal_hand_eye_mm << " mm "
            << angle_deg(cell.nominal_rig.left_in_flange.linear(), truth.left_in_flange.linear())
            << " deg\n";
  // Measured, not copied: closer to the truth than the nominal values on every figure, and
  // within about twice what was measured here over 5 runs (the images' noise differs every
  // run): focal 0.26-1.4 px, principal point 0.13-1.05 px, baseline 0.01 mm, right in left
  // 0.003-0.043 deg, hand-eye 0.04-0.49 mm and 0.010-0.025 deg.
  const auto nominal_right = error(cell.nominal_rig.right, truth.right);
  const double nominal_baseline_mm = std::abs(cell.nominal_rig.right_in_left.translation().norm() -
                                              truth.right_in_left.translation().norm()) *
                                     1e3;
  const double nominal_extrinsic_deg =
      angle_deg(cell.nominal_rig.right_in_left.linear(), truth.right_in_left.linear());
  const double nominal_hand_eye_deg =
      angle_deg(cell.nominal_rig.left_in_flange.linear(), truth.left_in_flange.linear());
  std::cout << "nominal right focal " << nominal_right.focal_px << " px, principal point "
            << nominal_right.principal_px << " px; baseline " << nominal_baseline_mm
            << " mm; right in left " << nominal_extrinsic_deg << " deg\n";
  for (const auto& [e, nominal] : {std::pair{left, nominal_left}, {right, nominal_right}}) {
    EXPECT_LT(e.focal_px, nominal.focal_px);
    EXPECT_LT(e.principal_px, nominal.principal_px);
    EXPECT_LT(e.focal_px, 2.5);
    EXPECT_LT(e.principal_px, 1.5);
  }
  EXPECT_LT(baseline_mm, nominal_baseline_mm);
  EXPECT_LT(extrinsic_deg, nominal_extrinsic_deg);
  EXPECT_LT(hand_eye_mm, nominal_hand_eye_mm);
  EXPECT_LT(hand_eye_deg, nominal_hand_eye_deg);
  EXPECT_LT(baseline_mm, 0.05);
  EXPECT_LT(extrinsic_deg, 0.1);
  EXPECT_LT(hand_eye_mm, 1.0);
  EXPECT_LT(hand_eye_deg, 0.06);

  // The registration: models, grasps and the reference pose against where the sim laid it.
  const auto registration = cell::read_registration(data, "wheel_hub");
  EXPECT_GE(registration.overview_models.size(), 2u);
  EXPECT_GE(registration.fine_models.size(), 1u);
  // The hub declares its bottom face's features: it is registered turned over too, and the
  // models say which face they show.
  const auto count_face = [](const std::vector<cell::RegisteredModel>& models, sim::Face face) {
    return std::count_if(models.begin(), models.end(),
                         [&](const auto& m) { return pose::model_face(m) == face; });
  };
  for (const auto* models : {&registration.overview_models, &registration.fine_models}) {
    EXPECT_GE(count_face(*models, sim::Face::top), 1);
    EXPECT_GE(count_face(*models, sim::Face::bottom), 1);
  }
  // And tipped over onto its rim (binpick-sim's reference-tipped scene), for the overview
  // only: its models see the bottom face leaning as the sim laid it (49.4 deg, from above and
  // from aside) and propped half way from there to on edge (69.7 deg, from above), measured.
  int tipped = 0, propped = 0;
  for (const auto& m : registration.overview_models) {
    ASSERT_TRUE(m.part_in_camera);
    const double lean_deg = sim::lean_from_flat(*m.part_in_camera) * kDeg;
    if (lean_deg < 5) continue;
    EXPECT_EQ(pose::model_face(m), sim::Face::bottom) << m.file;
    if (std::abs(lean_deg - 49.4) < 0.5) {
      ++tipped;
    } else {
      ++propped;
      EXPECT_NEAR(lean_deg, 69.7, 0.5) << m.file;
    }
  }
  EXPECT_EQ(tipped, 2);
  EXPECT_EQ(propped, 1);
  for (const auto& m : registration.fine_models) {
    EXPECT_LT(sim::lean_from_flat(*m.part_in_camera) * kDeg, 10) << m.file;
  }
  for (const auto& m : registration.fine_models) {
    if (pose::model_face(m) != sim::Face::bottom) continue;
    for (const auto& f : m.features) EXPECT_NE(f.id.find("_bottom"), std::string::npos) << f.id;
  }
  const auto part = sim::load_part(testkit::source_dir() + "/config/parts/wheel_hub.yaml");
  ASSERT_EQ(registration.grasps.size(), part.grasps.size());
  const Eigen::Isometry3d laid = sim::place_reference_part(cell.bin, 1);
  const double position_mm =
      (registration.reference_pose.translation() - laid.translation()).norm() * 1e3;
  const double tilt_deg =
      std::acos(std::clamp(registration.reference_pose.linear().col(2).dot(laid.linear().col(2)),
                           -1.0, 1.0)) *
      kDeg;
  std::cout << "reference pose against the truth: " << position_mm << " mm, axis " << tilt_deg
            << " deg\n";
  EXPECT_LT(position_mm, 1.0);
  EXPECT_LT(tilt_deg, 0.5);
  // A taught grasp is the part file's grasp on the reference part.
  EXPECT_TRUE(registration.grasps[0].tool_in_base.isApprox(
      registration.reference_pose * part.grasps[0].pose, 1e-9));

  // The connecting rod also stands on its edge (binpick-sim's reference-on-edge scene): two
  // overview models of it so (from above and from aside), its pose measured from the fine
  // pair's edges against where the sim stood it. A hub does not stand on its edge.
  const auto rod = cell::read_registration(data, "connecting_rod");
  EXPECT_EQ(std::count_if(rod.overview_models.begin(), rod.overview_models.end(),
                          [](const auto& m) { return m.on_edge; }),
            2);
  EXPECT_TRUE(std::none_of(registration.overview_models.begin(), registration.overview_models.end(),
                           [](const auto& m) { return m.on_edge; }));
  const auto rod_part = sim::make_part_model(
      sim::load_part(testkit::source_dir() + "/config/parts/connecting_rod.yaml"));
  const Eigen::Isometry3d stood =
      sim::place_reference_part(cell.bin, 1, sim::on_edge(rod_part.mesh));
  const auto& on_edge = report["parts"][1]["on_edge"]["pose"];
  ASSERT_TRUE(on_edge.contains("t_m")) << report["parts"][1]["on_edge"].dump();
  const Eigen::Vector3d rvec(on_edge["rvec_rad"][0], on_edge["rvec_rad"][1],
                             on_edge["rvec_rad"][2]);
  Eigen::Isometry3d measured(Eigen::AngleAxisd(rvec.norm(), rvec.normalized()));
  measured.translation() = Eigen::Vector3d(on_edge["t_m"][0], on_edge["t_m"][1], on_edge["t_m"][2]);
  const Eigen::Vector3d shank(0.075, 0, 0.01);
  const double on_edge_mm = ((measured * shank) - (stood * shank)).norm() * 1e3;
  std::cout << "the rod on its edge against the truth: " << on_edge_mm << " mm\n";
  EXPECT_LT(on_edge_mm, 1.5);
}

}  // namespace
