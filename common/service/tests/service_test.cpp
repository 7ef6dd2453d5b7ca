// The service scaffold over the real bus: flags, Heartbeat and ServiceStatus as a peer sees them.
#include "binpick/service/service.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <set>

#include "binpick/cell/cell_config.hpp"
#include "binpick/testing/env.hpp"

using namespace binpick;
using namespace std::chrono_literals;

namespace {

const service::Description description{
    .program = "binpick-test", .service = "test", .version = "9.9", .usage = "usage: test\n"};

TEST(ServiceArgs, CommonFlagsAreReadAndTheRestGoesToTheService) {
  std::string mine;
  const auto o =
      service::parse_args(description,
                          {"--domain", "7", "--speed", "fast", "--instance", "t-2", "--cell-id",
                           "c9", "--log-level", "warn", "--config", "s.yaml"},
                          [&](config::ArgReader& r) {
                            if (!r.is("--speed")) return false;
                            mine = r.value();
                            return true;
                          });
  EXPECT_EQ(o.domain, 7);
  EXPECT_EQ(o.instance, "t-2");
  EXPECT_EQ(o.cell_id, "c9");
  EXPECT_EQ(o.config_path, "s.yaml");
  EXPECT_EQ(o.log_level, log::Level::warn);
  EXPECT_EQ(mine, "fast");
}

TEST(ServiceArgs, UnknownOptionOrBadValueIsOneLineAndExitCode2) {
  EXPECT_EXIT(service::parse_args(description, {"--frobnicate"}), testing::ExitedWithCode(2),
              "binpick-test: unknown option '--frobnicate'");
  EXPECT_EXIT(service::parse_args(description, {"--domain", "300"}), testing::ExitedWithCode(2),
              "--domain: expected an integer");
}

TEST(ServiceArgs, HelpAndVersionExitZero) {
  EXPECT_EXIT(service::parse_args(description, {"--help"}), testing::ExitedWithCode(0), "");
  EXPECT_EXIT(service::parse_args(description, {"--version"}), testing::ExitedWithCode(0), "");
}

TEST(ServiceRuntime, PublishesHeartbeatsAndStatusChangesToPeers) {
  const int domain = testkit::next_domain();
  service::CommonOptions options;
  options.domain = domain;
  options.instance = "test-7";
  auto cell = cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml");
  const auto cell_id = cell.cell_id;

  bus::Participant peer({.domain_id = domain, .name = "peer", .qos = testkit::qos_config()});
  bus::Subscriber<msg::Heartbeat> beats(peer, bus::topics::heartbeat);
  bus::Subscriber<msg::ServiceStatus> status(peer, bus::topics::service_status);

  service::Runtime runtime(description, options, std::move(cell), testkit::qos_config());
  runtime.set_status(msg::ServiceState::degraded, "no controller");

  // Transient-local and keyed: the peer ends up with the latest status of this instance.
  std::optional<msg::ServiceStatus> latest;
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < deadline &&
         !(latest && latest->state == msg::ServiceState::degraded)) {
    status.wait_for_data(200ms);
    for (auto& s : status.take()) latest = s;
  }
  ASSERT_TRUE(latest);
  EXPECT_EQ(latest->state, msg::ServiceState::degraded);
  EXPECT_EQ(latest->detail, "no controller");
  EXPECT_EQ(latest->instance, "test-7");
  EXPECT_EQ(latest->cell_id, cell_id);

  // Heartbeats keep coming (four a lease), counting up.
  std::set<std::uint64_t> counts;
  const auto beat_deadline = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < beat_deadline && counts.size() < 3) {
    beats.wait_for_data(200ms);
    for (const auto& h : beats.take()) {
      EXPECT_EQ(h.service, "test");
      EXPECT_EQ(h.version, "9.9");
      EXPECT_EQ(h.instance, "test-7");
      counts.insert(h.count);
    }
  }
  EXPECT_GE(counts.size(), 3u);
  EXPECT_GE(runtime.heartbeats(), 3u);
}

}  // namespace
