// Hand-eye calibration of a camera on the robot flange (eye in hand): the camera's pose in
// the flange frame X = eHc, from stations where the robot reported its flange pose bHe and
// the camera saw a fixed target (cHo). Poses map child to parent coordinates, in metres.
//
// Closed form AX = XB by one of OpenCV's methods, a check that the stations' rotations can
// determine X at all, then Levenberg-Marquardt on the corners' reprojection error over X, the
// target's pose in the base and small corrections of the reported flange poses (a robot is
// not exact). Also the paper's single-jig formula (eq. 7).
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "binpick/calib/calibration.hpp"

namespace binpick::calib {

// OpenCV 4.6's closed forms. Park and Horaud were far better here than Tsai (outliers) and
// Daniilidis (fails on noisy stations); Andreff is linear and less accurate.
enum class HandEyeMethod { park, horaud, tsai, andreff, daniilidis };

std::string_view method_name(HandEyeMethod method);
std::optional<HandEyeMethod> parse_method(std::string_view name);

struct HandEyeStation {
  Eigen::Isometry3d flange_in_base = Eigen::Isometry3d::Identity();  // bHe, from the robot
  std::vector<cv::Point2f> corners;  // the target's corners in this station's image
};

struct HandEyeOptions {
  HandEyeMethod method = HandEyeMethod::park;
  // AX = XB needs two relative motions with rotations about different axes: the largest
  // relative rotation must reach `min_rotation_deg`, and among relative rotations of at
  // least that size two axes must be `min_axis_angle_deg` apart.
  double min_rotation_deg = 5;
  double min_axis_angle_deg = 10;
  bool refine = true;  // reprojection-error refinement after the closed form
  int max_iterations = 100;
  // How far the refinement may correct each reported flange pose (one standard deviation);
  // 0: the stations' disagreement after the closed form (residual_mm, residual_deg).
  double flange_sigma_mm = 0;
  double flange_sigma_deg = 0;
};

struct HandEyeCalibration {
  Eigen::Isometry3d camera_in_flange = Eigen::Isometry3d::Identity();  // eHc (X)
  Eigen::Isometry3d target_in_base = Eigen::Isometry3d::Identity();    // bHo
  Eigen::Isometry3d closed_form = Eigen::Isometry3d::Identity();       // X before refinement
  // How well the stations agree: RMS over stations of the distance and angle between the
  // target's pose seen through each station (bHe eHc cHo) and target_in_base.
  double residual_mm = 0;
  double residual_deg = 0;
  // Of all corners through bHo, X and the flange poses as reported.
  double reprojection_rms_px = 0;
  double closed_form_reprojection_rms_px = 0;  // the same before refinement
  double flange_sigma_mm = 0;                  // the flange pose uncertainty the refinement used
  double flange_sigma_deg = 0;
  int stations_used = 0;
};

// Stations with fewer than all corners of `board` are an error (find them first with
// find_corners and leave out the stations where it failed). Throws CalibrationError for
// fewer than 3 stations or rotations too alike.
HandEyeCalibration calibrate_hand_eye(const std::vector<HandEyeStation>& stations,
                                      const geometry::CameraModel& camera, const BoardSpec& board,
                                      const HandEyeOptions& options = {});

// The closed form alone, from poses: flange in base and target in camera per station.
Eigen::Isometry3d solve_ax_xb(const std::vector<Eigen::Isometry3d>& flange_in_base,
                              const std::vector<Eigen::Isometry3d>& target_in_camera,
                              const HandEyeOptions& options = {});

// Throws CalibrationError when the relative rotations of the flange poses cannot determine
// the hand-eye transform (see HandEyeOptions), saying what was measured.
void check_rotation_diversity(const std::vector<Eigen::Isometry3d>& flange_in_base,
                              const HandEyeOptions& options = {});

// The paper's eq. 7, from one station and a jig whose pose in the base was taught with the
// robot: eHc = bHe^-1 * bHw * cHw^-1.
Eigen::Isometry3d hand_eye_from_jig(const Eigen::Isometry3d& flange_in_base,
                                    const Eigen::Isometry3d& jig_in_base,
                                    const Eigen::Isometry3d& jig_in_camera);

// The board's pose in the camera from its corners (solvePnP, iterative, distortion included).
Eigen::Isometry3d board_pose(const std::vector<cv::Point2f>& corners,
                             const geometry::CameraModel& camera, const BoardSpec& board);

// A pose from a translation and a rotation vector (theta-u, as cv::Rodrigues), and back.
Eigen::Isometry3d pose_from_rotation_vector(const Eigen::Vector3d& t_m,
                                            const Eigen::Vector3d& rvec_rad);
Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& rotation);

}  // namespace binpick::calib
