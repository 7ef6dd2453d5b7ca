// Hand-eye calibration on real data (ViSP's Franka Panda + RealSense stations) against
// ViSP's published result, on synthetic stations against known truth, and its clear errors.
#include "binpick/calib/hand_eye.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "binpick/calib/calib_io.hpp"
#include "binpick/testing/source_tree.hpp"

using namespace binpick;

namespace {

constexpr double deg = M_PI / 180;

std::string visp_dir() { return testkit::source_path("../shared/data/visp-eye-in-hand"); }

// ViSP's tutorial result on the same data (its README): eMc.
Eigen::Isometry3d visp_camera_in_flange() {
  return calib::pose_from_rotation_vector({0.057715, -0.033925, -0.042277},
                                          {0.0017835, 0.0091737, 1.5817824});
}

struct PoseError {
  double mm = 0;
  double deg = 0;
};

PoseError pose_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return {(a.translation() - b.translation()).norm() * 1e3,
          Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() / deg};
}

const calib::BoardSpec visp_board{9, 6, 0.0236};

// The 8 stations of the ViSP folder, read as the CLI reads them.
struct RealData {
  geometry::CameraModel camera;
  std::vector<calib::HandEyeStation> stations;
};

RealData real_data() {
  const auto dir = visp_dir();
  if (!std::filesystem::is_directory(dir)) throw std::runtime_error(dir + ": no such folder");
  RealData d;
  d.camera = calib::read_intrinsics(dir + "/franka_camera.xml");
  for (int i = 1; i <= 8; ++i) {
    const auto image =
        cv::imread(dir + "/franka_image-" + std::to_string(i) + ".png", cv::IMREAD_GRAYSCALE);
    const auto corners = calib::find_corners(image, visp_board);
    EXPECT_TRUE(corners) << "board not found in franka_image-" << i;
    if (!corners) continue;
    d.stations.push_back(
        {calib::read_visp_pose(dir + "/franka_pose_rPe_" + std::to_string(i) + ".yaml"), *corners});
  }
  return d;
}

TEST(HandEye, RealStationsLandNearViSPsPublishedResultWithEveryMethod) {
  const auto data = real_data();
  ASSERT_EQ(data.stations.size(), 8u);
  EXPECT_NEAR(data.camera.fx, 607.593, 1e-3);
  const auto visp = visp_camera_in_flange();
  std::cout << std::fixed << std::setprecision(3);
  for (const auto method :
       {calib::HandEyeMethod::park, calib::HandEyeMethod::horaud, calib::HandEyeMethod::tsai,
        calib::HandEyeMethod::andreff, calib::HandEyeMethod::daniilidis}) {
    calib::HandEyeOptions options;
    options.method = method;
    const auto r = calib::calibrate_hand_eye(data.stations, data.camera, visp_board, options);
    const auto closed = pose_error(r.closed_form, visp);
    const auto refined = pose_error(r.camera_in_flange, visp);
    std::cout << std::setw(10) << calib::method_name(method) << ": closed form " << closed.mm
              << " mm " << closed.deg << " deg (" << r.closed_form_reprojection_rms_px
              << " px), refined " << refined.mm << " mm " << refined.deg << " deg ("
              << r.reprojection_rms_px << " px); residual " << r.residual_mm << " mm "
              << r.residual_deg << " deg (flange sigma " << r.flange_sigma_mm << " mm "
              << r.flange_sigma_deg << " deg)\n";
    EXPECT_EQ(r.stations_used, 8);
    EXPECT_LT(refined.mm, 5.0) << calib::method_name(method);
    EXPECT_LT(refined.deg, 0.5) << calib::method_name(method);
  }
}

TEST(HandEye, NotEnoughStationsIsAClearError) {
  const auto data = real_data();
  ASSERT_GE(data.stations.size(), 2u);
  const std::vector<calib::HandEyeStation> two(data.stations.begin(), data.stations.begin() + 2);
  try {
    calib::calibrate_hand_eye(two, data.camera, visp_board);
    FAIL() << "no error";
  } catch (const calib::CalibrationError& e) {
    EXPECT_STREQ(e.what(), "hand-eye: 2 stations; AX = XB needs at least 3 (two relative motions)");
  }
}

// Synthetic stations around a board 0.5 m below the flange: truth known exactly.
struct Synthetic {
  Eigen::Isometry3d camera_in_flange;
  Eigen::Isometry3d target_in_base;
  geometry::CameraModel camera;
  calib::BoardSpec board{8, 5, 0.02};
  std::vector<Eigen::Isometry3d> flange;
  std::vector<Eigen::Isometry3d> target_in_camera;
  std::vector<calib::HandEyeStation> stations;
};

// rpy per station (deg): rotations about x, y and z, or only about one axis.
Synthetic synthetic(const std::vector<Eigen::Vector3d>& rpy_deg, double noise_px) {
  Synthetic s;
  s.camera_in_flange = calib::pose_from_rotation_vector({-0.05, 0.01, 0.08}, {0.01, -0.02, 0.03});
  s.target_in_base = calib::pose_from_rotation_vector({0.6, 0.05, 0.0}, {M_PI, 0, 0});
  s.camera.fx = 1621.0;
  s.camera.fy = 1623.0;
  s.camera.cx = 318.0;
  s.camera.cy = 241.0;
  s.camera.distortion = {-0.1, 0, 0, 0, 0};
  cv::RNG rng(7);                               // OpenCV's generator: the same draws everywhere
  const Eigen::Vector3d centre(0.07, 0.04, 0);  // of the board in its own frame
  for (const auto& a : rpy_deg) {
    // Camera 0.5 m above the board centre, looking down, turned by `a` about the centre.
    const Eigen::Matrix3d turn = (Eigen::AngleAxisd(a.z() * deg, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(a.y() * deg, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(a.x() * deg, Eigen::Vector3d::UnitX()))
                                     .toRotationMatrix();
    Eigen::Isometry3d camera_in_target = Eigen::Isometry3d::Identity();
    camera_in_target.linear() = turn;
    camera_in_target.translation() = centre - turn * Eigen::Vector3d(0, 0, 0.5);
    const Eigen::Isometry3d camera_in_base = s.target_in_base * camera_in_target;
    const Eigen::Isometry3d flange = camera_in_base * s.camera_in_flange.inverse();
    calib::HandEyeStation station{flange, {}};
    for (const auto& p : calib::board_points(s.board)) {
      const Eigen::Vector2d uv =
          geometry::project(s.camera, camera_in_target.inverse() * Eigen::Vector3d(p.x, p.y, p.z));
      station.corners.emplace_back(static_cast<float>(uv.x() + rng.gaussian(noise_px)),
                                   static_cast<float>(uv.y() + rng.gaussian(noise_px)));
    }
    s.flange.push_back(flange);
    s.target_in_camera.push_back(camera_in_target.inverse());
    s.stations.push_back(station);
  }
  return s;
}

const std::vector<Eigen::Vector3d> diverse{{0, 0, 0},   {15, 0, 10},  {-15, 5, -20},
                                           {0, 15, 30}, {5, -15, -5}, {-10, -10, 45},
                                           {12, 12, 0}, {-8, 14, -35}};

// The simulated robot is exact here: the refinement is told so (flange poses held to 1 um
// and 1e-4 deg). OpenCV 4.6's Andreff fails on these stations with a clear error.
TEST(HandEye, SyntheticStationsWithCornerNoiseRecoverTheTruth) {
  const auto s = synthetic(diverse, 0.1);
  std::cout << std::fixed << std::setprecision(4);
  for (const auto method :
       {calib::HandEyeMethod::park, calib::HandEyeMethod::horaud, calib::HandEyeMethod::tsai,
        calib::HandEyeMethod::andreff, calib::HandEyeMethod::daniilidis}) {
    calib::HandEyeOptions options;
    options.method = method;
    options.flange_sigma_mm = 1e-3;
    options.flange_sigma_deg = 1e-4;
    calib::HandEyeCalibration r;
    try {
      r = calib::calibrate_hand_eye(s.stations, s.camera, s.board, options);
    } catch (const calib::CalibrationError& e) {
      std::cout << std::setw(10) << calib::method_name(method) << ": " << e.what() << "\n";
      EXPECT_EQ(method, calib::HandEyeMethod::andreff) << e.what();
      EXPECT_NE(std::string(e.what()).find("andreff closed form failed"), std::string::npos);
      continue;
    }
    const auto closed = pose_error(r.closed_form, s.camera_in_flange);
    const auto refined = pose_error(r.camera_in_flange, s.camera_in_flange);
    std::cout << std::setw(10) << calib::method_name(method) << ": closed form " << closed.mm
              << " mm " << closed.deg << " deg, refined " << refined.mm << " mm " << refined.deg
              << " deg, " << r.reprojection_rms_px << " px\n";
    EXPECT_LT(refined.mm, 0.1) << calib::method_name(method);
    EXPECT_LT(refined.deg, 0.03) << calib::method_name(method);
    // 0.1 px in u and in v: 0.14 px a corner.
    EXPECT_NEAR(r.reprojection_rms_px, 0.1 * std::sqrt(2.0), 0.02);
  }
}

TEST(HandEye, PapersSingleJigFormulaIsExactOnExactPoses) {
  const auto s = synthetic(diverse, 0);
  for (std::size_t i = 0; i < s.flange.size(); ++i) {
    const auto x = calib::hand_eye_from_jig(s.flange[i], s.target_in_base, s.target_in_camera[i]);
    const auto e = pose_error(x, s.camera_in_flange);
    EXPECT_LT(e.mm, 1e-9);
    EXPECT_LT(e.deg, 1e-9);
  }
}

// The paper's eq. 7 on the real stations: the jig's pose in the base from the other seven
// stations (as if taught), eHc from the one left out; compared with ViSP's eMc.
TEST(HandEye, PapersSingleJigFormulaOnRealStationsLeftOutOneByOne) {
  const auto data = real_data();
  ASSERT_EQ(data.stations.size(), 8u);
  const auto visp = visp_camera_in_flange();
  double worst_mm = 0, worst_deg = 0;
  for (std::size_t i = 0; i < data.stations.size(); ++i) {
    auto others = data.stations;
    others.erase(others.begin() + static_cast<long>(i));
    const auto taught = calib::calibrate_hand_eye(others, data.camera, visp_board).target_in_base;
    const auto seen = calib::board_pose(data.stations[i].corners, data.camera, visp_board);
    const auto e =
        pose_error(calib::hand_eye_from_jig(data.stations[i].flange_in_base, taught, seen), visp);
    std::cout << "eq. 7 from station " << i + 1 << ": " << e.mm << " mm " << e.deg
              << " deg from ViSP's eMc\n";
    worst_mm = std::max(worst_mm, e.mm);
    worst_deg = std::max(worst_deg, e.deg);
  }
  // Measured: worst 9.0 mm and 0.85 deg, as the stations disagree by ~5 mm and ~0.46 deg.
  EXPECT_LT(worst_mm, 12.0);
  EXPECT_LT(worst_deg, 1.2);
}

TEST(HandEye, RotationsAboutOneAxisOnlyAreAClearError) {
  const auto s = synthetic({{0, 0, 0}, {0, 0, 20}, {0, 0, -30}, {0, 0, 45}}, 0.1);
  try {
    calib::calibrate_hand_eye(s.stations, s.camera, s.board);
    FAIL() << "no error";
  } catch (const calib::CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate stations: the rotations between stations are "
                                         "all about one axis"),
              std::string::npos)
        << e.what();
  }
}

TEST(HandEye, StationsThatBarelyRotateAreAClearError) {
  const auto s = synthetic({{0, 0, 0}, {1, 0, 0}, {0, 1, 2}, {0.5, 0.5, 0}}, 0.1);
  try {
    calib::solve_ax_xb(s.flange, s.target_in_camera);
    FAIL() << "no error";
  } catch (const calib::CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("the largest rotation between two stations is"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
