// Rigid transforms in the paper's and the IDL's conventions. A pose is the pose of a child
// frame in a parent frame (maps child coordinates to parent coordinates). Rotations from
// roll-pitch-yaw are R = Rz(rz) * Ry(ry) * Rx(rx): about the fixed X, then Y, then Z axis
// (the 6-DOF offset of idl/binpick.idl).
#pragma once

#include <Eigen/Geometry>

#include "binpick/msg/types.hpp"

namespace binpick::geometry {

Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy_rad);
// The inverse of rotation_from_rpy, with ry in [-pi/2, pi/2].
Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& rotation);

Eigen::Isometry3d pose_from_xyz_rpy(const Eigen::Vector3d& position_m,
                                    const Eigen::Vector3d& rpy_rad);

// To and from the wire (unit quaternion with w >= 0).
msg::Pose to_msg(const Eigen::Isometry3d& pose);
Eigen::Isometry3d from_msg(const msg::Pose& pose);

}  // namespace binpick::geometry
