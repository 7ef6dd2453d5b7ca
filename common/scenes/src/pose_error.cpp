#include "binpick/scenes/pose_error.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace binpick::scenes {

namespace {

PoseError error_to(const Eigen::Isometry3d& estimated, const Eigen::Isometry3d& truth,
                   int symmetry) {
  PoseError e;
  e.position = (estimated.translation() - truth.translation()).norm();
  const Eigen::Vector3d z_est = estimated.linear().col(2);
  const Eigen::Vector3d z_true = truth.linear().col(2);
  if (symmetry == 0) {
    e.angle = std::acos(std::clamp(z_est.dot(z_true), -1.0, 1.0));
    return e;
  }
  e.angle = M_PI;
  for (int k = 0; k < symmetry; ++k) {
    const Eigen::Matrix3d turned =
        truth.linear() * Eigen::AngleAxisd(2 * M_PI * k / symmetry, Eigen::Vector3d::UnitZ());
    e.angle = std::min(e.angle, Eigen::AngleAxisd(turned.transpose() * estimated.linear()).angle());
  }
  return e;
}

}  // namespace

PoseError pose_error(const Eigen::Isometry3d& estimated, const Eigen::Isometry3d& truth,
                     int symmetry, const std::optional<Eigen::Isometry3d>& turned_over) {
  if (symmetry < 0) throw std::invalid_argument("pose_error: symmetry must be >= 0");
  const PoseError e = error_to(estimated, truth, symmetry);
  if (!turned_over) return e;
  const PoseError t = error_to(estimated, truth * *turned_over, symmetry);
  return t.angle < e.angle ? t : e;
}

}  // namespace binpick::scenes
