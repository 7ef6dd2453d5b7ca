// Triangulation on the reference cell's nominal rig (distortion k1 = -0.1) against exact
// truth, and with 0.1 px noise against the depth noise the rig's geometry predicts.
#include "binpick/vision/triangulation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "reference_cell.hpp"

namespace binpick::vision {
namespace {

using testing::PixelNoise;
using testing::reference_cell;

const geometry::StereoRig& rig() { return reference_cell().nominal_rig; }

// A point at the fine-search distance seen by both cameras: between them in x, anywhere in y.
Eigen::Vector3d random_point(std::mt19937_64& engine) {
  std::uniform_real_distribution<double> x(0.0, 0.1), y(-0.06, 0.06), z(-0.05, 0.05);
  return {x(engine), y(engine), reference_cell().poses.fine_distance + z(engine)};
}

Eigen::Vector2d seen_right(const Eigen::Vector3d& p) {
  return geometry::project(rig().right, rig().right_in_left.inverse() * p);
}

TEST(Undistort, InvertsTheCameraModelOverTheWholeImage) {
  double worst = 0;
  for (int v = 0; v < 480; v += 16) {
    for (int u = 0; u < 640; u += 16) {
      const Eigen::Vector2d pixel(u, v);
      const Eigen::Vector2d n = undistort_normalized(rig().left, pixel);
      worst = std::max(worst, (geometry::project(rig().left, {n.x(), n.y(), 1}) - pixel).norm());
    }
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(Undistort, FoldedModelIsAClearError) {
  geometry::CameraModel camera = rig().left;
  camera.distortion[0] = -5;  // folds over at r ~ 0.26, inside the image's corners
  try {
    undistort_normalized(camera, {0, 0});
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot be inverted"), std::string::npos) << e.what();
  }
}

TEST(ProjectionMatrix, AgreesWithTheCameraModelWithoutDistortion) {
  geometry::StereoRig pinhole = rig();
  pinhole.left.distortion = {};
  pinhole.right.distortion = {};
  const ProjectionMatrix pl = left_projection_matrix(pinhole),
                         pr = right_projection_matrix(pinhole);
  const Eigen::Vector3d p(0.03, -0.02, 0.48);
  const Eigen::Vector3d xl = pl * p.homogeneous(), xr = pr * p.homogeneous();
  EXPECT_LT((xl.hnormalized() - geometry::project(pinhole.left, p)).norm(), 1e-9);
  EXPECT_LT(
      (xr.hnormalized() - geometry::project(pinhole.right, pinhole.right_in_left.inverse() * p))
          .norm(),
      1e-9);
}

TEST(Triangulate, ExactCorrespondencesGiveTheExactPoint) {
  std::mt19937_64 engine(3);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p = random_point(engine);
    const Eigen::Vector2d l = geometry::project(rig().left, p), r = seen_right(p);
    const Eigen::Vector3d linear =
        triangulate_linear(left_projection_matrix(rig()), right_projection_matrix(rig()),
                           undistort_pixel(rig().left, l), undistort_pixel(rig().right, r));
    EXPECT_LT((linear - p).norm(), 1e-9);
    const TriangulatedPoint t = triangulate(rig(), l, r);
    EXPECT_LT((t.position - p).norm(), 1e-9);
    EXPECT_LT(t.residual_px, 1e-6);
  }
}

// Depth noise of a parallel rig: sigma_Z = Z^2 sigma_d / (f B), with the disparity's sigma
// sqrt(2) x 0.1 px; the measured spread must match it, and the refinement must never leave
// a larger reprojection error than the linear solution.
TEST(Triangulate, NoiseGivesTheDepthSpreadTheRigPredicts) {
  std::mt19937_64 engine(5);
  PixelNoise noise(0.1, 7);
  const int n = 4000;
  double sum_dz2 = 0, sum_z2 = 0, sum_residual = 0, sum_linear_residual = 0;
  int refined_worse = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p = random_point(engine);
    const Eigen::Vector2d l = geometry::project(rig().left, p) + noise();
    const Eigen::Vector2d r = seen_right(p) + noise();
    const TriangulatedPoint refined = triangulate(rig(), l, r);
    const TriangulatedPoint linear = triangulate(rig(), l, r, {.refine = false});
    sum_dz2 += std::pow(refined.position.z() - p.z(), 2);
    sum_z2 += std::pow(p.z(), 4);
    sum_residual += refined.residual_px;
    sum_linear_residual += linear.residual_px;
    refined_worse += refined.residual_px > linear.residual_px + 1e-9;
  }
  const double measured = std::sqrt(sum_dz2 / n);
  const double predicted = std::sqrt(sum_z2 / n) * std::sqrt(2) * 0.1 /
                           (rig().left.fx * rig().right_in_left.translation().norm());
  std::printf(
      "depth sigma at %.0f mm: measured %.3f mm, predicted %.3f mm; mean residual "
      "linear %.4f px, refined %.4f px\n",
      reference_cell().poses.fine_distance * 1e3, measured * 1e3, predicted * 1e3,
      sum_linear_residual / n, sum_residual / n);
  EXPECT_NEAR(measured / predicted, 1.0, 0.1);
  EXPECT_EQ(refined_worse, 0);
  // One degree of freedom is left per point: E|r| of a 2-D residual from one sigma-0.1 axis.
  EXPECT_LT(sum_residual / n, 0.08);
}

TEST(Triangulate, BadInputsAreClearErrors) {
  const Eigen::Vector3d p(0.05, 0, 0.5);
  const Eigen::Vector2d l = geometry::project(rig().left, p);
  // Crossed rays (right image point far to the right of the left one) meet behind the rig.
  try {
    triangulate(rig(), l, l + Eigen::Vector2d(200, 0));
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("behind the cameras"), std::string::npos) << e.what();
  }
  try {
    triangulate(rig(), std::vector<Eigen::Vector2d>{l, l}, std::vector<Eigen::Vector2d>{l});
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("left_px has 2 points but right_px has 1"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace binpick::vision
