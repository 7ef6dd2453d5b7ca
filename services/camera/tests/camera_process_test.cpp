// binpick-camera as a process in a simulated cell: the real binpick-sim and binpick-camera (of
// the peer vendor) and binpick-robot-gateway (this test's vendor). The robot goes to the overview
// pose through RobotCommand; a CaptureRequest comes back as a rendered frame stamped with the
// RobotState pose. Also: config errors exit 2 with one line, and v4l2 without a device says so.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <sstream>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/process/child.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

// The processes read the source tree's config/: a build tree outside the source tree has none
// above its binaries.
void use_source_config() {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
}

std::string bin(const std::string& vendor, const std::string& name) {
  return testkit::binary_path(vendor, "bin", name);
}

double mean(const msg::Image& image) {
  return std::accumulate(image.data.begin(), image.data.end(), 0.0) /
         static_cast<double>(image.data.size());
}

double stddev(const msg::Image& image) {
  const double m = mean(image);
  double sum = 0;
  for (const auto v : image.data) sum += (v - m) * (v - m);
  return std::sqrt(sum / static_cast<double>(image.data.size()));
}

TEST(CameraProcess, AnswersACaptureRequestWithARenderedFrameAtTheRobotStatePose) {
  use_source_config();
  const int domain = testkit::next_domain();
  const auto d = std::to_string(domain);
  const testkit::TempDir dir;
  bus::Participant participant(
      {.domain_id = domain, .name = "camera-test", .qos = testkit::qos_config()});
  bus::Publisher<msg::RobotCommand> commands(participant, bus::topics::robot_command);
  bus::Subscriber<msg::RobotCommandResult> results(participant, bus::topics::robot_command_result);
  bus::Subscriber<msg::RobotState> states(participant, bus::topics::robot_state);
  bus::Publisher<msg::CaptureRequest> requests(participant, bus::topics::capture_request);
  bus::Subscriber<msg::StereoFrame> frames(participant, bus::topics::stereo_frame);

  process::Child sim(bin(testkit::peer_vendor(), "binpick-sim"),
                     {"--port", "0", "--time-scale", "50", "--parts", "5", "--no-error-model",
                      "--domain", d, "--log-level", "warn"});
  const auto line = sim.read_line(30s);
  ASSERT_TRUE(line && line->starts_with("listening on 127.0.0.1:")) << line.value_or("(none)");
  process::Child gateway(bin(bus::Participant::vendor(), "binpick-robot-gateway"),
                         {"--controller", "127.0.0.1:" + line->substr(line->rfind(':') + 1),
                          "--domain", d, "--journal", dir.path() + "/ids", "--log-level", "warn"});
  // In the cross-vendor variant the camera is the peer vendor's too: RobotState and the
  // frames cross vendors, as sim/World does.
  // The cell was prepared at half the base exposure.
  std::filesystem::create_directories(dir.path() + "/cell/calibration");
  dir.write("cell/calibration/camera.yaml", "exposure: 0.5\n");
  process::Child camera(
      bin(testkit::peer_vendor(), "binpick-camera"),
      {"--backend", "sim", "--domain", d, "--data", dir.path() + "/cell", "--log-level", "warn"});

  // The overview pose: the left camera 1.4 m above the bin floor, with the nominal hand-eye
  // (the true one differs: that is calibration's business).
  const auto cell = cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml");
  const auto flange = geometry::to_msg(cell::overview_camera_pose(cell) *
                                       cell.nominal_rig.left_in_flange.inverse());
  msg::RobotCommand move;
  move.header = {.cell_id = cell.cell_id, .source = "test", .request_id = 1};
  move.kind = msg::RobotCommandKind::move;
  move.waypoints.resize(1);
  move.waypoints[0].flange_pose = flange;
  move.waypoints[0].speed = 1.0;
  ASSERT_TRUE(results.wait_for_matched(1, 20s));
  std::optional<msg::RobotCommandResult> moved;
  for (auto deadline = Clock::now() + 30s; !moved && Clock::now() < deadline;) {
    commands.write(move);  // repeated until the gateway is up: the same id moves once
    results.wait_for_data(500ms);
    for (const auto& r : results.take()) {
      if (r.header.request_id == 1 && r.status == msg::Status::ok) moved = r;
    }
  }
  ASSERT_TRUE(moved) << "the robot never reached the overview pose";

  auto capture = [&](std::uint64_t id, msg::CapturePurpose purpose, double& latency_ms,
                     double exposure = 0, bool with_right = false) {
    msg::CaptureRequest request;
    request.header = {.cell_id = cell.cell_id, .source = "test", .request_id = id};
    request.purpose = purpose;
    request.exposure = exposure;
    request.with_right = with_right;
    for (auto deadline = Clock::now() + 30s; Clock::now() < deadline;) {
      const auto t0 = Clock::now();
      requests.write(request);
      for (auto answer = Clock::now() + 5s; Clock::now() < answer;) {
        frames.wait_for_data(20ms);
        for (auto& f : frames.take()) {
          if (f.header.request_id != id) continue;
          latency_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
          if (f.status == msg::Status::ok || f.status == msg::Status::rejected) return f;
          answer = Clock::now();  // not ready yet (no RobotState or world): ask again
        }
      }
      std::this_thread::sleep_for(200ms);
    }
    ADD_FAILURE() << "no frame for request " << id;
    return msg::StereoFrame{};
  };

  double overview_ms = 0, fine_ms = 0;
  const auto overview = capture(10, msg::CapturePurpose::overview, overview_ms);
  ASSERT_EQ(overview.status, msg::Status::ok) << overview.reason;
  // Stamped with the gateway's RobotState pose: the robot is at rest there, exactly on target.
  const auto state = states.take();
  ASSERT_FALSE(state.empty());
  EXPECT_EQ(overview.flange_pose, state.back().flange_pose);
  EXPECT_EQ(overview.flange_pose, moved->flange_pose);
  EXPECT_NEAR(overview.flange_pose.position.z, flange.position.z, 1e-9);
  EXPECT_EQ(overview.left.width, 640u);
  EXPECT_EQ(overview.left.height, 480u);
  EXPECT_EQ(overview.left.data.size(), 640u * 480u);
  EXPECT_EQ(overview.right.width, 0u);
  // A rendered bin: structure, neither black nor white.
  EXPECT_GT(mean(overview.left), 10);
  EXPECT_LT(mean(overview.left), 245);
  EXPECT_GT(stddev(overview.left), 5);

  const auto fine = capture(11, msg::CapturePurpose::fine, fine_ms);
  ASSERT_EQ(fine.status, msg::Status::ok) << fine.reason;
  ASSERT_EQ(fine.right.data.size(), 640u * 480u);
  EXPECT_NE(fine.left.data, fine.right.data) << "the right camera sees from 100 mm aside";
  std::cout << "capture latency: overview (left) " << overview_ms << " ms, fine (stereo) "
            << fine_ms << " ms\n";

  // Exposure: the prepared one unless the request asks for a multiple of the base.
  double unused = 0;
  const auto half = capture(12, msg::CapturePurpose::overview, unused, 0.5);
  const auto base = capture(13, msg::CapturePurpose::overview, unused, 1.0);
  ASSERT_EQ(half.status, msg::Status::ok) << half.reason;
  ASSERT_EQ(base.status, msg::Status::ok) << base.reason;
  EXPECT_NEAR(mean(half.left), mean(overview.left), 1.0) << "the prepared exposure is 0.5";
  EXPECT_NE(half.left.data, overview.left.data) << "a shot taken again has new sensor noise";
  EXPECT_GT(mean(base.left) / mean(overview.left), 1.6);
  EXPECT_LT(mean(base.left) / mean(overview.left), 2.05);
  // An overview asked with the right image (the detector's surface of the bin).
  const auto pair = capture(20, msg::CapturePurpose::overview, unused, 0, true);
  ASSERT_EQ(pair.status, msg::Status::ok) << pair.reason;
  EXPECT_EQ(pair.right.data.size(), 640u * 480u);
  std::uint64_t id = 14;
  for (const double bad : {-1.0, 1e3, std::nan("")}) {
    const auto refused = capture(id++, msg::CapturePurpose::overview, unused, bad);
    EXPECT_EQ(refused.status, msg::Status::rejected) << bad;
    EXPECT_NE(refused.reason.find("exposure"), std::string::npos) << refused.reason;
  }

  ::kill(camera.pid(), SIGTERM);
  EXPECT_EQ(camera.wait_exit(10s), 0);

  // Another run's first shot of the same view of the same pile has the same noise: a run of
  // the twin repeats exactly (eval bins compares changes on it).
  process::Child again(
      bin(testkit::peer_vendor(), "binpick-camera"),
      {"--backend", "sim", "--domain", d, "--data", dir.path() + "/cell", "--log-level", "warn"});
  const auto repeated = capture(30, msg::CapturePurpose::overview, unused);
  ASSERT_EQ(repeated.status, msg::Status::ok) << repeated.reason;
  EXPECT_EQ(repeated.left.data, overview.left.data);
  ::kill(again.pid(), SIGTERM);
  EXPECT_EQ(again.wait_exit(10s), 0);
}

struct Run {
  int exit_code = -1;
  std::string err;
};

Run run_camera(const std::string& args) {
  use_source_config();
  const testkit::TempDir dir;
  const auto command = bin(bus::Participant::vendor(), "binpick-camera") + " " + args +
                       " >/dev/null 2>" + dir.path() + "/err";
  const int status = std::system(command.c_str());
  std::ifstream in(dir.path() + "/err");
  std::stringstream s;
  s << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str()};
}

TEST(CameraConfig, BadSettingsOrFolderAreOneLineWithExitCode2) {
  const testkit::TempDir dir;
  auto r = run_camera("--config " + dir.write("bad.yaml", "backend: film\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("bad.yaml:1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("backend"), std::string::npos) << r.err;

  r = run_camera("--backend files --folder " + dir.path() + "/none");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("--folder"), std::string::npos) << r.err;

  r = run_camera("--config " +
                 dir.write("f.yaml", "backend: files\nfiles: {folder: " + dir.path() + "}\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("f.yaml:2"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("files.folder"), std::string::npos) << r.err;

  // A stream would take the replay's pairs from the requests.
  dir.write("000_left.png", "");
  r = run_camera("--config " + dir.write("s.yaml", "backend: files\nfiles: {folder: " +
                                                       dir.path() + "}\nstream: {rate_hz: 2}\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("stream.rate_hz"), std::string::npos) << r.err;
  r = run_camera("--config " + dir.write("r.yaml", "stream: {rate_hz: 90}\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("stream.rate_hz"), std::string::npos) << r.err;

  // The prepared camera settings are checked at start-up too.
  std::filesystem::create_directories(dir.path() + "/cell/calibration");
  dir.write("cell/calibration/camera.yaml", "exposure: -3\n");
  r = run_camera("--data " + dir.path() + "/cell");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("camera.yaml:1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("exposure"), std::string::npos) << r.err;
}

TEST(CameraConfig, V4l2WithoutTheDeviceIsAClearOneLineError) {
  const auto r = run_camera("--backend v4l2 --device /dev/binpick-no-such-camera");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("no video device /dev/binpick-no-such-camera"), std::string::npos) << r.err;
}

}  // namespace
