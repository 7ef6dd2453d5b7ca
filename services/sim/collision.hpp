// The on-line collision monitor of binpick-sim (DESIGN §7, the paper's monitor): boxes standing
// for the gripper and the forearm, checked with FCL against the bin and the parts at every
// controller step while the robot moves.
//
// Proxies, in the flange frame (z out of the flange, towards the tool): the forearm is a box
// behind the flange (negative z); the gripper a box in front of it that ends `finger_length`
// before the TCP. The fingers themselves are left out on purpose: they close around the part
// being grasped and would always touch it.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"
#include "world.hpp"

namespace binpick::sim {

struct CollisionConfig {
  Eigen::Vector3d gripper_size{0.06, 0.03, 0.12};  // m, full sizes
  double finger_length = 0.06;                     // m before the TCP, not modelled
  Eigen::Vector3d forearm_size{0.08, 0.08, 0.30};  // m, from the flange backwards
};

class CollisionMonitor {
 public:
  CollisionMonitor(const SimWorld& world, const CollisionConfig& config = {});
  ~CollisionMonitor();

  // What a proxy touches at the world's current flange pose, as a one-line text (e.g.
  // "gripper touches bin wall 2", "forearm touches part 7"); nullopt when nothing does.
  // The held part moves with the gripper and is never a contact.
  std::optional<std::string> contact() const;

 private:
  struct Geometry;
  const SimWorld& world_;
  CollisionConfig config_;
  std::unique_ptr<Geometry> geometry_;
};

}  // namespace binpick::sim
