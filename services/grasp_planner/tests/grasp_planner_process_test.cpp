// binpick-grasp-planner as a process: a settings file and a cell data folder written here, a
// PoseEstimate in and a GraspPlan out over the bus, a clean stop on SIGTERM; bad settings and a
// missing registration exit 2 with one line naming the file.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <sstream>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/process/child.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double pi = std::numbers::pi;

// The processes read the source tree's config/: a build tree outside the source tree has none
// above its binaries.
void use_source_config() {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
}

std::string planner_binary() {
  return testkit::binary_path(bus::Participant::vendor(), "bin", "binpick-grasp-planner");
}

const Eigen::Isometry3d tool_down(Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitX()));

// The hub registered at the bin's centre with the part file's hub_outside grasp.
void register_hub(const std::string& folder) {
  cell::PartRegistration r;
  r.part = "wheel_hub";
  r.reference_pose = Eigen::Translation3d(0.65, 0, 0) * Eigen::Isometry3d::Identity();
  r.reference_flange = Eigen::Translation3d(0.65, 0, 0.7) * tool_down;
  r.grasps.push_back(
      {.id = "hub_outside",
       .tool_in_base = r.reference_pose * Eigen::Translation3d(0, 0, 0.032) * tool_down,
       .opening = 0.080,
       .symmetry_order = 5});
  cell::write_registration(cell::CellData(folder), r);
}

TEST(GraspPlannerProcess, AnswersAPoseEstimateWithTheSettingsPlaceAndStopsOnSigterm) {
  use_source_config();
  const testkit::TempDir dir;
  register_hub(dir.path() + "/data");
  const auto settings = dir.write(
      "planner.yaml",
      "approach_distance_mm: 80\nplace: {position_mm: [300, -500, 250], rpy_deg: [180, 0, 0]}\n");
  const int domain = testkit::next_domain();
  bus::Participant peer({.domain_id = domain, .name = "peers", .qos = testkit::qos_config()});
  bus::Publisher<msg::RobotState> gateway(peer, bus::topics::robot_state);
  bus::Publisher<msg::PoseEstimate> estimator(peer, bus::topics::pose_estimate);
  bus::Publisher<msg::Candidates> detector(peer, bus::topics::candidates);
  bus::Subscriber<msg::GraspPlan> plans(peer, bus::topics::grasp_plan);
  process::Child planner(planner_binary(),
                         {"--config", settings, "--data", dir.path() + "/data", "--domain",
                          std::to_string(domain), "--log-level", "warn"});

  msg::RobotState state;
  state.cell_id = "cell-1";
  state.instance = "robot-gateway-1";
  state.header = {.cell_id = "cell-1", .source = "test"};
  state.connected = true;
  state.flange_pose = geometry::to_msg(Eigen::Translation3d(0.65, 0, 0.7) * tool_down);
  msg::PoseEstimate estimate;
  estimate.header = {.cell_id = "cell-1", .source = "test", .request_id = 42};
  estimate.part = "wheel_hub";
  estimate.pose =
      geometry::to_msg(Eigen::Translation3d(0.65, 0, 0) * Eigen::Isometry3d::Identity());
  // The overview the estimate's candidate came from: nothing else in the bin.
  msg::Candidates overview;
  overview.header = {.cell_id = "cell-1", .source = "test", .request_id = 41};
  overview.status = msg::Status::ok;
  std::optional<msg::GraspPlan> plan;
  // Until the process is up and has a RobotState and the overview: then the same id gets its
  // plan.
  for (auto deadline = Clock::now() + 30s; Clock::now() < deadline;) {
    gateway.write(state);
    detector.write(overview);
    estimator.write(estimate);
    plans.wait_for_data(300ms);
    for (auto& p : plans.take()) {
      if (p.header.request_id == 42 && p.status == msg::Status::ok) plan = p;
    }
    if (plan) break;
  }
  ASSERT_TRUE(plan) << "no GraspPlan from the process";
  ASSERT_EQ(plan->waypoints.size(), 5u);
  const Eigen::Isometry3d tcp = Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.2));
  const auto tool = [&](int i) { return geometry::from_msg(plan->waypoints[i].flange_pose) * tcp; };
  // From the settings: the pre-grasp 80 mm up the approach, the release where the file says.
  EXPECT_NEAR((tool(0).translation() - tool(1).translation()).norm(), 0.080, 1e-9);
  EXPECT_TRUE(tool(4).translation().isApprox(Eigen::Vector3d(0.3, -0.5, 0.25), 1e-9))
      << tool(4).translation().transpose();
  EXPECT_EQ(planner.terminate(10s), 0);
}

struct Run {
  int exit_code = -1;
  std::string err;
};

Run run_planner(const std::string& args) {
  use_source_config();
  const testkit::TempDir dir;
  const auto command = planner_binary() + " " + args + " >/dev/null 2>" + dir.path() + "/err";
  const int status = std::system(command.c_str());
  std::ifstream in(dir.path() + "/err");
  std::stringstream s;
  s << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str()};
}

int lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

TEST(GraspPlannerConfig, BadSettingsAreOneLineWithExitCode2) {
  const testkit::TempDir dir;
  auto r = run_planner("--config " + dir.write("bad.yaml", "clearance_mm: -1\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("bad.yaml:1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("clearance_mm"), std::string::npos) << r.err;

  r = run_planner("--config " + dir.write("typo.yaml", "max_tilt_deg: 50\nclearence_mm: 3\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("clearence_mm"), std::string::npos) << r.err;

  r = run_planner("--config " + dir.write("twice.yaml", "parts: [wheel_hub, wheel_hub]\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("twice.yaml:1: parts[1]: listed twice"), std::string::npos) << r.err;

  r = run_planner("--config " +
                  dir.write("ws.yaml", "workspace:\n  min: [-1, -1, 0]\n  max: [1, -1, 1.5]\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("ws.yaml:3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("workspace.max"), std::string::npos) << r.err;
}

TEST(GraspPlannerConfig, AMissingRegistrationIsOneLineWithExitCode2) {
  const testkit::TempDir dir;
  const auto domain = std::to_string(testkit::next_domain());
  auto r = run_planner("--data " + dir.path() + "/empty --domain " + domain);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(dir.path() + "/empty/parts"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("no registered part"), std::string::npos) << r.err;

  register_hub(dir.path() + "/data");
  r = run_planner("--data " + dir.path() + "/data --domain " + domain + " --config " +
                  dir.write("disc.yaml", "parts: [brake_disc]\n"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find(dir.path() + "/data/parts/brake_disc/registration.yaml"), std::string::npos)
      << r.err;
}

TEST(GraspPlannerConfig, HelpNamesEverySettingsKey) {
  use_source_config();
  const testkit::TempDir dir;
  const auto command = planner_binary() + " --help >" + dir.path() + "/out";
  ASSERT_EQ(std::system(command.c_str()), 0);
  std::ifstream in(dir.path() + "/out");
  std::stringstream s;
  s << in.rdbuf();
  for (const char* key : {"parts:", "others_from_candidates:", "clearance_mm:",
                          "approach_distance_mm:", "lift_clearance_mm:", "max_tilt_deg:",
                          "steep_tilt_deg:", "max_vertical_tilt_deg:", "border_width_mm:", "place:",
                          "speeds:", "workspace:", "max_reach_m:", "gripper:", "--data DIR"}) {
    EXPECT_NE(s.str().find(key), std::string::npos) << key;
  }
}

}  // namespace
