// Camera calibration from chessboard views, in the style of OpenCV's calib3d: small free
// functions over plain types. Cameras are geometry::CameraModel and geometry::StereoRig
// (OpenCV's conventions: distortion k1, k2, p1, p2, k3); lengths in metres.
//
// Views where the board is not found are skipped and reported with a reason, never an
// error; an error (CalibrationError) is when too few views are left to calibrate.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "binpick/geometry/camera.hpp"

namespace binpick::calib {

// A calibration that cannot be done with the data given (no board found, too few views or
// stations, degenerate motions); the message is one line saying what and why.
class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A chessboard target: `inner_cols` x `inner_rows` inner corners, squares of `square_m`.
struct BoardSpec {
  int inner_cols = 9;
  int inner_rows = 6;
  double square_m = 0.02;
};

// The inner corners in the board frame (z = 0), row by row: cv::findChessboardCorners order.
std::vector<cv::Point3f> board_points(const BoardSpec& board);

struct CornerOptions {
  // Half size of cv::cornerSubPix's search window; a square must be wider than the window.
  int subpix_half_window = 5;
  int subpix_iterations = 100;
  double subpix_epsilon_px = 1e-4;
};

// The board's inner corners in an 8-bit grey image, refined to sub-pixel; nullopt when the
// whole board is not found.
std::optional<std::vector<cv::Point2f>> find_corners(const cv::Mat& grey, const BoardSpec& board,
                                                     const CornerOptions& options = {});

struct CalibrationOptions {
  // Radial terms fitted (1: k1; 2: k1, k2; 3: k1, k2, k3) and whether p1, p2 are. The cell's
  // 12 mm lenses see +-11 deg: there k2 and p1, p2 trade off against focal length and
  // principal point (fitted, they moved the principal point by 6 px on rendered views of a
  // k1-only lens), so k1 alone is the default; wide-angle lenses want more.
  int radial_terms = 1;
  bool tangential = false;
  int min_views = 3;
  // Stereo: intrinsics as each camera's mono calibration found them (from all its views),
  // or refined again with the extrinsics on the pairs alone. Pairs lie in the cameras'
  // common field, one side of each image: refined there, the rendered test's principal
  // points moved by up to 6 px from the truth.
  bool refine_intrinsics_in_stereo = false;
  CornerOptions corners;
};

struct ViewError {
  std::size_t index = 0;  // of the view (or pair) in the input
  double rms_px = 0;      // reprojection RMS of its corners (both images for a pair)
};

struct RejectedView {
  std::size_t index = 0;
  std::string reason;  // e.g. "board not found in the left image"
};

struct CameraCalibration {
  geometry::CameraModel camera;
  double rms_px = 0;  // over all corners of the views used
  std::vector<ViewError> views;
  std::vector<Eigen::Isometry3d> board_in_camera;  // one per entry of `views`
  std::vector<RejectedView> rejected;
};

// Mono calibration from the corners of each view (an empty vector: board not found there).
CameraCalibration calibrate_camera(const std::vector<std::vector<cv::Point2f>>& corners,
                                   cv::Size image_size, const BoardSpec& board,
                                   const CalibrationOptions& options = {});
// The same from grey images (all of one size), finding the corners first.
CameraCalibration calibrate_camera(const std::vector<cv::Mat>& images, const BoardSpec& board,
                                   const CalibrationOptions& options = {});

struct StereoCalibration {
  // left, right and right_in_left; left_in_flange stays identity (that is the hand-eye's).
  geometry::StereoRig rig;
  // P = K [R | t] of each camera in the left camera's frame, for undistorted pixels and
  // points in metres: what the paper's triangulation (eq. 2-6) takes.
  cv::Matx34d projection_left;
  cv::Matx34d projection_right;
  double rms_px = 0;             // stereo reprojection RMS over both images of the pairs used
  std::vector<ViewError> pairs;  // per pair used
  std::vector<RejectedView> rejected;
  // Mono calibrations: each camera also learns from pairs where only it saw the whole board.
  CameraCalibration left;
  CameraCalibration right;
};

// Stereo calibration from image pairs (left[i], right[i]): both cameras' intrinsics from all
// their views, then intrinsics and extrinsics refined together on the pairs where both see
// the board.
StereoCalibration calibrate_stereo(const std::vector<std::vector<cv::Point2f>>& left_corners,
                                   const std::vector<std::vector<cv::Point2f>>& right_corners,
                                   cv::Size left_size, cv::Size right_size, const BoardSpec& board,
                                   const CalibrationOptions& options = {});
StereoCalibration calibrate_stereo(const std::vector<cv::Mat>& left,
                                   const std::vector<cv::Mat>& right, const BoardSpec& board,
                                   const CalibrationOptions& options = {});

// K [R | t] of a camera whose pose in the reference frame is `camera_in_reference`.
cv::Matx34d projection_matrix(const geometry::CameraModel& camera,
                              const Eigen::Isometry3d& camera_in_reference);

// The paper's calibration (§4.2, eq. 1): P by the normalised direct linear transform from
// 3D points taught with the robot (any frame, e.g. the robot base, in metres) and their
// pixels; at least 6 points, not all in one plane. The DLT models no lens distortion.
struct DltCalibration {
  cv::Matx34d projection;  // scaled so that the last row's rotation part has unit norm
  double rms_px = 0;       // reprojection RMS of the points
  // P decomposed: intrinsics (no distortion) and the camera's pose in the points' frame.
  geometry::CameraModel camera;
  Eigen::Isometry3d camera_in_reference = Eigen::Isometry3d::Identity();
};
DltCalibration calibrate_dlt(const std::vector<Eigen::Vector3d>& points,
                             const std::vector<cv::Point2d>& pixels, cv::Size image_size);

cv::Matx33d camera_matrix(const geometry::CameraModel& camera);

}  // namespace binpick::calib
