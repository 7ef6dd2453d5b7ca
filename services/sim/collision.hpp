// The on-line collision monitor of binpick-sim (DESIGN §7, the paper's monitor): boxes standing
// for the gripper and the forearm, checked with FCL against the bin and the parts at every
// controller step while the robot moves.
//
// The proxies and the obstacles are common/collision's (binpick/collision/collision.hpp), which
// the grasp planner checks too: the gripper box ends `finger_length` before the TCP and the
// jaws are left out, because they close around the part being grasped and would always touch it.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "binpick/collision/collision.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"
#include "world.hpp"

namespace binpick::sim {

// The gripper's sizes; its tool_offset is ignored here: the monitor takes the world's
// (WorldConfig::tool_offset), which is where the sim grasps.
using CollisionConfig = collision::GripperModel;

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
  std::unique_ptr<Geometry> geometry_;
};

}  // namespace binpick::sim
