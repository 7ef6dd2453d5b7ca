// binpick cell start|pause|resume|stop|ack against a fake sequencer on the real bus: the
// command arrives with one request id however often it is resent, the answer decides the exit
// code, and no sequencer is a clear failure rather than a hang.
#include <gtest/gtest.h>

#include <mutex>
#include <set>

#include "binpick/bus/bus.hpp"
#include "binpick/testing/env.hpp"
#include "cell_control_verbs.hpp"

using namespace binpick;

namespace {

class FakeSequencer {
 public:
  explicit FakeSequencer(int domain)
      : participant_({.domain_id = domain, .name = "fake-sequencer", .qos = testkit::qos_config()}),
        events_(participant_, bus::topics::cycle_event),
        status_(participant_, bus::topics::service_status),
        controls_(participant_, bus::topics::cell_control,
                  {.on_data = [this](const msg::CellControl& c) {
                    if (c.header.cell_id != "cell-1") return;
                    std::string answer;
                    {
                      const std::lock_guard lock(mutex_);
                      ids_.insert(c.header.request_id);
                      commands_.push_back(c.command);
                      answer = c.command == msg::CellCommand::start
                                   ? "refused: a fault stopped the cell (COLLISION); ack it first"
                                   : "paused";
                    }
                    msg::ServiceStatus s;
                    s.cell_id = "cell-1";
                    s.instance = "sequencer-1";
                    s.state = msg::ServiceState::ready;
                    s.detail = "paused: holding before the next step";
                    status_.write(s);
                    msg::CycleEvent e;
                    e.header = {.cell_id = "cell-1", .request_id = c.header.request_id};
                    e.event = "control";
                    e.detail = answer;
                    events_.write(e);
                  }}) {}
  std::set<std::uint64_t> ids() {
    const std::lock_guard lock(mutex_);
    return ids_;
  }
  std::vector<msg::CellCommand> commands() {
    const std::lock_guard lock(mutex_);
    return commands_;
  }

 private:
  std::mutex mutex_;
  std::set<std::uint64_t> ids_;
  std::vector<msg::CellCommand> commands_;
  bus::Participant participant_;
  bus::Publisher<msg::CycleEvent> events_;
  bus::Publisher<msg::ServiceStatus> status_;
  bus::Subscriber<msg::CellControl> controls_;
};

int run_verb(const std::string& verb, int domain, const std::string& cell_id = "cell-1",
             const std::string& timeout = "10") {
  return cli::cell_control(
      verb, config::ArgReader("binpick", {"--cell-id", cell_id, "--domain", std::to_string(domain),
                                          "--timeout", timeout}));
}

TEST(CellControl, TheSequencersAnswerDecidesTheExitCode) {
  const int domain = testkit::next_domain();
  FakeSequencer sequencer(domain);
  EXPECT_EQ(run_verb("pause", domain), 0);
  EXPECT_EQ(run_verb("start", domain), 1);  // refused
  EXPECT_EQ(sequencer.commands().front(), msg::CellCommand::pause);
  EXPECT_EQ(sequencer.commands().back(), msg::CellCommand::start);
  // However often each was resent, two commands: two request ids.
  EXPECT_EQ(sequencer.ids().size(), 2u);
}

TEST(CellControl, NoSequencerOfTheCellFailsWithinTheTimeout) {
  const int domain = testkit::next_domain();
  FakeSequencer sequencer(domain);
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(run_verb("stop", domain, "cell-9", "1"), 1);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  EXPECT_TRUE(sequencer.ids().empty());
}

TEST(CellControl, VerbsAndUsageErrors) {
  for (const char* verb : {"start", "pause", "resume", "stop", "ack"}) {
    EXPECT_TRUE(cli::is_cell_control_verb(verb)) << verb;
  }
  EXPECT_FALSE(cli::is_cell_control_verb("run"));
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(cli::cell_control("ack", config::ArgReader("binpick", {"--speed", "3"})),
              ::testing::ExitedWithCode(2), "unknown option '--speed'");
}

}  // namespace
