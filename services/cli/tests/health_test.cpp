// binpick health against the scaffold every service runs on (service::Runtime: its Heartbeat
// and ServiceStatus), each case on its own DDS domain: ready is exit 0, a service that beats
// but is not ready, no service, or another cell's service is exit 1 within the timeout, and
// bad arguments exit 2.
#include <gtest/gtest.h>

#include <chrono>

#include "binpick/bus/bus.hpp"
#include "binpick/service/service.hpp"
#include "binpick/testing/env.hpp"
#include "health_verb.hpp"

using namespace binpick;

namespace {

// A service as binpick-detector runs it, without its node: the scaffold alone.
class FakeService {
 public:
  FakeService(int domain, const std::string& cell_id)
      : runtime_({.program = "binpick-detector", .service = "detector", .version = "test"},
                 {.domain = domain}, cell_config(cell_id), testkit::qos_config()) {}
  service::Runtime& runtime() { return runtime_; }

 private:
  static cell::CellConfig cell_config(const std::string& cell_id) {
    cell::CellConfig c;
    c.cell_id = cell_id;
    return c;
  }
  service::Runtime runtime_;
};

cli::Health check(const std::string& service, int domain, double timeout_s = 5,
                  const std::string& instance = "") {
  return cli::check_health({.service = service,
                            .cell_id = "cell-1",
                            .instance = instance,
                            .domain = domain,
                            .timeout_s = timeout_s});
}

int run_verb(const std::vector<std::string>& args) { return cli::health(args); }

TEST(Health, AReadyServiceIsAliveAndReady) {
  const int domain = testkit::next_domain();
  FakeService detector(domain, "cell-1");
  detector.runtime().set_status(msg::ServiceState::ready, "");
  const auto h = check("detector", domain);
  EXPECT_TRUE(h.alive);
  EXPECT_TRUE(h.ready);
  EXPECT_EQ(h.instance, "detector-1");
  EXPECT_EQ(run_verb({"detector", "--cell-id", "cell-1", "--domain", std::to_string(domain)}), 0);
  // Another instance's name does not count.
  EXPECT_FALSE(check("detector", domain, 1, "detector-2").alive);
}

TEST(Health, AServiceThatBeatsButIsNotReadyFails) {
  const int domain = testkit::next_domain();
  FakeService detector(domain, "cell-1");
  detector.runtime().set_status(msg::ServiceState::degraded, "no calibration");
  const auto h = check("detector", domain, 1.5);
  EXPECT_TRUE(h.alive);
  EXPECT_FALSE(h.ready);
  EXPECT_EQ(h.state, "degraded: no calibration");
  EXPECT_EQ(run_verb({"detector", "--cell-id", "cell-1", "--domain", std::to_string(domain),
                      "--timeout", "1"}),
            1);
}

TEST(Health, NoServiceOrAnotherCellsFailsWithinTheTimeout) {
  const int domain = testkit::next_domain();
  FakeService other_cell(domain, "cell-9");
  other_cell.runtime().set_status(msg::ServiceState::ready, "");
  const auto start = std::chrono::steady_clock::now();
  const auto h = check("detector", domain, 1);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(4));
  EXPECT_FALSE(h.alive);
  EXPECT_FALSE(h.ready);
  EXPECT_TRUE(h.instance.empty());
  // The detector's heartbeat does not make a camera alive.
  EXPECT_FALSE(check("camera", domain, 1).alive);
}

TEST(Health, TheSimIsAliveWhenItsWorldArrives) {
  const int domain = testkit::next_domain();
  EXPECT_FALSE(check("sim", domain, 0.5).alive);
  bus::Participant participant(
      {.domain_id = domain, .name = "fake-sim", .qos = testkit::qos_config()});
  bus::Publisher<msg::sim::World> world(participant, bus::topics::sim_world);
  msg::sim::World w;
  w.header = {.cell_id = "cell-1", .source = "binpick-sim"};
  world.write(w);  // transient-local: a health check that starts later still gets it
  const auto h = check("sim", domain);
  EXPECT_TRUE(h.ready);
  EXPECT_EQ(h.instance, "binpick-sim");
}

TEST(Health, BadArgumentsExitTwo) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(run_verb({}), ::testing::ExitedWithCode(2), "expected a service");
  EXPECT_EXIT(run_verb({"--domain", "3"}), ::testing::ExitedWithCode(2), "expected a service");
  EXPECT_EXIT(run_verb({"vision"}), ::testing::ExitedWithCode(2), "unknown service 'vision'");
  EXPECT_EXIT(run_verb({"camera", "--timeout", "0"}), ::testing::ExitedWithCode(2), "--timeout");
  EXPECT_EXIT(run_verb({"camera", "--speed", "3"}), ::testing::ExitedWithCode(2),
              "unknown option '--speed'");
}

}  // namespace
