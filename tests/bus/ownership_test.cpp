// Exclusive ownership across processes (DESIGN §5, hot standby), per vendor pairing: the
// reader takes only the strongest live writer's samples; once that writer is SIGKILLed, a
// Cyclone reader takes the weaker one's one liveliness lease (1 s) later and drops what it
// wrote meanwhile (for Fast DDS see hands_over_at_the_lease). The writers are peer processes
// of the peer vendor (label `cross`: the other one); in the mixed case the standby is of the
// other vendor than the owner. Prints the handover it measured.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/process/child.hpp"
#include "binpick/testing/env.hpp"
#include "echo_topics.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

constexpr int owner_strength = 20;
constexpr int standby_strength = 10;

std::string source_of(int strength) { return "strength-" + std::to_string(strength); }

std::string other_vendor(const std::string& vendor) {
  return vendor == "fastdds" ? "cyclonedds" : "fastdds";
}

// Fast DDS 2.9.1 (Debian 12) keeps a SIGKILLed writer with automatic liveliness alive while
// another participant's writer of that kind lives (eProsima/Fast-DDS#4373; the 2024 fix #4501
// reached later 2.x releases, not 2.9): its reader hands over only at the dead participant's lease,
// 10 s (a Cyclone owner) or 20 s (a Fast DDS owner). So hot standby uses shared ownership
// (config/qos.yaml); this test says so when an upgraded Fast DDS hands over at the lease.
bool hands_over_at_the_lease() { return std::string(bus::Participant::vendor()) != "fastdds"; }

std::string peer_binary(const std::string& vendor) {
  return testkit::binary_path(vendor, "tests", "binpick-bus-peer");
}

class Ownership : public ::testing::Test {
 protected:
  void SetUp() override {
    domain_ = testkit::next_domain();
    participant_ = std::make_unique<bus::Participant>(bus::ParticipantOptions{
        .domain_id = domain_, .name = "standby-reader", .qos = testkit::qos_config()});
    reader_ = std::make_unique<bus::Subscriber<msg::PoseEstimate>>(
        *participant_, testkit::standby_topic, bus::Subscriber<msg::PoseEstimate>::Callbacks{},
        testkit::standby_qos(participant_->qos()));
  }

  std::unique_ptr<process::Child> start_writer(const std::string& vendor, int strength) {
    auto child = std::make_unique<process::Child>(
        peer_binary(vendor),
        std::vector<std::string>{"standby", std::to_string(domain_), std::to_string(strength)});
    EXPECT_TRUE(child->wait_for_line("ready", 20s)) << vendor << " writer did not start";
    return child;
  }

  // Takes samples until one of `strength`'s arrives and returns it; nullopt after `timeout`.
  std::optional<msg::PoseEstimate> wait_for_writer(int strength,
                                                   std::chrono::milliseconds timeout) {
    const auto source = source_of(strength);
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      reader_->wait_for_data(100ms);
      for (auto& s : reader_->take()) {
        if (s.header.source == source) return s;
      }
    }
    return std::nullopt;
  }

  // Samples taken per writer during `window`.
  std::map<std::string, int> samples_per_writer(std::chrono::milliseconds window) {
    std::map<std::string, int> n;
    const auto end = Clock::now() + window;
    while (Clock::now() < end) {
      reader_->wait_for_data(50ms);
      for (const auto& s : reader_->take()) ++n[s.header.source];
    }
    return n;
  }

  void check_takeover(const std::string& owner_vendor, const std::string& standby_vendor) {
    auto standby = start_writer(standby_vendor, standby_strength);
    ASSERT_TRUE(wait_for_writer(standby_strength, 15s)) << "the standby alone is not delivered";
    auto owner = start_writer(owner_vendor, owner_strength);
    ASSERT_TRUE(wait_for_writer(owner_strength, 15s)) << "the stronger writer did not take over";
    auto seen = samples_per_writer(1s);
    EXPECT_EQ(seen[source_of(standby_strength)], 0) << "the standby was delivered beside the owner";
    EXPECT_GT(seen[source_of(owner_strength)], 10) << "the owner's samples stopped";

    const auto killed = Clock::now();
    const auto killed_ns = testkit::wall_clock_ns();
    owner->kill_hard();
    if (!hands_over_at_the_lease()) {
      EXPECT_FALSE(wait_for_writer(standby_strength, 3s))
          << "Fast DDS now hands over at the lease: exclusive ownership could serve hot standby";
      return;
    }
    // Lease 1 s; the bound is generous so that two busy cores do not make it flaky.
    const auto first = wait_for_writer(standby_strength, 10s);
    ASSERT_TRUE(first) << "no takeover after the owner's death";
    const auto handover =
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - killed);
    // What the standby wrote while the dead owner's lease ran is dropped, not delivered late:
    // a reply to a request in flight would be lost.
    const auto first_written_ms = (first->header.stamp_ns - killed_ns) / 1'000'000;
    std::cout << "handover, owner " << owner_vendor << ", standby " << standby_vendor << ", reader "
              << bus::Participant::vendor() << ": " << handover.count()
              << " ms; the standby's first sample delivered was written " << first_written_ms
              << " ms after the kill\n";
    EXPECT_LT(handover, 5s);
    EXPECT_GT(first_written_ms, 500);
  }

  int domain_ = 0;
  std::unique_ptr<bus::Participant> participant_;
  std::unique_ptr<bus::Subscriber<msg::PoseEstimate>> reader_;
};

TEST_F(Ownership, OnlyTheOwnerIsDeliveredAndTheStandbyTakesOverAfterItsDeath) {
  const auto vendor = testkit::peer_vendor();
  check_takeover(vendor, vendor);
}

TEST_F(Ownership, AStandbyOfTheOtherVendorTakesOver) {
  const auto owner = testkit::peer_vendor();
  if (!std::filesystem::exists(peer_binary(other_vendor(owner)))) {
    GTEST_SKIP() << "only " << owner << " is built";
  }
  check_takeover(owner, other_vendor(owner));
}

}  // namespace
