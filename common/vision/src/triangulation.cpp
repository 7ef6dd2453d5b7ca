#include "binpick/vision/triangulation.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <string>

#include "projection.hpp"

namespace binpick::vision {
namespace {

Eigen::Matrix3d intrinsic_matrix(const geometry::CameraModel& c) {
  Eigen::Matrix3d k;
  k << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
  return k;
}

std::string format_pixel(const Eigen::Vector2d& p) {
  return "(" + std::to_string(p.x()) + ", " + std::to_string(p.y()) + ")";
}

// Stacked reprojection residuals of a point in the left frame, and their Jacobian.
Eigen::Vector4d stereo_residual(const geometry::StereoRig& rig, const Eigen::Vector3d& point,
                                const Eigen::Vector2d& left_px, const Eigen::Vector2d& right_px,
                                Eigen::Matrix<double, 4, 3>* jacobian) {
  const Eigen::Isometry3d left_in_right = rig.right_in_left.inverse();
  Eigen::Matrix<double, 2, 3> jl, jr;
  Eigen::Vector4d r;
  r.head<2>() = detail::project(rig.left, point, jacobian ? &jl : nullptr) - left_px;
  r.tail<2>() =
      detail::project(rig.right, left_in_right * point, jacobian ? &jr : nullptr) - right_px;
  if (jacobian) {
    jacobian->topRows<2>() = jl;
    jacobian->bottomRows<2>() = jr * left_in_right.linear();
  }
  return r;
}

}  // namespace

ProjectionMatrix projection_matrix(const geometry::CameraModel& camera,
                                   const Eigen::Isometry3d& camera_pose) {
  const Eigen::Isometry3d world_to_camera = camera_pose.inverse();
  ProjectionMatrix rt;
  rt.leftCols<3>() = world_to_camera.linear();
  rt.col(3) = world_to_camera.translation();
  return intrinsic_matrix(camera) * rt;
}

ProjectionMatrix left_projection_matrix(const geometry::StereoRig& rig) {
  return projection_matrix(rig.left, Eigen::Isometry3d::Identity());
}

ProjectionMatrix right_projection_matrix(const geometry::StereoRig& rig) {
  return projection_matrix(rig.right, rig.right_in_left);
}

Eigen::Vector2d undistort_normalized(const geometry::CameraModel& camera,
                                     const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d target((pixel.x() - camera.cx) / camera.fx,
                               (pixel.y() - camera.cy) / camera.fy);
  Eigen::Vector2d n = target;
  for (int i = 0; i < 50; ++i) {
    Eigen::Matrix2d j;
    const Eigen::Vector2d r = detail::distort(camera, n, &j) - target;
    if (r.norm() < 1e-13) return n;
    // A non-positive determinant means the model folds over here: no unique inverse.
    if (j.determinant() <= 0) break;
    n -= j.lu().solve(r);
  }
  throw VisionError("undistort: pixel " + format_pixel(pixel) +
                    " lies where the distortion model cannot be inverted");
}

Eigen::Vector2d undistort_pixel(const geometry::CameraModel& camera, const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d n = undistort_normalized(camera, pixel);
  return {camera.fx * n.x() + camera.cx, camera.fy * n.y() + camera.cy};
}

Eigen::Vector3d triangulate_linear(const ProjectionMatrix& left, const ProjectionMatrix& right,
                                   const Eigen::Vector2d& left_ideal_px,
                                   const Eigen::Vector2d& right_ideal_px) {
  Eigen::Matrix4d m;  // eq. 5
  m.row(0) = left.row(0) - left_ideal_px.x() * left.row(2);
  m.row(1) = left.row(1) - left_ideal_px.y() * left.row(2);
  m.row(2) = right.row(0) - right_ideal_px.x() * right.row(2);
  m.row(3) = right.row(1) - right_ideal_px.y() * right.row(2);
  // The rows are in pixels times the matrices' scale; normalising them makes the smallest
  // singular vector that of the geometric problem rather than of the rows' magnitudes.
  for (int i = 0; i < 4; ++i) m.row(i).normalize();
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(m, Eigen::ComputeFullV);
  const Eigen::Vector4d x = svd.matrixV().col(3);  // eq. 6, up to scale
  if (std::abs(x(3)) < 1e-12 * x.head<3>().norm()) {
    throw VisionError("triangulate_linear: left " + format_pixel(left_ideal_px) + " and right " +
                      format_pixel(right_ideal_px) + " meet at infinity (parallel rays)");
  }
  return x.head<3>() / x(3);
}

TriangulatedPoint triangulate(const geometry::StereoRig& rig, const Eigen::Vector2d& left_px,
                              const Eigen::Vector2d& right_px,
                              const TriangulationOptions& options) {
  Eigen::Vector3d x =
      triangulate_linear(left_projection_matrix(rig), right_projection_matrix(rig),
                         undistort_pixel(rig.left, left_px), undistort_pixel(rig.right, right_px));
  const auto in_front = [&](const Eigen::Vector3d& p) {
    return p.z() > 0 && (rig.right_in_left.inverse() * p).z() > 0;
  };
  if (!in_front(x)) {
    throw VisionError("triangulate: left " + format_pixel(left_px) + " and right " +
                      format_pixel(right_px) + " meet behind the cameras");
  }
  Eigen::Vector4d r = stereo_residual(rig, x, left_px, right_px, nullptr);
  if (options.refine) {
    // Gauss-Newton with step halving: 3 unknowns, 4 residuals, started within a fraction
    // of a pixel of the minimum, so it converges in two or three steps.
    for (int it = 0; it < options.max_iterations; ++it) {
      Eigen::Matrix<double, 4, 3> j;
      stereo_residual(rig, x, left_px, right_px, &j);
      const Eigen::Vector3d step = (j.transpose() * j).ldlt().solve(-j.transpose() * r);
      double scale = 1;
      bool improved = false;
      for (int h = 0; h < 8 && !improved; ++h, scale /= 2) {
        const Eigen::Vector3d candidate = x + scale * step;
        const Eigen::Vector4d rc = stereo_residual(rig, candidate, left_px, right_px, nullptr);
        if (in_front(candidate) && rc.squaredNorm() <= r.squaredNorm()) {
          x = candidate;
          r = rc;
          improved = true;
        }
      }
      if (!improved || step.norm() < 1e-12) break;
    }
  }
  TriangulatedPoint out;
  out.position = x;
  out.left_residual_px = r.head<2>().norm();
  out.right_residual_px = r.tail<2>().norm();
  out.residual_px = std::sqrt(r.squaredNorm() / 2);
  return out;
}

std::vector<TriangulatedPoint> triangulate(const geometry::StereoRig& rig,
                                           const std::vector<Eigen::Vector2d>& left_px,
                                           const std::vector<Eigen::Vector2d>& right_px,
                                           const TriangulationOptions& options) {
  if (left_px.size() != right_px.size()) {
    throw VisionError("triangulate: left_px has " + std::to_string(left_px.size()) +
                      " points but right_px has " + std::to_string(right_px.size()));
  }
  std::vector<TriangulatedPoint> out;
  out.reserve(left_px.size());
  for (std::size_t i = 0; i < left_px.size(); ++i) {
    out.push_back(triangulate(rig, left_px[i], right_px[i], options));
  }
  return out;
}

}  // namespace binpick::vision
