// The camera node over the real bus with fake peers: a fake robot gateway (RobotState) and a
// fake sequencer (CaptureRequest), the files backend replaying pairs written here.
#include "camera_node.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "binpick/cell/cell_config.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "files_backend.hpp"
#include "sim_backend.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

msg::RobotState robot_at(double x, bool moving = false) {
  msg::RobotState s;
  s.cell_id = "cell-1";
  s.instance = "robot-gateway-1";
  s.header = {.cell_id = "cell-1", .source = "fake-gateway", .stamp_ns = service::now_ns()};
  s.connected = true;
  s.moving = moving;
  s.flange_pose.position = {x, 0.0123456789, 1.4};
  s.flange_pose.orientation = {1, 0, 0, 0};
  return s;
}

cv::Mat pattern(int seed) {
  cv::Mat m(48, 64, CV_8UC1);
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c)
      m.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(r * seed + c);
  }
  return m;
}

bool same(const msg::Image& image, const cv::Mat& expected) {
  return image.width == static_cast<std::uint32_t>(expected.cols) &&
         image.height == static_cast<std::uint32_t>(expected.rows) &&
         std::equal(image.data.begin(), image.data.end(), expected.datastart);
}

TEST(StateProblem, NoStateNoLinkMovingOrStaleStateIsNoCapture) {
  const auto now = service::now_ns();
  EXPECT_TRUE(camera::state_problem(std::nullopt, now, 500ms));
  auto s = robot_at(0.5);
  EXPECT_FALSE(camera::state_problem(s, now, 500ms));
  EXPECT_TRUE(camera::state_problem(robot_at(0.5, true), now, 500ms));
  s.connected = false;
  EXPECT_TRUE(camera::state_problem(s, now, 500ms));
  EXPECT_TRUE(camera::state_problem(robot_at(0.5), now + 2'000'000'000, 500ms));
  // Taken before the request: maybe before the move the requester waited for.
  const auto before = robot_at(0.5);
  EXPECT_TRUE(camera::state_problem(before, now, 500ms, before.header.stamp_ns + 1));
  EXPECT_FALSE(camera::state_problem(before, now, 500ms, before.header.stamp_ns));
}

TEST(CameraNode, AnswersCaptureRequestsWithFramesStampedWithTheRobotStatePose) {
  const testkit::TempDir dir;
  cv::imwrite(dir.path() + "/000_left.png", pattern(1));
  cv::imwrite(dir.path() + "/000_right.png", pattern(2));
  cv::imwrite(dir.path() + "/001_left.png", pattern(3));
  cv::imwrite(dir.path() + "/001_right.png", pattern(4));

  const int domain = testkit::next_domain();
  service::CommonOptions options;
  options.domain = domain;
  service::Runtime runtime(
      {.program = "binpick-camera", .service = "camera", .version = "t"}, options,
      cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml"), testkit::qos_config());
  ASSERT_EQ(runtime.cell_id(), "cell-1");
  // Replies within 300 ms: before request() resends (every 500 ms), so that no repeat of a
  // request still waits in the camera when the next one is asked.
  camera::CameraNode node(
      runtime, std::make_unique<camera::FilesBackend>(camera::find_stereo_pairs(dir.path())),
      {.state_wait = 300ms, .first_state_wait = 300ms});

  bus::Participant peer({.domain_id = domain, .name = "peers", .qos = testkit::qos_config()});
  bus::Publisher<msg::RobotState> gateway(peer, bus::topics::robot_state);
  bus::Publisher<msg::CaptureRequest> sequencer(peer, bus::topics::capture_request);
  bus::Subscriber<msg::StereoFrame> frames(peer, bus::topics::stereo_frame);
  ASSERT_TRUE(frames.wait_for_matched(1, 10s));
  // Requests are volatile: one written before the camera's reader matched is lost.
  for (auto deadline = std::chrono::steady_clock::now() + 10s;
       (sequencer.matched() < 1 || gateway.matched() < 1) &&
       std::chrono::steady_clock::now() < deadline;) {
    std::this_thread::sleep_for(10ms);
  }

  auto request = [&](std::uint64_t id, msg::CapturePurpose purpose) {
    msg::CaptureRequest r;
    r.header = {.cell_id = "cell-1", .source = "fake-sequencer", .request_id = id};
    r.purpose = purpose;
    r.hint.candidate_id = 7;
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    auto resend = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() < deadline) {
      // Resent as the sequencer does (same id): a request racing discovery may be lost.
      if (std::chrono::steady_clock::now() >= resend) {
        EXPECT_TRUE(sequencer.write(r));
        resend += 500ms;
      }
      frames.wait_for_data(50ms);
      for (auto& f : frames.take()) {
        if (f.header.request_id == id) return f;
      }
    }
    ADD_FAILURE() << "no frame for request " << id;
    return msg::StereoFrame{};
  };

  // No robot pose yet: a failure with its reason, and no images.
  auto failed = request(1, msg::CapturePurpose::overview);
  EXPECT_EQ(failed.status, msg::Status::failed);
  EXPECT_NE(failed.reason.find("RobotState"), std::string::npos) << failed.reason;
  EXPECT_EQ(failed.left.width, 0u);
  // A repeat of request 1 sent meanwhile fails the same way while no state exists; once the
  // robot state below exists it would take a pair of the replay.
  std::this_thread::sleep_for(1s);
  frames.take();

  // RobotState is a stream (best effort, as the gateway sends it at its rate): written again
  // with every try, as one sample may be lost.
  const auto state = robot_at(0.61);
  msg::StereoFrame overview;
  overview.status = msg::Status::failed;
  for (auto deadline = std::chrono::steady_clock::now() + 10s;
       overview.status != msg::Status::ok && std::chrono::steady_clock::now() < deadline;) {
    ASSERT_TRUE(gateway.write(state));
    std::this_thread::sleep_for(20ms);
    overview = request(2, msg::CapturePurpose::overview);  // a failure is not remembered
  }
  ASSERT_EQ(overview.status, msg::Status::ok) << overview.reason;
  EXPECT_EQ(overview.flange_pose, state.flange_pose);
  EXPECT_EQ(overview.hint.candidate_id, 7u);
  EXPECT_EQ(overview.header.source, "camera-1");
  EXPECT_TRUE(same(overview.left, pattern(1)));
  EXPECT_EQ(overview.right.width, 0u) << "an overview has the left image only";

  const auto fine = request(3, msg::CapturePurpose::fine);
  ASSERT_EQ(fine.status, msg::Status::ok) << fine.reason;
  EXPECT_TRUE(same(fine.left, pattern(3)));
  EXPECT_TRUE(same(fine.right, pattern(4)));

  // The same request id again: the same frame, not a new capture.
  const auto again = request(2, msg::CapturePurpose::overview);
  EXPECT_EQ(again.capture_stamp_ns, overview.capture_stamp_ns);
  EXPECT_TRUE(same(again.left, pattern(1)));

  msg::StereoFrame moving;
  std::uint64_t id = 4;
  for (auto deadline = std::chrono::steady_clock::now() + 10s;
       moving.reason.find("moving") == std::string::npos &&
       std::chrono::steady_clock::now() < deadline;) {
    ASSERT_TRUE(gateway.write(robot_at(0.7, true)));
    std::this_thread::sleep_for(20ms);
    moving = request(id++, msg::CapturePurpose::fine);
  }
  EXPECT_EQ(moving.status, msg::Status::failed);
  EXPECT_NE(moving.reason.find("moving"), std::string::npos) << moving.reason;

  // Asked while the last state still says moving, the capture waits for the state that
  // says the motion ended (the gateway's stream lags the motion's end), well within
  // state_wait, and is taken at that pose.
  const auto still = robot_at(0.72);
  std::jthread motion_ends([&] {
    std::this_thread::sleep_for(150ms);
    EXPECT_TRUE(gateway.write(still));
  });
  const auto after_motion = request(id++, msg::CapturePurpose::fine);
  EXPECT_EQ(after_motion.status, msg::Status::ok) << after_motion.reason;
  EXPECT_EQ(after_motion.flange_pose, still.flange_pose);
}

// The monitoring stream: frames at its rate on camera_stream, taken at the latest RobotState's
// pose while the robot moves too, none on stereo_frame, and a request between them is answered
// as ever. The sim backend renders a real (empty) bin of a fake binpick-sim's world.
TEST(CameraNode, StreamsMonitoringFramesAtItsRateBetweenTheRequests) {
  const int domain = testkit::next_domain();
  service::CommonOptions options;
  options.domain = domain;
  const auto cell = cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml");
  service::Runtime runtime({.program = "binpick-camera", .service = "camera", .version = "t"},
                           options, cell, testkit::qos_config());
  camera::CameraNode node(runtime,
                          std::make_unique<camera::SimBackend>(runtime.participant(), cell),
                          {.state_wait = 300ms, .first_state_wait = 300ms, .stream_hz = 5});

  bus::Participant peer({.domain_id = domain, .name = "peers", .qos = testkit::qos_config()});
  bus::Publisher<msg::RobotState> gateway(peer, bus::topics::robot_state);
  bus::Publisher<msg::sim::World> sim(peer, bus::topics::sim_world);
  bus::Publisher<msg::CaptureRequest> sequencer(peer, bus::topics::capture_request);
  bus::Subscriber<msg::StereoFrame> stream(peer, bus::topics::camera_stream);
  bus::Subscriber<msg::StereoFrame> frames(peer, bus::topics::stereo_frame);
  ASSERT_TRUE(stream.wait_for_matched(1, 10s));

  // Before any RobotState: failed frames that say why.
  std::vector<msg::StereoFrame> seen;
  for (auto deadline = std::chrono::steady_clock::now() + 10s;
       seen.empty() && std::chrono::steady_clock::now() < deadline;) {
    stream.wait_for_data(100ms);
    for (auto& f : stream.take()) seen.push_back(std::move(f));
  }
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.front().status, msg::Status::failed);
  EXPECT_NE(seen.front().reason.find("RobotState"), std::string::npos) << seen.front().reason;

  msg::sim::World world;
  world.header = {.cell_id = "cell-1", .source = "fake-sim"};
  const auto moving = robot_at(0.64, true);
  std::vector<msg::StereoFrame> ok;
  auto first_ok = std::chrono::steady_clock::now();
  for (auto deadline = std::chrono::steady_clock::now() + 20s;
       ok.size() < 8 && std::chrono::steady_clock::now() < deadline;) {
    ASSERT_TRUE(gateway.write(moving));
    ASSERT_TRUE(sim.write(world));
    stream.wait_for_data(50ms);
    for (auto& f : stream.take()) {
      if (f.status != msg::Status::ok) continue;
      if (ok.empty()) first_ok = std::chrono::steady_clock::now();
      ok.push_back(std::move(f));
    }
  }
  ASSERT_EQ(ok.size(), 8u) << "the stream stopped";
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - first_ok).count();
  // 7 periods of 0.2 s; a render held up by load only delays a frame.
  EXPECT_GT(seconds, 7 * 0.2 * 0.8);
  EXPECT_LT(seconds, 7 * 0.2 * 4);
  for (const auto& f : ok) {
    EXPECT_EQ(f.purpose, msg::CapturePurpose::monitor);
    EXPECT_EQ(f.header.request_id, 0u);
    EXPECT_EQ(f.flange_pose, moving.flange_pose) << "taken while moving, at the latest pose";
    EXPECT_EQ(f.left.width, static_cast<std::uint32_t>(cell.nominal_rig.left.width));
    EXPECT_EQ(f.right.width, 0u) << "left only, unless stream_stereo";
  }
  EXPECT_TRUE(frames.take().empty()) << "stream frames went out on stereo_frame";

  // A request meanwhile: answered on stereo_frame, at the pose of a state after it (the
  // gateway's stream, each state stamped as it is written).
  msg::CaptureRequest r;
  r.header = {.cell_id = "cell-1",
              .source = "fake-sequencer",
              .request_id = 42,
              .stamp_ns = service::now_ns()};
  r.purpose = msg::CapturePurpose::fine;
  std::optional<msg::StereoFrame> answer;
  for (auto deadline = std::chrono::steady_clock::now() + 10s;
       !answer && std::chrono::steady_clock::now() < deadline;) {
    ASSERT_TRUE(gateway.write(robot_at(0.66)));
    ASSERT_TRUE(sequencer.write(r));
    frames.wait_for_data(200ms);
    for (auto& f : frames.take()) {
      if (f.header.request_id == 42 && f.status == msg::Status::ok) answer = std::move(f);
    }
  }
  ASSERT_TRUE(answer.has_value()) << "no frame for the request while streaming";
  EXPECT_EQ(answer->purpose, msg::CapturePurpose::fine);
  EXPECT_EQ(answer->flange_pose, robot_at(0.66).flange_pose);
  EXPECT_GT(answer->right.width, 0u);
}

TEST(CameraNode, AStreamFromAReplayIsRefused) {
  const testkit::TempDir dir;
  cv::imwrite(dir.path() + "/000_left.png", pattern(1));
  cv::imwrite(dir.path() + "/000_right.png", pattern(2));
  service::CommonOptions options;
  options.domain = testkit::next_domain();
  service::Runtime runtime(
      {.program = "binpick-camera", .service = "camera", .version = "t"}, options,
      cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml"), testkit::qos_config());
  EXPECT_THROW(
      camera::CameraNode(
          runtime, std::make_unique<camera::FilesBackend>(camera::find_stereo_pairs(dir.path())),
          {.stream_hz = 2}),
      std::invalid_argument);
}

}  // namespace
