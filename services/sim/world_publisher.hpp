// sim/World on the bus (DESIGN §2): the simulator's ground truth for the camera's sim backend
// and the evaluation tools. Driven from the server loop after every controller step.
#pragma once

#include <cstdint>

#include "binpick/bus/bus.hpp"
#include "world.hpp"

namespace binpick::sim {

class WorldPublisher {
 public:
  // Publishes the world as it is at once, so that a late joiner of the keep-last topic sees it
  // even if nothing ever moves. `flange_period` (s) spaces samples of a moving flange.
  WorldPublisher(bus::Participant& participant, const SimWorld& world, double flange_period = 0.02);

  // After every step (`now` on the controller's clock): a gripper, grasp or pile change goes out
  // at once; a moving flange at most every flange_period (50 Hz by default, well over the
  // 10 Hz asked for, without a sample per 4 ms step), and its pose at rest follows within it.
  void tick(double now);
  std::uint64_t published() const { return published_; }

 private:
  void publish(double now);

  const SimWorld& world_;
  bus::Publisher<msg::sim::World> publisher_;
  double flange_period_;
  double last_ = 0;
  std::uint64_t version_ = 0;
  std::uint64_t events_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace binpick::sim
