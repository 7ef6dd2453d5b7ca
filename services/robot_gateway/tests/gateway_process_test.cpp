// binpick-robot-gateway as a process between a real binpick-sim (the peer vendor's) and this
// test's participant: moves and the gripper through RobotCommand / RobotState, limits, the
// at-most-once rule across a gateway killed mid-move, a clean SIGTERM and config errors.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/process/child.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double kTimeScale = 20;

// The processes read the source tree's config/: a build tree outside the source tree has none
// above its binaries.
void use_source_config() {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
}

class GatewayProcess : public ::testing::Test {
 protected:
  GatewayProcess()
      : domain_((use_source_config(), testkit::next_domain())),
        participant_({.domain_id = domain_, .name = "gateway-test", .qos = testkit::qos_config()}),
        commands_(participant_, bus::topics::robot_command),
        results_(participant_, bus::topics::robot_command_result),
        states_(participant_, bus::topics::robot_state) {}

  void SetUp() override {
    std::vector<std::string> args{
        "--time-scale", std::to_string(kTimeScale), "--parts",     "2",   "--no-error-model",
        "--domain",     std::to_string(domain_),    "--log-level", "warn"};
    if (serial_) {
      args.push_back("--pty");
    } else {
      args.insert(args.end(), {"--port", "0"});
    }
    sim_ = std::make_unique<process::Child>(
        testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-sim"), args);
    const auto line = sim_->read_line(30s);
    ASSERT_TRUE(line) << "binpick-sim did not start";
    if (serial_) {
      ASSERT_TRUE(line->starts_with("serial on ")) << *line;
      link_ = {"--serial", line->substr(10), "--baud", "460800"};
    } else {
      ASSERT_TRUE(line->starts_with("listening on 127.0.0.1:")) << *line;
      port_ = line->substr(line->rfind(':') + 1);
      link_ = {"--controller", "127.0.0.1:" + port_};
    }
    start_gateway();
  }

  void start_gateway() {
    auto args = link_;
    args.insert(args.end(), {"--domain", std::to_string(domain_), "--journal", dir_.path() + "/ids",
                             "--config", settings(), "--log-level", "warn"});
    gateway_ = std::make_unique<process::Child>(
        testkit::binary_path(bus::Participant::vendor(), "bin", "binpick-robot-gateway"), args);
    ASSERT_TRUE(wait_state([](const msg::RobotState& s) { return s.connected; }, 20s))
        << "the gateway never reported a controller link";
    // Its state reaching us says nothing of our commands reaching it: a command written before
    // its reader matched ours is lost (seen on CI: the first move never started).
    const auto deadline = Clock::now() + 10s;
    while (commands_.matched() < 1 && Clock::now() < deadline) std::this_thread::sleep_for(20ms);
    ASSERT_GE(commands_.matched(), 1) << "the gateway never subscribed to our commands";
  }

  std::string settings() const {
    return dir_.write("gateway.yaml",
                      "workspace: {min: [0, -0.5, 0.2], max: [1, 0.5, 1.2]}\n"
                      "limits: {speed: 0.5, accel: 2}\n");
  }

  std::optional<msg::RobotState> wait_state(const std::function<bool(const msg::RobotState&)>& ok,
                                            Clock::duration timeout) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      states_.wait_for_data(50ms);
      for (const auto& s : states_.take()) {
        latest_ = s;
        if (ok(s)) return s;
      }
    }
    return std::nullopt;
  }

  msg::RobotCommandResult request(const msg::RobotCommand& command, Clock::duration timeout = 20s) {
    EXPECT_TRUE(commands_.write(command));
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      results_.wait_for_data(50ms);
      for (const auto& r : results_.take()) {
        if (r.header.request_id == command.header.request_id) return r;
      }
    }
    ADD_FAILURE() << "no result for request " << command.header.request_id;
    return {};
  }

  msg::RobotCommand move(std::uint64_t id, double x, double y, double z, double speed) {
    msg::RobotCommand c;
    c.header = {.cell_id = "cell-1", .source = "test", .request_id = id};
    c.kind = msg::RobotCommandKind::move;
    msg::Waypoint w;
    w.flange_pose.position = {x, y, z};
    w.flange_pose.orientation = {1, 0, 0, 0};  // tool down
    w.speed = speed;
    c.waypoints = {w};
    return c;
  }

  msg::RobotCommand gripper(std::uint64_t id, msg::GripperAction action, double opening) {
    msg::RobotCommand c;
    c.header = {.cell_id = "cell-1", .source = "test", .request_id = id};
    c.kind = msg::RobotCommandKind::gripper;
    c.waypoints.resize(1);
    c.waypoints[0].gripper = action;
    c.waypoints[0].gripper_opening = opening;
    return c;
  }

  int domain_;
  testkit::TempDir dir_;
  bus::Participant participant_;
  bus::Publisher<msg::RobotCommand> commands_;
  bus::Subscriber<msg::RobotCommandResult> results_;
  bus::Subscriber<msg::RobotState> states_;
  std::unique_ptr<process::Child> sim_;
  std::unique_ptr<process::Child> gateway_;
  std::string port_;
  std::vector<std::string> link_;  // the gateway's link flags
  bool serial_ = false;
  std::optional<msg::RobotState> latest_;
};

// The same cell over the serial variant: binpick-sim on a pseudo-terminal, 8N1 raw.
class GatewayOverSerial : public GatewayProcess {
 protected:
  GatewayOverSerial() { serial_ = true; }
};

TEST_F(GatewayOverSerial, MovesAndGripsOverASerialLine) {
  const auto r = request(move(501, 0.55, -0.05, 0.7, 0.5));
  EXPECT_EQ(r.status, msg::Status::ok) << r.reason;
  const auto& p = r.flange_pose.position;
  EXPECT_LT(std::hypot(p.x - 0.55, p.y + 0.05, p.z - 0.7), 1e-6);
  const auto open = request(gripper(502, msg::GripperAction::open, 0.05));
  EXPECT_EQ(open.status, msg::Status::ok) << open.reason;
}

double distance(const msg::Pose& p, double x, double y, double z) {
  return std::hypot(p.position.x - x, p.position.y - y, p.position.z - z);
}

TEST_F(GatewayProcess, MovesAndGripsThroughTheBusAndStreamsTheState) {
  const auto r = request(move(101, 0.6, 0.05, 0.8, 0.5));
  EXPECT_EQ(r.status, msg::Status::ok) << r.reason;
  EXPECT_LT(distance(r.flange_pose, 0.6, 0.05, 0.8), 1e-6);
  // The stream carries the pose too, at the controller's rate.
  const auto t0 = Clock::now();
  int count = 0;
  while (Clock::now() - t0 < 500ms) {
    states_.wait_for_data(50ms);
    for (const auto& s : states_.take()) {
      ++count;
      latest_ = s;
    }
  }
  EXPECT_GT(count, 10) << "RobotState samples in 0.5 s";
  ASSERT_TRUE(latest_);
  EXPECT_LT(distance(latest_->flange_pose, 0.6, 0.05, 0.8), 1e-6);
  EXPECT_FALSE(latest_->moving);
  EXPECT_EQ(latest_->last_command_id, 101u);

  const auto open = request(gripper(102, msg::GripperAction::open, 0.06));
  EXPECT_EQ(open.status, msg::Status::ok) << open.reason;
  ASSERT_TRUE(wait_state(
      [](const msg::RobotState& s) { return std::abs(s.gripper_opening - 0.06) < 1e-6; }, 5s));
  const auto shut = request(gripper(103, msg::GripperAction::close, 0));
  EXPECT_EQ(shut.status, msg::Status::ok) << shut.reason;
  ASSERT_TRUE(wait_state([](const msg::RobotState& s) { return s.gripper_opening < 1e-6; }, 5s));
}

TEST_F(GatewayProcess, RefusesOutsideItsLimitsBeforeTheController) {
  // Inside the controller's own box, but outside the gateway's (z >= 0.2) and too fast.
  const auto low = request(move(201, 0.6, 0.0, 0.1, 0.2));
  EXPECT_EQ(low.status, msg::Status::rejected);
  EXPECT_NE(low.reason.find("outside the workspace"), std::string::npos) << low.reason;
  const auto fast = request(move(202, 0.6, 0.0, 0.8, 0.9));
  EXPECT_EQ(fast.status, msg::Status::rejected);
  EXPECT_NE(fast.reason.find("above the limit"), std::string::npos) << fast.reason;
  ASSERT_TRUE(latest_);
  EXPECT_LT(distance(latest_->flange_pose, 0.5, 0, 0.9), 1e-6) << "the robot moved";
}

TEST_F(GatewayProcess, ACommandResentAfterTheGatewayDiedMidMoveGetsItsFirstResultNotASecondMove) {
  // A long, slow move (0.6 m at 0.05 m/s: 12 s / time scale), killed half-way.
  ASSERT_TRUE(commands_.write(move(301, 0.5, 0.0, 0.3, 0.05)));
  ASSERT_TRUE(wait_state([](const msg::RobotState& s) { return s.moving; }, 10s));
  gateway_->kill_hard();
  // The controller stops the robot and latches HEARTBEAT_LOST; the restarted gateway clears it.
  start_gateway();
  const auto stopped_at = wait_state(
      [](const msg::RobotState& s) { return s.connected && !s.moving && !s.fault; }, 10s);
  ASSERT_TRUE(stopped_at);
  EXPECT_GT(stopped_at->flange_pose.position.z, 0.31) << "the move did not stop half-way";

  const auto again = request(move(301, 0.5, 0.0, 0.3, 0.05));
  EXPECT_EQ(again.status, msg::Status::failed);
  EXPECT_NE(again.reason.find("HEARTBEAT_LOST"), std::string::npos) << again.reason;
  const auto after = wait_state([](const msg::RobotState&) { return true; }, 2s);
  ASSERT_TRUE(after);
  EXPECT_LT(distance(after->flange_pose, 0.5, 0, stopped_at->flange_pose.position.z), 1e-6)
      << "the robot moved again for the same request";

  // A new request id moves.
  const auto next = request(move(302, 0.5, 0.0, 0.6, 0.5));
  EXPECT_EQ(next.status, msg::Status::ok) << next.reason;
}

TEST_F(GatewayProcess, ReconnectsWhenTheControllerComesBackAndStopsCleanlyOnSigterm) {
  sim_->kill_hard();
  ASSERT_TRUE(wait_state([](const msg::RobotState& s) { return !s.connected; }, 5s));
  const auto refused = request(move(401, 0.6, 0.0, 0.8, 0.5));
  EXPECT_EQ(refused.status, msg::Status::failed);
  EXPECT_NE(refused.reason.find("link"), std::string::npos) << refused.reason;

  sim_ = std::make_unique<process::Child>(
      testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-sim"),
      std::vector<std::string>{"--port", port_, "--time-scale", std::to_string(kTimeScale),
                               "--parts", "2", "--no-error-model", "--domain",
                               std::to_string(domain_), "--log-level", "warn"});
  ASSERT_TRUE(sim_->read_line(30s));
  ASSERT_TRUE(wait_state([](const msg::RobotState& s) { return s.connected; }, 10s));
  // The same id again, now that the link is back: the failure was not remembered.
  const auto moved = request(move(401, 0.6, 0.0, 0.8, 0.5));
  EXPECT_EQ(moved.status, msg::Status::ok) << moved.reason;

  ::kill(gateway_->pid(), SIGTERM);
  EXPECT_EQ(gateway_->wait_exit(10s), 0);
}

struct Run {
  int exit_code = -1;
  std::string err;
};

Run run_gateway(const std::string& args) {
  use_source_config();
  const testkit::TempDir dir;
  const auto command =
      testkit::binary_path(bus::Participant::vendor(), "bin", "binpick-robot-gateway") + " " +
      args + " >/dev/null 2>" + dir.path() + "/err";
  const int status = std::system(command.c_str());
  std::ifstream in(dir.path() + "/err");
  std::stringstream s;
  s << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str()};
}

TEST(GatewayConfig, BadSettingsAreOneLineNamingFileAndKeyWithExitCode2) {
  const testkit::TempDir dir;
  const auto path = dir.write("bad.yaml", "limits:\n  speed: fast\n");
  auto r = run_gateway("--config " + path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("bad.yaml:2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("limits.speed"), std::string::npos) << r.err;

  const auto inverted = dir.write("box.yaml", "workspace: {min: [0, 0, 0], max: [1, -1, 1]}\n");
  r = run_gateway("--config " + inverted);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("workspace.max"), std::string::npos) << r.err;

  r = run_gateway("--baud 9600");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

  r = run_gateway("--help");
  EXPECT_EQ(r.exit_code, 0);
}

}  // namespace
