// The bus API within one process, per vendor: delivery to callbacks and to take(), keyed
// history, QoS from the profiles, and the errors a caller can make.
#include "binpick/bus/bus.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "binpick/testing/env.hpp"
#include "binpick/testing/samples.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

bus::Participant make_participant(int domain, const std::string& name) {
  return bus::Participant({.domain_id = domain, .name = name, .qos = testkit::qos_config()});
}

template <class Pred>
bool eventually(Pred pred, std::chrono::milliseconds timeout = 10s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

TEST(Bus, CallbackGetsEverySampleInOrderOnItsOwnThread) {
  const int domain = testkit::next_domain();
  auto a = make_participant(domain, "a");
  auto b = make_participant(domain, "b");
  std::mutex mutex;
  std::vector<std::uint64_t> got;
  std::thread::id callback_thread;
  bus::Subscriber<msg::CycleEvent> sub(b, bus::topics::cycle_event,
                                       {.on_data = [&](const msg::CycleEvent& e) {
                                         const std::lock_guard lock(mutex);
                                         got.push_back(e.pick_id);
                                         callback_thread = std::this_thread::get_id();
                                       }});
  bus::Publisher<msg::CycleEvent> pub(a, bus::topics::cycle_event);
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return pub.matched() == 1; }));
  for (std::uint64_t i = 1; i <= 20; ++i) {
    msg::CycleEvent e;
    e.pick_id = i;
    ASSERT_TRUE(pub.write(e));
  }
  ASSERT_TRUE(eventually([&] {
    const std::lock_guard lock(mutex);
    return got.size() == 20;
  }));
  const std::lock_guard lock(mutex);
  for (std::size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], i + 1);
  EXPECT_NE(callback_thread, std::this_thread::get_id());
}

TEST(Bus, KeyedStateKeepsTheLastSampleOfEachInstanceForLateJoiners) {
  const int domain = testkit::next_domain();
  auto a = make_participant(domain, "a");
  bus::Publisher<msg::ServiceStatus> pub(a, bus::topics::service_status);
  std::uint64_t n = 0;
  for (const char* instance : {"detector-1", "detector-2", "detector-1"}) {
    msg::ServiceStatus s;
    s.cell_id = "cell-a";
    s.instance = instance;
    s.state = msg::ServiceState::ready;
    s.header.request_id = ++n;
    ASSERT_TRUE(pub.write(s));
  }
  auto b = make_participant(domain, "b");
  bus::Subscriber<msg::ServiceStatus> late(b, bus::topics::service_status);
  std::vector<msg::ServiceStatus> got;
  ASSERT_TRUE(eventually([&] {
    for (auto& s : late.take()) got.push_back(std::move(s));
    return got.size() >= 2;
  }));
  std::this_thread::sleep_for(200ms);
  for (auto& s : late.take()) got.push_back(std::move(s));
  ASSERT_EQ(got.size(), 2u) << "keep_last 1 per key (cell_id, instance)";
  std::map<std::string, std::uint64_t> last;
  for (const auto& s : got) last[s.instance] = s.header.request_id;
  EXPECT_EQ(last["detector-1"], 3u);
  EXPECT_EQ(last["detector-2"], 2u);
}

// A PickRecord per pick is an instance of its own: a shift's picks are far more than the
// vendors' small default instance limits (Fast DDS: 10), and none may be refused or dropped.
TEST(Bus, ManyInstancesOfAKeyedEventTopicAreAllWrittenAndReceived) {
  const int domain = testkit::next_domain();
  auto a = make_participant(domain, "a");
  auto b = make_participant(domain, "b");
  std::mutex mutex;
  std::vector<std::uint64_t> got;
  bus::Subscriber<msg::PickRecord> sub(b, bus::topics::pick_record,
                                       {.on_data = [&](const msg::PickRecord& r) {
                                         const std::lock_guard lock(mutex);
                                         got.push_back(r.pick_id);
                                       }});
  bus::Publisher<msg::PickRecord> pub(a, bus::topics::pick_record);
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return pub.matched() == 1; }));
  constexpr std::uint64_t picks = 200;
  for (std::uint64_t i = 1; i <= picks; ++i) {
    msg::PickRecord r;
    r.cell_id = "cell-a";
    r.pick_id = i;
    ASSERT_TRUE(pub.write(r)) << "pick " << i;
  }
  ASSERT_TRUE(eventually([&] {
    const std::lock_guard lock(mutex);
    return got.size() == picks;
  })) << got.size()
      << " of " << picks;
  // A late joiner gets every instance's last record (transient_local).
  auto c = make_participant(domain, "c");
  bus::Subscriber<msg::PickRecord> late(c, bus::topics::pick_record);
  std::size_t late_count = 0;
  EXPECT_TRUE(eventually([&] {
    late_count += late.take().size();
    return late_count == picks;
  })) << late_count
      << " of " << picks;
}

// Two cells on one domain, each in its partition: a reader hears its own cell's writers only.
TEST(Bus, ParticipantsInOtherPartitionsDoNotMatch) {
  const int domain = testkit::next_domain();
  const auto in_partition = [&](const std::string& name, const std::string& partition) {
    auto qos = testkit::qos_config();
    qos.transport.partition = partition;
    return bus::Participant({.domain_id = domain, .name = name, .qos = qos});
  };
  auto cell1_writer = in_partition("w1", "cell-1");
  auto cell1_reader = in_partition("r1", "cell-1");
  auto cell2_reader = in_partition("r2", "cell-2");
  auto no_partition = make_participant(domain, "r0");
  bus::Publisher<msg::CycleEvent> pub(cell1_writer, bus::topics::cycle_event);
  bus::Subscriber<msg::CycleEvent> same(cell1_reader, bus::topics::cycle_event);
  bus::Subscriber<msg::CycleEvent> other(cell2_reader, bus::topics::cycle_event);
  bus::Subscriber<msg::CycleEvent> none(no_partition, bus::topics::cycle_event);
  ASSERT_TRUE(same.wait_for_matched(1, 10s));
  msg::CycleEvent e;
  e.pick_id = 7;
  ASSERT_TRUE(pub.write(e));
  std::vector<msg::CycleEvent> got;
  ASSERT_TRUE(eventually([&] {
    for (auto& s : same.take()) got.push_back(std::move(s));
    return !got.empty();
  }));
  EXPECT_EQ(got[0].pick_id, 7u);
  // Discovery has had its time (the same-partition reader matched and received).
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(pub.matched(), 1);
  EXPECT_TRUE(other.take().empty());
  EXPECT_TRUE(none.take().empty());
}

TEST(Bus, TakeIntoReusesTheCallersSample) {
  const int domain = testkit::next_domain();
  auto p = make_participant(domain, "p");
  bus::Subscriber<msg::StereoFrame> sub(p, bus::topics::stereo_frame);
  bus::Publisher<msg::StereoFrame> pub(p, bus::topics::stereo_frame);
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));
  const auto sent = testkit::make_sample<msg::StereoFrame>(42);
  ASSERT_TRUE(pub.write(sent));
  ASSERT_TRUE(sub.wait_for_data(10s));
  msg::StereoFrame got;
  ASSERT_TRUE(sub.take_into(got));
  EXPECT_EQ(got, sent);
  EXPECT_FALSE(sub.take_into(got));
}

TEST(Bus, ReportsAnUnknownProfileAndATopicReusedWithAnotherType) {
  auto p = make_participant(testkit::next_domain(), "p");
  EXPECT_THROW(bus::Publisher<msg::CycleEvent>(p, bus::Topic<msg::CycleEvent>{"x", "no-such"}),
               std::out_of_range);
  bus::Publisher<msg::CycleEvent> events(p, bus::Topic<msg::CycleEvent>{"binpick/shared", "event"});
  EXPECT_THROW(
      bus::Publisher<msg::PickRecord>(p, bus::Topic<msg::PickRecord>{"binpick/shared", "event"}),
      std::invalid_argument);
}

}  // namespace
