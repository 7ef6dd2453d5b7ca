// Stereo triangulation (paper §4.3): the linear SVD solution of eq. 4-6 on undistorted
// correspondences, then a refinement that minimises the two reprojection errors through the
// full camera models (distortion included), so lens distortion, the paper's weak point, costs
// nothing. Points are in the left camera's frame, metres; pixels are raw image pixels
// (OpenCV conventions of binpick/geometry/camera.hpp) unless a name says "ideal": an ideal
// pixel is K times the undistorted normalised coordinates.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "binpick/geometry/camera.hpp"
#include "binpick/vision/shape_model.hpp"  // VisionError

namespace binpick::vision {

using ProjectionMatrix = Eigen::Matrix<double, 3, 4>;

// K [R | t] of a camera whose pose in the reference frame is `camera_pose`.
ProjectionMatrix projection_matrix(const geometry::CameraModel& camera,
                                   const Eigen::Isometry3d& camera_pose);
// The left and right projection matrices of a rig in the left camera's frame (P_L, P_R).
ProjectionMatrix left_projection_matrix(const geometry::StereoRig& rig);
ProjectionMatrix right_projection_matrix(const geometry::StereoRig& rig);

// Undistorted normalised coordinates (x/z, y/z) of a raw pixel: the inverse of
// geometry::project, solved by Gauss-Newton to 1e-12. Throws VisionError when the model
// cannot be inverted there (outside the region where the distortion is monotonic).
Eigen::Vector2d undistort_normalized(const geometry::CameraModel& camera,
                                     const Eigen::Vector2d& pixel);
// The same as an ideal pixel (K times the normalised coordinates).
Eigen::Vector2d undistort_pixel(const geometry::CameraModel& camera, const Eigen::Vector2d& pixel);

// Paper eq. 4-6: the last right-singular vector of M built from both projection matrices and
// the ideal (undistorted) pixels. Throws VisionError when the point is at infinity.
Eigen::Vector3d triangulate_linear(const ProjectionMatrix& left, const ProjectionMatrix& right,
                                   const Eigen::Vector2d& left_ideal_px,
                                   const Eigen::Vector2d& right_ideal_px);

struct TriangulationOptions {
  bool refine = true;  // false: the linear solution only
  int max_iterations = 20;
};

struct TriangulatedPoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // left camera frame [m]
  double left_residual_px = 0;                         // reprojection error, raw pixels
  double right_residual_px = 0;
  double residual_px = 0;  // RMS of the two
};

// Triangulates one correspondence of raw pixels. Throws VisionError when the point does not
// lie in front of both cameras.
TriangulatedPoint triangulate(const geometry::StereoRig& rig, const Eigen::Vector2d& left_px,
                              const Eigen::Vector2d& right_px,
                              const TriangulationOptions& options = {});
// Point by point; throws VisionError when the lists differ in length.
std::vector<TriangulatedPoint> triangulate(const geometry::StereoRig& rig,
                                           const std::vector<Eigen::Vector2d>& left_px,
                                           const std::vector<Eigen::Vector2d>& right_px,
                                           const TriangulationOptions& options = {});

}  // namespace binpick::vision
