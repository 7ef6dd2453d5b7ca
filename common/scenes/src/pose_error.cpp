#include "binpick/scenes/pose_error.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace binpick::scenes {

PoseError pose_error(const Eigen::Isometry3d& estimated, const Eigen::Isometry3d& truth,
                     int symmetry) {
  if (symmetry < 0) throw std::invalid_argument("pose_error: symmetry must be >= 0");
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

}  // namespace binpick::scenes
