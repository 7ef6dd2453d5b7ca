#include "binpick/calib/calibration.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace binpick::calib {
namespace {

std::string board_text(const BoardSpec& b) {
  return std::to_string(b.inner_cols) + "x" + std::to_string(b.inner_rows);
}

void check_board(const BoardSpec& b) {
  // A board with as many rows as columns (or either below 2) has no unique orientation:
  // corner order would flip between views.
  if (b.inner_cols < 2 || b.inner_rows < 2 || b.inner_cols == b.inner_rows || !(b.square_m > 0)) {
    throw std::invalid_argument("chessboard " + board_text(b) + " of " +
                                std::to_string(b.square_m) +
                                " m squares: expected inner corners COLSxROWS, both >= 2 and "
                                "different, and a positive square size");
  }
}

Eigen::Isometry3d pose_from_rt(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) pose.linear()(i, j) = r(i, j);
    pose.translation()(i) = tvec[i];
  }
  return pose;
}

geometry::CameraModel model_from(const cv::Matx33d& k, const cv::Mat& dist, cv::Size size) {
  geometry::CameraModel c;
  c.width = size.width;
  c.height = size.height;
  c.fx = k(0, 0);
  c.fy = k(1, 1);
  c.cx = k(0, 2);
  c.cy = k(1, 2);
  for (int i = 0; i < 5; ++i) {
    c.distortion[static_cast<std::size_t>(i)] =
        i < static_cast<int>(dist.total()) ? dist.at<double>(i) : 0;
  }
  return c;
}

cv::Mat dist_of(const geometry::CameraModel& c) {
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(i) = c.distortion[static_cast<std::size_t>(i)];
  return d;
}

int flags_of(const CalibrationOptions& o) {
  if (o.radial_terms < 1 || o.radial_terms > 3) {
    throw std::invalid_argument("calibration: radial_terms must be 1, 2 or 3, got " +
                                std::to_string(o.radial_terms));
  }
  int flags = 0;
  if (o.radial_terms < 3) flags |= cv::CALIB_FIX_K3;
  if (o.radial_terms < 2) flags |= cv::CALIB_FIX_K2;
  if (!o.tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  return flags;
}

const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-12);

CameraCalibration calibrate_named(const std::vector<std::vector<cv::Point2f>>& corners,
                                  cv::Size size, const BoardSpec& board,
                                  const CalibrationOptions& options, const std::string& image) {
  check_board(board);
  const auto object = board_points(board);
  const std::size_t expected = object.size();
  CameraCalibration result;
  std::vector<std::vector<cv::Point3f>> objects;
  std::vector<std::vector<cv::Point2f>> images;
  std::vector<std::size_t> used;
  for (std::size_t i = 0; i < corners.size(); ++i) {
    if (corners[i].empty()) {
      result.rejected.push_back({i, "board not found in the " + image});
      continue;
    }
    if (corners[i].size() != expected) {
      throw std::invalid_argument("view " + std::to_string(i) + " has " +
                                  std::to_string(corners[i].size()) + " corners, the board " +
                                  board_text(board) + " has " + std::to_string(expected));
    }
    objects.push_back(object);
    images.push_back(corners[i]);
    used.push_back(i);
  }
  if (static_cast<int>(used.size()) < options.min_views) {
    throw CalibrationError("chessboard " + board_text(board) + " found in " +
                           std::to_string(used.size()) + " of " + std::to_string(corners.size()) +
                           " views of the " + image + ": calibration needs at least " +
                           std::to_string(options.min_views));
  }
  cv::Matx33d k = cv::Matx33d::eye();
  cv::Mat dist;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intrinsic, std_extrinsic, per_view;
  result.rms_px = cv::calibrateCamera(objects, images, size, k, dist, rvecs, tvecs, std_intrinsic,
                                      std_extrinsic, per_view, flags_of(options), criteria);
  result.camera = model_from(k, dist, size);
  for (std::size_t v = 0; v < used.size(); ++v) {
    result.views.push_back({used[v], per_view.at<double>(static_cast<int>(v))});
    result.board_in_camera.push_back(pose_from_rt(rvecs[v], tvecs[v]));
  }
  return result;
}

std::vector<std::vector<cv::Point2f>> corners_of(const std::vector<cv::Mat>& images,
                                                 const BoardSpec& board,
                                                 const CornerOptions& options, cv::Size& size,
                                                 const std::string& what) {
  std::vector<std::vector<cv::Point2f>> corners;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& image = images[i];
    if (image.empty() || image.type() != CV_8UC1) {
      throw std::invalid_argument(what + " image " + std::to_string(i) + " is not 8-bit grey");
    }
    if (i == 0) size = image.size();
    if (image.size() != size) {
      throw std::invalid_argument(what + " image " + std::to_string(i) + " is " +
                                  std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                  ", image 0 is " + std::to_string(size.width) + "x" +
                                  std::to_string(size.height));
    }
    auto found = find_corners(image, board, options);
    corners.push_back(found ? std::move(*found) : std::vector<cv::Point2f>{});
  }
  return corners;
}

}  // namespace

std::vector<cv::Point3f> board_points(const BoardSpec& board) {
  std::vector<cv::Point3f> points;
  for (int r = 0; r < board.inner_rows; ++r) {
    for (int c = 0; c < board.inner_cols; ++c) {
      points.emplace_back(static_cast<float>(c * board.square_m),
                          static_cast<float>(r * board.square_m), 0.0f);
    }
  }
  return points;
}

std::optional<std::vector<cv::Point2f>> find_corners(const cv::Mat& grey, const BoardSpec& board,
                                                     const CornerOptions& options) {
  check_board(board);
  std::vector<cv::Point2f> corners;
  const cv::Size pattern(board.inner_cols, board.inner_rows);
  if (!cv::findChessboardCorners(
          grey, pattern, corners,
          cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK)) {
    return std::nullopt;
  }
  // A window reaching past the neighbouring corners pulls the estimate towards them: keep
  // it within 40 % of the smallest corner spacing seen.
  double spacing = 1e9;
  for (int r = 0; r < board.inner_rows; ++r) {
    for (int c = 0; c + 1 < board.inner_cols; ++c) {
      const auto i = static_cast<std::size_t>(r * board.inner_cols + c);
      spacing = std::min(spacing, static_cast<double>(cv::norm(corners[i + 1] - corners[i])));
    }
  }
  const int half =
      std::max(2, std::min(options.subpix_half_window, static_cast<int>(0.4 * spacing)));
  cv::cornerSubPix(grey, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT,
                                    options.subpix_iterations, options.subpix_epsilon_px));
  return corners;
}

CameraCalibration calibrate_camera(const std::vector<std::vector<cv::Point2f>>& corners,
                                   cv::Size image_size, const BoardSpec& board,
                                   const CalibrationOptions& options) {
  return calibrate_named(corners, image_size, board, options, "image");
}

CameraCalibration calibrate_camera(const std::vector<cv::Mat>& images, const BoardSpec& board,
                                   const CalibrationOptions& options) {
  cv::Size size;
  const auto corners = corners_of(images, board, options.corners, size, "camera");
  return calibrate_named(corners, size, board, options, "image");
}

StereoCalibration calibrate_stereo(const std::vector<std::vector<cv::Point2f>>& left_corners,
                                   const std::vector<std::vector<cv::Point2f>>& right_corners,
                                   cv::Size left_size, cv::Size right_size, const BoardSpec& board,
                                   const CalibrationOptions& options) {
  if (left_corners.size() != right_corners.size()) {
    throw std::invalid_argument(std::to_string(left_corners.size()) + " left views but " +
                                std::to_string(right_corners.size()) + " right views");
  }
  StereoCalibration result;
  result.left = calibrate_named(left_corners, left_size, board, options, "left image");
  result.right = calibrate_named(right_corners, right_size, board, options, "right image");

  std::vector<std::vector<cv::Point3f>> objects;
  std::vector<std::vector<cv::Point2f>> left, right;
  std::vector<std::size_t> used;
  const auto object = board_points(board);
  for (std::size_t i = 0; i < left_corners.size(); ++i) {
    const bool l = !left_corners[i].empty(), r = !right_corners[i].empty();
    if (l && r) {
      objects.push_back(object);
      left.push_back(left_corners[i]);
      right.push_back(right_corners[i]);
      used.push_back(i);
    } else {
      result.rejected.push_back({i, !l && !r ? "board not found in either image"
                                    : !l     ? "board not found in the left image"
                                             : "board not found in the right image"});
    }
  }
  if (static_cast<int>(used.size()) < options.min_views) {
    throw CalibrationError(
        "chessboard " + board_text(board) + " found in both images of " +
        std::to_string(used.size()) + " of " + std::to_string(left_corners.size()) +
        " pairs: stereo calibration needs at least " + std::to_string(options.min_views));
  }
  cv::Matx33d kl = camera_matrix(result.left.camera), kr = camera_matrix(result.right.camera);
  cv::Mat dl = dist_of(result.left.camera), dr = dist_of(result.right.camera);
  cv::Mat r, t, e, f, per_view;
  result.rms_px =
      cv::stereoCalibrate(objects, left, right, kl, dl, kr, dr, left_size, r, t, e, f, per_view,
                          (options.refine_intrinsics_in_stereo ? cv::CALIB_USE_INTRINSIC_GUESS
                                                               : cv::CALIB_FIX_INTRINSIC) |
                              flags_of(options),
                          criteria);
  result.rig.left = model_from(kl, dl, left_size);
  result.rig.right = model_from(kr, dr, right_size);
  // stereoCalibrate's (R, T) maps left-camera points into the right camera's frame.
  cv::Vec3d rvec;
  cv::Rodrigues(r, rvec);
  const Eigen::Isometry3d left_in_right = pose_from_rt(rvec, cv::Vec3d(t));
  result.rig.right_in_left = left_in_right.inverse();
  result.projection_left = projection_matrix(result.rig.left, Eigen::Isometry3d::Identity());
  result.projection_right = projection_matrix(result.rig.right, result.rig.right_in_left);
  for (std::size_t v = 0; v < used.size(); ++v) {
    const double el = per_view.at<double>(static_cast<int>(v), 0);
    const double er = per_view.at<double>(static_cast<int>(v), 1);
    result.pairs.push_back({used[v], std::sqrt((el * el + er * er) / 2)});
  }
  return result;
}

StereoCalibration calibrate_stereo(const std::vector<cv::Mat>& left,
                                   const std::vector<cv::Mat>& right, const BoardSpec& board,
                                   const CalibrationOptions& options) {
  cv::Size left_size, right_size;
  const auto lc = corners_of(left, board, options.corners, left_size, "left");
  const auto rc = corners_of(right, board, options.corners, right_size, "right");
  return calibrate_stereo(lc, rc, left_size, right_size, board, options);
}

cv::Matx33d camera_matrix(const geometry::CameraModel& c) {
  return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
}

cv::Matx34d projection_matrix(const geometry::CameraModel& camera,
                              const Eigen::Isometry3d& camera_in_reference) {
  const Eigen::Isometry3d reference_in_camera = camera_in_reference.inverse();
  cv::Matx34d rt;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) rt(i, j) = reference_in_camera.linear()(i, j);
    rt(i, 3) = reference_in_camera.translation()(i);
  }
  return camera_matrix(camera) * rt;
}

DltCalibration calibrate_dlt(const std::vector<Eigen::Vector3d>& points,
                             const std::vector<cv::Point2d>& pixels, cv::Size image_size) {
  const std::size_t n = points.size();
  if (n != pixels.size()) {
    throw std::invalid_argument("DLT: " + std::to_string(n) + " points but " +
                                std::to_string(pixels.size()) + " pixels");
  }
  if (n < 6) {
    throw CalibrationError("DLT: " + std::to_string(n) +
                           " taught points; a projection matrix needs at least 6");
  }
  // Hartley's normalisation: centroid at the origin, mean distance sqrt(3) (sqrt(2) in the
  // image), or the equations' scales differ by 1e6 and the SVD loses the small ones.
  Eigen::Vector3d mean3 = Eigen::Vector3d::Zero();
  Eigen::Vector2d mean2 = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mean3 += points[i];
    mean2 += Eigen::Vector2d(pixels[i].x, pixels[i].y);
  }
  mean3 /= static_cast<double>(n);
  mean2 /= static_cast<double>(n);
  Eigen::MatrixXd centred(n, 3);
  double d3 = 0, d2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    centred.row(r) = (points[i] - mean3).transpose();
    d3 += centred.row(r).norm();
    d2 += (Eigen::Vector2d(pixels[i].x, pixels[i].y) - mean2).norm();
  }
  const Eigen::Vector3d spread = Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
  if (spread(2) < 1e-3 * spread(0)) {
    throw CalibrationError(
        "DLT: the taught points lie in one plane (or on a line): a projection "
        "matrix needs points at several depths of the jig");
  }
  const double s3 = std::sqrt(3.0) * static_cast<double>(n) / d3;
  const double s2 = std::sqrt(2.0) * static_cast<double>(n) / d2;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * static_cast<Eigen::Index>(n), 12);
  for (std::size_t i = 0; i < n; ++i) {
    const auto r = 2 * static_cast<Eigen::Index>(i);
    Eigen::Vector4d x;
    x << (points[i] - mean3) * s3, 1;
    const double u = (pixels[i].x - mean2.x()) * s2, v = (pixels[i].y - mean2.y()) * s2;
    a.block<1, 4>(r, 0) = x.transpose();
    a.block<1, 4>(r, 8) = -u * x.transpose();
    a.block<1, 4>(r + 1, 4) = x.transpose();
    a.block<1, 4>(r + 1, 8) = -v * x.transpose();
  }
  const Eigen::VectorXd p =
      Eigen::JacobiSVD<Eigen::MatrixXd>(a, Eigen::ComputeFullV).matrixV().col(11);
  Eigen::Matrix<double, 3, 4> pn;
  pn << p.segment<4>(0).transpose(), p.segment<4>(4).transpose(), p.segment<4>(8).transpose();
  Eigen::Matrix3d t2 = Eigen::Matrix3d::Identity();  // pixel normalisation, inverted
  t2(0, 0) = t2(1, 1) = 1 / s2;
  t2.block<2, 1>(0, 2) = mean2;
  Eigen::Matrix4d t3 = Eigen::Matrix4d::Identity();  // point normalisation
  t3.block<3, 3>(0, 0) *= s3;
  t3.block<3, 1>(0, 3) = -s3 * mean3;
  Eigen::Matrix<double, 3, 4> pm = t2 * pn * t3;
  pm /= pm.block<1, 3>(2, 0).norm();
  // The sign that puts the points in front of the camera.
  if (pm.row(2).dot(mean3.homogeneous()) < 0) pm = -pm;

  DltCalibration result;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 4; ++j) result.projection(i, j) = pm(i, j);
  }
  double sum2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d q = pm * points[i].homogeneous();
    sum2 += (q.hnormalized() - Eigen::Vector2d(pixels[i].x, pixels[i].y)).squaredNorm();
  }
  result.rms_px = std::sqrt(sum2 / static_cast<double>(n));

  // M = K R by RQ decomposition, signs fixed so that K has a positive diagonal.
  cv::Matx33d m, k, r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m(i, j) = pm(i, j);
  }
  cv::RQDecomp3x3(m, k, r);
  cv::Matx33d signs = cv::Matx33d::eye();
  for (int i = 0; i < 3; ++i) signs(i, i) = k(i, i) < 0 ? -1 : 1;
  k = k * signs;
  r = signs * r;
  Eigen::Matrix3d ke, re;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      ke(i, j) = k(i, j);
      re(i, j) = r(i, j);
    }
  }
  if (re.determinant() < 0) {
    throw CalibrationError(
        "DLT: the projection matrix is a reflection: the pixels do not "
        "match the points (mirrored or out of order?)");
  }
  Eigen::Isometry3d reference_in_camera = Eigen::Isometry3d::Identity();
  reference_in_camera.linear() = re;
  reference_in_camera.translation() = ke.inverse() * pm.col(3);
  ke /= ke(2, 2);
  result.camera.width = image_size.width;
  result.camera.height = image_size.height;
  result.camera.fx = ke(0, 0);
  result.camera.fy = ke(1, 1);
  result.camera.cx = ke(0, 2);
  result.camera.cy = ke(1, 2);
  result.camera_in_reference = reference_in_camera.inverse();
  return result;
}

}  // namespace binpick::calib
