// Camera models in OpenCV's conventions: camera x right, y down, z forward; pixel (0, 0) is
// the centre of the top-left pixel; distortion (k1, k2, p1, p2, k3) as in cv::projectPoints.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>

namespace binpick::geometry {

struct CameraModel {
  int width = 640;
  int height = 480;
  double fx = 1622, fy = 1622;
  double cx = 319.5, cy = 239.5;
  std::array<double, 5> distortion{};  // k1, k2, p1, p2, k3
};

// A stereo camera on the robot flange: two cameras, the right one's pose in the left
// camera's frame, and the left camera's pose in the flange frame (the hand-eye transform).
struct StereoRig {
  CameraModel left;
  CameraModel right;
  Eigen::Isometry3d right_in_left = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d left_in_flange = Eigen::Isometry3d::Identity();
};

// How far a real rig is from its nominal description (one standard deviation each).
struct RigPerturbation {
  double focal_px = 3;
  double principal_px = 2;
  double distortion_k1 = 0.005;
  double extrinsic_rad = 0.2 * 3.14159265358979 / 180;
  double extrinsic_m = 0.001;
};

// The "true" rig of a simulated cell: `nominal` perturbed by a seeded, repeatable draw, so
// that the cell must calibrate it rather than copy the nominal values.
StereoRig perturbed_rig(const StereoRig& nominal, const RigPerturbation& amount,
                        std::uint64_t seed);

// Projects a point given in the camera frame (z > 0) through the model, distortion included.
Eigen::Vector2d project(const CameraModel& camera, const Eigen::Vector3d& point_in_camera);

}  // namespace binpick::geometry
