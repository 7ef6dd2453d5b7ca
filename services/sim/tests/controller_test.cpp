// The controller's logic with time passed in: no sockets, no sleeping, exact timing.
#include "controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <variant>
#include <vector>

namespace binpick::sim {
namespace {

using protocol::Code;
using protocol::Message;

constexpr double kDeg = std::numbers::pi / 180;
// Checks at a moment a motion ends are made just before and just after it.
constexpr double kJustOver = 1e-9;

// Tests of anything but the watchdog send no heartbeats: their link never times out.
ControllerConfig calm(ControllerConfig c = {}) {
  c.link_timeout = 1e9;
  return c;
}

ControllerConfig exact(double link_timeout = 1e9) {
  ControllerConfig c;
  c.error_model = false;
  c.link_timeout = link_timeout;
  return c;
}

// Home is (0.5, 0, 0.9), tool pointing down (180 degrees about x); this is dx along x from it.
protocol::Pose home_plus_x(double dx) { return {0.5 + dx, 0, 0.9, 1, 0, 0, 0}; }

Message move(std::uint32_t id, const protocol::Pose& target, double speed = 0.5, double accel = 1) {
  return protocol::MoveLinear{id, target, speed, accel};
}

// A controller with a link and the gateway's HELLO at time 0.
struct Greeted {
  explicit Greeted(const ControllerConfig& config = exact()) : c(config) {
    c.link_opened(0);
    c.handle(protocol::Hello{protocol::kVersion, 1}, 0);
  }
  Controller c;
};

template <class T>
std::vector<T> all_of(const std::vector<Message>& out) {
  std::vector<T> found;
  for (const auto& m : out) {
    if (const auto* v = std::get_if<T>(&m)) found.push_back(*v);
  }
  return found;
}

Code error_code(const std::vector<Message>& out) {
  const auto errors = all_of<protocol::Error>(out);
  return errors.size() == 1 ? errors[0].code : Code::none;
}

double x_of(const Controller& c) { return c.state().flange.x; }

TEST(Trapezoid, ReachesTheSpeedLimitAndCruises) {
  const Trapezoid t(2, 4);  // accelerates for 0.5 s over 0.5, so it must cruise for 0 s
  EXPECT_NEAR(t.duration(), 1.0, 1e-12);
  const Trapezoid cruising(1, 4);  // 0.25 s and 0.125 each way, 0.75 at speed 1
  EXPECT_NEAR(cruising.duration(), 0.5 + 0.75, 1e-12);
  EXPECT_NEAR(cruising.position(0.25), 0.125, 1e-12);
  EXPECT_NEAR(cruising.position(0.25 + 0.75), 0.875, 1e-12);
  EXPECT_DOUBLE_EQ(cruising.position(10), 1);
}

TEST(Trapezoid, TriangleWhenTheSpeedIsOutOfReach) {
  const Trapezoid t(10, 4);  // 1/2 at 4: 0.5 s up, 0.5 s down, peak 2
  EXPECT_NEAR(t.duration(), 1.0, 1e-12);
  EXPECT_NEAR(t.speed, 2.0, 1e-12);
  EXPECT_NEAR(t.position(0.5), 0.5, 1e-12);
}

TEST(Motion, TimingMatchesTheTrapezoid) {
  Greeted g;
  // 0.3 m at 0.5 m/s and 1 m/s²: 0.5 s and 0.125 m each way, 0.05 m cruising for 0.1 s.
  const auto out = g.c.handle(move(1, home_plus_x(0.3)), 10);
  ASSERT_EQ(all_of<protocol::Ack>(out).size(), 1u);
  EXPECT_TRUE(g.c.state().moving);
  g.c.step(10.25);
  EXPECT_NEAR(x_of(g.c), 0.5 + 0.5 * 0.25 * 0.25, 1e-12);
  g.c.step(10.55);
  EXPECT_NEAR(x_of(g.c), 0.5 + 0.125 + 0.025, 1e-12);
  EXPECT_TRUE(all_of<protocol::Done>(g.c.step(11.1 - kJustOver)).empty());
  EXPECT_TRUE(g.c.state().moving);
  const auto done = all_of<protocol::Done>(g.c.step(11.1 + kJustOver));
  ASSERT_EQ(done.size(), 1u);
  EXPECT_EQ(done[0].id, 1u);
  const auto s = g.c.state();
  EXPECT_FALSE(s.moving);
  EXPECT_EQ(s.last_id, 1u);
  EXPECT_EQ(s.flange, home_plus_x(0.3));
}

TEST(Motion, NeverFasterThanCommanded) {
  Greeted g;
  const double speed = 0.4, accel = 2;
  g.c.handle(move(1, {0.2, 0.3, 0.5, 0, 0, 0, 1}, speed, accel), 0);
  const double dt = 1e-3;
  Eigen::Vector3d last(0.5, 0, 0.9);
  double last_speed = 0;
  for (int i = 1; i < 5000 && g.c.state().moving; ++i) {
    g.c.step(i * dt);
    const auto& f = g.c.state().flange;
    const Eigen::Vector3d p(f.x, f.y, f.z);
    const double v = (p - last).norm() / dt;
    EXPECT_LE(v, speed + 1e-9);
    EXPECT_LE(std::abs(v - last_speed) / dt, accel * 1.01);
    last = p;
    last_speed = v;
  }
  EXPECT_FALSE(g.c.state().moving);
}

TEST(Motion, RotationIsLimitedByTheAngularMaxima) {
  ControllerConfig config = exact();
  config.max_angular_speed = 1;  // rad/s
  config.max_angular_accel = 1;  // rad/s²
  config.home = {0.5, 0, 0.9, 0, 0, 0, 1};
  Greeted g(config);
  // 90 degrees about z, no translation: 1 s up to 1 rad/s (0.5 rad), pi/2 - 1 rad at 1 rad/s,
  // 1 s down.
  const double h = std::sqrt(0.5);
  g.c.handle(move(1, {0.5, 0, 0.9, 0, 0, h, h}), 0);
  const double duration = 2 + (std::numbers::pi / 2 - 1);
  EXPECT_TRUE(all_of<protocol::Done>(g.c.step(duration - 1e-3)).empty());
  const auto half =
      Eigen::Quaterniond(1, 0, 0, 0)
          .angularDistance(Eigen::Quaterniond(g.c.state().flange.qw, 0, 0, g.c.state().flange.qz));
  EXPECT_GT(half, 80 * kDeg);
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(duration + kJustOver)).size(), 1u);
}

TEST(Motion, AMoveToWhereTheRobotIsEndsAtTheNextStep) {
  Greeted g;
  EXPECT_EQ(all_of<protocol::Ack>(g.c.handle(move(1, home_plus_x(0)), 1)).size(), 1u);
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(1)).size(), 1u);
  EXPECT_EQ(g.c.state().flange, home_plus_x(0));
}

TEST(Motion, MoveJointReachesThePoseLikeALinearMove) {
  Greeted g;
  g.c.handle(protocol::MoveJoint{1, home_plus_x(-0.3), 0.5, 1}, 0);
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(1.1)).size(), 1u);
  EXPECT_EQ(g.c.state().flange, home_plus_x(-0.3));
}

TEST(Limits, RejectedWithTheProtocolsCodes) {
  Greeted g;
  EXPECT_EQ(error_code(g.c.handle(move(1, home_plus_x(0.1), 0), 0)), Code::speed_limit);
  EXPECT_EQ(error_code(g.c.handle(move(2, home_plus_x(0.1), 1.5), 0)), Code::speed_limit);
  EXPECT_EQ(error_code(g.c.handle(move(3, home_plus_x(0.1), 0.5, 6), 0)), Code::speed_limit);
  EXPECT_EQ(error_code(g.c.handle(move(4, home_plus_x(0.1), 0.5, -1), 0)), Code::speed_limit);
  EXPECT_EQ(error_code(g.c.handle(move(5, {0.5, 0, 1.6, 0, 0, 0, 1}), 0)), Code::workspace);
  EXPECT_EQ(
      error_code(g.c.handle(protocol::MoveJoint{6, {0.5, -1.01, 0.9, 0, 0, 0, 1}, 0.5, 1}, 0)),
      Code::workspace);
  EXPECT_EQ(error_code(g.c.handle(protocol::GripperOpen{7, 0.09}, 0)), Code::gripper_range);
  EXPECT_EQ(error_code(g.c.handle(protocol::GripperOpen{8, 0}, 0)), Code::gripper_range);
  // Rejections never move anything, nor count as finished commands.
  EXPECT_FALSE(g.c.state().moving);
  EXPECT_EQ(g.c.state().last_id, 0u);
}

TEST(Limits, NoCommandBeforeHello) {
  Controller c(exact());
  c.link_opened(0);
  EXPECT_EQ(error_code(c.handle(move(1, home_plus_x(0.1)), 0)), Code::not_ready);
  EXPECT_EQ(error_code(c.handle(protocol::Hello{2, 1}, 0)), Code::bad_version);
  EXPECT_EQ(error_code(c.handle(move(1, home_plus_x(0.1)), 0)), Code::not_ready);
  const auto hello = c.handle(protocol::Hello{protocol::kVersion, 1}, 0);
  ASSERT_EQ(all_of<protocol::Hello>(hello).size(), 1u);
  EXPECT_EQ(all_of<protocol::State>(hello).size(), 1u);
  // NOT_READY was no result: the same id now runs.
  EXPECT_EQ(all_of<protocol::Ack>(c.handle(move(1, home_plus_x(0.1)), 0)).size(), 1u);
}

TEST(Limits, MessagesOfTheControllerAreRefused) {
  Greeted g;
  EXPECT_EQ(error_code(g.c.handle(protocol::Done{3}, 0)), Code::unknown_type);
}

TEST(Limits, BadConfigurationsAreRefused) {
  for (double scale : {0.0, -1.0, 1e6, std::nan("")}) {
    ControllerConfig c;
    c.time_scale = scale;
    EXPECT_TRUE(check(c).has_value()) << scale;
    EXPECT_THROW(Controller{c}, std::invalid_argument);
  }
  ControllerConfig c;
  c.home.z = 2;
  EXPECT_TRUE(check(c).has_value());
  c = ControllerConfig{};
  c.id_memory = 63;
  EXPECT_TRUE(check(c).has_value());
  EXPECT_FALSE(check(ControllerConfig{}).has_value());
}

TEST(CommandIds, RepeatedIdNeverMovesTwice) {
  Greeted g;
  g.c.handle(move(5, home_plus_x(0.3)), 0);
  // Again while running: ACK again, and still exactly one DONE.
  EXPECT_EQ(all_of<protocol::Ack>(g.c.handle(move(5, home_plus_x(0.3)), 0.5)).size(), 1u);
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(1.1)).size(), 1u);
  // Back home, then the same id again: the first result, and the robot stays home.
  g.c.handle(move(6, home_plus_x(0)), 2);
  g.c.step(4);
  ASSERT_FALSE(g.c.state().moving);
  const auto again = g.c.handle(move(5, home_plus_x(0.3)), 5);
  ASSERT_EQ(again.size(), 1u);
  EXPECT_EQ(again[0], Message{protocol::Done{5}});
  EXPECT_FALSE(g.c.state().moving);
  for (double t = 5; t < 7; t += 0.1) EXPECT_TRUE(g.c.step(t).empty());
  EXPECT_EQ(g.c.state().flange, home_plus_x(0));
}

TEST(CommandIds, ARejectionIsTheFirstResultToo) {
  Greeted g;
  const auto first = g.c.handle(move(9, home_plus_x(0.1), 3), 0);
  EXPECT_EQ(g.c.handle(move(9, home_plus_x(0.1), 3), 1), first);
}

TEST(CommandIds, SameIdDifferentParametersIsIdReused) {
  Greeted g;
  g.c.handle(move(5, home_plus_x(0.3)), 0);
  EXPECT_EQ(error_code(g.c.handle(move(5, home_plus_x(0.2)), 0.1)), Code::id_reused);
  EXPECT_EQ(error_code(g.c.handle(protocol::GripperClose{5}, 0.1)), Code::id_reused);
  // The first command is unaffected.
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(1.1)), std::vector{protocol::Done{5}});
}

TEST(CommandIds, RemembersAtLeast64AndRefusesForgottenIds) {
  ControllerConfig config = exact();
  config.id_memory = 64;
  Greeted g(config);
  for (std::uint32_t id = 1; id <= 100; ++id) g.c.handle(move(id, home_plus_x(0.1), 0), 0);
  // The last 64 (37 ... 100) answer with their first result; older ones are refused.
  EXPECT_EQ(error_code(g.c.handle(move(37, home_plus_x(0.1), 0), 0)), Code::speed_limit);
  EXPECT_EQ(error_code(g.c.handle(move(36, home_plus_x(0.1), 0), 0)), Code::id_reused);
  EXPECT_EQ(error_code(g.c.handle(move(1, home_plus_x(0.1)), 0)), Code::id_reused);
  EXPECT_FALSE(g.c.state().moving);
}

TEST(CommandIds, OneCommandAtATime) {
  Greeted g;
  g.c.handle(move(1, home_plus_x(0.3)), 0);
  EXPECT_EQ(error_code(g.c.handle(move(2, home_plus_x(0.1)), 0.2)), Code::busy);
  EXPECT_EQ(error_code(g.c.handle(protocol::GripperOpen{3, 0.05}, 0.2)), Code::busy);
  g.c.step(1.1);
  // BUSY was id 2's result; a new id runs.
  EXPECT_EQ(error_code(g.c.handle(move(2, home_plus_x(0.1)), 1.2)), Code::busy);
  EXPECT_EQ(all_of<protocol::Ack>(g.c.handle(move(4, home_plus_x(0.1)), 1.2)).size(), 1u);
}

TEST(Stop, DeceleratesAtOnceAndEndsTheCommandWithStopped) {
  Greeted g;
  g.c.handle(move(1, home_plus_x(0.3)), 0);
  // At 0.55 s it cruises at 0.5 m/s at x + 0.15; braking at 1 m/s² takes 0.5 s and 0.125 m.
  EXPECT_TRUE(g.c.handle(protocol::Stop{}, 0.55).empty());
  EXPECT_TRUE(g.c.step(1.05 - kJustOver).empty());
  EXPECT_TRUE(g.c.state().moving);
  const auto out = g.c.step(1.05 + kJustOver);
  ASSERT_EQ(error_code(out), Code::stopped);
  const auto s = g.c.state();
  EXPECT_FALSE(s.moving);
  EXPECT_NEAR(s.flange.x, 0.5 + 0.15 + 0.125, 1e-9);
  EXPECT_EQ(s.fault, Code::none);  // STOP latches nothing
  EXPECT_EQ(s.last_id, 1u);
  EXPECT_TRUE(g.c.step(3).empty());
  EXPECT_NEAR(x_of(g.c), 0.5 + 0.15 + 0.125, 1e-9);
}

TEST(Stop, LetsAGripperStrokeFinish) {
  Greeted g;
  g.c.handle(protocol::GripperOpen{1, 0.06}, 0);
  g.c.handle(protocol::Stop{}, 0.1);
  EXPECT_EQ(g.c.state().gripper, protocol::GripperState::moving);
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(0.3)).size(), 1u);
  EXPECT_EQ(g.c.state().gripper, protocol::GripperState::open);
  EXPECT_DOUBLE_EQ(g.c.state().opening, 0.06);
}

TEST(Gripper, OpensAndClosesInItsStrokeTime) {
  Greeted g;
  EXPECT_EQ(g.c.state().gripper, protocol::GripperState::closed);
  g.c.handle(protocol::GripperOpen{1, 0.08}, 0);
  g.c.step(0.15);
  EXPECT_NEAR(g.c.state().opening, 0.04, 1e-12);
  EXPECT_TRUE(g.c.step(0.3 - kJustOver).empty());
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(0.3 + kJustOver)).size(), 1u);
  g.c.handle(protocol::GripperClose{2}, 1);
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(1.3 + kJustOver)).size(), 1u);
  const auto s = g.c.state();
  EXPECT_EQ(s.gripper, protocol::GripperState::closed);
  EXPECT_EQ(s.opening, 0);
  EXPECT_FALSE(s.holding);
  EXPECT_EQ(s.last_id, 2u);
}

TEST(Watchdog, HeartbeatsKeepTheLinkUp) {
  Greeted g(exact(1));
  for (double t = 0.5; t < 5; t += 0.5) {
    g.c.handle(protocol::Heartbeat{}, t);
    g.c.step(t + 0.4);
  }
  EXPECT_TRUE(g.c.link_up());
}

TEST(Watchdog, LinkLostWhileMovingStopsAndFaults) {
  Greeted g(exact(1));
  // 3.1 s: 0.1 s up to 0.1 m/s, 2.9 s cruising, 0.1 s down.
  g.c.handle(move(1, home_plus_x(0.3), 0.1, 1), 0);
  g.c.handle(protocol::Heartbeat{}, 0.1);
  EXPECT_TRUE(g.c.step(1.09).empty());  // 0.99 s of silence is fine
  const auto out = g.c.step(1.11);
  EXPECT_FALSE(g.c.link_up());
  ASSERT_EQ(all_of<protocol::Fault>(out).size(), 1u);
  EXPECT_EQ(all_of<protocol::Fault>(out)[0].code, Code::heartbeat_lost);
  EXPECT_EQ(g.c.state().fault, Code::heartbeat_lost);
  const auto end = g.c.step(1.3);
  EXPECT_EQ(error_code(end), Code::heartbeat_lost);
  EXPECT_FALSE(g.c.state().moving);
  EXPECT_NEAR(x_of(g.c), 0.5 + 0.005 + 0.1 * 1.01 + 0.005, 1e-9);
  EXPECT_EQ(g.c.state().last_id, 1u);
}

TEST(Watchdog, ClosedLinkStopsTheRobotShortOfItsTarget) {
  Greeted g;
  g.c.handle(move(1, home_plus_x(0.3)), 0);
  g.c.link_closed(0.55);
  g.c.step(5);
  const auto s = g.c.state();
  EXPECT_FALSE(s.moving);
  EXPECT_NEAR(s.flange.x, 0.5 + 0.15 + 0.125, 1e-9);
  EXPECT_EQ(s.fault, Code::heartbeat_lost);
  EXPECT_EQ(s.fault_text, "gateway link lost while moving");
}

TEST(Watchdog, LinkLostAtRestLatchesNothing) {
  Greeted g(exact(1));
  g.c.step(2);
  EXPECT_FALSE(g.c.link_up());
  EXPECT_EQ(g.c.state().fault, Code::none);
}

TEST(Reset, ClearsTheFaultAndTheResendGetsTheFirstResult) {
  Greeted g;
  g.c.handle(move(1, home_plus_x(0.3)), 0);
  g.c.link_closed(0.55);
  g.c.step(2);
  const double x = x_of(g.c);
  // The restarted gateway: new link, HELLO, resend of its journaled command.
  g.c.link_opened(3);
  const auto hello = g.c.handle(protocol::Hello{protocol::kVersion, 2}, 3);
  EXPECT_EQ(all_of<protocol::State>(hello).at(0).fault, Code::heartbeat_lost);
  const auto resend = g.c.handle(move(1, home_plus_x(0.3)), 3.1);
  ASSERT_EQ(error_code(resend), Code::heartbeat_lost);
  EXPECT_EQ(all_of<protocol::Error>(resend)[0].text, "gateway link lost while moving");
  EXPECT_EQ(error_code(g.c.handle(move(2, home_plus_x(0.3)), 3.2)), Code::faulted);
  const auto reset = g.c.handle(protocol::Reset{}, 3.3);
  ASSERT_EQ(all_of<protocol::State>(reset).size(), 1u);
  EXPECT_EQ(all_of<protocol::State>(reset)[0].fault, Code::none);
  EXPECT_EQ(all_of<protocol::State>(reset)[0].last_id, 1u);
  g.c.step(5);
  EXPECT_EQ(x_of(g.c), x);  // nothing moved
  EXPECT_EQ(all_of<protocol::Ack>(g.c.handle(move(3, home_plus_x(0.3)), 5)).size(), 1u);
}

TEST(ErrorModel, WithinTheRepeatabilityAndNeverExactlyOnTarget) {
  Greeted g(calm());
  double largest_mm = 0, largest_deg = 0;
  for (std::uint32_t id = 1; id <= 50; ++id) {
    const double h = std::sqrt(0.5);
    const protocol::Pose target =
        id % 2 ? protocol::Pose{0.4, 0.1, 0.5, h, 0, 0, h} : protocol::Pose{0.6, -0.1, 0.7};
    g.c.handle(move(id, target), id * 10.0);
    g.c.step(id * 10.0 + 9);
    const auto& f = g.c.state().flange;
    const double mm = Eigen::Vector3d(f.x - target.x, f.y - target.y, f.z - target.z).norm() * 1e3;
    const double deg =
        Eigen::Quaterniond(f.qw, f.qx, f.qy, f.qz)
            .angularDistance(Eigen::Quaterniond(target.qw, target.qx, target.qy, target.qz)) /
        kDeg;
    EXPECT_LE(mm, 0.05 + 1e-9);
    EXPECT_LE(deg, 0.01 + 1e-9);
    EXPECT_GT(mm, 0);
    largest_mm = std::max(largest_mm, mm);
    largest_deg = std::max(largest_deg, deg);
  }
  // Not a vanishing error: the spread reaches most of the bound.
  EXPECT_GT(largest_mm, 0.03);
  EXPECT_GT(largest_deg, 0.006);
}

TEST(ErrorModel, SeededAndSwitchable) {
  auto final_pose = [](const ControllerConfig& config) {
    Greeted g(config);
    g.c.handle(move(1, home_plus_x(0.3)), 0);
    g.c.step(2);
    return g.c.state().flange;
  };
  ControllerConfig seeded = calm();
  seeded.seed = 42;
  EXPECT_EQ(final_pose(seeded), final_pose(seeded));
  ControllerConfig other = seeded;
  other.seed = 43;
  EXPECT_NE(final_pose(seeded), final_pose(other));
  EXPECT_EQ(final_pose(exact()), home_plus_x(0.3));
}

TEST(TimeScale, FasterButNeverInstant) {
  ControllerConfig config = exact();
  config.time_scale = 10;
  Greeted g(config);
  g.c.handle(move(1, home_plus_x(0.3)), 0);  // 1.1 s of motion: 0.11 s of wall time
  EXPECT_TRUE(g.c.step(0).empty());
  EXPECT_TRUE(g.c.state().moving);
  EXPECT_TRUE(g.c.step(0.11 - kJustOver).empty());
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(0.11 + kJustOver)).size(), 1u);
  g.c.handle(protocol::GripperOpen{2, 0.05}, 1);
  EXPECT_TRUE(g.c.step(1.03 - kJustOver).empty());
  EXPECT_EQ(all_of<protocol::Done>(g.c.step(1.03 + kJustOver)).size(), 1u);
}

}  // namespace
}  // namespace binpick::sim
