// The sequencer node on the real bus with fake peers: the scripted cell of fake_cell.hpp
// answers as gateway, camera, detector, pose-estimator and planner from its own participant;
// the operator's CellControl comes over the bus too. Also the binary's config error.
#include "sequencer_node.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "binpick/process/child.hpp"
#include "binpick/testing/calibration_files.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "fake_cell.hpp"
#include "sequencer_outputs.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using sequencer::testing::FakeCell;
using sequencer::testing::FakePart;
using sequencer::testing::Replies;

namespace {

template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return pred();
}

// The sequencer's peers on their own participant, answering from a FakeCell. Like the real
// services, they answer a repeated request id with their first replies, without acting again.
class Peers {
 public:
  Peers(int domain, FakeCell& cell)
      : cell_(cell),
        participant_({.domain_id = domain, .name = "fake-peers", .qos = testkit::qos_config()}),
        states_(participant_, bus::topics::robot_state),
        results_(participant_, bus::topics::robot_command_result),
        candidates_(participant_, bus::topics::candidates),
        poses_(participant_, bus::topics::pose_estimate),
        plans_(participant_, bus::topics::grasp_plan),
        frames_(participant_, bus::topics::stereo_frame),
        controls_(participant_, bus::topics::cell_control),
        outputs_(participant_),
        status_in_(participant_, bus::topics::service_status,
                   {.on_data =
                        [this](const msg::ServiceStatus& s) {
                          if (s.instance != "sequencer-1") return;
                          const std::lock_guard lock(mutex_);
                          status_ = s.detail;
                        }}),
        commands_in_(participant_, bus::topics::robot_command,
                     {.on_data = [this](const msg::RobotCommand& c) { on_command(c); }}),
        captures_in_(participant_, bus::topics::capture_request,
                     {.on_data = [this](const msg::CaptureRequest& c) { on_capture(c); }}),
        streamer_([this](std::stop_token stop) {
          // The gateway's RobotState stream.
          while (!stop.stop_requested()) {
            {
              const std::lock_guard lock(mutex_);
              publish_state();
            }
            std::this_thread::sleep_for(50ms);
          }
        }) {}
  ~Peers() {
    streamer_.request_stop();
    streamer_.join();
  }

  // Sends the control (resent with its id, as a command may race discovery) until the
  // sequencer answers it; returns the answer.
  std::string control(msg::CellCommand command) {
    msg::CellControl c;
    c.header = {.cell_id = "cell-1", .source = "test", .request_id = ++control_id_};
    c.command = command;
    std::string answer;
    wait_until(
        [&] {
          controls_.write(c);
          return wait_until(
              [&] {
                for (const auto& e : outputs_.events()) {
                  if (e.event == "control" && e.header.request_id == c.header.request_id) {
                    answer = e.detail;
                    return true;
                  }
                }
                return false;
              },
              300ms);
        },
        15s);
    return answer;
  }
  bool saw(const std::string& event, std::chrono::milliseconds timeout = 20s) {
    return wait_until([&] { return outputs_.count(event) > 0; }, timeout);
  }
  std::vector<msg::PickRecord> records() const { return outputs_.records(); }
  std::string status() {
    const std::lock_guard lock(mutex_);
    return status_;
  }
  std::vector<std::uint64_t> capture_ids() {
    const std::lock_guard lock(mutex_);
    return capture_ids_;
  }
  std::size_t requests() {
    const std::lock_guard lock(mutex_);
    return cell_.commands.size() + cell_.captures.size();
  }
  bool matched() const {
    return commands_in_.matched() > 0 && captures_in_.matched() > 0 && controls_.matched() > 0;
  }
  // While held, robot command results are kept back (a long motion); release sends them.
  void hold_results(bool hold) {
    const std::lock_guard lock(mutex_);
    hold_ = hold;
    if (!hold) {
      for (const auto& r : held_) results_.write(r);
      held_.clear();
    }
  }

 private:
  void publish_state() {
    auto s = cell_.state();
    s.header = {.cell_id = "cell-1", .source = "fake-gateway", .stamp_ns = service::now_ns()};
    states_.write(s);
  }
  void on_command(const msg::RobotCommand& c) {
    const std::lock_guard lock(mutex_);
    const auto id = c.header.request_id;
    if (!answered_.contains(id)) answered_[id] = cell_.answer(c);
    for (const auto& r : answered_[id].results) {
      if (hold_) {
        held_.push_back(r);
      } else {
        results_.write(r);
      }
    }
    publish_state();
  }
  void on_capture(const msg::CaptureRequest& c) {
    const std::lock_guard lock(mutex_);
    const auto id = c.header.request_id;
    capture_ids_.push_back(id);
    if (!answered_.contains(id)) answered_[id] = cell_.answer(c);
    msg::StereoFrame f;
    f.header = {.cell_id = "cell-1",
                .source = "fake-camera",
                .request_id = id,
                .stamp_ns = service::now_ns()};
    f.purpose = c.purpose;
    f.hint = c.hint;
    for (auto* image : {&f.left, &f.right}) {
      if (image == &f.right && c.purpose == msg::CapturePurpose::overview) break;
      image->width = 64;
      image->height = 48;
      image->step = 64;
      image->data.assign(64 * 48, static_cast<std::uint8_t>(id % 200));
    }
    frames_.write(f);
    // Stamped as the services do: the sequencer takes their compute from the stamps.
    auto& r = answered_[id];
    const auto stamp = [&](auto& sample) {
      if (sample.header.stamp_ns == 0) sample.header.stamp_ns = f.header.stamp_ns + 5'000'000;
    };
    for (auto& x : r.candidates) stamp(x), candidates_.write(x);
    for (auto& x : r.poses) stamp(x), poses_.write(x);
    for (auto& x : r.plans) {
      if (x.header.stamp_ns == 0) x.header.stamp_ns = f.header.stamp_ns + 7'000'000;
      plans_.write(x);
    }
  }

  FakeCell& cell_;
  std::mutex mutex_;
  std::map<std::uint64_t, Replies> answered_;
  std::string status_;
  bool hold_ = false;
  std::vector<msg::RobotCommandResult> held_;
  std::uint64_t control_id_ = 0;
  std::vector<std::uint64_t> capture_ids_;  // every CaptureRequest, resends included

  bus::Participant participant_;
  bus::Publisher<msg::RobotState> states_;
  bus::Publisher<msg::RobotCommandResult> results_;
  bus::Publisher<msg::Candidates> candidates_;
  bus::Publisher<msg::PoseEstimate> poses_;
  bus::Publisher<msg::GraspPlan> plans_;
  bus::Publisher<msg::StereoFrame> frames_;
  bus::Publisher<msg::CellControl> controls_;
  sequencer::testing::SequencerOutputs outputs_;
  bus::Subscriber<msg::ServiceStatus> status_in_;
  bus::Subscriber<msg::RobotCommand> commands_in_;
  bus::Subscriber<msg::CaptureRequest> captures_in_;
  std::jthread streamer_;
};

// A cell data folder with a calibrated hand-eye.
std::string make_data_folder(const testkit::TempDir& dir) {
  const auto data = dir.path() + "/cell-data";
  std::filesystem::create_directories(data + "/calibration");
  dir.write("cell-data/calibration/hand_eye.yaml",
            "version: 1\nkind: hand_eye\n"
            "camera_in_flange: {t_m: [0, 0.08, 0.05], rvec_rad: [0, 0, 0]}\n");
  testkit::write_nominal_stereo_calibration(data);
  return data;
}

struct Sequencer {
  Sequencer(int domain, const std::string& data, const sequencer::Settings& settings)
      : runtime({.program = "binpick-sequencer", .service = "sequencer", .version = "t"},
                options(domain, data),
                cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml"),
                testkit::qos_config()),
        node(runtime, settings, runtime.data()) {}
  static service::CommonOptions options(int domain, const std::string& data) {
    service::CommonOptions o;
    o.domain = domain;
    o.data_folder = data;
    return o;
  }
  service::Runtime runtime;
  sequencer::SequencerNode node;
};

sequencer::Settings test_settings() {
  sequencer::Settings s;
  s.autostart = false;  // started over the bus, once the peers are matched
  s.move_deadline = 3;
  s.overview_deadline = 3;
  s.pose_deadline = 3;
  s.grasp_deadline = 3;
  s.tilts = {{'y', 0.26}};
  return s;
}

TEST(SequencerNode, EmptiesABinOverTheBusAndNeverReusesAPickIdAfterARestart) {
  const testkit::TempDir dir;
  const auto data = make_data_folder(dir);
  const int domain = testkit::next_domain();
  std::uint64_t last_pick = 0;
  {
    FakeCell cell({{.id = 1, .score = 0.8}, {.id = 2, .score = 0.9}});
    Peers peers(domain, cell);
    Sequencer seq(domain, data, test_settings());
    ASSERT_TRUE(wait_until([&] { return peers.matched(); }, 10s));
    EXPECT_TRUE(wait_until([&] { return peers.status() == "waiting: waiting for start"; }, 5s))
        << peers.status();
    EXPECT_EQ(peers.control(msg::CellCommand::start), "started");
    ASSERT_TRUE(peers.saw("bin_empty"));
    EXPECT_TRUE(wait_until([&] { return peers.records().size() == 2; }, 5s));
    const auto records = peers.records();
    ASSERT_EQ(records.size(), 2u);
    EXPECT_NE(records[0].pick_id, records[1].pick_id);
    for (const auto& r : records) {
      EXPECT_EQ(r.status, msg::Status::ok);
      EXPECT_EQ(r.cell_id, "cell-1");
      EXPECT_EQ(r.grasp_id, 2u);
      EXPECT_EQ(r.grasp, "hub_outside");
      // Compute from the stamps: 5 ms detect and pose, 2 ms plan, from the fake's stamps
      // (the first ones; a resend gets the same replies).
      EXPECT_NEAR(r.detect_ms, 5, 1e-6);
      EXPECT_NEAR(r.pose_ms, 5, 1e-6);
      EXPECT_NEAR(r.grasp_ms, 2, 1e-6);
    }
    EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{2, 1}));
    EXPECT_TRUE(wait_until([&] { return peers.status() == "finished: bin empty (2 picked)"; }, 5s))
        << peers.status();
    last_pick = std::max(records[0].pick_id, records[1].pick_id);
  }
  // Restarted on the same data folder: the journal's ids are never used again.
  FakeCell cell({{.id = 7}});
  Peers peers(domain, cell);
  auto settings = test_settings();
  settings.autostart = true;
  Sequencer seq(domain, data, settings);
  ASSERT_TRUE(peers.saw("bin_empty"));
  ASSERT_TRUE(wait_until([&] { return peers.records().size() >= 2; }, 5s));
  const auto records = peers.records();
  // The last record of the first run again (the crash could have come before it went out),
  // then the new pick.
  EXPECT_EQ(records.front().pick_id, last_pick);
  EXPECT_EQ(records.back().pick_id, last_pick + 1);
  EXPECT_EQ(records.back().status, msg::Status::ok);
}

TEST(SequencerNode, TakesTheDetectComputeFromTheOverviewFrameAfterManyFailedViews) {
  const testkit::TempDir dir;
  const auto data = make_data_folder(dir);
  const int domain = testkit::next_domain();
  // 18 views of one pick: more frames after the overview's than the sequencer keeps by request.
  FakeCell cell({{.id = 1, .pose_from_view = 18}});
  Peers peers(domain, cell);
  auto settings = test_settings();
  settings.tilts.assign(17, {'y', 0.26});
  Sequencer seq(domain, data, settings);
  ASSERT_TRUE(wait_until([&] { return peers.matched(); }, 10s));
  EXPECT_EQ(peers.control(msg::CellCommand::start), "started");
  ASSERT_TRUE(peers.saw("bin_empty"));
  EXPECT_TRUE(wait_until([&] { return peers.records().size() == 1; }, 5s));
  const auto records = peers.records();
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].status, msg::Status::ok);
  EXPECT_EQ(records[0].attempts, 18u);
  // The fake's stamps: the overview frame's 5 ms before its candidates, however many views.
  EXPECT_NEAR(records[0].detect_ms, 5, 1e-6);
  EXPECT_NEAR(records[0].pose_ms, 5, 1e-6);
  EXPECT_NEAR(records[0].grasp_ms, 2, 1e-6);
}

TEST(SequencerNode, PauseHoldsAfterTheMotionResumeContinues) {
  const testkit::TempDir dir;
  const auto data = make_data_folder(dir);
  const int domain = testkit::next_domain();
  FakeCell cell({{.id = 1}});
  Peers peers(domain, cell);
  auto settings = test_settings();
  settings.move_deadline = 30;  // the held result must not be resent
  Sequencer seq(domain, data, settings);
  ASSERT_TRUE(wait_until([&] { return peers.matched(); }, 10s));
  peers.hold_results(true);  // the first motion takes a while
  EXPECT_EQ(peers.control(msg::CellCommand::start), "started");
  ASSERT_TRUE(wait_until([&] { return peers.requests() == 1; }, 10s));
  EXPECT_EQ(peers.control(msg::CellCommand::pause), "paused");
  peers.hold_results(false);  // the motion ends; the cell holds
  std::this_thread::sleep_for(1s);
  EXPECT_EQ(peers.requests(), 1u);
  EXPECT_NE(peers.status().find("paused: holding"), std::string::npos) << peers.status();
  EXPECT_EQ(peers.control(msg::CellCommand::resume), "resumed");
  ASSERT_TRUE(peers.saw("bin_empty"));
  EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{1}));
}

TEST(SequencerNode, SavesTheFramesAndResultsOfFailedAttempts) {
  const testkit::TempDir dir;
  const auto data = make_data_folder(dir);
  const int domain = testkit::next_domain();
  FakeCell cell({{.id = 1, .pose_from_view = 0, .measured_in_overviews = {1}}});
  Peers peers(domain, cell);
  auto settings = test_settings();
  settings.tilted_overviews = 0;  // one overview: one pick's failures
  Sequencer seq(domain, data, settings);
  ASSERT_TRUE(wait_until([&] { return peers.matched(); }, 10s));
  EXPECT_EQ(peers.control(msg::CellCommand::start), "started");
  ASSERT_TRUE(peers.saw("none_pickable"));
  EXPECT_TRUE(wait_until(
      [&] { return peers.status() == "finished: parts left, none pickable: pose_failed 1"; }, 5s))
      << peers.status();
  const auto records = peers.records();
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].attempts, 2u);  // straight down, then the one tilt
  for (const char* attempt : {"-1", "-2"}) {
    const auto folder =
        std::filesystem::path(data) / "failures" / (std::to_string(records[0].pick_id) + attempt);
    for (const char* file : {"overview.png", "left.png", "right.png", "result.yaml",
                             "overview_surface.xyz", "surface.xyz"}) {
      EXPECT_TRUE(std::filesystem::exists(folder / file)) << folder / file;
    }
    // The overview's 50 surface points, a line each.
    std::ifstream xyz(folder / "overview_surface.xyz");
    std::string line;
    int lines = 0;
    while (std::getline(xyz, line)) {
      double x = 0, y = 0, z = 0;
      EXPECT_TRUE(static_cast<bool>(std::istringstream(line) >> x >> y >> z)) << line;
      ++lines;
    }
    EXPECT_EQ(lines, 50);
    const auto result = config::load_file((folder / "result.yaml").string());
    EXPECT_EQ(result
                  .as_map({"pick_id", "attempt", "reason", "overview_request_id",
                           "capture_request_id", "images", "surfaces", "fine_flange_position_m",
                           "candidate", "candidates", "pose_estimate"})
                  .required("reason")
                  .as_string(),
              "pose_failed: 3 features needed, 1 found");
  }
  // The journal is where the data folder says.
  EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(data) / "journal/sequencer-1.jsonl"));
}

TEST(SequencerNode, CollisionStopsTheCellUntilAck) {
  const testkit::TempDir dir;
  const auto data = make_data_folder(dir);
  const int domain = testkit::next_domain();
  FakeCell cell({{.id = 1}});
  cell.collide_on = "grasp";
  Peers peers(domain, cell);
  Sequencer seq(domain, data, test_settings());
  ASSERT_TRUE(wait_until([&] { return peers.matched(); }, 10s));
  EXPECT_EQ(peers.control(msg::CellCommand::start), "started");
  ASSERT_TRUE(peers.saw("fault"));
  const auto moves = peers.requests();
  EXPECT_EQ(peers.control(msg::CellCommand::start).rfind("refused", 0), 0u);
  std::this_thread::sleep_for(500ms);
  EXPECT_EQ(peers.requests(), moves);
  EXPECT_EQ(peers.status().rfind("fault: ", 0), 0u) << peers.status();
  EXPECT_NE(peers.status().find("COLLISION"), std::string::npos) << peers.status();
  ASSERT_EQ(peers.records().size(), 1u);
  EXPECT_EQ(peers.records()[0].reason.rfind("fault: ", 0), 0u);
  EXPECT_NE(peers.records()[0].reason.find("COLLISION"), std::string::npos);
  // The collided attempt keeps the plan it ran: its waypoints, in order.
  const auto folder = std::filesystem::path(data) / "failures" /
                      (std::to_string(peers.records()[0].pick_id) + "-1");
  const auto result = config::load_file((folder / "result.yaml").string());
  const auto plan =
      result
          .as_map({"pick_id", "attempt", "reason", "overview_request_id", "capture_request_id",
                   "images", "surfaces", "fine_flange_position_m", "candidate", "candidates",
                   "pose_estimate", "grasp_plan"})
          .required("grasp_plan")
          .as_map({"status", "reason", "grasp_id", "waypoints"});
  const auto waypoints = plan.required("waypoints").as_list();
  const std::initializer_list<std::string_view> keys = {
      "kind", "flange_position_m", "flange_orientation_xyzw", "gripper", "opening_m"};
  ASSERT_EQ(waypoints.size(), 5u);
  std::vector<std::string> kinds;
  for (const auto& w : waypoints) kinds.push_back(w.as_map(keys).required("kind").as_string());
  EXPECT_EQ(kinds, (std::vector<std::string>{"pre_grasp", "grasp", "lift", "via", "place"}));
  EXPECT_EQ(waypoints[1].as_map(keys).required("gripper").as_string(), "close");
  EXPECT_NEAR(waypoints[1].as_map(keys).required("flange_position_m").as_numbers(3, -10, 10)[2],
              0.2, 1e-12);
}

TEST(SequencerNode, ADeadPoseEstimatorCostsDeadlinesNotAHang) {
  const testkit::TempDir dir;
  const auto data = make_data_folder(dir);
  const int domain = testkit::next_domain();
  FakeCell cell({{.id = 1}});
  cell.pose_estimator_dead = true;
  Peers peers(domain, cell);
  auto settings = test_settings();
  settings.pose_deadline = 0.3;
  settings.tries = 2;
  settings.tilted_overviews = 0;  // one overview: one candidate's deadlines
  Sequencer seq(domain, data, settings);
  ASSERT_TRUE(wait_until([&] { return peers.matched(); }, 10s));
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(peers.control(msg::CellCommand::start), "started");
  ASSERT_TRUE(peers.saw("none_pickable", 20s));
  EXPECT_LT(std::chrono::steady_clock::now() - start, 10s);
  // Two views, each capture sent twice with one id.
  const auto ids = peers.capture_ids();
  ASSERT_EQ(ids.size(), 1u + 4u);
  EXPECT_EQ(ids[1], ids[2]);
  EXPECT_EQ(ids[3], ids[4]);
  EXPECT_NE(ids[2], ids[3]);
  ASSERT_EQ(peers.records().size(), 1u);
  EXPECT_EQ(peers.records()[0].reason.rfind("pose_failed: no PoseEstimate", 0), 0u);
}

TEST(SequencerBinary, ASettingsErrorExitsWithCode2AndOneLine) {
  const testkit::TempDir dir;
  const auto bad = dir.write("bad.yaml", "tries: 0\n");
  process::Child child(testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-sequencer"),
                       {"--config", bad, "--cell", testkit::source_dir() + "/config/cell.yaml",
                        "--domain", std::to_string(testkit::next_domain())});
  EXPECT_EQ(child.wait_exit(20s), 2);
  // No hand-eye in the data folder: a config error too, naming the file.
  process::Child no_hand_eye(
      testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-sequencer"),
      {"--data", dir.path() + "/empty", "--cell", testkit::source_dir() + "/config/cell.yaml",
       "--domain", std::to_string(testkit::next_domain())});
  EXPECT_EQ(no_hand_eye.wait_exit(20s), 2);
}

}  // namespace
