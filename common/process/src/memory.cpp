#include "binpick/process/memory.hpp"

#include <malloc.h>

#include <mutex>

namespace binpick::process {

void keep_large_allocations_warm() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's upper limit on 64-bit
    mallopt(M_TRIM_THRESHOLD, 256 << 20);
    mallopt(M_TOP_PAD, 16 << 20);
  });
}

}  // namespace binpick::process
