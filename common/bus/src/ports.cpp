#include "binpick/bus/ports.hpp"

#include <algorithm>
#include <atomic>
#include <fstream>

#include "binpick/log/log.hpp"

namespace binpick::bus {

PortRange domain_ports(int domain_id, std::uint32_t max_participants) {
  const int base = 7400 + 250 * domain_id;
  const int participants = static_cast<int>(std::max<std::uint32_t>(max_participants, 1));
  return {base, base + 11 + 2 * (participants - 1)};
}

std::optional<PortRange> ephemeral_ports() {
  std::ifstream in("/proc/sys/net/ipv4/ip_local_port_range");
  PortRange r;
  if (!(in >> r.first >> r.last)) return std::nullopt;
  return r;
}

bool overlap(PortRange a, PortRange b) { return a.first <= b.last && b.first <= a.last; }

bool warn_if_ports_ephemeral(int domain_id, std::uint32_t max_participants) {
  const auto ephemeral = ephemeral_ports();
  const auto ports = domain_ports(domain_id, max_participants);
  if (!ephemeral || !overlap(ports, *ephemeral)) return false;
  static std::atomic<bool> warned{false};
  if (warned.exchange(true)) return false;
  LOG_WARN << "DDS domain " << domain_id << " uses UDP ports " << ports.first << "-" << ports.last
           << ", inside the kernel's ephemeral port range " << ephemeral->first << "-"
           << ephemeral->last
           << " (net.ipv4.ip_local_port_range): another program's socket may take one and "
              "join two domains; use a domain of 0-101";
  return true;
}

}  // namespace binpick::bus
