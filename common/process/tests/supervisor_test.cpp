#include "binpick/process/supervisor.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <thread>

#include "binpick/testing/temp_dir.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

process::Program shell(const std::string& name, const std::string& script,
                       const std::string& log = {}) {
  return {.name = name, .path = "/bin/sh", .args = {"-c", script}, .log_file = log};
}

// Polls until `done` holds or `timeout` passes.
template <class Done>
bool poll_until(process::Supervisor& s, Done done, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    s.poll();
    if (done()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return false;
}

TEST(Supervisor, RestartsAnExitedProgramWithGrowingBackoff) {
  std::vector<process::SupervisorEvent> events;
  process::Supervisor s({.first_backoff = 20ms, .max_backoff = 80ms, .healthy_run = 10s},
                        [&](const process::SupervisorEvent& e) { events.push_back(e); });
  s.add(shell("crasher", "exit 3"));
  ASSERT_TRUE(poll_until(
      s, [&] { return s.restarts("crasher") >= 4; }, 5s));
  std::vector<long> backoffs;
  for (const auto& e : events) {
    if (e.kind == process::SupervisorEvent::Kind::exited) {
      EXPECT_EQ(e.exit_code, 3);
      backoffs.push_back(e.restart_in.count());
    }
  }
  ASSERT_GE(backoffs.size(), 4u);
  EXPECT_EQ(std::vector<long>(backoffs.begin(), backoffs.begin() + 4),
            (std::vector<long>{20, 40, 80, 80}));
  EXPECT_NE(process::describe(events[1]).find("crasher exited with status 3; restart in 20 ms"),
            std::string::npos)
      << process::describe(events[1]);
}

TEST(Supervisor, ARunningProgramIsLeftAloneAndAKilledOneComesBack) {
  process::Supervisor s({.first_backoff = 10ms, .max_backoff = 100ms});
  s.add(shell("sleeper", "exec sleep 30"));
  for (int i = 0; i < 10; ++i) {
    s.poll();
    std::this_thread::sleep_for(5ms);
  }
  EXPECT_EQ(s.restarts("sleeper"), 0);
  const auto first = s.pid("sleeper");
  ASSERT_TRUE(first);
  ::kill(*first, SIGKILL);
  ASSERT_TRUE(poll_until(
      s, [&] { return s.restarts("sleeper") == 1 && s.running("sleeper"); }, 3s));
  EXPECT_NE(*s.pid("sleeper"), *first);
}

TEST(Supervisor, StopEndsEveryProgramAndKillsOneIgnoringSigterm) {
  std::vector<std::string> stopped;
  process::Supervisor s({.stop_grace = 300ms}, [&](const process::SupervisorEvent& e) {
    if (e.kind == process::SupervisorEvent::Kind::stopped) stopped.push_back(process::describe(e));
  });
  s.add(shell("polite", "exec sleep 30"));
  s.add(shell("stubborn", "trap '' TERM; while true; do sleep 0.05; done"));
  std::this_thread::sleep_for(100ms);  // the shell installs its trap
  const auto t0 = std::chrono::steady_clock::now();
  s.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
  EXPECT_FALSE(s.running("polite"));
  EXPECT_FALSE(s.running("stubborn"));
  // Last started, first stopped.
  EXPECT_EQ(stopped, (std::vector<std::string>{"stubborn killed after the grace period",
                                               "polite stopped with status 143"}));
  s.poll();
  EXPECT_EQ(s.restarts("polite"), 0);  // nothing comes back after stop
}

TEST(Supervisor, OutputGoesToTheLogFileAcrossRestarts) {
  testkit::TempDir dir;
  const auto log = dir.path() + "/talker.log";
  process::Supervisor s({.first_backoff = 10ms, .max_backoff = 10ms});
  s.add(shell("talker", "echo out; echo err >&2; exit 1", log));
  const auto text = [&] {
    std::ifstream in(log);
    std::stringstream t;
    t << in.rdbuf();
    return t.str();
  };
  // Two runs have written all they write.
  ASSERT_TRUE(poll_until(
      s, [&] { return text().size() >= 16; }, 3s))
      << text();
  s.stop();
  EXPECT_EQ(text().substr(0, 16), "out\nerr\nout\nerr\n");
}

TEST(Supervisor, SetupErrorsAreReportedAtOnce) {
  process::Supervisor s;
  EXPECT_THROW(s.add({.name = "ghost", .path = "/nonexistent/binpick-ghost", .args = {}}),
               std::runtime_error);
  s.add(shell("one", "exec sleep 30"));
  EXPECT_THROW(s.add(shell("one", "true")), std::invalid_argument);
  EXPECT_THROW(s.restarts("two"), std::invalid_argument);
  EXPECT_THROW(process::Supervisor({.first_backoff = 0ms}), std::invalid_argument);
}

}  // namespace
