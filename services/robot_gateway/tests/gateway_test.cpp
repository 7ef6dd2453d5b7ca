// The gateway's logic without I/O: limits, the id journal, and the Gateway state machine driven
// frame by frame as a controller would answer (PROTOCOL.md, sections 6 and 8).
#include "gateway.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <variant>

#include "binpick/testing/temp_dir.hpp"
#include "command_journal.hpp"
#include "limits.hpp"

using namespace binpick;
using namespace binpick::gateway;

namespace {

msg::Waypoint waypoint(double x, double y, double z, double speed = 0.1) {
  msg::Waypoint w;
  w.flange_pose.position = {x, y, z};
  w.flange_pose.orientation = {1, 0, 0, 0};
  w.speed = speed;
  return w;
}

msg::RobotCommand move(std::uint64_t request_id, std::vector<msg::Waypoint> waypoints) {
  msg::RobotCommand c;
  c.header.request_id = request_id;
  c.kind = msg::RobotCommandKind::move;
  c.waypoints = std::move(waypoints);
  return c;
}

protocol::State state_at(double x, std::uint32_t last_id = 0) {
  protocol::State s;
  s.flange = {x, 0, 0.9, 1, 0, 0, 0};
  s.last_id = last_id;
  return s;
}

template <class T>
const T* only(const Output& out) {
  return out.send.size() == 1 ? std::get_if<T>(&out.send[0]) : nullptr;
}

TEST(Limits, RefusesOutsideTheWorkspaceAboveTheSpeedLimitAndBadGripperOpenings) {
  const Limits limits;  // box (-1,-1,0)..(1,1,1.5), 1 m/s, gripper 0.085 m
  EXPECT_FALSE(refusal(move(1, {waypoint(0.5, 0, 0.5)}), limits));
  const auto outside = refusal(move(1, {waypoint(0.5, 0, 0.5), waypoint(0.5, 0, -0.1)}), limits);
  ASSERT_TRUE(outside);
  EXPECT_NE(outside->find("waypoint 1"), std::string::npos) << *outside;
  EXPECT_NE(outside->find("outside the workspace"), std::string::npos) << *outside;
  const auto fast = refusal(move(1, {waypoint(0.5, 0, 0.5, 2.5)}), limits);
  ASSERT_TRUE(fast);
  EXPECT_NE(fast->find("above the limit"), std::string::npos) << *fast;
  EXPECT_TRUE(refusal(move(1, {}), limits));
  auto skewed = waypoint(0.5, 0, 0.5);
  skewed.flange_pose.orientation = {1, 1, 0, 0};
  EXPECT_TRUE(refusal(move(1, {skewed}), limits));
  msg::RobotCommand grip;
  grip.kind = msg::RobotCommandKind::gripper;
  grip.waypoints = {waypoint(0, 0, 0)};
  EXPECT_TRUE(refusal(grip, limits));  // no action
  grip.waypoints[0].gripper = msg::GripperAction::open;
  grip.waypoints[0].gripper_opening = 0.2;
  EXPECT_TRUE(refusal(grip, limits));
  grip.waypoints[0].gripper_opening = 0.05;
  EXPECT_FALSE(refusal(grip, limits));  // its pose is not a target: not checked
}

TEST(Limits, AMoveBecomesOneLinearMovePerWaypointAndItsGripperActions) {
  Limits limits;
  auto w0 = waypoint(0.5, 0, 0.5, 0);  // default speed
  w0.gripper = msg::GripperAction::open;
  w0.gripper_opening = 0.06;
  auto w1 = waypoint(0.6, 0, 0.4);
  w1.gripper = msg::GripperAction::close;
  const auto steps = protocol_commands(move(1, {w0, w1}), limits, 40);
  ASSERT_EQ(steps.size(), 4u);
  const auto& m0 = std::get<protocol::MoveLinear>(steps[0]);
  EXPECT_EQ(m0.id, 40u);
  EXPECT_DOUBLE_EQ(m0.speed, limits.default_speed);
  EXPECT_DOUBLE_EQ(m0.accel, limits.accel);
  EXPECT_EQ(std::get<protocol::GripperOpen>(steps[1]).id, 41u);
  EXPECT_DOUBLE_EQ(std::get<protocol::GripperOpen>(steps[1]).opening, 0.06);
  EXPECT_DOUBLE_EQ(std::get<protocol::MoveLinear>(steps[2]).target.x, 0.6);
  EXPECT_EQ(std::get<protocol::GripperClose>(steps[3]).id, 43u);
}

TEST(CommandJournal, IdsIncreaseAndSurviveARestartAndATornLastLine) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/ids";
  {
    CommandJournal j(path);
    EXPECT_EQ(j.record(7, 2, 99, 0).first_id, 1u);
    EXPECT_EQ(j.record(8, 1, 99, 10).first_id, 11u);  // above the controller's last id
  }
  std::ofstream(path, std::ios::app) << "9 12 1";  // a crash in the middle of a line
  CommandJournal again(path);
  const auto seven = again.find(7);
  ASSERT_TRUE(seven);
  EXPECT_EQ(seven->first_id, 1u);
  EXPECT_EQ(seven->count, 2u);
  EXPECT_EQ(seven->boot, 99u);
  EXPECT_FALSE(again.find(9));
  EXPECT_EQ(again.record(10, 1, 99, 0).first_id, 12u);
}

TEST(CommandJournal, UnwritablePathThrows) {
  EXPECT_THROW(CommandJournal("/nonexistent-dir/ids"), std::runtime_error);
}

class GatewayLogic : public ::testing::Test {
 protected:
  GatewayLogic() : gateway_(limits_, journal_, 17) {}

  // Opens a link and answers HELLO as the controller with `boot`.
  void connect(std::uint32_t boot = 4711) {
    const auto out = gateway_.link_opened(now_);
    ASSERT_TRUE(only<protocol::Hello>(out));
    EXPECT_EQ(only<protocol::Hello>(out)->boot, 17u);
    gateway_.on_message(protocol::Hello{1, boot}, now_);
    gateway_.on_message(state_at(0.5), now_);
  }

  Limits limits_;
  CommandJournal journal_{""};
  Gateway gateway_;
  double now_ = 0;
};

TEST_F(GatewayLogic, RunsAMoveStepByStepAndAnswersOnTheStateAfterDone) {
  connect();
  auto w = waypoint(0.6, 0, 0.5);
  w.gripper = msg::GripperAction::close;
  auto out = gateway_.submit(move(5, {w}), now_);
  ASSERT_TRUE(only<protocol::MoveLinear>(out));
  const auto move_id = only<protocol::MoveLinear>(out)->id;
  EXPECT_TRUE(gateway_.on_message(protocol::Ack{move_id}, now_).send.empty());
  out = gateway_.on_message(protocol::Done{move_id}, now_);
  ASSERT_TRUE(only<protocol::GripperClose>(out));
  const auto close_id = only<protocol::GripperClose>(out)->id;
  EXPECT_EQ(close_id, move_id + 1);
  out = gateway_.on_message(protocol::Done{close_id}, now_);
  EXPECT_TRUE(out.results.empty());  // the pose comes with the next STATE
  out = gateway_.on_message(state_at(0.6, close_id), now_);
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].header.request_id, 5u);
  EXPECT_EQ(out.results[0].status, msg::Status::ok);
  EXPECT_DOUBLE_EQ(out.results[0].flange_pose.position.x, 0.6);
  EXPECT_EQ(gateway_.last_request_id(), 5u);

  // The same request again: the same reply, nothing sent to the robot.
  out = gateway_.submit(move(5, {w}), now_);
  EXPECT_TRUE(out.send.empty());
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].status, msg::Status::ok);
}

TEST_F(GatewayLogic, RefusesBeforeSendingAndReportsControllerErrorsWithTheirCode) {
  connect();
  auto out = gateway_.submit(move(6, {waypoint(0.6, 0, 3.0)}), now_);
  EXPECT_TRUE(out.send.empty());
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].status, msg::Status::rejected);

  out = gateway_.submit(move(7, {waypoint(0.6, 0, 0.5)}), now_);
  ASSERT_TRUE(only<protocol::MoveLinear>(out));
  const auto id = only<protocol::MoveLinear>(out)->id;
  out = gateway_.on_message(protocol::Error{id, protocol::Code::unreachable, "no solution"}, now_);
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].status, msg::Status::rejected);
  EXPECT_NE(out.results[0].reason.find("UNREACHABLE: no solution"), std::string::npos);
}

TEST_F(GatewayLogic, ALostLinkFailsTheCommandInFlightAndALinkDownRefusesNewOnes) {
  connect();
  auto out = gateway_.submit(move(8, {waypoint(0.6, 0, 0.5)}), now_);
  ASSERT_TRUE(only<protocol::MoveLinear>(out));
  now_ += 1.5;  // no frame for longer than the link timeout
  EXPECT_TRUE(gateway_.tick(now_).close_link);
  out = gateway_.link_closed("timeout");
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].status, msg::Status::failed);
  EXPECT_NE(out.results[0].reason.find("not retried"), std::string::npos);
  EXPECT_FALSE(gateway_.connected());
  EXPECT_NE(gateway_.fault_reason().find("link down"), std::string::npos);

  out = gateway_.submit(move(9, {waypoint(0.6, 0, 0.5)}), now_);
  EXPECT_TRUE(out.send.empty());
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].status, msg::Status::failed);
}

TEST_F(GatewayLogic, SendsHeartbeatsWhenIdle) {
  connect();
  now_ += 0.1;
  gateway_.on_message(state_at(0.5), now_);
  EXPECT_TRUE(gateway_.tick(now_).send.empty());
  now_ += 0.15;
  gateway_.on_message(state_at(0.5), now_);
  EXPECT_TRUE(only<protocol::Heartbeat>(gateway_.tick(now_)));
}

TEST_F(GatewayLogic, StopsAMovingRobotOnceWhenTheSequencerFallsSilent) {
  connect();
  auto moving = state_at(0.55);
  moving.moving = true;
  gateway_.on_message(moving, now_);
  now_ += 0.1;
  gateway_.on_message(moving, now_);
  EXPECT_TRUE(gateway_.tick(now_).send.empty()) << "no sequencer ever seen: no watchdog";
  EXPECT_TRUE(gateway_.tick(now_, 0.5).send.empty());
  EXPECT_TRUE(only<protocol::Stop>(gateway_.tick(now_, 1.2)));
  EXPECT_TRUE(gateway_.tick(now_, 1.3).send.empty()) << "once per silence";
  gateway_.on_message(state_at(0.55), now_);  // at rest: nothing to stop
  EXPECT_TRUE(gateway_.tick(now_, 0.1).send.empty());
  EXPECT_TRUE(gateway_.tick(now_, 2.0).send.empty());
}

TEST_F(GatewayLogic, AMotionItStoppedForSilenceEndsAsInterruptedOnItsPath) {
  connect();
  auto out = gateway_.submit(move(31, {waypoint(0.6, 0, 0.5)}), now_);
  ASSERT_TRUE(only<protocol::MoveLinear>(out));
  const auto id = only<protocol::MoveLinear>(out)->id;
  auto moving = state_at(0.55);
  moving.moving = true;
  gateway_.on_message(moving, now_);
  ASSERT_TRUE(only<protocol::Stop>(gateway_.tick(now_, 1.2)));
  out = gateway_.on_message(protocol::Error{id, protocol::Code::stopped, "stopped by STOP"}, now_);
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].status, msg::Status::failed);
  EXPECT_EQ(out.results[0].reason.rfind(msg::kInterruptedMotion, 0), 0u) << out.results[0].reason;
  // An operator's STOP is no such thing: its STOPPED is a plain failure.
  out = gateway_.submit(move(32, {waypoint(0.6, 0, 0.5)}), now_);
  const auto next = only<protocol::MoveLinear>(out)->id;
  gateway_.submit(
      msg::RobotCommand{.header = {.request_id = 33}, .kind = msg::RobotCommandKind::stop}, now_);
  out =
      gateway_.on_message(protocol::Error{next, protocol::Code::stopped, "stopped by STOP"}, now_);
  ASSERT_EQ(out.results.size(), 1u);
  EXPECT_EQ(out.results[0].reason.find(msg::kInterruptedMotion), std::string::npos);
}

TEST_F(GatewayLogic, ClearsItsOwnHeartbeatLostFaultButNotACollision) {
  connect();
  auto s = state_at(0.5);
  s.fault = protocol::Code::collision;
  EXPECT_TRUE(gateway_.on_message(s, now_).send.empty());
  EXPECT_NE(gateway_.fault_reason().find("COLLISION"), std::string::npos);
  s.fault = protocol::Code::heartbeat_lost;
  EXPECT_TRUE(only<protocol::Reset>(gateway_.on_message(s, now_)));
  EXPECT_TRUE(gateway_.on_message(s, now_).send.empty());  // once per link
  // While it is being cleared it is no fault of the robot's (a sequencer would stop for it).
  EXPECT_EQ(gateway_.fault_reason(), "");
}

TEST(GatewayRestart, AJournaledRequestIsResentWithItsIdsAndNeverToANewControllerBoot) {
  const testkit::TempDir dir;
  const Limits limits;
  std::uint32_t first = 0;
  {
    CommandJournal journal(dir.path() + "/ids");
    Gateway g(limits, journal, 1);
    g.link_opened(0);
    g.on_message(protocol::Hello{1, 4711}, 0);
    const auto out = g.submit(move(21, {waypoint(0.6, 0, 0.5)}), 0);
    ASSERT_TRUE(only<protocol::MoveLinear>(out));
    first = only<protocol::MoveLinear>(out)->id;
  }  // the gateway dies with the move in flight
  {
    CommandJournal journal(dir.path() + "/ids");
    Gateway g(limits, journal, 2);
    g.link_opened(0);
    g.on_message(protocol::Hello{1, 4711}, 0);  // the same controller
    auto out = g.submit(move(21, {waypoint(0.6, 0, 0.5)}), 0);
    ASSERT_TRUE(only<protocol::MoveLinear>(out));
    EXPECT_EQ(only<protocol::MoveLinear>(out)->id, first);
    // The controller answers with the first result (PROTOCOL.md, section 6): that is the reply.
    out = g.on_message(protocol::Error{first, protocol::Code::heartbeat_lost, "link lost"}, 0);
    ASSERT_EQ(out.results.size(), 1u);
    EXPECT_EQ(out.results[0].status, msg::Status::failed);
    // Stopped on its path by the controller's link rule: the sequencer may go on with it.
    EXPECT_EQ(out.results[0].reason.rfind(msg::kInterruptedMotion, 0), 0u) << out.results[0].reason;
    // A new request gets a new, higher id.
    out = g.submit(move(22, {waypoint(0.6, 0, 0.5)}), 0);
    ASSERT_TRUE(only<protocol::MoveLinear>(out));
    EXPECT_GT(only<protocol::MoveLinear>(out)->id, first);
  }
  {
    CommandJournal journal(dir.path() + "/ids");
    Gateway g(limits, journal, 3);
    g.link_opened(0);
    g.on_message(protocol::Hello{1, 5000}, 0);  // the controller restarted: its memory is gone
    const auto out = g.submit(move(21, {waypoint(0.6, 0, 0.5)}), 0);
    EXPECT_TRUE(out.send.empty());
    ASSERT_EQ(out.results.size(), 1u);
    EXPECT_EQ(out.results[0].status, msg::Status::failed);
    EXPECT_NE(out.results[0].reason.find("outcome unknown"), std::string::npos);
  }
}

}  // namespace
