// binpick-detector as a process: configuration errors (settings, a data folder without
// calibration, a registration naming a missing model file, an unregistered part) exit 2 with
// one line naming the file; with a good data folder it answers an overview frame on the bus
// and stops cleanly on SIGTERM.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "binpick/bus/bus.hpp"
#include "binpick/process/child.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "drawn_part.hpp"

using namespace binpick;
using namespace binpick::detector::testing;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

struct Run {
  int exit_code = -1;
  std::string err;
};

Run run_detector(const std::string& args) {
  use_source_config();
  const testkit::TempDir dir;
  const auto command = detector_binary() + " " + args + " >/dev/null 2>" + dir.path() + "/err";
  const int status = std::system(command.c_str());
  std::ifstream in(dir.path() + "/err");
  std::stringstream s;
  s << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str()};
}

void expect_one_line_exit_2(const Run& r, const std::string& names) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(names), std::string::npos) << "expected '" << names << "' in: " << r.err;
}

TEST(DetectorConfig, BadSettingsMissingFilesOrPartsAreOneLineWithExitCode2) {
  const testkit::TempDir dir;
  auto r = run_detector("--config " + dir.write("bad.yaml", "search:\n  min_scor: 0.5\n"));
  expect_one_line_exit_2(r, "bad.yaml:2");
  EXPECT_NE(r.err.find("search.min_scor"), std::string::npos) << r.err;
  r = run_detector("--config " + dir.write("range.yaml", "search: {scale: [1.2, 0.9]}\n"));
  expect_one_line_exit_2(r, "search.scale");

  const testkit::TempDir uncalibrated;
  write_data(uncalibrated.path(), false, true);
  expect_one_line_exit_2(run_detector("--data " + uncalibrated.path()), "stereo.yaml");

  const testkit::TempDir no_model;
  write_data(no_model.path(), true, false);
  expect_one_line_exit_2(run_detector("--data " + no_model.path()), "ring/overview_0.yml");

  const testkit::TempDir good;
  write_data(good.path(), true, true);
  expect_one_line_exit_2(run_detector("--data " + good.path() + " --parts ring,gear"),
                         "gear/registration.yaml");
  const testkit::TempDir no_part;
  std::filesystem::remove_all(write_data(no_part.path(), true, false).root() / "parts");
  expect_one_line_exit_2(run_detector("--data " + no_part.path()), "no registered part");
}

TEST(DetectorProcess, AnswersAnOverviewFrameAndStopsOnSigterm) {
  use_source_config();
  const testkit::TempDir dir;
  write_data(dir.path(), true, true);
  const int domain = testkit::next_domain();
  bus::Participant participant(
      {.domain_id = domain, .name = "detector-test", .qos = testkit::qos_config()});
  bus::Publisher<msg::StereoFrame> frames(participant, bus::topics::stereo_frame);
  bus::Subscriber<msg::Candidates> replies(participant, bus::topics::candidates);
  // A settings file with every key: it is read, and the search still finds the part.
  const auto settings = dir.write(
      "detector.yaml",
      "parts: [ring]\nsearch: {min_score: 0.6, max_overlap: 0.4, scale: [0.95, 1.1], polarity: "
      "ignore, max_tilt_deg: 0, greediness: 0.8, num_matches: 5, threads: 1}\n"
      "remembered_replies: 2\n");
  process::Child detector(detector_binary(),
                          {"--config", settings, "--data", dir.path(), "--domain",
                           std::to_string(domain), "--log-level", "warn"});

  const auto cell = reference_cell();
  const auto f = overview_frame(cell, 42, drawn_part({250, 300}, 30));
  std::optional<msg::Candidates> reply;
  for (auto deadline = Clock::now() + 30s; !reply && Clock::now() < deadline;) {
    frames.write(f);  // until the detector is up: volatile frames before it matched are lost
    replies.wait_for_data(500ms);
    for (auto& r : replies.take()) {
      if (r.header.request_id == 42) reply = r;
    }
  }
  ASSERT_TRUE(reply) << "no Candidates from binpick-detector";
  ASSERT_EQ(reply->status, msg::Status::ok) << reply->reason;
  ASSERT_EQ(reply->items.size(), 1u);
  const auto& c = reply->items[0];
  EXPECT_EQ(c.part, "ring");
  EXPECT_NEAR(c.image_px.x, 250, 1);
  EXPECT_NEAR(c.image_px.y, 300, 1);
  EXPECT_NEAR(c.angle, 30 * CV_PI / 180, 0.03);
  // Registered at 1.4 m at scale 1: back-projected 1.4 m from the camera, the bin floor.
  EXPECT_NEAR(c.position.z, cell.bin.pose.translation().z(), 0.01);

  ::kill(detector.pid(), SIGTERM);
  EXPECT_EQ(detector.wait_exit(10s), 0);
}

}  // namespace
