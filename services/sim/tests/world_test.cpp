// The simulator's world with the controller driving it: grasping, carrying and placing parts.
// No I/O: time is passed in and the pile is small, so that every test runs in well under 1 s.
#include "world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <numbers>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "binpick/testing/source_tree.hpp"
#include "collision.hpp"
#include "controller.hpp"
#include "protocol_pose.hpp"

namespace binpick::sim {
namespace {

using sim::testing::to_pose;

// The shipped part file, from the source tree ctest names (the build tree may be anywhere).
std::string wheel_hub() { return testkit::source_path("config/parts/wheel_hub.yaml"); }
std::string connecting_rod() { return testkit::source_path("config/parts/connecting_rod.yaml"); }

// The reference cell's bin: its floor centre 0.65 m in front of the robot.
Bin cell_bin() {
  Bin bin;
  bin.pose = Eigen::Translation3d(0.65, 0, 0) * Eigen::Isometry3d::Identity();
  return bin;
}

PileOptions small_pile() {
  PileOptions options;
  options.part_count = 4;
  options.seed = 3;
  return options;
}

// The flange pose that puts the TCP at `tcp`, tool pointing down.
Eigen::Isometry3d flange_for(const Eigen::Vector3d& tcp, const WorldConfig& config = {}) {
  const Eigen::Isometry3d down(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()));
  return Eigen::Translation3d(tcp) * down * config.tool_offset.inverse();
}

// A controller wired to the world as binpick-sim wires them, driven command by command.
class WorldTest : public ::testing::Test {
 protected:
  WorldTest()
      : world_(make_part_model(load_part(wheel_hub())), cell_bin(), small_pile(), {}),
        controller_(exact()) {
    controller_.set_grip_check([this](const protocol::State& s) { return world_.grip(s); });
    controller_.link_opened(0);
    controller_.handle(protocol::Hello{protocol::kVersion, 1}, 0);
    world_.follow(controller_.state());
  }

  static ControllerConfig exact() {
    ControllerConfig c;
    c.error_model = false;
    c.link_timeout = 1e9;
    c.time_scale = 100;
    return c;
  }

  // Runs one command to its end; false if it did not end DONE.
  bool run(const protocol::Message& command) {
    for (const auto& reply : controller_.handle(command, now_)) {
      if (const auto* e = std::get_if<protocol::Error>(&reply)) {
        last_error_ = e->text;
        return false;
      }
    }
    for (int i = 0; i < 1000000; ++i) {
      now_ += step_;
      const auto out = controller_.step(now_);
      world_.follow(controller_.state());
      for (const auto& m : out) {
        if (std::holds_alternative<protocol::Done>(m)) return true;
        if (std::holds_alternative<protocol::Error>(m)) return false;
      }
    }
    return false;
  }
  bool move_to(const Eigen::Isometry3d& flange) {
    return run(protocol::MoveLinear{++id_, to_pose(flange), 0.5, 2});
  }
  bool open() { return run(protocol::GripperOpen{++id_, 0.08}); }
  bool close() { return run(protocol::GripperClose{++id_}); }

  // The centre of the first collision box of the part: a point between the jaws for sure.
  Eigen::Vector3d grasp_point(const WorldPart& part) const {
    return part.pose * world_.model().collision_boxes.front().pose.translation();
  }

  SimWorld world_;
  Controller controller_;
  double now_ = 0;
  double step_ = 0.004;  // s of wall time: 0.4 s of motion at the time scale of 100
  std::uint32_t id_ = 0;
  std::string last_error_;  // of the last command rejected
};

TEST_F(WorldTest, ClosingAtAPartAttachesIt) {
  ASSERT_EQ(world_.parts().size(), 4u);
  const WorldPart target = world_.parts()[1];
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(flange_for(grasp_point(target))));
  EXPECT_FALSE(world_.held());
  ASSERT_TRUE(close());
  ASSERT_TRUE(world_.held());
  EXPECT_EQ(*world_.held(), target.id);
  EXPECT_TRUE(controller_.state().holding);
  EXPECT_EQ(world_.message(0).held_part, target.id);
}

TEST_F(WorldTest, AHeldPartMovesWithTheFlange) {
  const WorldPart target = world_.parts()[0];
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(flange_for(grasp_point(target))));
  ASSERT_TRUE(close());
  const Eigen::Isometry3d grip = world_.flange().inverse() * target.pose;
  const Eigen::Isometry3d lifted = Eigen::Translation3d(0, 0.05, 0.3) * world_.flange() *
                                   Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ());
  ASSERT_TRUE(move_to(lifted));
  const WorldPart* held = nullptr;
  for (const auto& p : world_.parts()) {
    if (p.id == target.id) held = &p;
  }
  ASSERT_NE(held, nullptr);
  EXPECT_TRUE(held->pose.isApprox(lifted * grip, 1e-6));
  EXPECT_GT(held->pose.translation().z(), target.pose.translation().z() + 0.29);
}

TEST_F(WorldTest, PlacingOutsideTheBinRemovesThePartAndTheRestStaysInside) {
  const WorldPart target = world_.parts()[2];
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(flange_for(grasp_point(target))));
  ASSERT_TRUE(close());
  ASSERT_TRUE(move_to(flange_for({0.65, 0, 0.5})));
  ASSERT_TRUE(move_to(flange_for({0.0, 0.6, 0.2})));  // beside the bin
  ASSERT_TRUE(open());
  EXPECT_FALSE(world_.held());
  EXPECT_FALSE(controller_.state().holding);
  EXPECT_EQ(world_.placed(), 1);
  EXPECT_EQ(world_.dropped(), 0);
  ASSERT_EQ(world_.parts().size(), 3u);
  for (const auto& p : world_.parts()) {
    EXPECT_NE(p.id, target.id);
    EXPECT_TRUE(inside_bin(world_.model().collision_boxes, p.pose, world_.bin(), 0.002))
        << "part " << p.id;
  }
  EXPECT_TRUE(world_.at_rest());
}

TEST_F(WorldTest, ReleasingOverTheBinDropsThePartOutOfTheWorld) {
  const WorldPart target = world_.parts()[0];
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(flange_for(grasp_point(target))));
  ASSERT_TRUE(close());
  ASSERT_TRUE(open());
  EXPECT_FALSE(world_.held());
  EXPECT_EQ(world_.placed(), 0);
  EXPECT_EQ(world_.dropped(), 1);
  EXPECT_EQ(world_.parts().size(), 3u);
}

TEST_F(WorldTest, ClosingOnNothingHoldsNothing) {
  const auto parts = world_.message(0).parts;
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(flange_for({0.65, 0, 0.4})));  // 0.4 m above the floor: air
  ASSERT_TRUE(close());
  EXPECT_FALSE(world_.held());
  EXPECT_FALSE(controller_.state().holding);
  EXPECT_TRUE(world_.gripper_closed());
  EXPECT_EQ(world_.message(0).held_part, -1);
  EXPECT_EQ(world_.message(0).parts, parts);
}

TEST_F(WorldTest, TheMessageCarriesTheWorld) {
  const auto before = world_.version();
  ASSERT_TRUE(move_to(flange_for({0.65, 0.1, 0.4})));
  const auto w = world_.message(42);
  EXPECT_GT(w.step, before);
  EXPECT_EQ(w.header.source, "binpick-sim");
  EXPECT_EQ(w.header.cell_id, "cell-1");
  EXPECT_EQ(w.header.stamp_ns, 42);
  EXPECT_NEAR(w.flange_pose.position.x, 0.65, 1e-9);
  ASSERT_EQ(w.parts.size(), 4u);
  EXPECT_EQ(w.parts[0].part, "wheel_hub");
}

// The monitor wired as binpick-sim wires it.
class CollisionTest : public WorldTest {
 protected:
  // Steps of 1 ms of motion time, so that the monitor sees a contact where it begins.
  CollisionTest() : monitor_(world_) {
    step_ = 1e-5;
    controller_.set_contact_check([this](const protocol::State& s) {
      world_.follow(s);
      return monitor_.contact();
    });
  }
  CollisionMonitor monitor_;
};

TEST_F(CollisionTest, MovingTheGripperIntoAWallFaultsAndStops) {
  // Down onto the bin's +x wall (inner face at x = 0.9, top at z = 0.2): the gripper box,
  // which ends finger_length (0.06 m) before the TCP, meets it with the TCP at z = 0.14.
  const Eigen::Isometry3d above = flange_for({0.905, 0, 0.4});
  ASSERT_TRUE(move_to(above));
  EXPECT_FALSE(move_to(flange_for({0.905, 0, 0.0})));
  const auto state = controller_.state();
  EXPECT_EQ(state.fault, protocol::Code::collision);
  EXPECT_NE(state.fault_text.find("gripper touches bin wall"), std::string::npos)
      << state.fault_text;
  EXPECT_FALSE(state.moving);
  // Braked from at most 0.5 m/s at 2 m/s² (0.0625 m): well short of the target.
  const double z = world_.tool_centre_point().translation().z();
  EXPECT_GT(z, 0.14 - 0.07);
  EXPECT_LT(z, 0.14);
  EXPECT_FALSE(move_to(above));  // a fault is latched until RESET
}

TEST_F(CollisionTest, PickingTheTopPartAndPlacingItBesideTheBinDoesNotFault) {
  // The highest part lying face up: the taught grasp comes from above.
  std::optional<WorldPart> top;
  for (const auto& p : world_.parts()) {
    if (p.pose.linear()(2, 2) < 0.95) continue;
    if (!top || p.pose.translation().z() > top->pose.translation().z()) top = p;
  }
  ASSERT_TRUE(top) << "no part lies face up";
  // The taught grasp (jaws around the hub, from above), with the TCP in the bore: no collision
  // box holds it, the grasp radius does.
  const Eigen::Isometry3d tool = top->pose * world_.model().part.grasps.front().pose;
  const Eigen::Isometry3d flange = tool * world_.config().tool_offset.inverse();
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(Eigen::Translation3d(0, 0, 0.3) * flange))
      << controller_.state().fault_text << " " << last_error_;
  ASSERT_TRUE(move_to(flange)) << controller_.state().fault_text;
  ASSERT_TRUE(close());
  ASSERT_EQ(world_.held(), top->id);
  ASSERT_TRUE(move_to(Eigen::Translation3d(0, 0, 0.3) * flange));
  ASSERT_TRUE(move_to(flange_for({0.0, 0.6, 0.3})));
  ASSERT_TRUE(open());
  EXPECT_EQ(world_.placed(), 1);
  EXPECT_EQ(controller_.state().fault, protocol::Code::none) << controller_.state().fault_text;
}

TEST_F(CollisionTest, AFreePathDoesNotFault) {
  ASSERT_TRUE(open());
  ASSERT_TRUE(move_to(flange_for({0.65, 0.1, 0.4})));
  ASSERT_TRUE(move_to(flange_for({0.3, -0.3, 0.5})));
  ASSERT_TRUE(move_to(flange_for({0.65, 0, 0.35})));
  EXPECT_EQ(controller_.state().fault, protocol::Code::none);
}

// The preparatory stage's still scenes: a board face up near the floor's centre, one part
// lying flat; seeded, and different seeds lay them differently.
TEST(StillScene, TheCalibrationTargetLiesFaceUpNearTheFloorCentre) {
  const Bin bin = cell_bin();
  const auto a = place_calibration_target(bin, 9, 6, 0.01, 1);
  const auto b = place_calibration_target(bin, 9, 6, 0.01, 2);
  EXPECT_FALSE(a.pose.isApprox(b.pose, 1e-6));
  EXPECT_TRUE(a.pose.isApprox(place_calibration_target(bin, 9, 6, 0.01, 1).pose, 0));
  // Board z (into the board) points down; its centre within 20 mm of the floor's, 2 mm up.
  EXPECT_NEAR(a.pose.linear().col(2).z(), -1, 1e-12);
  const Eigen::Vector3d centre = a.pose * Eigen::Vector3d(0.04, 0.025, 0);
  EXPECT_LE(std::abs(centre.x() - 0.65), 0.02);
  EXPECT_LE(std::abs(centre.y()), 0.02);
  EXPECT_NEAR(centre.z(), 0.002, 1e-12);
  // Turned by at most 10 degrees: the board's rows stay along the bin's x.
  EXPECT_GE(a.pose.linear().col(0).x(), std::cos(10 * std::numbers::pi / 180) - 1e-12);

  SimWorld world(make_part_model(load_part(wheel_hub())), bin, {}, a, {});
  EXPECT_TRUE(world.parts().empty());
  EXPECT_TRUE(world.at_rest());
  const auto w = world.message(0);
  EXPECT_EQ(w.target_inner_cols, 9u);
  EXPECT_EQ(w.target_inner_rows, 6u);
  EXPECT_EQ(w.target_square, 0.01);
  EXPECT_NEAR(w.target_pose.position.x, a.pose.translation().x(), 1e-12);
  EXPECT_TRUE(w.parts.empty());
}

TEST(StillScene, TheReferencePartTurnedOverLiesOnItsTop) {
  const Bin bin = cell_bin();
  const auto model = make_part_model(load_part(wheel_hub()));
  const auto pose = place_reference_part(bin, 1, upside_down(model.mesh));
  EXPECT_NEAR(pose.linear().col(2).z(), -1, 1e-12);  // part z down
  EXPECT_NEAR(pose.translation().z(), 0.047, 1e-12);
  double lowest = 1;
  for (const auto& v : model.mesh.vertices) lowest = std::min(lowest, (pose * v).z());
  EXPECT_NEAR(lowest, 0, 1e-9) << "its top on the floor";
  // Where the upright one lies, turned over about its x.
  const auto upright = place_reference_part(bin, 1);
  EXPECT_LT((pose.translation().head<2>() - upright.translation().head<2>()).norm(), 1e-12);
}

TEST(StillScene, TheReferencePartTippedOverLeansOnItsRim) {
  const Bin bin = cell_bin();
  const auto model = make_part_model(load_part(wheel_hub()));
  const auto pose = place_reference_part(bin, 1, tipped_over(model.mesh));
  EXPECT_NEAR(lean_from_flat(bin.pose.inverse() * pose) * 180 / std::numbers::pi, 49.4, 0.1);
  EXPECT_LT(pose.linear().col(2).z(), 0);  // its bottom face looks up
  double lowest = 1;
  for (const auto& v : model.mesh.vertices) lowest = std::min(lowest, (pose * v).z());
  EXPECT_NEAR(lowest, 0, 1e-9) << "on its rim on the floor";
  const auto upright = place_reference_part(bin, 1);
  EXPECT_LT((pose.translation().head<2>() - upright.translation().head<2>()).norm(), 1e-12);
}

TEST(StillScene, TheReferencePartLiesFlatNearTheCentreAndLeavesWhenReleased) {
  const Bin bin = cell_bin();
  const auto pose = place_reference_part(bin, 1);
  EXPECT_FALSE(pose.isApprox(place_reference_part(bin, 2), 1e-6));
  EXPECT_NEAR(pose.linear().col(2).z(), 1, 1e-12);
  EXPECT_NEAR(pose.translation().z(), 0, 1e-12);
  EXPECT_LE(std::abs(pose.translation().x() - 0.65), 0.03);
  EXPECT_LE(std::abs(pose.translation().y()), 0.03);

  SimWorld world(make_part_model(load_part(wheel_hub())), bin, {pose}, std::nullopt, {});
  ASSERT_EQ(world.parts().size(), 1u);
  EXPECT_EQ(world.message(0).target_inner_cols, 0u);
  // Closed at the part's first collision box, then opened beside the bin: placed, gone.
  protocol::State state;
  state.flange =
      to_pose(flange_for(pose * world.model().collision_boxes.front().pose.translation()));
  state.gripper = protocol::GripperState::closed;
  EXPECT_TRUE(world.grip(state));
  state.flange = to_pose(flange_for({0.65, 0.5, 0.4}));
  state.gripper = protocol::GripperState::open;
  EXPECT_FALSE(world.grip(state));
  EXPECT_TRUE(world.parts().empty());
  EXPECT_EQ(world.placed(), 1);
}

// In a pile a standing rod's small eye may poke up through another's big eye (seed 5 of 20
// rods): jaws opening in that bore at its taught grasp hold the rod they open in, though the
// TCP lies in the other's eye ring too.
TEST(StillScene, TheJawsHoldThePartWhoseTaughtGraspTheyAreAt) {
  const Bin bin = cell_bin();
  const auto rod = make_part_model(load_part(connecting_rod()));
  const auto inside_bore = std::find_if(rod.part.grasps.begin(), rod.part.grasps.end(),
                                        [](const Grasp& g) { return g.id == "big_eye_inside"; });
  ASSERT_NE(inside_bore, rod.part.grasps.end());
  const Eigen::Isometry3d gripped = place_reference_part(bin, 1);
  // The other's small eye centre 6 mm from the TCP: its ring (10-15 mm out) 4 mm away.
  const Eigen::Isometry3d other = gripped * Eigen::Translation3d(-0.15 + 0.006, 0, 0);
  SimWorld world(rod, bin, {other, gripped}, std::nullopt, {});
  protocol::State state;
  state.flange = to_pose(flange_for(gripped * inside_bore->pose.translation()));
  state.gripper = protocol::GripperState::closed;
  ASSERT_TRUE(world.grip(state));
  EXPECT_EQ(world.message(0).held_part, world.parts()[1].id);
}

}  // namespace
}  // namespace binpick::sim
