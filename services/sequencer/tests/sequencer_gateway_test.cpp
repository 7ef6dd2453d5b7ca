// The sequencer node with the real robot gateway and binpick-sim's controller (the vision
// services are fakes that see one candidate in the bin): the views pass the gateway's limits,
// and the plan is executed phase by phase on a controller whose RobotState says, after the
// gripper closed, that it holds nothing (the fake grasp is high above the parts): a missed
// grasp, backed out along the lift, looked at again, then reported as not pickable.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <mutex>
#include <thread>

#include "binpick/process/child.hpp"
#include "binpick/testing/calibration_files.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "sequencer_node.hpp"
#include "sequencer_outputs.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

// Camera, detector, pose-estimator and planner in one: answers from the request alone.
class FakeVision {
 public:
  explicit FakeVision(int domain)
      : participant_({.domain_id = domain, .name = "fake-vision", .qos = testkit::qos_config()}),
        candidates_(participant_, bus::topics::candidates),
        poses_(participant_, bus::topics::pose_estimate),
        plans_(participant_, bus::topics::grasp_plan),
        outputs_(participant_),
        captures_in_(participant_, bus::topics::capture_request,
                     {.on_data = [this](const msg::CaptureRequest& c) { answer(c); }}) {}

  std::optional<msg::CycleEvent> end(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      for (const auto& e : outputs_.events()) {
        if (e.event == "none_pickable" || e.event == "bin_empty" || e.event == "fault" ||
            e.event == "error") {
          return e;
        }
      }
      std::this_thread::sleep_for(20ms);
    }
    return std::nullopt;
  }
  std::vector<msg::PickRecord> records() const { return outputs_.records(); }
  int count(const std::string& event) const { return outputs_.count(event); }

 private:
  void answer(const msg::CaptureRequest& c) {
    msg::Header h{.cell_id = "cell-1",
                  .source = "fake-vision",
                  .request_id = c.header.request_id,
                  .stamp_ns = service::now_ns()};
    if (c.purpose == msg::CapturePurpose::overview) {
      msg::Candidates out;
      out.header = h;
      msg::Candidate k;
      k.id = 1;
      k.part = "wheel_hub";
      k.score = 0.9;
      k.position = {0.65, 0.0, 0.03};  // the bin's floor centre, config/cell.yaml
      out.items.push_back(k);
      candidates_.write(out);
      return;
    }
    msg::PoseEstimate pose;
    pose.header = h;
    pose.part = "wheel_hub";
    pose.candidate_id = c.hint.candidate_id;
    pose.pose.position = c.hint.position;
    poses_.write(pose);
    // Looking down (flange z along -z of the base); the TCP 0.2 m below the flange stays
    // 0.4 m above the bin floor: it touches nothing, and closes on nothing.
    auto wp = [](msg::WaypointKind kind, double x, double y, double z, msg::GripperAction g) {
      msg::Waypoint w;
      w.kind = kind;
      w.flange_pose.position = {x, y, z};
      w.flange_pose.orientation = {1, 0, 0, 0};
      w.gripper = g;
      w.gripper_opening = g == msg::GripperAction::open ? 0.06 : 0;
      w.speed = 0.5;
      return w;
    };
    using K = msg::WaypointKind;
    using G = msg::GripperAction;
    msg::GraspPlan plan;
    plan.header = h;
    plan.header.stamp_ns += 1'000'000;
    plan.reason = "hub_outside rotation 0/5";
    plan.waypoints = {wp(K::pre_grasp, 0.65, 0, 0.75, G::open),
                      wp(K::grasp, 0.65, 0, 0.6, G::close), wp(K::lift, 0.65, 0, 0.8, G::none),
                      wp(K::via, 0.4, 0.3, 0.8, G::none), wp(K::place, 0.3, 0.5, 0.7, G::open)};
    plans_.write(plan);
  }

  bus::Participant participant_;
  bus::Publisher<msg::Candidates> candidates_;
  bus::Publisher<msg::PoseEstimate> poses_;
  bus::Publisher<msg::GraspPlan> plans_;
  sequencer::testing::SequencerOutputs outputs_;
  bus::Subscriber<msg::CaptureRequest> captures_in_;
};

TEST(SequencerWithGateway, AMissedGraspOnTheSimulatedControllerIsBackedOutAndReported) {
  const testkit::TempDir dir;
  const int domain = testkit::next_domain();
  const auto d = std::to_string(domain);
  const auto data = dir.path() + "/cell-data";
  std::filesystem::create_directories(data + "/calibration");
  dir.write("cell-data/calibration/hand_eye.yaml",
            "version: 1\nkind: hand_eye\n"
            "camera_in_flange: {t_m: [-0.05, 0, 0.08], rvec_rad: [0, 0, 0]}\n");
  testkit::write_nominal_stereo_calibration(data);

  FakeVision vision(domain);
  process::Child sim(testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-sim"),
                     {"--port", "0", "--time-scale", "50", "--parts", "3", "--no-error-model",
                      "--domain", d, "--log-level", "warn"});
  const auto line = sim.read_line(30s);
  ASSERT_TRUE(line && line->starts_with("listening on 127.0.0.1:")) << line.value_or("(none)");
  process::Child gateway(
      testkit::binary_path(testkit::peer_vendor(), "bin", "binpick-robot-gateway"),
      {"--controller", "127.0.0.1:" + line->substr(line->rfind(':') + 1), "--domain", d,
       "--journal", dir.path() + "/ids", "--log-level", "warn"});

  service::CommonOptions options;
  options.domain = domain;
  options.data_folder = data;
  service::Runtime runtime(
      {.program = "binpick-sequencer", .service = "sequencer", .version = "t"}, options,
      cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml"), testkit::qos_config());
  sequencer::Settings settings;
  settings.tilts.clear();
  settings.max_fruitless_overviews = 2;
  settings.move_deadline = 20;
  settings.travel_speed = 1.0;
  sequencer::SequencerNode node(runtime, settings, runtime.data());

  const auto end = vision.end(90s);
  ASSERT_TRUE(end.has_value()) << "the run did not end";
  EXPECT_EQ(end->event, "none_pickable") << end->detail;
  EXPECT_EQ(end->detail, "parts left, none pickable: missed 1");
  const auto records = vision.records();
  ASSERT_EQ(records.size(), 2u);  // one per overview: the pile was touched, so looked at again
  for (const auto& r : records) {
    EXPECT_EQ(r.reason, "missed: the gripper closed on nothing");
  }
  EXPECT_NE(records[0].pick_id, records[1].pick_id);
  EXPECT_EQ(vision.count("retreat"), 2);
  EXPECT_EQ(vision.count("fault"), 0);
}

}  // namespace
