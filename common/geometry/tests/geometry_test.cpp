#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/calib3d.hpp>

#include "binpick/geometry/camera.hpp"
#include "binpick/geometry/pose.hpp"

using namespace binpick::geometry;

namespace {

TEST(Pose, RpyIsFixedAxesXThenYThenZ) {
  const Eigen::Vector3d rpy(0.1, -0.2, 0.3);
  const Eigen::Matrix3d expected = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
  EXPECT_TRUE(rotation_from_rpy(rpy).isApprox(expected, 1e-15));
  EXPECT_TRUE(rpy_from_rotation(expected).isApprox(rpy, 1e-12));
}

TEST(Pose, RpyRoundTripsOverTheRangeAndAtGimbalLock) {
  for (double rx = -3.0; rx <= 3.0; rx += 0.7) {
    for (double ry = -1.5; ry <= 1.5; ry += 0.5) {
      for (double rz = -3.0; rz <= 3.0; rz += 0.9) {
        const Eigen::Matrix3d r = rotation_from_rpy({rx, ry, rz});
        EXPECT_TRUE(rotation_from_rpy(rpy_from_rotation(r)).isApprox(r, 1e-9));
      }
    }
  }
  const Eigen::Matrix3d locked = rotation_from_rpy({0.4, M_PI / 2, 0.1});
  EXPECT_TRUE(rotation_from_rpy(rpy_from_rotation(locked)).isApprox(locked, 1e-9));
}

TEST(Pose, MessagesCarryUnitQuaternionsWithNonNegativeW) {
  const auto pose = pose_from_xyz_rpy({0.1, -0.2, 0.3}, {3.0, 0.2, -2.9});
  const auto m = to_msg(pose);
  EXPECT_GE(m.orientation.w, 0.0);
  const double n = std::sqrt(m.orientation.x * m.orientation.x + m.orientation.y * m.orientation.y +
                             m.orientation.z * m.orientation.z + m.orientation.w * m.orientation.w);
  EXPECT_NEAR(n, 1.0, 1e-15);
  EXPECT_TRUE(from_msg(m).isApprox(pose, 1e-12));
}

TEST(Camera, ProjectMatchesOpenCv) {
  CameraModel c;
  c.fx = 1621.7;
  c.fy = 1622.9;
  c.cx = 321.4;
  c.cy = 238.6;
  c.distortion = {-0.1, 0.02, 0.001, -0.0005, 0.003};
  const std::vector<cv::Point3d> points{{0.05, -0.03, 0.5}, {-0.08, 0.06, 0.45}, {0, 0, 1}};
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0),
                    cv::Matx33d(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1), c.distortion, expected);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto p = project(c, {points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(p.x(), expected[i].x, 1e-9);
    EXPECT_NEAR(p.y(), expected[i].y, 1e-9);
  }
}

TEST(Camera, PerturbedRigIsRepeatablePerSeedAndOfTheStatedSize) {
  StereoRig nominal;
  nominal.right = nominal.left;
  nominal.right_in_left.translation() = Eigen::Vector3d(0.1, 0, 0);
  const RigPerturbation amount;
  const auto a = perturbed_rig(nominal, amount, 7);
  const auto b = perturbed_rig(nominal, amount, 7);
  const auto c = perturbed_rig(nominal, amount, 8);
  EXPECT_EQ(a.left.fx, b.left.fx);
  EXPECT_TRUE(a.right_in_left.isApprox(b.right_in_left, 0));
  EXPECT_NE(a.left.fx, c.left.fx);
  // Over many seeds the draws have the stated spread.
  double sum2_focal = 0, sum2_mm = 0;
  const int n = 2000;
  for (int seed = 0; seed < n; ++seed) {
    const auto r = perturbed_rig(nominal, amount, static_cast<std::uint64_t>(seed));
    sum2_focal += std::pow(r.left.fx - nominal.left.fx, 2);
    sum2_mm += std::pow(r.left_in_flange.translation().x(), 2);
  }
  EXPECT_NEAR(std::sqrt(sum2_focal / n), amount.focal_px, 0.2);
  EXPECT_NEAR(std::sqrt(sum2_mm / n), amount.extrinsic_m, 0.0001);
}

}  // namespace
