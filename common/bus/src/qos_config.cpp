#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "binpick/bus/qos.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"

namespace binpick::bus {
namespace {

constexpr const char* required_profiles[] = {"image",     "command", "result", "state",
                                             "heartbeat", "event",   "world"};

QosProfile read_profile(const std::string& name, const config::Value& value) {
  const auto m =
      value.as_map({"reliability", "history", "depth", "durability", "deadline_ms",
                    "liveliness_lease_ms", "ownership", "ownership_strength", "max_sample_bytes"});
  QosProfile p;
  p.name = name;
  p.reliability = m.required("reliability").as_choice({"reliable", "best_effort"}) == 0
                      ? Reliability::reliable
                      : Reliability::best_effort;
  p.history = m.required("history").as_choice({"keep_last", "keep_all"}) == 0 ? History::keep_last
                                                                              : History::keep_all;
  p.depth = static_cast<std::int32_t>(m.get("depth", std::int64_t{1}, 1, 100000));
  p.durability = m.required("durability").as_choice({"volatile", "transient_local"}) == 0
                     ? Durability::volatile_
                     : Durability::transient_local;
  p.deadline = std::chrono::milliseconds(m.get("deadline_ms", std::int64_t{0}, 0, 3600000));
  p.liveliness_lease =
      std::chrono::milliseconds(m.get("liveliness_lease_ms", std::int64_t{0}, 0, 3600000));
  if (const auto v = m.optional("ownership")) {
    p.ownership =
        v->as_choice({"shared", "exclusive"}) == 0 ? Ownership::shared : Ownership::exclusive;
  }
  p.ownership_strength =
      static_cast<std::int32_t>(m.get("ownership_strength", std::int64_t{0}, 0, 1000000));
  p.max_sample_bytes =
      static_cast<std::uint32_t>(m.get("max_sample_bytes", std::int64_t{0}, 0, 1LL << 30));
  return p;
}

std::vector<std::string> read_addresses(const config::Value& value) {
  std::vector<std::string> out;
  for (const auto& item : value.as_list()) {
    auto text = item.as_string();
    if (text.empty()) item.fail("expected an IPv4 address or host name, got an empty string");
    out.push_back(std::move(text));
  }
  return out;
}

std::uint32_t mib(std::int64_t n) { return static_cast<std::uint32_t>(n) << 20; }

TransportSettings read_transport(const config::Map& m) {
  TransportSettings t;
  if (const auto v = m.optional("interfaces")) t.interfaces = read_addresses(*v);
  if (const auto v = m.optional("peers")) t.peers = read_addresses(*v);
  t.max_participants_per_host =
      static_cast<std::uint32_t>(m.get("max_participants_per_host", std::int64_t{32}, 1, 120));
  t.shared_memory = m.get("shared_memory", false);
  t.shm_segment_bytes = mib(m.get("shm_segment_mib", std::int64_t{32}, 1, 1024));
  t.socket_buffer_bytes = mib(m.get("socket_buffer_mib", std::int64_t{4}, 1, 256));
  t.max_message_bytes =
      static_cast<std::uint32_t>(m.get("max_message_bytes", std::int64_t{65500}, 1400, 65500));
  t.fragment_bytes =
      static_cast<std::uint32_t>(m.get("fragment_bytes", std::int64_t{16000}, 1024, 65000));
  if (t.fragment_bytes > t.max_message_bytes) {
    // fragment_bytes may be left at its default; then the key the file does set is wrong.
    if (const auto v = m.optional("fragment_bytes")) v->fail("must not exceed max_message_bytes");
    m.required("max_message_bytes")
        .fail("must be at least fragment_bytes (" + std::to_string(t.fragment_bytes) + ")");
  }
  t.writer_high_watermark_bytes = mib(m.get("writer_high_watermark_mib", std::int64_t{8}, 1, 1024));
  t.writer_heartbeat_ms =
      static_cast<std::uint32_t>(m.get("writer_heartbeat_ms", std::int64_t{100}, 10, 10000));
  if (const auto v = m.optional("partition")) t.partition = v->as_string();
  return t;
}

std::vector<std::string> split_list(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    const auto first = item.find_first_not_of(" \t");
    if (first == std::string::npos) continue;
    out.push_back(item.substr(first, item.find_last_not_of(" \t") - first + 1));
  }
  return out;
}

}  // namespace

const QosProfile& QosConfig::profile(const std::string& name) const {
  const auto it = profiles.find(name);
  if (it == profiles.end()) throw std::out_of_range("no QoS profile named '" + name + "'");
  return it->second;
}

QosConfig load_qos_config(const std::string& path) {
  const auto doc = config::load_file(path).as_map({"profiles", "transport"});
  QosConfig out;
  const auto profiles = doc.required("profiles");
  const auto pm =
      profiles.as_map({"image", "command", "result", "state", "heartbeat", "event", "world"});
  for (const auto* name : required_profiles) {
    out.profiles.emplace(name, read_profile(name, pm.required(name)));
  }
  if (const auto t = doc.optional("transport")) {
    out.transport = read_transport(
        t->as_map({"interfaces", "peers", "max_participants_per_host", "shared_memory",
                   "shm_segment_mib", "socket_buffer_mib", "max_message_bytes", "fragment_bytes",
                   "writer_high_watermark_mib", "writer_heartbeat_ms", "partition"}));
  }
  apply_environment(out.transport);
  return out;
}

void apply_environment(TransportSettings& transport) {
  if (const char* v = std::getenv("BINPICK_INTERFACES")) transport.interfaces = split_list(v);
  if (const char* v = std::getenv("BINPICK_PEERS")) transport.peers = split_list(v);
  if (const char* v = std::getenv("BINPICK_PARTITION")) transport.partition = v;
  if (const char* v = std::getenv("BINPICK_SHM")) {
    const std::string text(v);
    if (text == "0" || text == "off" || text == "false") {
      transport.shared_memory = false;
    } else if (text == "1" || text == "on" || text == "true") {
      transport.shared_memory = true;
    } else {
      LOG_WARN << "BINPICK_SHM='" << text << "' is not 0/1/on/off/true/false; ignored";
    }
  }
}

std::string default_qos_path() {
  if (const char* v = std::getenv("BINPICK_QOS_FILE")) return v;
  return config::default_config_path("qos.yaml");
}

}  // namespace binpick::bus
