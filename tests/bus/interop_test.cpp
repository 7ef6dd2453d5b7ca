// Two separate processes exchange every topic type over DDS. Built per vendor; run with
// a peer of the same vendor and (label `cross`) of the other vendor.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <map>
#include <numeric>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/process/child.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/samples.hpp"
#include "echo_topics.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

constexpr auto discovery_timeout = 15s;

// Writes `sample` until its echo arrives. Matching is seen at different times on the two
// sides: a volatile sample written before the peer's writer has matched our reader is
// rightly never delivered, so the first write may go unanswered.
template <class T>
std::optional<T> echo_until_answered(bus::Publisher<T>& ping, bus::Subscriber<T>& pong,
                                     const T& sample) {
  const auto deadline = std::chrono::steady_clock::now() + discovery_timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (ping.matched() < 1 || pong.matched() < 1) {
      std::this_thread::sleep_for(10ms);
      continue;
    }
    if (!ping.write(sample)) return std::nullopt;
    if (pong.wait_for_data(500ms)) return pong.take_one();
  }
  return std::nullopt;
}

class Interop : public ::testing::Test {
 protected:
  void SetUp() override {
    domain_ = testkit::next_domain();
    participant_ = std::make_unique<bus::Participant>(bus::ParticipantOptions{
        .domain_id = domain_, .name = "driver", .qos = testkit::qos_config()});
  }

  std::unique_ptr<process::Child> start_peer(const std::string& mode) {
    auto child = std::make_unique<process::Child>(
        testkit::binary_path(testkit::peer_vendor(), "tests", "binpick-bus-peer"),
        std::vector<std::string>{mode, std::to_string(domain_)});
    EXPECT_TRUE(child->wait_for_line("ready", 20s)) << "peer " << mode << " did not start";
    return child;
  }

  // Sends `sample` to the echo peer and returns what comes back.
  template <class T>
  std::optional<T> round_trip(const std::string& name, const T& sample) {
    bus::Publisher<T> ping(*participant_, testkit::echo_topic<T>(name, true), testkit::echo_qos());
    bus::Subscriber<T> pong(*participant_, testkit::echo_topic<T>(name, false), {},
                            testkit::echo_qos());
    return echo_until_answered(ping, pong, sample);
  }

  int domain_ = 0;
  std::unique_ptr<bus::Participant> participant_;
};

TEST_F(Interop, EveryTopicTypeRoundTripsFieldForField) {
  auto peer = start_peer("echo");
  std::uint64_t seed = 1000;
#define BINPICK_CHECK_ROUND_TRIP(Type, Name)                   \
  {                                                            \
    const auto sent = testkit::make_sample<Type>(seed += 100); \
    const auto got = round_trip<Type>(#Name, sent);            \
    ASSERT_TRUE(got.has_value()) << #Name << ": no echo";      \
    EXPECT_EQ(*got, sent) << #Name << " changed on the way";   \
  }
  BINPICK_ECHO_TYPES(BINPICK_CHECK_ROUND_TRIP)
#undef BINPICK_CHECK_ROUND_TRIP
}

// Streams `count` stereo frames of width x height (mono) through the echo peer, at most
// `window` in flight, and checks that every one comes back intact.
void stream_frames(bus::Participant& participant, std::uint32_t width, std::uint32_t height,
                   int count, int window) {
  bus::Publisher<msg::StereoFrame> ping(
      participant, testkit::echo_topic<msg::StereoFrame>("StereoFrame", true), testkit::echo_qos());
  bus::Subscriber<msg::StereoFrame> pong(
      participant, testkit::echo_topic<msg::StereoFrame>("StereoFrame", false), {},
      testkit::echo_qos());
  msg::StereoFrame frame;
  frame.header.cell_id = "cell-test";
  for (auto* image : {&frame.left, &frame.right}) {
    image->width = width;
    image->height = height;
    image->step = width;
    image->data.resize(std::size_t{width} * height);
  }
  // Connected when a first frame (request id 0) has come back; then drop its repeats.
  ASSERT_TRUE(echo_until_answered(ping, pong, frame).has_value()) << "no echo of a first frame";
  std::this_thread::sleep_for(600ms);
  pong.take();

  int sent = 0;
  int received = 0;
  while (received < count) {
    while (sent < count && sent - received < window) {
      frame.header.request_id = static_cast<std::uint64_t>(sent) + 1;
      // Content depends on the frame number, so a stale or mixed frame is caught.
      std::iota(frame.left.data.begin(), frame.left.data.end(), static_cast<std::uint8_t>(sent));
      std::iota(frame.right.data.begin(), frame.right.data.end(),
                static_cast<std::uint8_t>(sent + 1));
      ASSERT_TRUE(ping.write(frame)) << "frame " << sent;
      ++sent;
    }
    ASSERT_TRUE(pong.wait_for_data(10s)) << "lost after " << received << " of " << count;
    for (const auto& got : pong.take()) {
      ++received;
      const auto n = static_cast<int>(got.header.request_id) - 1;
      ASSERT_EQ(n, received - 1) << "lost or out of order";
      ASSERT_EQ(got.left.data.size(), std::size_t{width} * height);
      ASSERT_EQ(got.right.data.size(), std::size_t{width} * height);
      ASSERT_EQ(got.left.data.front(), static_cast<std::uint8_t>(n));
      ASSERT_EQ(got.left.data.back(),
                static_cast<std::uint8_t>(n + static_cast<int>(got.left.data.size() - 1)));
      ASSERT_EQ(got.right.data[12345], static_cast<std::uint8_t>(n + 1 + 12345));
    }
  }
  EXPECT_EQ(received, count);
}

TEST_F(Interop, HundredVgaStereoFramesNoneLost) {
  auto peer = start_peer("echo");
  stream_frames(*participant_, 640, 480, 100, 4);  // 614,400 B a frame
}

TEST_F(Interop, HundredFullHdStereoFramesNoneLost) {
  auto peer = start_peer("echo");
  stream_frames(*participant_, 1920, 1200, 100, 4);  // 4,608,000 B a frame
}

TEST_F(Interop, LateJoinerGetsLastStateOfEachInstance) {
  auto peer = start_peer("state");
  ASSERT_TRUE(peer->wait_for_line("published", 10s));
  // Joins after every sample was written: transient_local must replay them.
  bus::Subscriber<msg::RobotState> state(*participant_, bus::topics::robot_state);
  std::map<std::string, std::uint64_t> last;
  const auto deadline = std::chrono::steady_clock::now() + 15s;
  while (last.size() < 2 && std::chrono::steady_clock::now() < deadline) {
    state.wait_for_data(200ms);
    for (const auto& s : state.take()) last[s.instance] = s.last_command_id;
  }
  std::this_thread::sleep_for(300ms);  // anything more would be a history-depth bug
  for (const auto& s : state.take()) last[s.instance] = s.last_command_id + 1000;
  ASSERT_EQ(last.size(), 2u);
  EXPECT_EQ(last["gateway-a"], 3u);
  EXPECT_EQ(last["gateway-b"], 2u);
}

TEST_F(Interop, KilledPublisherIsReportedNotAlive) {
  auto peer = start_peer("heartbeat");
  std::atomic<int> loss_reports{0};
  bus::Subscriber<msg::Heartbeat> heartbeat(*participant_, bus::topics::heartbeat,
                                            {.on_data = [](const msg::Heartbeat&) {},
                                             .on_liveliness =
                                                 [&](const bus::LivelinessStatus& s) {
                                                   if (s.alive_count_change < 0) ++loss_reports;
                                                 }});
  ASSERT_TRUE(heartbeat.wait_for_liveliness([](const auto& s) { return s.alive_count == 1; }, 15s));
  const auto killed = std::chrono::steady_clock::now();
  peer->kill_hard();
  // Lease 1 s; the bound is generous so that two busy cores do not make it flaky.
  ASSERT_TRUE(heartbeat.wait_for_liveliness([](const auto& s) { return s.alive_count == 0; }, 5s));
  const auto seen_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::steady_clock::now() - killed);
  std::cout << "liveliness loss seen after " << seen_ms.count() << " ms\n";
  EXPECT_GE(loss_reports.load(), 1) << "the listener was not told";
}

}  // namespace
