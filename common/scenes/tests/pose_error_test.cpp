#include "binpick/scenes/pose_error.hpp"

#include <gtest/gtest.h>

using namespace binpick;

namespace {

Eigen::Isometry3d pose(double x, double y, double z, double rz, double rx = 0) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.translate(Eigen::Vector3d(x, y, z));
  p.rotate(Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()));
  p.rotate(Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()));
  return p;
}

constexpr double deg = M_PI / 180;

TEST(PoseError, PositionIsTheOriginDistance) {
  const auto e = scenes::pose_error(pose(0.6, 0.1, 0.05, 0), pose(0.6003, 0.1004, 0.05, 0), 1);
  EXPECT_NEAR(e.position, 0.0005, 1e-12);
  EXPECT_NEAR(e.angle, 0, 1e-9);
}

TEST(PoseError, AngleIsTakenOverTheSymmetry) {
  const auto truth = pose(0, 0, 0, 10 * deg, 20 * deg);
  // 72° + 0.1° away about the part's own z: a five-fold part is 0.1° off, an asymmetric one 72.1°.
  const Eigen::Isometry3d est = truth * Eigen::AngleAxisd(72.1 * deg, Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(scenes::pose_error(est, truth, 5).angle / deg, 0.1, 1e-6);
  EXPECT_NEAR(scenes::pose_error(est, truth, 1).angle / deg, 72.1, 1e-6);
  // Any turn about z is free for a plain ring; a tilt of the axis is not.
  EXPECT_NEAR(scenes::pose_error(est, truth, 0).angle, 0, 1e-6);
  const Eigen::Isometry3d tilted = truth * Eigen::AngleAxisd(0.3 * deg, Eigen::Vector3d::UnitX());
  EXPECT_NEAR(scenes::pose_error(tilted, truth, 0).angle / deg, 0.3, 1e-6);
  EXPECT_NEAR(scenes::pose_error(tilted, truth, 5).angle / deg, 0.3, 1e-6);
}

TEST(PoseError, APartThatTurnsOverOntoItselfIsScoredEitherWayUp) {
  // A 20 mm rod lying upside down: its frame's origin on top, its z down.
  const Eigen::Isometry3d turn =
      Eigen::Translation3d(0, 0, 0.02) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  const auto truth =
      pose(0.6, 0.1, 0.02, 30 * deg) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  // Measured as lying upright, 0.2 mm and 0.1° off.
  const auto est = pose(0.6002, 0.1, 0, 30.1 * deg);
  const auto plain = scenes::pose_error(est, truth, 1);
  EXPECT_NEAR(plain.position, 0.02, 1e-3);
  EXPECT_NEAR(plain.angle / deg, 180, 0.2);
  const auto either = scenes::pose_error(est, truth, 1, turn);
  EXPECT_NEAR(either.position, 0.0002, 1e-9);
  EXPECT_NEAR(either.angle / deg, 0.1, 1e-6);
  // Upright truth: the turn does not help a wrong estimate.
  EXPECT_NEAR(scenes::pose_error(est, pose(0.6, 0.1, 0, 40 * deg), 1, turn).angle / deg, 9.9, 1e-6);
}

TEST(PoseError, NegativeSymmetryIsRejected) {
  EXPECT_THROW(scenes::pose_error(pose(0, 0, 0, 0), pose(0, 0, 0, 0), -1), std::invalid_argument);
}

}  // namespace
