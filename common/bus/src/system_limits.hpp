// Kernel limits that transport tuning depends on.
#pragma once

#include <cstdint>
#include <string>

namespace binpick::bus::detail {

// net.core.rmem_max in bytes, or 0 when it cannot be read.
std::uint32_t kernel_rmem_max();

// The socket buffer size to ask for: `wanted`, or the kernel's maximum with a warning
// (once per process) when that is lower, so that a participant is never refused.
std::uint32_t usable_socket_buffer(std::uint32_t wanted, const std::string& vendor);

}  // namespace binpick::bus::detail
