// sim/World on DDS, per vendor: the simulator's world and publisher in this process, driven by
// its controller as binpick-sim drives them, seen by a subscriber of its own participant.
#include <gtest/gtest.h>

#include <chrono>
#include <numbers>
#include <optional>
#include <variant>

#include "binpick/bus/bus.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/testing/env.hpp"
#include "controller.hpp"
#include "protocol_pose.hpp"
#include "world.hpp"
#include "world_publisher.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

using sim::testing::to_pose;

constexpr int kParts = 3;

class WorldTopic : public ::testing::Test {
 protected:
  WorldTopic()
      : participant_({.domain_id = testkit::next_domain(),
                      .name = "sim-world-test",
                      .qos = testkit::qos_config()}),
        subscriber_(participant_, bus::topics::sim_world),
        world_(sim::make_part_model(
                   sim::load_part(testkit::source_dir() + "/config/parts/wheel_hub.yaml")),
               bin(), options(), {}),
        controller_(controller_config()) {
    controller_.set_grip_check([this](const protocol::State& s) { return world_.grip(s); });
    controller_.link_opened(0);
    controller_.handle(protocol::Hello{protocol::kVersion, 1}, 0);
    world_.follow(controller_.state());
  }

  static sim::Bin bin() {
    sim::Bin b;
    b.pose = Eigen::Translation3d(0.65, 0, 0) * Eigen::Isometry3d::Identity();
    return b;
  }
  static sim::PileOptions options() {
    sim::PileOptions o;
    o.part_count = kParts;
    return o;
  }
  static sim::ControllerConfig controller_config() {
    sim::ControllerConfig c;
    c.error_model = false;
    c.link_timeout = 1e9;
    c.time_scale = 100;
    return c;
  }

  // Runs a command to its end as the server loop would, publishing after every step.
  bool run(sim::WorldPublisher& publisher, const protocol::Message& command) {
    for (const auto& reply : controller_.handle(command, now_)) {
      if (std::holds_alternative<protocol::Error>(reply)) return false;
    }
    for (int i = 0; i < 100000; ++i) {
      now_ += 0.004;
      const auto out = controller_.step(now_);
      world_.follow(controller_.state());
      publisher.tick(now_);
      for (const auto& m : out) {
        if (std::holds_alternative<protocol::Done>(m)) return true;
        if (std::holds_alternative<protocol::Error>(m)) return false;
      }
    }
    return false;
  }

  // The newest sample that arrives within the timeout and satisfies `wanted`.
  template <class Pred>
  std::optional<msg::sim::World> wait_for(Pred wanted) {
    const auto deadline = std::chrono::steady_clock::now() + 15s;
    while (std::chrono::steady_clock::now() < deadline) {
      if (!subscriber_.wait_for_data(200ms)) continue;
      std::optional<msg::sim::World> found;
      for (auto& w : subscriber_.take()) {
        if (wanted(w)) found = std::move(w);
      }
      if (found) return found;
    }
    return std::nullopt;
  }

  bus::Participant participant_;
  bus::Subscriber<msg::sim::World> subscriber_;
  sim::SimWorld world_;
  sim::Controller controller_;
  double now_ = 0;
};

TEST_F(WorldTopic, ShowsThePileTheFlangeAndTheHeldPart) {
  sim::WorldPublisher publisher(participant_, world_);
  // The topic keeps its last sample for late joiners, so the first one arrives after matching.
  const auto first = wait_for([](const msg::sim::World&) { return true; });
  ASSERT_TRUE(first);
  EXPECT_EQ(first->header.source, "binpick-sim");
  ASSERT_EQ(first->parts.size(), static_cast<std::size_t>(kParts));
  EXPECT_EQ(first->parts[0].part, "wheel_hub");
  EXPECT_EQ(first->held_part, -1);
  EXPECT_TRUE(geometry::from_msg(first->flange_pose)
                  .isApprox(sim::to_isometry(controller_.state().flange), 1e-9));

  const sim::WorldPart target = world_.parts()[1];
  const Eigen::Vector3d tcp =
      target.pose * world_.model().collision_boxes.front().pose.translation();
  const Eigen::Isometry3d down(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()));
  const Eigen::Isometry3d flange =
      Eigen::Translation3d(tcp) * down * sim::WorldConfig{}.tool_offset.inverse();
  ASSERT_TRUE(run(publisher, protocol::GripperOpen{1, 0.08}));
  ASSERT_TRUE(run(publisher, protocol::MoveLinear{2, to_pose(flange), 0.5, 2}));
  ASSERT_TRUE(run(publisher, protocol::GripperClose{3}));

  const auto held = wait_for([](const msg::sim::World& w) { return w.held_part >= 0; });
  ASSERT_TRUE(held);
  EXPECT_EQ(held->held_part, target.id);
  EXPECT_TRUE(held->gripper_closed);
  EXPECT_TRUE(geometry::from_msg(held->flange_pose).isApprox(flange, 1e-6));
  EXPECT_GT(held->step, first->step);
}

}  // namespace
