// Stereo calibration from chessboard pairs rendered by the twin through the cell's true
// (perturbed) rig recovers that rig; the paper's DLT; clear errors on bad input.
#include <gtest/gtest.h>

#include <cstdlib>
#include <iomanip>
#include <iostream>
#include <opencv2/calib3d.hpp>

#include "binpick/calib/calibration.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/testing/source_tree.hpp"

using namespace binpick;

namespace {

constexpr double deg = M_PI / 180;

// The twin's true rig: the nominal one of config/cell.yaml perturbed by the sim's seed.
struct Twin {
  cell::CellConfig cell;
  geometry::StereoRig truth;
};

Twin twin() {
  Twin t;
  t.cell = cell::load_cell_config(testkit::source_path("config/cell.yaml"));
  t.truth =
      geometry::perturbed_rig(t.cell.nominal_rig, t.cell.sim.rig_perturbation, t.cell.sim.seed);
  return t;
}

const calib::BoardSpec board{8, 5, 0.012};

// Whether the board's squares and half its white frame project into the camera's image.
bool in_view(const geometry::CameraModel& c, const Eigen::Isometry3d& board_in_camera) {
  const double s = board.square_m;
  for (const double x : {-1.5 * s, (board.inner_cols + 0.5) * s}) {
    for (const double y : {-1.5 * s, (board.inner_rows + 0.5) * s}) {
      for (double f = 0; f <= 1.0; f += 0.25) {  // edges too: distortion bends them
        const Eigen::Vector3d p = board_in_camera * Eigen::Vector3d(x, y * f, 0);
        const Eigen::Vector3d q = board_in_camera * Eigen::Vector3d(x * f, y, 0);
        for (const auto& v : {p, q}) {
          if (v.z() <= 0) return false;
          const Eigen::Vector2d uv = geometry::project(c, v);
          if (uv.x() < 4 || uv.y() < 4 || uv.x() > c.width - 5 || uv.y() > c.height - 5) {
            return false;
          }
        }
      }
    }
  }
  return true;
}

// The board's pose in the left camera: its centre at `centre`, tilted by rx, ry, rz (deg).
Eigen::Isometry3d board_at(const Eigen::Vector3d& centre, double rx, double ry, double rz) {
  const Eigen::Vector3d middle((board.inner_cols - 1) * board.square_m / 2,
                               (board.inner_rows - 1) * board.square_m / 2, 0);
  return Eigen::Translation3d(centre) * Eigen::AngleAxisd(rz * deg, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(ry * deg, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(rx * deg, Eigen::Vector3d::UnitX()) * Eigen::Translation3d(-middle);
}

struct Views {
  std::vector<cv::Mat> left, right;
  std::vector<bool> both;  // the whole board in both images
};

// Pairs at 0.66-0.74 m tilted by up to 40 deg in the cameras' common field, and pairs at
// 0.55 m towards the outer side of one camera's image (the other sees too little of the
// board): those give that camera's intrinsics the image borders and must be rejected as
// pairs. Placements that neither camera sees whole are left out.
Views render_views(const Twin& t) {
  render::Renderer renderer;
  render::RenderOptions options;
  options.supersampling = t.cell.sim.supersampling;
  options.blur_sigma_px = t.cell.sim.blur_sigma_px;
  options.noise_sigma = t.cell.sim.image_noise_grey;
  options.specular = 0;  // a calibration board is matte
  options.exposure = 1.6;
  const double b = t.truth.right_in_left.translation().x();
  struct Placement {
    double x, y, z, rx, ry, rz;
  };
  std::vector<Placement> placements;
  const double tilts[][2] = {{40, 0},   {-40, 0},  {0, 40},    {0, -40}, {30, 30},
                             {-30, 30}, {30, -30}, {-30, -30}, {0, 0}};
  for (const double z : {0.66, 0.74}) {
    for (const double y : {-0.025, 0.025}) {
      for (const auto& tilt : tilts) {
        placements.push_back({b / 2, y, z, tilt[0], tilt[1], y > 0 ? 10.0 : -10.0});
      }
    }
  }
  for (const double x : {-0.035, b + 0.035}) {
    for (const double y : {-0.03, 0.0, 0.03}) {
      for (const auto& tilt : tilts) {
        if (tilt[0] != 0 || tilt[1] != 0) placements.push_back({x, y, 0.55, tilt[0], tilt[1], 0});
      }
    }
  }
  Views v;
  const Eigen::Isometry3d left_pose = Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d right_pose = t.truth.right_in_left;
  for (const auto& p : placements) {
    render::Chessboard target;
    target.inner_cols = board.inner_cols;
    target.inner_rows = board.inner_rows;
    target.square_m = board.square_m;
    target.pose = board_at({p.x, p.y, p.z}, p.rx, p.ry, p.rz);
    const bool l = in_view(t.truth.left, target.pose);
    const bool r = in_view(t.truth.right, right_pose.inverse() * target.pose);
    if (!l && !r) continue;
    options.noise_seed = v.left.size() * 2 + 1;
    v.left.push_back(renderer.render(t.truth.left, left_pose, {}, {target}, options).grey);
    options.noise_seed += 1;
    v.right.push_back(renderer.render(t.truth.right, right_pose, {}, {target}, options).grey);
    v.both.push_back(l && r);
  }
  return v;
}

TEST(Stereo, RenderedPairsRecoverTheTwinsTrueRig) {
  const auto t = twin();
  const auto views = render_views(t);
  const auto pairs = std::count(views.both.begin(), views.both.end(), true);
  std::cout << views.left.size() << " pairs rendered, " << pairs
            << " with the whole board in both images\n";
  ASSERT_GE(pairs, 15);
  ASSERT_GE(views.left.size() - static_cast<std::size_t>(pairs), 6u);
  const auto s = calib::calibrate_stereo(views.left, views.right, board);

  std::cout << std::fixed << std::setprecision(4) << "stereo RMS " << s.rms_px << " px over "
            << s.pairs.size() << " pairs (left mono " << s.left.rms_px << " px, "
            << s.left.views.size() << " views; right mono " << s.right.rms_px << " px, "
            << s.right.views.size() << " views)\n";
  for (const auto& r : s.rejected)
    std::cout << "pair " << r.index << " rejected: " << r.reason << "\n";
  for (std::size_t i = 0; i < views.both.size(); ++i) {
    const bool rejected = std::any_of(s.rejected.begin(), s.rejected.end(),
                                      [&](const auto& r) { return r.index == i; });
    EXPECT_EQ(rejected, !views.both[i]) << "pair " << i;
  }
  for (const auto& [name, got, want] : {std::tuple{"left", s.rig.left, t.truth.left},
                                        std::tuple{"right", s.rig.right, t.truth.right}}) {
    const double efx = (got.fx - want.fx) / want.fx * 100;
    const double efy = (got.fy - want.fy) / want.fy * 100;
    const double ecx = got.cx - want.cx, ecy = got.cy - want.cy;
    std::cout << name << ": fx " << got.fx << " (true " << want.fx << ", " << efx << " %), fy "
              << got.fy << " (" << want.fy << ", " << efy << " %), cx " << got.cx << " (" << want.cx
              << ", " << ecx << " px), cy " << got.cy << " (" << want.cy << ", " << ecy
              << " px), k1 " << got.distortion[0] << " (" << want.distortion[0] << "), k2 "
              << got.distortion[1] << "\n";
    EXPECT_LT(std::abs(efx), 0.1) << name;
    EXPECT_LT(std::abs(efy), 0.1) << name;
    EXPECT_LT(std::abs(ecx), 1.0) << name;
    EXPECT_LT(std::abs(ecy), 1.0) << name;
  }
  const double baseline = s.rig.right_in_left.translation().norm() * 1e3;
  const double true_baseline = t.truth.right_in_left.translation().norm() * 1e3;
  const double rotation =
      Eigen::AngleAxisd(s.rig.right_in_left.linear().transpose() * t.truth.right_in_left.linear())
          .angle() /
      deg;
  const double translation =
      (s.rig.right_in_left.translation() - t.truth.right_in_left.translation()).norm() * 1e3;
  std::cout << "baseline " << baseline << " mm (true " << true_baseline << ", "
            << baseline - true_baseline << " mm); right in left: " << translation << " mm, "
            << rotation << " deg from the truth\n";
  EXPECT_LT(std::abs(baseline - true_baseline), 0.2);
  EXPECT_LT(rotation, 0.05);
  EXPECT_LT(s.rms_px, 0.1);

  // P_R maps a point of the left camera's frame to where the right camera sees it.
  const Eigen::Vector3d point(0.03, -0.02, 0.55);
  const cv::Vec4d x(point.x(), point.y(), point.z(), 1);
  const cv::Vec3d pr = s.projection_right * x;
  const Eigen::Vector3d in_right = s.rig.right_in_left.inverse() * point;
  auto pinhole = s.rig.right;
  pinhole.distortion = {};
  const Eigen::Vector2d expected = geometry::project(pinhole, in_right);
  EXPECT_NEAR(pr[0] / pr[2], expected.x(), 1e-9);
  EXPECT_NEAR(pr[1] / pr[2], expected.y(), 1e-9);
}

TEST(Stereo, NoBoardFoundAnywhereIsAClearError) {
  const std::vector<cv::Mat> blank(4, cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  try {
    calib::calibrate_stereo(blank, blank, board);
    FAIL() << "no error";
  } catch (const calib::CalibrationError& e) {
    EXPECT_STREQ(e.what(),
                 "chessboard 8x5 found in 0 of 4 views of the left image: calibration needs at "
                 "least 3");
  }
}

// The paper's way: a jig's corners taught with the robot (two heights: a DLT needs depth)
// seen by a pinhole camera with 0.1 px noise.
TEST(Stereo, PapersDltFromTaughtPointsRecoversCameraAndPose) {
  geometry::CameraModel camera;
  camera.fx = 1619.5;
  camera.fy = 1624.0;
  camera.cx = 321.0;
  camera.cy = 238.0;
  const Eigen::Isometry3d camera_in_base = Eigen::Translation3d(0.65, 0.02, 0.55) *
                                           Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()) *
                                           Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY());
  std::vector<Eigen::Vector3d> points;
  std::vector<cv::Point2d> pixels;
  cv::RNG rng(3);
  for (const double z : {0.0, 0.06}) {
    for (int r = 0; r < 6; ++r) {
      for (int c = 0; c < 9; ++c) {
        const Eigen::Vector3d p(0.6 + 0.012 * c, -0.03 + 0.012 * r, z);
        const Eigen::Vector2d uv = geometry::project(camera, camera_in_base.inverse() * p);
        points.push_back(p);
        pixels.emplace_back(uv.x() + rng.gaussian(0.1), uv.y() + rng.gaussian(0.1));
      }
    }
  }
  const auto d = calib::calibrate_dlt(points, pixels, {640, 480});
  const double position =
      (d.camera_in_reference.translation() - camera_in_base.translation()).norm() * 1e3;
  const double angle =
      Eigen::AngleAxisd(d.camera_in_reference.linear().transpose() * camera_in_base.linear())
          .angle() /
      deg;
  std::cout << std::fixed << std::setprecision(4) << "DLT: rms " << d.rms_px << " px, fx "
            << d.camera.fx << " fy " << d.camera.fy << " cx " << d.camera.cx << " cy "
            << d.camera.cy << ", camera " << position << " mm " << angle << " deg from truth\n";
  EXPECT_LT(d.rms_px, 0.15);
  EXPECT_NEAR(d.camera.fx, camera.fx, 0.01 * camera.fx);
  EXPECT_NEAR(d.camera.fy, camera.fy, 0.01 * camera.fy);
  EXPECT_NEAR(d.camera.cx, camera.cx, 10);
  EXPECT_NEAR(d.camera.cy, camera.cy, 10);
  EXPECT_LT(position, 5.0);
  EXPECT_LT(angle, 0.5);

  std::vector<Eigen::Vector3d> flat(points.begin(), points.begin() + 54);
  std::vector<cv::Point2d> flat_pixels(pixels.begin(), pixels.begin() + 54);
  try {
    calib::calibrate_dlt(flat, flat_pixels, {640, 480});
    FAIL() << "no error";
  } catch (const calib::CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("lie in one plane"), std::string::npos) << e.what();
  }
}

}  // namespace
