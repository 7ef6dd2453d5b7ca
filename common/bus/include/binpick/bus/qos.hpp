// QoS profiles (DESIGN §5) and transport settings, as loaded from config/qos.yaml.
// Both backends apply every policy explicitly from these; vendor defaults never leak in.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace binpick::bus {

enum class Reliability { reliable, best_effort };
enum class History { keep_last, keep_all };
enum class Durability { volatile_, transient_local };
enum class Ownership { shared, exclusive };

struct QosProfile {
  std::string name;
  Reliability reliability = Reliability::reliable;
  History history = History::keep_last;
  std::int32_t depth = 1;
  Durability durability = Durability::volatile_;
  std::chrono::nanoseconds deadline{0};          // 0: no deadline
  std::chrono::nanoseconds liveliness_lease{0};  // 0: infinite; automatic liveliness otherwise
  Ownership ownership = Ownership::shared;
  std::int32_t ownership_strength = 0;  // writers, with exclusive ownership
  // Largest sample the writer is expected to send; sizes vendor buffers, never a limit.
  std::uint32_t max_sample_bytes = 0;
};

struct TransportSettings {
  // Interface addresses to bind (e.g. "127.0.0.1"); empty: every interface.
  std::vector<std::string> interfaces;
  // Unicast discovery peers (addresses); empty: multicast discovery.
  std::vector<std::string> peers;
  // Highest participant index probed on each peer (both vendors).
  std::uint32_t max_participants_per_host = 32;
  bool shared_memory = false;  // Fast DDS shared-memory transport (same host only)
  std::uint32_t shm_segment_bytes = 32u << 20;
  std::uint32_t socket_buffer_bytes = 4u << 20;  // UDP send and receive buffers
  std::uint32_t max_message_bytes = 65500;
  std::uint32_t fragment_bytes = 16000;                  // Cyclone DDSI fragment size
  std::uint32_t writer_high_watermark_bytes = 8u << 20;  // Cyclone WHC high watermark
  std::uint32_t writer_heartbeat_ms = 100;  // Fast DDS reliable writer heartbeat period
  // The DDS partition of every writer and reader: cells sharing one domain keep apart on the
  // wire (a writer and a reader match only in the same partition); empty: the default one.
  std::string partition;
};

struct QosConfig {
  std::map<std::string, QosProfile> profiles;
  TransportSettings transport;

  // The named profile; throws std::out_of_range naming it when absent.
  const QosProfile& profile(const std::string& name) const;
};

// Loads qos.yaml; errors are binpick::config::ConfigError. Every profile of DESIGN §5
// (image, command, result, state, heartbeat, event) and `world` must be present.
QosConfig load_qos_config(const std::string& path);

// Environment overrides, applied after the file: BINPICK_INTERFACES and BINPICK_PEERS
// (comma-separated addresses, spaces ignored), BINPICK_SHM (0/off/false or 1/on/true;
// anything else is ignored with a warning), BINPICK_PARTITION. Tests and containers use them.
void apply_environment(TransportSettings& transport);

// Where qos.yaml is looked for when no path is given: $BINPICK_QOS_FILE, then
// config::default_config_path("qos.yaml").
std::string default_qos_path();

}  // namespace binpick::bus
