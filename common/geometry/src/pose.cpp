#include "binpick/geometry/pose.hpp"

#include <cmath>

namespace binpick::geometry {

Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy_rad) {
  return (Eigen::AngleAxisd(rpy_rad.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy_rad.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy_rad.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& r) {
  // R = Rz Ry Rx: r20 = -sin(ry), |(r00, r10)| = cos(ry); atan2 stays exact near +-pi/2
  // where asin loses half the digits.
  const double ry = std::atan2(-r(2, 0), std::hypot(r(0, 0), r(1, 0)));
  if (std::abs(r(2, 0)) > 1 - 1e-12) {  // gimbal lock: only rz - rx (or rz + rx) is defined
    return {0.0, ry, std::atan2(-r(0, 1), r(1, 1))};
  }
  return {std::atan2(r(2, 1), r(2, 2)), ry, std::atan2(r(1, 0), r(0, 0))};
}

Eigen::Isometry3d pose_from_xyz_rpy(const Eigen::Vector3d& position_m,
                                    const Eigen::Vector3d& rpy_rad) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = rotation_from_rpy(rpy_rad);
  pose.translation() = position_m;
  return pose;
}

msg::Pose to_msg(const Eigen::Isometry3d& pose) {
  Eigen::Quaterniond q(pose.rotation());
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const auto& t = pose.translation();
  return {{t.x(), t.y(), t.z()}, {q.x(), q.y(), q.z(), q.w()}};
}

Eigen::Isometry3d from_msg(const msg::Pose& pose) {
  const auto& o = pose.orientation;
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = Eigen::Quaterniond(o.w, o.x, o.y, o.z).normalized().toRotationMatrix();
  out.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return out;
}

}  // namespace binpick::geometry
