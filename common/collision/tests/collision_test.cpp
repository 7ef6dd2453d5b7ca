#include "binpick/collision/collision.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>

namespace binpick::collision {
namespace {

sim::Box cube(const Eigen::Vector3d& centre, double size) {
  sim::Box b;
  b.pose.translation() = centre;
  b.half_extents = Eigen::Vector3d::Constant(size / 2);
  return b;
}

// The reference bin: inner 500 x 380 mm, walls 200 mm high and 10 mm thick, floor centre at
// (0.65, 0, 0) in the base frame.
sim::Bin reference_bin() {
  sim::Bin bin;
  bin.pose.translation() = Eigen::Vector3d(0.65, 0, 0);
  return bin;
}

TEST(Collision, MonitorProxiesSitWhereTheSimPutsThem) {
  const auto proxies = monitor_proxies(GripperModel{});
  ASSERT_EQ(proxies.size(), 2u);
  EXPECT_EQ(proxies[0].name, "gripper");
  // TCP 0.2 m out, gripper box ending 0.06 m before it and 0.12 m long: z in [0.02, 0.14].
  EXPECT_NEAR(proxies[0].box.pose.translation().z() - proxies[0].box.half_extents.z(), 0.02, 1e-12);
  EXPECT_NEAR(proxies[0].box.pose.translation().z() + proxies[0].box.half_extents.z(), 0.14, 1e-12);
  EXPECT_EQ(proxies[1].name, "forearm");
  EXPECT_NEAR(proxies[1].box.pose.translation().z() + proxies[1].box.half_extents.z(), 0, 1e-12);
}

TEST(Collision, JawsOpenAlongToolYAndReachPastTheTcp) {
  const GripperModel g;
  const auto jaws = jaw_proxies(g, 0.08);
  ASSERT_EQ(jaws.size(), 2u);
  for (const auto& j : jaws) {
    // Inner face at 40 mm from the TCP's axis, tip 5 mm beyond the TCP, top at the gripper box.
    EXPECT_NEAR(std::abs(j.box.pose.translation().y()) - j.box.half_extents.y(), 0.04, 1e-12);
    EXPECT_NEAR(j.box.pose.translation().z() + j.box.half_extents.z(), 0.2 + g.jaw_tip, 1e-12);
    EXPECT_NEAR(j.box.pose.translation().z() - j.box.half_extents.z(), 0.14, 1e-12);
  }
  EXPECT_THROW(jaw_proxies(g, -0.01), std::invalid_argument);
}

TEST(Collision, ContactsComeInAFixedOrderAndNameTheObstacle) {
  Obstacles obstacles(reference_bin());
  // Low in the +x corner: floor first, then wall 1 (+x).
  const sim::Box corner = cube({0.65 + 0.25, 0.0, 0.0}, 0.02);
  auto c = obstacles.contact(corner, {});
  ASSERT_TRUE(c);
  EXPECT_EQ(c->text("gripper"), "gripper touches the bin floor");
  Obstacles::Query no_floor;
  no_floor.floor = false;
  c = obstacles.contact(corner, no_floor);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->text("jaw"), "jaw touches bin wall 1");

  auto shape = std::make_shared<PartShape>(std::vector<sim::Box>{cube({0, 0, 0.01}, 0.02)});
  obstacles.set_parts({{3, shape, Eigen::Isometry3d(Eigen::Translation3d(0.6, 0.0, 0.0))},
                       {7, shape, Eigen::Isometry3d(Eigen::Translation3d(0.7, 0.0, 0.0))}});
  const sim::Box above = cube({0.7, 0.0, 0.04}, 0.02);  // 10 mm above part 7's top face
  EXPECT_FALSE(obstacles.contact(above, {}));
  Obstacles::Query grown;
  grown.margin = 0.011;
  c = obstacles.contact(above, grown);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->text("forearm"), "forearm touches part 7");
  grown.except = 7;
  EXPECT_FALSE(obstacles.contact(above, grown));
  EXPECT_THROW(obstacles.set_parts({{1, nullptr, Eigen::Isometry3d::Identity()}}),
               std::invalid_argument);

  // A part placed only roughly, grown by 11 mm: the box 10 mm above it touches, with no query
  // margin; the distance to it shrinks by its margin.
  obstacles.set_parts({{7, shape, Eigen::Isometry3d(Eigen::Translation3d(0.7, 0.0, 0.0)), 0.011}});
  c = obstacles.contact(above, {});
  ASSERT_TRUE(c);
  EXPECT_EQ(c->text("forearm"), "forearm touches part 7");
  obstacles.set_parts({{7, shape, Eigen::Isometry3d(Eigen::Translation3d(0.7, 0.0, 0.0)), 0.004}});
  Obstacles::Query parts_only;
  parts_only.bin = false;
  EXPECT_FALSE(obstacles.contact(above, parts_only));
  EXPECT_NEAR(obstacles.distance(above, parts_only, 0.1), 0.006, 1e-6);
  EXPECT_THROW(obstacles.set_parts({{1, shape, Eigen::Isometry3d::Identity(), -0.001}}),
               std::invalid_argument);
}

TEST(Collision, DistanceIsTheGapToTheNearestObstacle) {
  Obstacles obstacles(reference_bin());
  auto shape = std::make_shared<PartShape>(std::vector<sim::Box>{cube({0, 0, 0.01}, 0.02)});
  obstacles.set_parts({{1, shape, Eigen::Isometry3d(Eigen::Translation3d(0.6, 0.0, 0.0))}});
  Obstacles::Query parts_only;
  parts_only.bin = false;
  // 12 mm above the part's top face, rotated 45 degrees about z (still face to face).
  sim::Box b = cube({0.6, 0.0, 0.042}, 0.02);
  b.pose.linear() = Eigen::AngleAxisd(0.785398, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_NEAR(obstacles.distance(b, parts_only, 0.1), 0.012, 1e-6);
  EXPECT_DOUBLE_EQ(obstacles.distance(b, parts_only, 0.005), 0.005);  // capped
  // The floor's top face is 32 mm below the box.
  Obstacles::Query bin_only;
  bin_only.parts = false;
  EXPECT_NEAR(obstacles.distance(b, bin_only, 0.1), 0.032, 1e-6);
  b.pose.translation().z() = 0.005;  // into the part
  EXPECT_EQ(obstacles.distance(b, parts_only, 0.1), 0.0);
}

// The measured surface: a box must contain none of its points (grown by the query's margin);
// the distance reaches the nearest point; a point that is not finite is refused.
TEST(Collision, MeasuredSurfacePointsAreObstaclesToo) {
  Obstacles obstacles(reference_bin());
  // A patch of points 50 mm above the floor's top, 10 mm apart.
  std::vector<Eigen::Vector3d> patch;
  for (int i = -2; i <= 2; ++i) {
    for (int j = -2; j <= 2; ++j) patch.emplace_back(0.6 + 0.01 * i, 0.01 * j, 0.05);
  }
  obstacles.set_surface(patch);
  Obstacles::Query surface_only;
  surface_only.bin = false;
  surface_only.parts = false;
  sim::Box b = cube({0.6, 0.0, 0.07}, 0.02);  // its bottom 10 mm above the patch
  EXPECT_FALSE(obstacles.contact(b, surface_only));
  EXPECT_NEAR(obstacles.distance(b, surface_only, 0.1), 0.01, 1e-9);
  Obstacles::Query grown = surface_only;
  grown.margin = 0.011;
  auto c = obstacles.contact(b, grown);
  ASSERT_TRUE(c);
  // The point it names is one of the patch's, inside the grown box.
  EXPECT_NEAR(c->point.z(), 0.05, 1e-12);
  EXPECT_LE((c->point - Eigen::Vector3d(0.6, 0, 0.05)).cwiseAbs().maxCoeff(), 0.021);
  char at[64];
  std::snprintf(at, sizeof at, " at (%.0f, %.0f, 50) mm", c->point.x() * 1e3, c->point.y() * 1e3);
  EXPECT_EQ(c->text("gripper"), std::string("gripper touches the measured surface") + at);
  grown.surface = false;
  EXPECT_FALSE(obstacles.contact(b, grown));
  // Turned 45 degrees and lowered onto the patch: a corner point is inside.
  b.pose.linear() = Eigen::AngleAxisd(0.785398, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.pose.translation().z() = 0.055;
  EXPECT_TRUE(obstacles.contact(b, surface_only));
  EXPECT_EQ(obstacles.distance(b, surface_only, 0.1), 0.0);
  // Beside the patch (its nearest point 15 mm from the box's face): nothing.
  b = cube({0.6 + 0.045, 0.0, 0.05}, 0.02);
  EXPECT_FALSE(obstacles.contact(b, surface_only));
  EXPECT_NEAR(obstacles.distance(b, surface_only, 0.1), 0.015, 1e-9);
  obstacles.set_surface({});
  EXPECT_FALSE(obstacles.contact(cube({0.6, 0.0, 0.05}, 0.02), surface_only));
  EXPECT_THROW(obstacles.set_surface({{0.6, 0.0, std::nan("")}}), std::invalid_argument);
}

}  // namespace
}  // namespace binpick::collision
