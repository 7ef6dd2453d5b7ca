#include <condition_variable>
#include <mutex>

#include "binpick/bus/bus.hpp"

namespace binpick::bus::detail {

struct Signal::State {
  std::mutex mutex;
  std::condition_variable cv;
};

Signal::Signal() : state_(std::make_unique<State>()) {}
Signal::~Signal() = default;

void Signal::notify() {
  { const std::lock_guard lock(state_->mutex); }
  state_->cv.notify_all();
}

bool Signal::wait_until(const std::function<bool()>& ready, std::chrono::nanoseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  std::unique_lock lock(state_->mutex);
  // Re-check periodically too: status changes may not all be signalled by every vendor.
  while (!ready()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return false;
    state_->cv.wait_for(
        lock, std::min<std::chrono::nanoseconds>(deadline - now, std::chrono::milliseconds(20)));
  }
  return true;
}

}  // namespace binpick::bus::detail
