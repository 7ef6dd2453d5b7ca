// Process-wide allocator tuning for code that moves large buffers every cycle (DDS frames,
// rendered images).
#pragma once

namespace binpick::process {

// Once per process: keep large blocks on the heap. glibc otherwise maps and unmaps every
// allocation above 128 KiB, and each frame then pays a page fault per 4 KiB of fresh zeroed
// memory (frame latency doubled here; llvmpipe renders took 3x as long).
void keep_large_allocations_warm();

}  // namespace binpick::process
