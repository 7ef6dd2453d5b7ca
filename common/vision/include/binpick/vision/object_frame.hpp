// The object frame (paper §4.5, eq. 9-11): from features seen in both stereo images to the
// part's 6-DOF pose in the robot base frame and its 6-DOF offset from the registered
// reference pose. Three ways to the frame, each better than the one before:
//   - the paper's: X along F1F2, Y in the features' plane, Z = X × Y, from three features;
//   - a least-squares fit (Umeyama) of the part model's feature positions, 3 or more;
//   - a joint refinement of the 6-DOF pose on the stereo reprojection errors of all
//     features (triangulation noise is anisotropic, 3-4x larger in depth; the images are
//     where the noise is isotropic).
// Feature sets whose pairwise distances disagree with the part model are rejected (paper
// Fig. 22: a neighbour part's feature swapped in); with more than three features seen, the
// largest consistent subset is used. Metres and radians, poses as in geometry/pose.hpp.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "binpick/geometry/camera.hpp"
#include "binpick/vision/triangulation.hpp"

namespace binpick::vision {

// A feature of the part model (sim::Feature without the sim): where it is in the part frame.
struct PartFeature {
  std::string id;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // part frame [m]
};

// A feature found in both images (raw pixels; circle centres perspective-corrected).
struct FeatureObservation {
  std::string id;
  Eigen::Vector2d left_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d right_px = Eigen::Vector2d::Zero();
};

// Paper eq. 9-11: the frame of three features, origin at F1, X along F1F2, Y in the plane
// towards F3, Z = X × Y. Throws VisionError when the three are collinear (or coincide).
Eigen::Isometry3d three_feature_frame(const Eigen::Vector3d& f1, const Eigen::Vector3d& f2,
                                      const Eigen::Vector3d& f3);

// The rigid transform T minimising sum |T model_i - measured_i|² (Umeyama 1991, no scale).
// Throws VisionError for fewer than 3 pairs, lists of different lengths, or collinear
// model positions.
Eigen::Isometry3d fit_model_pose(const std::vector<Eigen::Vector3d>& model,
                                 const std::vector<Eigen::Vector3d>& measured);

// Paper eq. 11 decomposed: the current pose relative to the reference, as tx, ty, tz and
// rx, ry, rz (R = Rz Ry Rx about fixed axes, geometry::rpy_from_rotation).
struct SixDofOffset {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // tx, ty, tz [m]
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();          // rx, ry, rz [rad]
};
SixDofOffset six_dof_offset(const Eigen::Isometry3d& reference_in_base,
                            const Eigen::Isometry3d& current_in_base);

// Paper eq. 13: the robot motion from the reference station to the current one that the
// camera sees, from the object's pose in the flange frame at each (compare with eq. 12).
Eigen::Isometry3d estimated_flange_motion(const Eigen::Isometry3d& object_in_reference_flange,
                                          const Eigen::Isometry3d& object_in_current_flange);

enum class FrameMethod {
  paper_three_features,  // eq. 9-11 on the three used features spanning the largest triangle
  least_squares,         // Umeyama on all used features
  stereo_refined,        // least squares, then the joint stereo reprojection refinement
};

struct ObjectFrameOptions {
  FrameMethod method = FrameMethod::stereo_refined;
  // Largest disagreement of a measured pairwise distance with the part model. Noise at the
  // fine-search distance (0.1 px) gives ~0.3 mm; a neighbour's feature is off by centimetres.
  double distance_tolerance = 2e-3;  // [m]
  // Features whose triangulation residual exceeds this are mismatched between the images.
  double max_triangulation_residual_px = 2;
  // A feature whose stereo reprojection error at the pose exceeds this is left out (the
  // worst first, while more than 3 remain): right ones miss by tenths of a pixel.
  double max_feature_reprojection_px = 1.0;
  // Three features closer to a line than this leave the rotation about it undetermined.
  double min_offset_from_line = 5e-3;  // [m]
  int max_iterations = 30;             // of the stereo refinement
};

enum class PoseStatus { ok, too_few_features, collinear_features, distances_disagree };

struct DroppedFeature {
  std::string id;
  std::string reason;
};

struct ObjectPose {
  PoseStatus status = PoseStatus::ok;
  std::string reason;                                           // why not ok
  Eigen::Isometry3d in_camera = Eigen::Isometry3d::Identity();  // part in the left camera
  Eigen::Isometry3d in_base = Eigen::Isometry3d::Identity();    // flange × hand-eye × in_camera
  SixDofOffset offset;                                          // from the reference pose
  std::vector<std::string> features_used;                       // in the order seen
  std::vector<DroppedFeature> dropped;
  // Per used feature: stereo reprojection error of the model feature at the final pose
  // (RMS of left and right, raw pixels), and its distance from its triangulated position.
  std::vector<double> reprojection_residual_px;
  std::vector<double> fit_residual;  // [m]
  double rms_reprojection_px = 0;
  double max_distance_error = 0;  // worst pairwise-distance disagreement of the used set [m]
};

// Estimates the part's pose from features seen in both images of `rig` with the flange at
// `flange_in_base`; `reference_in_base` is the registered reference pose (eq. 9) the offset
// is taken from. Problems of the data (too few, collinear or inconsistent features) are a
// status with a reason; a part model with fewer than 3 features or repeated ids, or more
// than 16 observations, throws VisionError.
ObjectPose estimate_object_pose(const std::vector<PartFeature>& part_features,
                                const std::vector<FeatureObservation>& observations,
                                const geometry::StereoRig& rig,
                                const Eigen::Isometry3d& flange_in_base,
                                const Eigen::Isometry3d& reference_in_base,
                                const ObjectFrameOptions& options = {});

}  // namespace binpick::vision
