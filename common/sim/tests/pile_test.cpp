#include "binpick/sim/pile.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>

#include "binpick/testing/source_tree.hpp"

namespace binpick::sim {
namespace {

const PartModel& model(const std::string& name) {
  static std::map<std::string, PartModel> models;
  auto it = models.find(name);
  if (it == models.end()) {
    const std::string path = testkit::source_path("config/parts/" + name + ".yaml");
    it = models.emplace(name, make_part_model(load_part(path))).first;
  }
  return it->second;
}

PileOptions with_parts(int count, std::uint64_t seed = 1) {
  PileOptions options;
  options.part_count = count;
  options.seed = seed;
  return options;
}

// Independently of inside_bin: every collision-box corner within the inner walls and at most
// 2 mm below the floor (contact margins and penetration), in the bin frame.
void expect_inside(const Pile& pile, const PartModel& part, const Bin& bin) {
  const Eigen::Isometry3d base_to_bin = bin.pose.inverse();
  constexpr double tolerance = 2e-3;
  for (const PilePart& p : pile.parts) {
    for (const Box& box : part.collision_boxes) {
      for (int corner = 0; corner < 8; ++corner) {
        const Eigen::Vector3d sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1,
                                   (corner & 4) ? 1 : -1);
        const Eigen::Vector3d c =
            base_to_bin * p.pose * box.pose * Eigen::Vector3d(sign.cwiseProduct(box.half_extents));
        EXPECT_LE(std::abs(c.x()), bin.inner_size_x / 2 + tolerance) << "part " << p.id;
        EXPECT_LE(std::abs(c.y()), bin.inner_size_y / 2 + tolerance) << "part " << p.id;
        EXPECT_GE(c.z(), -tolerance) << "part " << p.id;
      }
    }
    EXPECT_TRUE(p.inside) << "part " << p.id;
  }
}

double max_pose_difference(const Pile& a, const Pile& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.parts.size(); ++i) {
    d = std::max(d, (a.parts[i].pose.matrix() - b.parts[i].pose.matrix()).cwiseAbs().maxCoeff());
  }
  return d;
}

void print(const char* what, const Pile& pile) {
  std::printf("%s: %zu parts, %s after %.2f s simulated, %.0f ms wall\n", what, pile.parts.size(),
              pile.at_rest ? "at rest" : "NOT at rest", pile.settle_time, pile.settle_wall_ms);
}

TEST(Pile, TwentyWheelHubsSettleInsideTheReferenceBin) {
  const Bin bin;
  const Pile pile = make_pile(model("wheel_hub"), bin, with_parts(20));
  print("20 wheel hubs", pile);
  EXPECT_TRUE(pile.at_rest);
  EXPECT_TRUE(pile.escaped.empty());
  EXPECT_TRUE(pile.all_inside());
  ASSERT_EQ(pile.parts.size(), 20u);
  for (int i = 0; i < 20; ++i) EXPECT_EQ(pile.parts[i].id, i);
  expect_inside(pile, model("wheel_hub"), bin);
}

TEST(Pile, PosesAreInTheBaseFrame) {
  Bin bin;
  bin.pose =
      Eigen::Translation3d(0.7, -0.2, 0.35) * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ());
  const Pile moved = make_pile(model("wheel_hub"), bin, with_parts(6));
  const Pile origin = make_pile(model("wheel_hub"), Bin{}, with_parts(6));
  EXPECT_TRUE(moved.all_inside());
  expect_inside(moved, model("wheel_hub"), bin);
  // The same world in the bin frame, up to float rounding of the larger coordinates.
  ASSERT_EQ(moved.parts.size(), origin.parts.size());
  for (std::size_t i = 0; i < moved.parts.size(); ++i) {
    const Eigen::Isometry3d in_bin = bin.pose.inverse() * moved.parts[i].pose;
    EXPECT_LT((in_bin.translation() - origin.parts[i].pose.translation()).norm(), 1e-3);
  }
}

TEST(Pile, SameSeedSamePile) {
  const Pile a = make_pile(model("wheel_hub"), Bin{}, with_parts(20, 7));
  const Pile b = make_pile(model("wheel_hub"), Bin{}, with_parts(20, 7));
  ASSERT_EQ(a.parts.size(), b.parts.size());
  EXPECT_LE(max_pose_difference(a, b), 1e-9);
  EXPECT_EQ(a.settle_time, b.settle_time);
}

TEST(Pile, OtherSeedOtherPile) {
  const Pile a = make_pile(model("wheel_hub"), Bin{}, with_parts(10, 7));
  const Pile b = make_pile(model("wheel_hub"), Bin{}, with_parts(10, 8));
  ASSERT_EQ(a.parts.size(), b.parts.size());
  EXPECT_GT(max_pose_difference(a, b), 1e-2);
}

TEST(Pile, RemovingAPartResettlesTheRest) {
  const Bin bin;
  PileWorld world(model("wheel_hub"), bin, with_parts(20));
  // The topmost part, as the cell would grasp it.
  int top = -1;
  double top_z = -1;
  for (const PilePart& p : world.pile().parts) {
    if (p.pose.translation().z() > top_z) {
      top_z = p.pose.translation().z();
      top = p.id;
    }
  }
  const Pile& after = world.remove_and_settle(top);
  print("20 wheel hubs, one removed", after);
  EXPECT_TRUE(after.at_rest);
  EXPECT_TRUE(after.all_inside());
  ASSERT_EQ(after.parts.size(), 19u);
  for (const PilePart& p : after.parts) EXPECT_NE(p.id, top);
  expect_inside(after, model("wheel_hub"), bin);
  EXPECT_THROW(world.remove_and_settle(top), std::invalid_argument);
}

// Walls too low for the pile: parts spill over. Those that fell are on record and out of the
// pile; those left on a rim are flagged; none passes as inside.
TEST(Pile, PartsThatLeaveTheBinAreFlagged) {
  Bin bin;
  bin.wall_height = 0.01;
  const Pile pile = make_pile(model("wheel_hub"), bin, with_parts(30));
  std::printf("30 wheel hubs behind 10 mm walls: %zu in the bin, %zu escaped\n", pile.parts.size(),
              pile.escaped.size());
  EXPECT_FALSE(pile.all_inside());
  EXPECT_FALSE(pile.escaped.empty());
  EXPECT_EQ(pile.parts.size() + pile.escaped.size(), 30u);
  for (const PilePart& p : pile.parts) {
    EXPECT_EQ(std::count(pile.escaped.begin(), pile.escaped.end(), p.id), 0);
    EXPECT_EQ(p.inside, inside_bin(model("wheel_hub").collision_boxes, p.pose, bin, 2e-3));
  }
}

TEST(Pile, TheTimeLimitIsReported) {
  PileOptions options = with_parts(5);
  options.max_settle_time = 0.01;
  options.max_wave_time = 0.01;
  const Pile pile = make_pile(model("wheel_hub"), Bin{}, options);
  EXPECT_FALSE(pile.at_rest);
  EXPECT_NEAR(pile.settle_time, 0.02, 2 * options.time_step);
}

struct Shipped {
  const char* name;
  int count;
  Bin bin;
};

// Brake discs (Ø 280 mm) lean over the rim of the 380 mm wide reference bin in about one pile in
// five even when only two are dropped (measured over 60 seeds), so they get a bin of their size.
Bin brake_disc_bin() {
  Bin bin;
  bin.inner_size_x = 0.8;
  bin.inner_size_y = 0.6;
  bin.wall_height = 0.3;
  return bin;
}

class ShippedPartPile : public ::testing::TestWithParam<Shipped> {};

TEST_P(ShippedPartPile, SettlesInsideTheBin) {
  const Bin& bin = GetParam().bin;
  const Pile pile = make_pile(model(GetParam().name), bin, with_parts(GetParam().count, 3));
  print(GetParam().name, pile);
  EXPECT_TRUE(pile.at_rest);
  EXPECT_TRUE(pile.all_inside());
  EXPECT_EQ(pile.parts.size(), static_cast<std::size_t>(GetParam().count));
  expect_inside(pile, model(GetParam().name), bin);
}

INSTANTIATE_TEST_SUITE_P(Reference, ShippedPartPile,
                         ::testing::Values(Shipped{"wheel_hub", 8, Bin{}},
                                           Shipped{"brake_disc", 4, brake_disc_bin()},
                                           Shipped{"connecting_rod", 20, Bin{}}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(Pile, BadOptionsAreNamed) {
  const PartModel& hub = model("wheel_hub");
  const auto expect_error = [&](const Bin& bin, const PileOptions& options, const char* name) {
    try {
      make_pile(hub, bin, options);
      ADD_FAILURE() << "no error for " << name;
    } catch (const std::invalid_argument& e) {
      std::printf("%s\n", e.what());
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  expect_error(Bin{}, with_parts(0), "PileOptions.part_count");
  expect_error(Bin{}, with_parts(-3), "PileOptions.part_count");
  PileOptions options;
  options.wave_size = 0;
  expect_error(Bin{}, options, "PileOptions.wave_size");
  options = {};
  options.time_step = -1.0 / 240;
  expect_error(Bin{}, options, "PileOptions.time_step");
  options = {};
  options.drop_height = -0.1;
  expect_error(Bin{}, options, "PileOptions.drop_height");
  Bin bin;
  bin.inner_size_x = -0.5;
  expect_error(bin, {}, "Bin.inner_size_x");
  bin = {};
  bin.wall_height = 0;
  expect_error(bin, {}, "Bin.wall_height");
  bin = {};
  bin.inner_size_y = 0.1;  // narrower than a wheel hub
  expect_error(bin, {}, "Bin.inner_size_y");
}

TEST(Pile, BodyFrameIsAtTheCentreOfMassOnPrincipalAxes) {
  const PartModel& rod = model("connecting_rod");
  const RigidBody body = rigid_body(rod);
  EXPECT_TRUE(body.principal.translation().isApprox(rod.mass.centre_of_mass));
  EXPECT_NEAR(body.principal.linear().determinant(), 1, 1e-12);
  EXPECT_DOUBLE_EQ(body.mass, rod.mass.mass);
  EXPECT_GT(body.inertia.minCoeff(), 0);
  // A flat rod: largest moment about its plane's normal, smallest along its length.
  EXPECT_NEAR(std::abs(body.principal.linear().col(2).dot(Eigen::Vector3d::UnitZ())), 1, 1e-9);
  EXPECT_NEAR(std::abs(body.principal.linear().col(0).dot(Eigen::Vector3d::UnitX())), 1, 1e-9);
  EXPECT_GT(body.bounding_radius, 0.075);
}

}  // namespace
}  // namespace binpick::sim
