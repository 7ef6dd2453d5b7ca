// Circle features on drawn holes with exact truth: a dark hole in a bright plate, its outline
// projected through the reference cell's left camera (distortion included), filled at 8x with
// sub-pixel vertices and averaged down (anti-aliased), blurred and noised as the twin's error
// model says. The truth is the projection of the circle's centre.
#include "binpick/vision/circle_feature.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "drawing.hpp"
#include "reference_cell.hpp"

namespace binpick::vision {
namespace {

using testing::Canvas;
using testing::Circle3d;
using testing::reference_cell;

const geometry::CameraModel& camera() { return reference_cell().nominal_rig.left; }

// A hole of `radius` whose plane is tilted by `tilt_deg` about an axis at `axis_deg` in the
// image plane, centred at `centre` (camera frame).
Circle3d tilted_hole(const Eigen::Vector3d& centre, double radius, double tilt_deg,
                     double axis_deg) {
  const Eigen::Vector3d axis(std::cos(axis_deg * M_PI / 180), std::sin(axis_deg * M_PI / 180), 0);
  return {centre, Eigen::AngleAxisd(tilt_deg * M_PI / 180, axis) * Eigen::Vector3d(0, 0, -1),
          radius};
}

// The plate at grey 170 with the hole at 40; `occluder` (image pixels) is another part at
// grey 230 lying over it, `specks` 2x2 px glints at 255; blur and noise of the twin.
cv::Mat draw(const Circle3d& hole, const std::vector<Eigen::Vector2d>& occluder = {},
             const std::vector<Eigen::Vector2d>& specks = {}) {
  Canvas canvas(camera(), 170);
  canvas.fill(hole, 40);
  if (!occluder.empty()) canvas.fill(occluder, 230);
  for (const auto& p : specks) canvas.speck(p, 255);
  return canvas.image(reference_cell().sim.blur_sigma_px, reference_cell().sim.image_noise_grey, 1);
}

// What a pose estimate `error_deg` off predicts (its centre 1.2 mm off as well).
CircleSearch search_from_pose(const Circle3d& hole, double error_deg) {
  const Eigen::Vector3d normal =
      Eigen::AngleAxisd(error_deg * M_PI / 180, Eigen::Vector3d::UnitX()) * hole.normal;
  return predicted_circle_search(camera(), hole.centre + Eigen::Vector3d(0.5e-3, -0.3e-3, 1e-3),
                                 normal, hole.radius);
}

Eigen::Vector2d true_centre(const Circle3d& hole) {
  return geometry::project(camera(), hole.centre);
}

TEST(Conic, PointsOfTheEllipseLieOnItAndAFrontalPlaneKeepsItsCentre) {
  const Ellipse e{{300.25, 200.5}, 90, 55, 0.4};
  const Eigen::Matrix3d c = conic_from_ellipse(e);
  for (int i = 0; i < 12; ++i) {
    const double t = i * M_PI / 6;
    const Eigen::Vector2d local(90 * std::cos(t), 55 * std::sin(t));
    const Eigen::Vector3d p((Eigen::Rotation2Dd(0.4) * local + e.centre).homogeneous());
    EXPECT_NEAR(p.dot(c * p), 0, 1e-12);
  }
  EXPECT_LT(Eigen::Vector3d(e.centre.homogeneous()).dot(c * e.centre.homogeneous()), 0);
  // A plane facing the camera has the line at infinity as its vanishing line: its pole is
  // the conic's centre.
  EXPECT_LT((projected_circle_centre(c, camera(), {0, 0, 1}) - e.centre).norm(), 1e-9);
  EXPECT_THROW(projected_circle_centre(c, camera(), {0, 0, 0}), VisionError);
}

// The case: a 30 mm-radius hole at 50° tilt at the fine-search distance. The ellipse
// centre misses the projected circle centre by ~2.9 px here; the pole corrects it to the
// accuracy of the fit when the normal is right, and the normal's error costs ~0.1 px per
// degree (printed), so the normal should come from a refined pose: 0.1° is the worst
// stereo-refined rotation error of object_frame_test.
TEST(CircleFeature, PerspectiveBiasOfALargeTiltedHoleIsCorrected) {
  const double z = reference_cell().poses.fine_distance;
  double worst_exact = 0, worst_corrected = 0, least_uncorrected = 1e9, worst_residual = 0;
  double seconds = 0;
  int runs = 0;
  for (double axis_deg : {0.0, 45.0, 90.0, 160.0}) {
    const Circle3d hole = tilted_hole({0.01, -0.005, z}, 0.03, 50, axis_deg);
    const cv::Mat image = draw(hole);
    for (double normal_error_deg : {0.0, 0.1, 1.0}) {
      const auto start = std::chrono::steady_clock::now();
      const CircleFeature f =
          find_circle_feature(image, camera(), search_from_pose(hole, normal_error_deg));
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      ++runs;
      const double corrected = (f.centre_px - true_centre(hole)).norm();
      const double uncorrected = (f.ellipse_centre_px - true_centre(hole)).norm();
      std::printf(
          "  tilt 50 deg about %5.1f deg, normal %.1f deg off: ellipse centre off "
          "%.3f px, corrected %.3f px; fit residual %.3f px, %d of %zu inliers\n",
          axis_deg, normal_error_deg, uncorrected, corrected, f.residual_px, f.inlier_count,
          f.edge_points.size());
      EXPECT_TRUE(f.perspective_corrected);
      if (normal_error_deg == 0.0) worst_exact = std::max(worst_exact, corrected);
      if (normal_error_deg == 0.1) worst_corrected = std::max(worst_corrected, corrected);
      if (normal_error_deg == 1.0) {
        EXPECT_LT(corrected, 0.2);
      }
      least_uncorrected = std::min(least_uncorrected, uncorrected);
      worst_residual = std::max(worst_residual, f.residual_px);
      EXPECT_EQ(f.inlier_count, static_cast<int>(f.edge_points.size()));
    }
  }
  std::printf("  find_circle_feature: %.2f ms per hole\n", seconds / runs * 1e3);
  EXPECT_LT(worst_exact, 0.03);
  EXPECT_LT(worst_corrected, 0.04);
  EXPECT_GT(least_uncorrected, 2.0);
  EXPECT_LT(worst_residual, 0.2);  // edge noise of 2 grey levels on a 130-level, 0.7 px edge
}

// A bright neighbour part covers a third of the hole's edge (no edge found there) and glints
// inside the hole give stronger edges than the hole's on other rays (outliers): the rest of
// the arc still gives the centre.
TEST(CircleFeature, PartialOcclusionAndOutliers) {
  const double z = reference_cell().poses.fine_distance;
  const Circle3d hole = tilted_hole({0.01, -0.005, z}, 0.03, 50, 30);
  const Eigen::Vector2d c = true_centre(hole);
  const CircleSearch search = search_from_pose(hole, 0.1);
  const CircleFeature clear = find_circle_feature(draw(hole), camera(), search);
  // A wide bar whose edge crosses the hole left of its centre.
  const std::vector<Eigen::Vector2d> bar{
      c + Eigen::Vector2d(-200, -150), c + Eigen::Vector2d(-40, -150),
      c + Eigen::Vector2d(-20, 150), c + Eigen::Vector2d(-200, 150)};
  // Glints 4 px inside the edge on the right-hand side.
  std::vector<Eigen::Vector2d> specks;
  const auto outline = hole.outline_px(camera(), 120);
  for (std::size_t i = 0; i < outline.size(); i += 2) {
    const Eigen::Vector2d p = outline[i];
    if (p.x() > c.x() + 10) specks.push_back(p + 4 * (c - p).normalized());
  }
  const CircleFeature f = find_circle_feature(draw(hole, bar, specks), camera(), search);
  const double corrected = (f.centre_px - c).norm();
  const int outliers = static_cast<int>(f.edge_points.size()) - f.inlier_count;
  std::printf(
      "  occluded + %zu glints: corrected centre off %.3f px (unoccluded %.3f px), "
      "residual %.3f px, %d inliers, %d outliers rejected (unoccluded: %d inliers)\n",
      specks.size(), corrected, (clear.centre_px - c).norm(), f.residual_px, f.inlier_count,
      outliers, clear.inlier_count);
  EXPECT_LT(corrected, 0.07);
  EXPECT_LT(f.inlier_count, 0.75 * clear.inlier_count);  // the occluded third is missing
  EXPECT_GE(outliers, 10);                               // the glints were found and rejected
  EXPECT_LT(f.residual_px, 0.2);
}

// A small hole seen face-on with only a circle estimate from the matcher (no pose yet).
TEST(CircleFeature, SmallHoleFromTheMatchersEstimateOnly) {
  const double z = reference_cell().poses.fine_distance;
  const Circle3d hole{{0.03, 0.02, z}, {0, 0, -1}, 6.5e-3};
  CircleSearch s;
  s.centre_px = true_centre(hole) + Eigen::Vector2d(1.5, -1.0);
  s.radius_px = 20;
  const CircleFeature f = find_circle_feature(draw(hole), camera(), s);
  EXPECT_FALSE(f.perspective_corrected);
  const double error = (f.centre_px - true_centre(hole)).norm();
  std::printf("  r 6.5 mm face-on: centre off %.3f px, residual %.3f px\n", error, f.residual_px);
  EXPECT_LT(error, 0.05);
}

TEST(CircleFeature, BadInputsAreClearErrors) {
  const cv::Mat blank(480, 640, CV_8UC1, cv::Scalar(170));
  CircleSearch s;
  s.centre_px = {320, 240};
  s.radius_px = 30;
  try {
    find_circle_feature(blank, camera(), s);
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("rays found an edge"), std::string::npos) << e.what();
  }
  EXPECT_THROW(find_circle_feature(cv::Mat(480, 640, CV_32F), camera(), s), VisionError);
  EXPECT_THROW(predicted_circle_search(camera(), {0, 0, 0.5}, {0, 0, 1}, 0), VisionError);
  EXPECT_THROW(predicted_circle_search(camera(), {0, 0, 0.01}, {1, 0, 0}, 0.03), VisionError);
  s.radius_px = 0;
  try {
    find_circle_feature(blank, camera(), s);
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("search.radius_px must be > 0"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace binpick::vision
