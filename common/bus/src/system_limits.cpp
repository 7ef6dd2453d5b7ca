#include "system_limits.hpp"

#include <atomic>
#include <fstream>

#include "binpick/log/log.hpp"

namespace binpick::bus::detail {

std::uint32_t kernel_rmem_max() {
  std::ifstream in("/proc/sys/net/core/rmem_max");
  std::uint64_t value = 0;
  if (!(in >> value)) return 0;
  return static_cast<std::uint32_t>(std::min<std::uint64_t>(value, UINT32_MAX));
}

std::uint32_t usable_socket_buffer(std::uint32_t wanted, const std::string& vendor) {
  const auto limit = kernel_rmem_max();
  if (limit == 0 || limit >= wanted) return wanted;
  static std::atomic<bool> warned{false};
  if (!warned.exchange(true)) {
    LOG_WARN << vendor << ": net.core.rmem_max is " << limit << " bytes, below the " << wanted
             << " bytes configured for socket buffers; large frames may stall "
             << "(run 'deploy/cell deps' as root, or sysctl -w net.core.rmem_max=" << wanted << ")";
  }
  return limit;
}

}  // namespace binpick::bus::detail
