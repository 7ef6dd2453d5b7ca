#include "world_publisher.hpp"

#include <chrono>

#include "binpick/log/log.hpp"

namespace binpick::sim {

WorldPublisher::WorldPublisher(bus::Participant& participant, const SimWorld& world,
                               double flange_period)
    : world_(world),
      publisher_(participant, bus::topics::sim_world),
      flange_period_(flange_period) {
  publish(0);
}

void WorldPublisher::tick(double now) {
  if (world_.events() != events_ ||
      (world_.version() != version_ && now - last_ >= flange_period_)) {
    publish(now);
  }
}

void WorldPublisher::publish(double now) {
  const auto stamp = std::chrono::duration_cast<std::chrono::nanoseconds>(
      std::chrono::system_clock::now().time_since_epoch());
  if (!publisher_.write(world_.message(stamp.count()))) {
    LOG_WARN << "sim/World not written";
  }
  last_ = now;
  version_ = world_.version();
  events_ = world_.events();
  ++published_;
}

}  // namespace binpick::sim
