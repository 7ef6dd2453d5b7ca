// qos.yaml loading: the shipped file holds every profile of DESIGN §5 with its values, and
// each kind of bad file is refused with a message naming the file, key path and expectation.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "binpick/bus/ports.hpp"
#include "binpick/bus/qos.hpp"
#include "binpick/config/config.hpp"
#include "binpick/testing/source_tree.hpp"
#include "binpick/testing/temp_dir.hpp"

namespace binpick::bus {
namespace {

using namespace std::chrono_literals;

// Sets (or, with nullopt, unsets) an environment variable and restores it on destruction,
// so that ctest's own BINPICK_* settings survive for the next test.
class ScopedEnv {
 public:
  ScopedEnv(std::string name, const std::optional<std::string>& value) : name_(std::move(name)) {
    if (const char* old = std::getenv(name_.c_str())) old_ = old;
    if (value) {
      setenv(name_.c_str(), value->c_str(), 1);
    } else {
      unsetenv(name_.c_str());
    }
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;
  ~ScopedEnv() {
    if (old_) {
      setenv(name_.c_str(), old_->c_str(), 1);
    } else {
      unsetenv(name_.c_str());
    }
  }

 private:
  std::string name_;
  std::optional<std::string> old_;
};

// Clears every override apply_environment reads; ctest sets two of them for DDS tests.
class NoEnvironmentOverrides {
 private:
  ScopedEnv interfaces_{"BINPICK_INTERFACES", std::nullopt};
  ScopedEnv peers_{"BINPICK_PEERS", std::nullopt};
  ScopedEnv shm_{"BINPICK_SHM", std::nullopt};
  ScopedEnv partition_{"BINPICK_PARTITION", std::nullopt};
};

using binpick::testkit::TempDir;

struct ExpectedProfile {
  std::string name;
  Reliability reliability;
  Durability durability;
  std::int32_t depth;
  std::chrono::milliseconds deadline = 0ms;
  std::chrono::milliseconds liveliness_lease = 0ms;
  std::uint32_t max_sample_bytes = 0;
};

TEST(ShippedQos, HasEveryProfileWithTheValuesOfTheFile) {
  const NoEnvironmentOverrides no_overrides;
  const auto qos = load_qos_config(testkit::source_path("config/qos.yaml"));

  const std::vector<ExpectedProfile> expected = {
      {.name = "image",
       .reliability = Reliability::reliable,
       .durability = Durability::volatile_,
       .depth = 2,
       .max_sample_bytes = 9300000},
      {"command", Reliability::reliable, Durability::volatile_, 16},
      {"result", Reliability::reliable, Durability::volatile_, 16},
      {"state", Reliability::reliable, Durability::transient_local, 1},
      {.name = "heartbeat",
       .reliability = Reliability::best_effort,
       .durability = Durability::volatile_,
       .depth = 1,
       .liveliness_lease = 1000ms},
      {"event", Reliability::reliable, Durability::transient_local, 64},
      {"world", Reliability::reliable, Durability::transient_local, 1},
  };
  EXPECT_EQ(qos.profiles.size(), expected.size());
  for (const auto& e : expected) {
    SCOPED_TRACE("profile " + e.name);
    ASSERT_EQ(qos.profiles.count(e.name), 1u);
    const auto& p = qos.profile(e.name);
    EXPECT_EQ(p.name, e.name);
    EXPECT_EQ(p.reliability, e.reliability);
    EXPECT_EQ(p.history, History::keep_last);
    EXPECT_EQ(p.depth, e.depth);
    EXPECT_EQ(p.durability, e.durability);
    EXPECT_EQ(p.deadline, e.deadline);
    EXPECT_EQ(p.liveliness_lease, e.liveliness_lease);
    EXPECT_EQ(p.ownership, Ownership::shared);
    EXPECT_EQ(p.ownership_strength, 0);
    EXPECT_EQ(p.max_sample_bytes, e.max_sample_bytes);
  }

  const auto& t = qos.transport;
  EXPECT_TRUE(t.interfaces.empty());
  EXPECT_TRUE(t.peers.empty());
  EXPECT_EQ(t.max_participants_per_host, 32u);
  EXPECT_FALSE(t.shared_memory);
  EXPECT_EQ(t.shm_segment_bytes, 32u << 20);
  EXPECT_EQ(t.socket_buffer_bytes, 4u << 20);
  EXPECT_EQ(t.max_message_bytes, 65500u);
  EXPECT_EQ(t.fragment_bytes, 16000u);
  EXPECT_EQ(t.writer_high_watermark_bytes, 8u << 20);
  EXPECT_EQ(t.writer_heartbeat_ms, 100u);
  EXPECT_EQ(t.partition, "") << "the default partition";
}

TEST(ShippedQos, UnknownProfileNameThrowsNamingIt) {
  QosConfig qos;
  try {
    qos.profile("telemetry");
    FAIL() << "no exception";
  } catch (const std::out_of_range& e) {
    EXPECT_STREQ(e.what(), "no QoS profile named 'telemetry'");
  }
}

// Every bad file below is this one with one edit; the line numbers in the expected
// messages are lines of this text.
constexpr const char* valid_qos = R"(profiles:
  image: {reliability: reliable, history: keep_last, depth: 2, durability: volatile}
  command: {reliability: reliable, history: keep_last, depth: 16, durability: volatile}
  result: {reliability: reliable, history: keep_last, depth: 16, durability: volatile}
  state: {reliability: reliable, history: keep_last, depth: 1, durability: transient_local}
  heartbeat:
    reliability: best_effort
    history: keep_last
    depth: 1
    durability: volatile
    liveliness_lease_ms: 1000
  event: {reliability: reliable, history: keep_last, depth: 64, durability: transient_local}
  world: {reliability: reliable, history: keep_last, depth: 1, durability: transient_local}
transport:
  peers: [127.0.0.22]
  max_message_bytes: 65500
  fragment_bytes: 16000
)";

TEST(QosFile, BaseOfTheBadFilesIsValid) {
  const TempDir dir;
  const NoEnvironmentOverrides no_overrides;
  const auto qos = load_qos_config(dir.write("valid.yaml", valid_qos));
  EXPECT_EQ(qos.profile("heartbeat").reliability, Reliability::best_effort);
  EXPECT_EQ(qos.profile("heartbeat").liveliness_lease, 1000ms);
  EXPECT_EQ(qos.profile("image").depth, 2);
  EXPECT_EQ(qos.transport.peers, std::vector<std::string>{"127.0.0.22"});
}

struct BadQos {
  std::string name;  // also the file name, <name>.yaml
  std::string from;  // replaced, once, in valid_qos
  std::string to;
  int line;
  std::string key_path;
  std::string problem;
};

// Failures then name the case instead of dumping its bytes.
void PrintTo(const BadQos& bad, std::ostream* os) { *os << bad.name; }

const std::string profile_keys =
    "reliability, history, depth, durability, deadline_ms, liveliness_lease_ms, ownership, "
    "ownership_strength, max_sample_bytes";

const BadQos bad_files[] = {
    {"unknown_profile", "  world:", "  wrold:", 13, "profiles.wrold",
     "unknown key (expected one of image, command, result, state, heartbeat, event, world)"},
    {"unknown_profile_key", "liveliness_lease_ms: 1000", "lease_ms: 1000", 11,
     "profiles.heartbeat.lease_ms", "unknown key (expected one of " + profile_keys + ")"},
    {"misspelled_policy_key", "reliability: best_effort", "reliabilty: best_effort", 7,
     "profiles.heartbeat.reliabilty", "unknown key (expected one of " + profile_keys + ")"},
    {"reliability_not_a_choice", "reliability: best_effort", "reliability: besteffort", 7,
     "profiles.heartbeat.reliability", "expected one of reliable, best_effort, got \"besteffort\""},
    {"durability_not_a_choice", "durability: volatile\n", "durability: persistent\n", 10,
     "profiles.heartbeat.durability",
     "expected one of volatile, transient_local, got \"persistent\""},
    {"depth_zero", "    depth: 1\n", "    depth: 0\n", 9, "profiles.heartbeat.depth",
     "expected an integer in [1, 100000], got 0"},
    {"depth_negative", "depth: 2,", "depth: -3,", 2, "profiles.image.depth",
     "expected an integer in [1, 100000], got -3"},
    {"depth_string", "depth: 2,", "depth: two,", 2, "profiles.image.depth",
     "expected an integer in [1, 100000], got \"two\""},
    {"lease_out_of_range", "liveliness_lease_ms: 1000", "liveliness_lease_ms: -1", 11,
     "profiles.heartbeat.liveliness_lease_ms", "expected an integer in [0, 3600000], got -1"},
    {"missing_heartbeat",
     "  heartbeat:\n    reliability: best_effort\n    history: keep_last\n    depth: 1\n"
     "    durability: volatile\n    liveliness_lease_ms: 1000\n",
     "", 2, "profiles.heartbeat", "required key is missing"},
    {"missing_history", "history: keep_last, depth: 16, durability: volatile}\n  result",
     "depth: 16, durability: volatile}\n  result", 3, "profiles.command.history",
     "required key is missing"},
    {"fragment_above_max_message", "max_message_bytes: 65500", "max_message_bytes: 8000", 17,
     "transport.fragment_bytes", "must not exceed max_message_bytes"},
    // fragment_bytes left at its default of 16000 is not in the file, so the key that is
    // must be blamed.
    {"default_fragment_above_max_message", "  max_message_bytes: 65500\n  fragment_bytes: 16000\n",
     "  max_message_bytes: 8000\n", 16, "transport.max_message_bytes",
     "must be at least fragment_bytes (16000)"},
    {"peers_not_a_list", "peers: [127.0.0.22]", "peers: 127.0.0.22", 15, "transport.peers",
     "expected a list, got \"127.0.0.22\""},
    {"empty_peer", "peers: [127.0.0.22]", "peers: [127.0.0.22, \"\"]", 15, "transport.peers[1]",
     "expected an IPv4 address or host name, got an empty string"},
    {"unknown_top_level_key", "transport:", "transports:", 14, "transports",
     "unknown key (expected one of profiles, transport)"},
    {"unknown_transport_key", "  peers:", "  peer:", 15, "transport.peer",
     "unknown key (expected one of interfaces, peers, max_participants_per_host, "
     "shared_memory, shm_segment_mib, socket_buffer_mib, max_message_bytes, fragment_bytes, "
     "writer_high_watermark_mib, writer_heartbeat_ms, partition)"},
    {"yaml_syntax_error", "    depth: 1\n", "    depth: 1\n      priority: 2\n", 10, "",
     "YAML syntax error: illegal map value"},
};

class BadQosFile : public ::testing::TestWithParam<BadQos> {};

TEST_P(BadQosFile, IsRefusedWithFileKeyPathAndExpectation) {
  const auto& bad = GetParam();
  std::string text = valid_qos;
  const auto at = text.find(bad.from);
  ASSERT_NE(at, std::string::npos) << "edit does not apply: " << bad.from;
  ASSERT_EQ(text.find(bad.from, at + 1), std::string::npos) << "edit is ambiguous: " << bad.from;
  text.replace(at, bad.from.size(), bad.to);

  const TempDir dir;
  const auto path = dir.write(bad.name + ".yaml", text);
  try {
    load_qos_config(path);
    FAIL() << "loaded without error:\n" << text;
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.line(), bad.line);
    EXPECT_EQ(e.key_path(), bad.key_path);
    EXPECT_EQ(e.problem(), bad.problem);
    EXPECT_EQ(std::string(e.what()), path + ":" + std::to_string(bad.line) + ": " +
                                         (bad.key_path.empty() ? "(document)" : bad.key_path) +
                                         ": " + bad.problem);
  }
}

INSTANTIATE_TEST_SUITE_P(QosFile, BadQosFile, ::testing::ValuesIn(bad_files),
                         [](const auto& param_info) { return param_info.param.name; });

TEST(QosFile, MissingFileIsAConfigError) {
  const TempDir dir;
  const auto path = dir.path() + "/missing.yaml";
  try {
    load_qos_config(path);
    FAIL() << "loaded a missing file";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.problem(), "cannot read file (missing or not a regular file)");
  }
}

TEST(ApplyEnvironment, LeavesSettingsAloneWithoutVariables) {
  const NoEnvironmentOverrides no_overrides;
  TransportSettings t;
  t.interfaces = {"127.0.0.25"};
  t.peers = {"127.0.0.26"};
  t.shared_memory = false;
  apply_environment(t);
  EXPECT_EQ(t.interfaces, std::vector<std::string>{"127.0.0.25"});
  EXPECT_EQ(t.peers, std::vector<std::string>{"127.0.0.26"});
  EXPECT_FALSE(t.shared_memory);
}

TEST(ApplyEnvironment, ReplacesAddressListsFromCommaSeparatedValues) {
  const NoEnvironmentOverrides no_overrides;
  const ScopedEnv interfaces("BINPICK_INTERFACES", "127.0.0.1,127.0.0.21");
  const ScopedEnv peers("BINPICK_PEERS", ",127.0.0.22,,127.0.0.23,");
  TransportSettings t;
  t.interfaces = {"127.0.0.25"};
  apply_environment(t);
  EXPECT_EQ(t.interfaces, (std::vector<std::string>{"127.0.0.1", "127.0.0.21"}));
  // Empty items (stray commas) are dropped rather than handed to DDS as addresses.
  EXPECT_EQ(t.peers, (std::vector<std::string>{"127.0.0.22", "127.0.0.23"}));
}

TEST(ApplyEnvironment, PartitionComesFromTheVariable) {
  const NoEnvironmentOverrides no_overrides;
  const ScopedEnv partition("BINPICK_PARTITION", "cell-2");
  TransportSettings t;
  t.partition = "cell-1";
  apply_environment(t);
  EXPECT_EQ(t.partition, "cell-2");
}

TEST(ApplyEnvironment, EmptyVariableClearsTheList) {
  const NoEnvironmentOverrides no_overrides;
  const ScopedEnv peers("BINPICK_PEERS", "");
  TransportSettings t;
  t.peers = {"127.0.0.22"};
  apply_environment(t);
  // No peers means multicast discovery; an empty variable is how a container asks for it.
  EXPECT_TRUE(t.peers.empty());
}

TEST(ApplyEnvironment, SharedMemoryFollowsBinpickShm) {
  const NoEnvironmentOverrides no_overrides;
  TransportSettings t;
  // In order: each value applied to the result of the one before.
  const std::pair<const char*, bool> steps[] = {{"0", false},     {"1", true},      {"off", false},
                                                {"maybe", false},  // unknown: left as it was
                                                {"true", true},   {"false", false}, {"on", true}};
  for (const auto& [value, expected] : steps) {
    const ScopedEnv shm("BINPICK_SHM", value);
    apply_environment(t);
    EXPECT_EQ(t.shared_memory, expected) << "BINPICK_SHM=" << value;
  }
}

TEST(ApplyEnvironment, SpacesAroundAddressesAreIgnored) {
  const NoEnvironmentOverrides no_overrides;
  const ScopedEnv peers("BINPICK_PEERS", " 127.0.0.2 , 127.0.0.3,, ");
  TransportSettings t;
  apply_environment(t);
  EXPECT_EQ(t.peers, (std::vector<std::string>{"127.0.0.2", "127.0.0.3"}));
}

TEST(ApplyEnvironment, OverridesTheLoadedFile) {
  const TempDir dir;
  const NoEnvironmentOverrides no_overrides;
  const ScopedEnv peers("BINPICK_PEERS", "127.0.0.1");
  const ScopedEnv shm("BINPICK_SHM", "0");
  const auto qos = load_qos_config(dir.write("qos.yaml", valid_qos));
  EXPECT_EQ(qos.transport.peers, std::vector<std::string>{"127.0.0.1"});
  EXPECT_FALSE(qos.transport.shared_memory);
}

TEST(DomainPorts, FollowTheRtpsPortMapping) {
  const auto d0 = domain_ports(0, 32);
  EXPECT_EQ(d0.first, 7400);
  EXPECT_EQ(d0.last, 7400 + 11 + 2 * 31);
  EXPECT_EQ(domain_ports(1, 1).first, 7650);
  EXPECT_EQ(domain_ports(1, 1).last, 7661);
}

TEST(DomainPorts, Domains0To101StayBelowLinuxsEphemeralRange) {
  const PortRange linux_default{32768, 60999};
  EXPECT_FALSE(overlap(domain_ports(0, 32), linux_default));
  EXPECT_FALSE(overlap(domain_ports(101, 32), linux_default));
  EXPECT_TRUE(overlap(domain_ports(102, 32), linux_default));
  EXPECT_TRUE(overlap(domain_ports(201, 32), linux_default));
  EXPECT_FALSE(overlap(domain_ports(232, 32), linux_default));  // above it
}

TEST(DomainPorts, TheKernelsEphemeralRangeIsRead) {
  const auto r = ephemeral_ports();
  ASSERT_TRUE(r.has_value());
  EXPECT_GT(r->first, 1023);
  EXPECT_LE(r->first, r->last);
  EXPECT_FALSE(warn_if_ports_ephemeral(0, 32));
}

}  // namespace
}  // namespace binpick::bus
