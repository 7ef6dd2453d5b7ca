// The UDP ports a DDS domain takes (the RTPS standard's port mapping, which both vendors use
// unchanged), and the check that they stay out of the kernel's ephemeral port range.
#pragma once

#include <cstdint>
#include <optional>

namespace binpick::bus {

struct PortRange {
  int first = 0;
  int last = 0;
};

// 7400 + 250 d (discovery multicast) up to the user unicast port of participant
// `max_participants` - 1 (7400 + 250 d + 11 + 2 i).
PortRange domain_ports(int domain_id, std::uint32_t max_participants);

// net.ipv4.ip_local_port_range: where the kernel binds sockets that ask for no port (every
// vendor's send sockets); nullopt when it cannot be read.
std::optional<PortRange> ephemeral_ports();

bool overlap(PortRange a, PortRange b);

// A domain whose ports lie in the ephemeral range can lose one to any process's send socket,
// and two domains then cross. Warns once per process; true when it warned.
bool warn_if_ports_ephemeral(int domain_id, std::uint32_t max_participants);

}  // namespace binpick::bus
