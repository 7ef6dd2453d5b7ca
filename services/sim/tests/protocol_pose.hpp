// A pose as the robot protocol carries it (position, then the quaternion x y z w), for the
// sim's tests that command the controller.
#pragma once

#include <Eigen/Geometry>

#include "binpick/protocol/messages.hpp"

namespace binpick::sim::testing {

inline protocol::Pose to_pose(const Eigen::Isometry3d& pose) {
  const Eigen::Quaterniond q(pose.linear());
  const Eigen::Vector3d t = pose.translation();
  return {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()};
}

}  // namespace binpick::sim::testing
