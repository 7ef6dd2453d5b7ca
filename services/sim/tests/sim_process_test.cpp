// binpick-sim end to end, per vendor: the real executable, started as a cell starts it, driven
// over loopback TCP by a test gateway (hello, gripper, linear moves, a grasp and a place),
// watched on the bus through sim/World, and stopped with SIGTERM.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cstdlib>
#include <memory>
#include <numbers>
#include <optional>
#include <string>
#include <variant>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/process/child.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/testing/env.hpp"
#include "gateway.hpp"
#include "protocol_pose.hpp"
#include "world.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using sim::testing_gateway::Gateway;

namespace {

using sim::testing::to_pose;

// The pile of the world tests (seed 3, 4 wheel hubs in the reference cell's bin): its top part
// lies face up and is picked from above without touching the others.
constexpr int kParts = 4;

class SimProcess : public ::testing::Test {
 protected:
  SimProcess()
      : domain_(testkit::next_domain()),
        participant_(
            {.domain_id = domain_, .name = "sim-process-test", .qos = testkit::qos_config()}),
        subscriber_(participant_, bus::topics::sim_world) {
    // The simulator finds the shipped part files here when the build tree is outside the
    // source tree; a value set by the caller wins.
    setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 0);
  }

  // Starts binpick-sim with `scene` (its options after the common ones).
  void start(std::vector<std::string> scene) {
    std::vector<std::string> args = {"--port",
                                     "0",
                                     "--domain",
                                     std::to_string(domain_),
                                     "--seed",
                                     "3",
                                     "--time-scale",
                                     "20",
                                     "--no-error-model",
                                     "--cell",
                                     testkit::source_dir() + "/config/cell.yaml"};
    args.insert(args.end(), scene.begin(), scene.end());
    sim_ = std::make_unique<process::Child>(
        testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-sim"), args);
  }
  ~SimProcess() override {
    if (sim_) sim_->kill_hard();
  }

  // The port binpick-sim prints once it serves; 0 if it did not within the timeout.
  std::uint16_t wait_until_listening() {
    const std::string prefix = "listening on 127.0.0.1:";
    for (;;) {
      const auto line = sim_->read_line(30s);
      if (!line) return 0;
      if (line->rfind(prefix, 0) == 0) {
        return static_cast<std::uint16_t>(std::stoi(line->substr(prefix.size())));
      }
    }
  }

  // The newest sim/World sample within the timeout that satisfies `wanted`.
  template <class Pred>
  std::optional<msg::sim::World> wait_for_world(Pred wanted) {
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

  // Sends a motion or gripper command and waits for its result: true if DONE.
  bool run(Gateway& g, const protocol::Message& command, std::uint32_t id) {
    g.send(command);
    const auto result = g.wait_for(
        [id](const protocol::Message& m) {
          if (const auto* d = std::get_if<protocol::Done>(&m)) return d->id == id;
          if (const auto* e = std::get_if<protocol::Error>(&m)) return e->id == id;
          return false;
        },
        20s);
    return result && std::holds_alternative<protocol::Done>(*result);
  }

  int domain_;
  bus::Participant participant_;
  bus::Subscriber<msg::sim::World> subscriber_;
  std::unique_ptr<process::Child> sim_;
};

TEST_F(SimProcess, MovesGraspsAndPlacesAPartAndPublishesTheWorld) {
  start({"--parts", std::to_string(kParts)});
  const auto port = wait_until_listening();
  ASSERT_NE(port, 0) << "binpick-sim did not start";
  const auto first = wait_for_world([](const msg::sim::World&) { return true; });
  ASSERT_TRUE(first) << "no sim/World sample";
  EXPECT_EQ(first->header.source, "binpick-sim");
  ASSERT_EQ(first->parts.size(), static_cast<std::size_t>(kParts));
  EXPECT_EQ(first->held_part, -1);

  // The highest part lying face up, and its taught grasp from above.
  const auto model =
      sim::make_part_model(sim::load_part(testkit::source_dir() + "/config/parts/wheel_hub.yaml"));
  std::optional<msg::sim::PartPose> top;
  for (const auto& p : first->parts) {
    const Eigen::Isometry3d pose = geometry::from_msg(p.pose);
    if (pose.linear()(2, 2) < 0.95) continue;
    if (!top || p.pose.position.z > top->pose.position.z) top = p;
  }
  ASSERT_TRUE(top) << "no part lies face up";
  const Eigen::Isometry3d tool = geometry::from_msg(top->pose) * model.part.grasps.front().pose;
  const Eigen::Isometry3d flange = tool * sim::WorldConfig{}.tool_offset.inverse();
  const Eigen::Isometry3d above = Eigen::Translation3d(0, 0, 0.3) * flange;
  const Eigen::Isometry3d down(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()));
  const Eigen::Isometry3d beside_bin = Eigen::Translation3d(0.0, 0.6, 0.5) * down;

  Gateway g(port);
  ASSERT_TRUE(g.connected());
  g.send(protocol::Hello{protocol::kVersion, 1});
  ASSERT_TRUE(g.wait_for_type<protocol::Hello>().has_value());
  ASSERT_TRUE(run(g, protocol::GripperOpen{1, 0.08}, 1));
  ASSERT_TRUE(run(g, protocol::MoveLinear{2, to_pose(above), 0.5, 2}, 2));
  ASSERT_TRUE(run(g, protocol::MoveLinear{3, to_pose(flange), 0.2, 2}, 3));
  ASSERT_TRUE(run(g, protocol::GripperClose{4}, 4));

  const auto held = wait_for_world([](const msg::sim::World& w) { return w.held_part >= 0; });
  ASSERT_TRUE(held) << "sim/World never showed a held part";
  EXPECT_EQ(held->held_part, static_cast<std::int32_t>(top->id));
  EXPECT_TRUE(held->gripper_closed);
  EXPECT_TRUE(geometry::from_msg(held->flange_pose).isApprox(flange, 1e-6))
      << "the flange is where it was sent (no error model)";

  ASSERT_TRUE(run(g, protocol::MoveLinear{5, to_pose(above), 0.5, 2}, 5));
  ASSERT_TRUE(run(g, protocol::MoveLinear{6, to_pose(beside_bin), 0.5, 2}, 6));
  ASSERT_TRUE(run(g, protocol::GripperOpen{7, 0.08}, 7));
  const auto placed = wait_for_world([](const msg::sim::World& w) {
    return w.held_part < 0 && w.parts.size() == static_cast<std::size_t>(kParts - 1);
  });
  ASSERT_TRUE(placed) << "sim/World never showed the part placed";
  for (const auto& p : placed->parts) EXPECT_NE(p.id, top->id);
  g.send(protocol::GetState{});
  const auto state = g.wait_for_type<protocol::State>();
  ASSERT_TRUE(state.has_value());
  EXPECT_EQ(state->fault, protocol::Code::none) << state->fault_text;

  ASSERT_EQ(kill(sim_->pid(), SIGTERM), 0);
  EXPECT_EQ(sim_->wait_exit(10s), 0) << "binpick-sim stops cleanly on SIGTERM";
}

TEST_F(SimProcess, StandsAReferenceRodOnEdge) {
  start({"--scene", "reference-on-edge", "--part", "connecting_rod"});
  ASSERT_NE(wait_until_listening(), 0) << "binpick-sim did not start";
  const auto world = wait_for_world([](const msg::sim::World&) { return true; });
  ASSERT_TRUE(world) << "no sim/World sample";
  ASSERT_EQ(world->parts.size(), 1u);
  const auto cell = cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml");
  const Eigen::Isometry3d on_floor =
      cell.bin.pose.inverse() * geometry::from_msg(world->parts[0].pose);
  EXPECT_NEAR(sim::lean_from_flat(on_floor) * 180 / std::numbers::pi, 90, 0.01);
  // Its origin, the big eye's centre, above the boss it stands on (37 mm below it, 8.4 deg).
  EXPECT_NEAR(on_floor.translation().z(), 0.0366, 0.0005);
  ASSERT_EQ(kill(sim_->pid(), SIGTERM), 0);
  EXPECT_EQ(sim_->wait_exit(10s), 0);
}

}  // namespace
