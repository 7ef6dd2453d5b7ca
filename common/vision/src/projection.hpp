// The camera model of binpick/geometry/camera.hpp with its derivatives, for the Gauss-Newton
// refinements of triangulation and object frame (analytic Jacobians: numeric ones would cost
// digits that a 0.01 px refinement needs).
#pragma once

#include <Eigen/Core>

#include "binpick/geometry/camera.hpp"

namespace binpick::vision::detail {

// Distorted normalised coordinates of undistorted ones, and d(distorted)/d(undistorted).
inline Eigen::Vector2d distort(const geometry::CameraModel& c, const Eigen::Vector2d& n,
                               Eigen::Matrix2d* jacobian = nullptr) {
  const auto& d = c.distortion;
  const double x = n.x(), y = n.y(), r2 = x * x + y * y;
  const double radial = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
  if (jacobian) {
    const double dradial = d[0] + 2 * d[1] * r2 + 3 * d[4] * r2 * r2;  // d radial / d r2
    *jacobian << radial + 2 * x * x * dradial + 2 * d[2] * y + 6 * d[3] * x,
        2 * x * y * dradial + 2 * d[2] * x + 2 * d[3] * y,
        2 * x * y * dradial + 2 * d[2] * x + 2 * d[3] * y,
        radial + 2 * y * y * dradial + 6 * d[2] * y + 2 * d[3] * x;
  }
  return {x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x),
          y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y};
}

// geometry::project with d(pixel)/d(point) when `jacobian` is given.
inline Eigen::Vector2d project(const geometry::CameraModel& c, const Eigen::Vector3d& p,
                               Eigen::Matrix<double, 2, 3>* jacobian = nullptr) {
  const double iz = 1 / p.z();
  const Eigen::Vector2d n(p.x() * iz, p.y() * iz);
  Eigen::Matrix2d jd;
  const Eigen::Vector2d nd = distort(c, n, jacobian ? &jd : nullptr);
  if (jacobian) {
    Eigen::Matrix<double, 2, 3> jn;
    jn << iz, 0, -n.x() * iz, 0, iz, -n.y() * iz;
    *jacobian = Eigen::Vector2d(c.fx, c.fy).asDiagonal() * jd * jn;
  }
  return {c.fx * nd.x() + c.cx, c.fy * nd.y() + c.cy};
}

}  // namespace binpick::vision::detail
