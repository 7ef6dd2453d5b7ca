#include "binpick/calib/hand_eye.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <sstream>

namespace binpick::calib {
namespace {

constexpr double deg = M_PI / 180;

constexpr std::array<std::pair<HandEyeMethod, std::string_view>, 5> methods{{
    {HandEyeMethod::park, "park"},
    {HandEyeMethod::horaud, "horaud"},
    {HandEyeMethod::tsai, "tsai"},
    {HandEyeMethod::andreff, "andreff"},
    {HandEyeMethod::daniilidis, "daniilidis"},
}};

cv::HandEyeCalibrationMethod cv_method(HandEyeMethod m) {
  switch (m) {
    case HandEyeMethod::park:
      return cv::CALIB_HAND_EYE_PARK;
    case HandEyeMethod::horaud:
      return cv::CALIB_HAND_EYE_HORAUD;
    case HandEyeMethod::tsai:
      return cv::CALIB_HAND_EYE_TSAI;
    case HandEyeMethod::andreff:
      return cv::CALIB_HAND_EYE_ANDREFF;
    case HandEyeMethod::daniilidis:
      return cv::CALIB_HAND_EYE_DANIILIDIS;
  }
  return cv::CALIB_HAND_EYE_PARK;
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

void require_stations(std::size_t n) {
  if (n < 3) {
    throw CalibrationError("hand-eye: " + std::to_string(n) +
                           " stations; AX = XB needs at least 3 (two relative motions)");
  }
}

double angle_of(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle(); }

// The rotation closest to the mean of `rotations` (chordal L2 mean).
Eigen::Matrix3d mean_rotation(const std::vector<Eigen::Matrix3d>& rotations) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const auto& r : rotations) sum += r;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

// The refinement's unknowns: X, bHo and a correction of every station's flange pose, each a
// local increment (rotation vector, translation) on its start value.
struct Unknowns {
  Eigen::Isometry3d x;
  Eigen::Isometry3d o;
  std::vector<Eigen::Isometry3d> flange;
};

Eigen::Isometry3d increment(const Eigen::VectorXd& d, Eigen::Index at) {
  return pose_from_rotation_vector(d.segment<3>(at + 3), d.segment<3>(at));
}

Unknowns moved(const Unknowns& u, const Eigen::VectorXd& d) {
  Unknowns m{u.x * increment(d, 0), u.o * increment(d, 6), u.flange};
  for (std::size_t s = 0; s < m.flange.size(); ++s) {
    m.flange[s] = m.flange[s] * increment(d, 12 + 6 * static_cast<Eigen::Index>(s));
  }
  return m;
}

// Reprojection error of every corner plus the flange corrections, each over its standard
// deviation. A robot's reported pose is not exact: taken as exact, a few millimetres of pose
// error (the ViSP stations have ~5 mm) would be absorbed by tilting X by degrees, since the
// pixels are far more sensitive to the target's position than to the rotation that
// reconciles it. With the corrections, X and bHo are where the stations need the least
// correction for what the camera saw.
struct Problem {
  const std::vector<HandEyeStation>& stations;
  const std::vector<Eigen::Isometry3d>& measured_flange;
  const geometry::CameraModel& camera;
  std::vector<Eigen::Vector3d> object;
  double sigma_px = 1;
  double sigma_m = 1;
  double sigma_rad = 1;

  Eigen::Index corner_rows() const {
    return static_cast<Eigen::Index>(2 * stations.size() * object.size());
  }

  Eigen::VectorXd residuals(const Unknowns& u) const {
    const Eigen::Isometry3d x_inv = u.x.inverse();
    Eigen::VectorXd r(corner_rows() + 6 * static_cast<Eigen::Index>(stations.size()));
    Eigen::Index k = 0;
    for (std::size_t s = 0; s < stations.size(); ++s) {
      const Eigen::Isometry3d target_in_camera = x_inv * u.flange[s].inverse() * u.o;
      for (std::size_t j = 0; j < object.size(); ++j) {
        const Eigen::Vector2d p = geometry::project(camera, target_in_camera * object[j]);
        r(k++) = (p.x() - stations[s].corners[j].x) / sigma_px;
        r(k++) = (p.y() - stations[s].corners[j].y) / sigma_px;
      }
    }
    for (std::size_t s = 0; s < stations.size(); ++s) {
      const Eigen::Isometry3d c = measured_flange[s].inverse() * u.flange[s];
      r.segment<3>(k) = rotation_vector(c.linear()) / sigma_rad;
      r.segment<3>(k + 3) = c.translation() / sigma_m;
      k += 6;
    }
    return r;
  }

  double corner_rms_px(const Unknowns& u) const {
    return std::sqrt(residuals(u).head(corner_rows()).squaredNorm() /
                     static_cast<double>(corner_rows() / 2)) *
           sigma_px;
  }
};

// Levenberg-Marquardt with a central-difference Jacobian: 12 + 6 N unknowns and a few
// hundred corners, so numeric derivatives cost little and leave no room for an analytic
// one's mistakes.
void refine(const Problem& problem, Unknowns& u, int max_iterations) {
  Eigen::VectorXd r = problem.residuals(u);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  constexpr double h = 1e-7;
  const Eigen::Index n = 12 + 6 * static_cast<Eigen::Index>(u.flange.size());
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::MatrixXd j(r.size(), n);
    for (Eigen::Index p = 0; p < n; ++p) {
      Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
      d(p) = h;
      j.col(p) = (problem.residuals(moved(u, d)) - problem.residuals(moved(u, -d))) / (2 * h);
    }
    const Eigen::MatrixXd jtj = j.transpose() * j;
    const Eigen::VectorXd jtr = j.transpose() * r;
    bool improved = false;
    while (lambda < 1e12) {
      Eigen::MatrixXd a = jtj;
      a.diagonal() *= 1 + lambda;
      const Eigen::VectorXd step = a.ldlt().solve(-jtr);
      const Unknowns next = moved(u, step);
      const Eigen::VectorXd rn = problem.residuals(next);
      const double cn = rn.squaredNorm();
      if (cn < cost) {
        const bool converged = cost - cn < 1e-12 * cost || step.norm() < 1e-12;
        u = next;
        r = rn;
        cost = cn;
        lambda = std::max(lambda / 10, 1e-9);
        improved = !converged;
        break;
      }
      lambda *= 10;
    }
    if (!improved) return;
  }
}

}  // namespace

std::string_view method_name(HandEyeMethod method) {
  for (const auto& [m, name] : methods) {
    if (m == method) return name;
  }
  return "park";
}

std::optional<HandEyeMethod> parse_method(std::string_view name) {
  for (const auto& [m, n] : methods) {
    if (n == name) return m;
  }
  return std::nullopt;
}

Eigen::Isometry3d pose_from_rotation_vector(const Eigen::Vector3d& t_m,
                                            const Eigen::Vector3d& rvec_rad) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  const double angle = rvec_rad.norm();
  if (angle > 0) pose.linear() = Eigen::AngleAxisd(angle, rvec_rad / angle).toRotationMatrix();
  pose.translation() = t_m;
  return pose;
}

Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd aa(rotation);
  return aa.axis() * aa.angle();
}

void check_rotation_diversity(const std::vector<Eigen::Isometry3d>& flange_in_base,
                              const HandEyeOptions& options) {
  require_stations(flange_in_base.size());
  double largest = 0;
  std::vector<Eigen::Vector3d> axes;  // of the relative rotations large enough to count
  for (std::size_t i = 0; i < flange_in_base.size(); ++i) {
    for (std::size_t j = i + 1; j < flange_in_base.size(); ++j) {
      const Eigen::AngleAxisd a(flange_in_base[i].linear().transpose() *
                                flange_in_base[j].linear());
      largest = std::max(largest, a.angle());
      if (a.angle() >= options.min_rotation_deg * deg) axes.push_back(a.axis());
    }
  }
  if (largest < options.min_rotation_deg * deg) {
    throw CalibrationError(
        "hand-eye: degenerate stations: the largest rotation between two "
        "stations is " +
        fixed(largest / deg, 2) + " deg, it must reach " + fixed(options.min_rotation_deg, 1) +
        " deg");
  }
  double spread = 0;  // the largest angle between two axes (either sense)
  for (std::size_t i = 0; i < axes.size(); ++i) {
    for (std::size_t j = i + 1; j < axes.size(); ++j) {
      spread = std::max(spread, std::acos(std::min(1.0, std::abs(axes[i].dot(axes[j])))));
    }
  }
  if (spread < options.min_axis_angle_deg * deg) {
    throw CalibrationError(
        "hand-eye: degenerate stations: the rotations between stations are "
        "all about one axis (axes at most " +
        fixed(spread / deg, 2) + " deg apart, need " + fixed(options.min_axis_angle_deg, 1) +
        " deg): rotate the flange about a second axis too");
  }
}

Eigen::Isometry3d solve_ax_xb(const std::vector<Eigen::Isometry3d>& flange_in_base,
                              const std::vector<Eigen::Isometry3d>& target_in_camera,
                              const HandEyeOptions& options) {
  if (flange_in_base.size() != target_in_camera.size()) {
    throw std::invalid_argument("hand-eye: " + std::to_string(flange_in_base.size()) +
                                " flange poses but " + std::to_string(target_in_camera.size()) +
                                " target poses");
  }
  check_rotation_diversity(flange_in_base, options);
  std::vector<cv::Mat> rg, tg, rc, tc;
  auto push = [](const Eigen::Isometry3d& p, std::vector<cv::Mat>& r, std::vector<cv::Mat>& t) {
    cv::Mat rm(3, 3, CV_64F), tm(3, 1, CV_64F);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) rm.at<double>(i, j) = p.linear()(i, j);
      tm.at<double>(i) = p.translation()(i);
    }
    r.push_back(rm);
    t.push_back(tm);
  };
  for (std::size_t i = 0; i < flange_in_base.size(); ++i) {
    push(flange_in_base[i], rg, tg);
    push(target_in_camera[i], rc, tc);
  }
  cv::Mat r, t;
  try {
    cv::calibrateHandEye(rg, tg, rc, tc, r, t, cv_method(options.method));
  } catch (const cv::Exception& e) {
    throw CalibrationError("hand-eye: the " + std::string(method_name(options.method)) +
                           " closed form failed (" + e.err + "); try another --method");
  }
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) x.linear()(i, j) = r.at<double>(i, j);
    x.translation()(i) = t.at<double>(i);
  }
  if (!x.matrix().allFinite() || std::abs(x.linear().determinant() - 1) > 1e-6) {
    throw CalibrationError("hand-eye: the " + std::string(method_name(options.method)) +
                           " closed form gave no rotation; try another --method");
  }
  return x;
}

Eigen::Isometry3d hand_eye_from_jig(const Eigen::Isometry3d& flange_in_base,
                                    const Eigen::Isometry3d& jig_in_base,
                                    const Eigen::Isometry3d& jig_in_camera) {
  return flange_in_base.inverse() * jig_in_base * jig_in_camera.inverse();
}

Eigen::Isometry3d board_pose(const std::vector<cv::Point2f>& corners,
                             const geometry::CameraModel& camera, const BoardSpec& board) {
  const auto object = board_points(board);
  if (corners.size() != object.size()) {
    throw std::invalid_argument("board pose: " + std::to_string(corners.size()) +
                                " corners, the board has " + std::to_string(object.size()));
  }
  const cv::Matx<double, 1, 5> dist(camera.distortion.data());
  cv::Vec3d rvec, tvec;
  cv::solvePnP(object, corners, camera_matrix(camera), dist, rvec, tvec, false, cv::SOLVEPNP_IPPE);
  cv::solvePnPRefineLM(object, corners, camera_matrix(camera), dist, rvec, tvec);
  return pose_from_rotation_vector({tvec[0], tvec[1], tvec[2]}, {rvec[0], rvec[1], rvec[2]});
}

HandEyeCalibration calibrate_hand_eye(const std::vector<HandEyeStation>& stations,
                                      const geometry::CameraModel& camera, const BoardSpec& board,
                                      const HandEyeOptions& options) {
  require_stations(stations.size());
  std::vector<Eigen::Isometry3d> flange, target_in_camera;
  for (const auto& s : stations) {
    flange.push_back(s.flange_in_base);
    target_in_camera.push_back(board_pose(s.corners, camera, board));
  }
  HandEyeCalibration result;
  result.stations_used = static_cast<int>(stations.size());
  result.closed_form = solve_ax_xb(flange, target_in_camera, options);

  // bHo seen through each station with the closed-form X, averaged.
  std::vector<Eigen::Matrix3d> rotations;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < stations.size(); ++i) {
    const Eigen::Isometry3d seen = flange[i] * result.closed_form * target_in_camera[i];
    rotations.push_back(seen.linear());
    position += seen.translation();
  }
  Eigen::Isometry3d o = Eigen::Isometry3d::Identity();
  o.linear() = mean_rotation(rotations);
  o.translation() = position / static_cast<double>(stations.size());

  // The stations' disagreement with the closed form sets how far each flange pose may be
  // corrected; the corners' own PnP fit sets the pixel noise.
  const auto disagreement = [&](const Eigen::Isometry3d& x, const Eigen::Isometry3d& target) {
    double sum_t = 0, sum_r = 0;
    for (std::size_t i = 0; i < stations.size(); ++i) {
      const Eigen::Isometry3d seen = flange[i] * x * target_in_camera[i];
      sum_t += (seen.translation() - target.translation()).squaredNorm();
      sum_r += std::pow(angle_of(target.linear().transpose() * seen.linear()), 2);
    }
    const double n = static_cast<double>(stations.size());
    return std::pair{std::sqrt(sum_t / n), std::sqrt(sum_r / n)};
  };
  Problem problem{stations, flange, camera, {}};
  for (const auto& p : board_points(board)) problem.object.emplace_back(p.x, p.y, p.z);
  double pnp_sum2 = 0;
  for (std::size_t i = 0; i < stations.size(); ++i) {
    for (std::size_t j = 0; j < problem.object.size(); ++j) {
      const Eigen::Vector2d p = geometry::project(camera, target_in_camera[i] * problem.object[j]);
      pnp_sum2 +=
          (p - Eigen::Vector2d(stations[i].corners[j].x, stations[i].corners[j].y)).squaredNorm();
    }
  }
  const double corners = static_cast<double>(stations.size() * problem.object.size());
  // Floors keep exact synthetic data from dividing by zero.
  problem.sigma_px = std::max(std::sqrt(pnp_sum2 / corners / 2), 1e-3);
  const auto [closed_m, closed_rad] = disagreement(result.closed_form, o);
  problem.sigma_m =
      options.flange_sigma_mm > 0 ? options.flange_sigma_mm * 1e-3 : std::max(closed_m, 1e-7);
  problem.sigma_rad =
      options.flange_sigma_deg > 0 ? options.flange_sigma_deg * deg : std::max(closed_rad, 1e-7);
  result.flange_sigma_mm = problem.sigma_m * 1e3;
  result.flange_sigma_deg = problem.sigma_rad / deg;

  Unknowns u{result.closed_form, o, flange};
  result.closed_form_reprojection_rms_px = problem.corner_rms_px(u);
  if (options.refine) refine(problem, u, options.max_iterations);
  result.camera_in_flange = u.x;
  result.target_in_base = u.o;
  // Through the flange poses as the robot reported them, not the corrected ones.
  result.reprojection_rms_px = problem.corner_rms_px(Unknowns{u.x, u.o, flange});

  const auto [residual_m, residual_rad] = disagreement(u.x, u.o);
  result.residual_mm = residual_m * 1e3;
  result.residual_deg = residual_rad / deg;
  return result;
}

}  // namespace binpick::calib
