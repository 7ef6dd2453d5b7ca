// A hot-standby pair of binpick-detector processes (DESIGN §6): both instances answer every
// overview frame (shared ownership; the sequencer takes the first reply of a request id), so
// when one is SIGKILLed mid-search the other's reply answers the request, with no lease to
// wait for. Per vendor, and (label `cross`) with the surviving instance of the other vendor.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <thread>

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

// Both instances search a bin full of rings with six overview patterns, at every scale and
// tilt, on one thread: slow enough that a kill on the log line of the search's start lands
// long before its end.
constexpr const char* slow_search =
    "parts: [ring]\nsearch: {scale: [0.6, 1.6], max_tilt_deg: 45, greediness: 0, threads: 1}\n";

void register_six_patterns(const cell::CellData& data) {
  auto registration = cell::read_registration(data, "ring");
  registration.overview_models.resize(6, registration.overview_models.front());
  cell::write_registration(data, registration);
}

cv::Mat full_bin() {
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(60));
  for (int row = 0; row < 4; ++row) {
    for (int column = 0; column < 5; ++column) {
      draw_part(image, {75 + 120 * column, 60 + 120 * row}, 37.0 * (row * 5 + column));
    }
  }
  return image;
}

// Polls the log file until a line holds both `request` and `text`.
bool wait_for_log_line(const std::string& file, const std::string& request, const std::string& text,
                       std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    std::ifstream in(file);
    for (std::string line; std::getline(in, line);) {
      if (line.find(request) != std::string::npos && line.find(text) != std::string::npos) {
        return true;
      }
    }
    std::this_thread::sleep_for(10ms);
  }
  return false;
}

TEST(DetectorStandby, ThePeerOfAnInstanceKilledMidSearchAnswersTheRequest) {
  use_source_config();
  const testkit::TempDir dir;
  register_six_patterns(write_data(dir.path(), true, true));
  const auto settings = dir.write("detector.yaml", slow_search);
  const int domain = testkit::next_domain();
  bus::Participant participant(
      {.domain_id = domain, .name = "standby-test", .qos = testkit::qos_config()});
  bus::Publisher<msg::StereoFrame> frames(participant, bus::topics::stereo_frame);
  bus::Subscriber<msg::Candidates> replies(participant, bus::topics::candidates);
  const auto start = [&](const std::string& vendor, const std::string& instance) {
    return std::make_unique<process::Child>(
        detector_binary(vendor),
        std::vector<std::string>{"--config", settings, "--data", dir.path(), "--domain",
                                 std::to_string(domain), "--instance", instance, "--log-level",
                                 "debug"},
        dir.path() + "/" + instance + ".log");
  };
  auto first = start(bus::Participant::vendor(), "detector-1");
  auto second = start(testkit::peer_vendor(), "detector-2");
  const auto cell = reference_cell();
  const auto image = full_bin();

  // Request 1, resent until both answered (volatile frames before a detector matched are
  // lost): the pair gives the same candidates, so whichever answers first may be used.
  std::map<std::string, msg::Candidates> answers;
  for (auto deadline = Clock::now() + 60s; answers.size() < 2 && Clock::now() < deadline;) {
    frames.write(overview_frame(cell, 1, image));
    replies.wait_for_data(1s);
    for (auto& r : replies.take()) {
      if (r.header.request_id == 1) answers.emplace(r.header.source, r);
    }
  }
  ASSERT_EQ(answers.size(), 2u) << "the pair did not both answer";
  const auto& expected = answers["detector-1"];
  ASSERT_EQ(expected.status, msg::Status::ok) << expected.reason;
  ASSERT_EQ(expected.items.size(), 20u);
  EXPECT_EQ(answers["detector-2"].items, expected.items);

  // Request 2: detector-1 is killed as its search starts.
  frames.write(overview_frame(cell, 2, image));
  ASSERT_TRUE(wait_for_log_line(dir.path() + "/detector-1.log", "req=2 ", "searching", 20s))
      << "detector-1 did not start the search";
  const auto killed = Clock::now();
  first->kill_hard();
  std::optional<msg::Candidates> reply;
  while (!reply && Clock::now() < killed + 10s) {
    replies.wait_for_data(100ms);
    for (auto& r : replies.take()) {
      if (r.header.request_id == 2 && !reply) reply = r;
    }
  }
  ASSERT_TRUE(reply) << "no reply after detector-1's death";
  EXPECT_EQ(reply->header.source, "detector-2")
      << "detector-1 answered before its death: the kill was not mid-search";
  EXPECT_EQ(reply->items, expected.items);
  std::cout << "the standby's reply "
            << std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - killed).count()
            << " ms after the kill\n";
  EXPECT_EQ(second->terminate(10s), 0);
}

}  // namespace
