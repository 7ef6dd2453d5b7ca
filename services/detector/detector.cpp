#include "detector.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include "binpick/calib/calib_io.hpp"
#include "binpick/config/config.hpp"
#include "binpick/vision/triangulation.hpp"

namespace binpick::detector {
namespace {

// The bin's inner corners, at the floor's inner face and at the rim, in the bin frame.
std::array<Eigen::Vector3d, 8> inner_corners(const sim::Bin& bin) {
  std::array<Eigen::Vector3d, 8> corners;
  std::size_t i = 0;
  for (const double z : {0.0, bin.wall_height}) {
    for (const double sx : {-0.5, 0.5}) {
      for (const double sy : {-0.5, 0.5}) {
        corners[i++] = Eigen::Vector3d(sx * bin.inner_size_x, sy * bin.inner_size_y, z);
      }
    }
  }
  return corners;
}

}  // namespace

vision::SearchOptions default_search() {
  vision::SearchOptions o;
  o.scale_min = 0.97;
  o.scale_max = 1.25;
  o.min_score = 0.5;
  o.max_overlap = 0.5;
  o.num_matches = 40;
  o.polarity = vision::Polarity::use;
  o.max_tilt_deg = 0;
  o.threads = 2;
  return o;
}

vision::SurfaceOptions overview_surface_options() {
  vision::SurfaceOptions o;
  o.image_scale = 0.5;
  o.min_depth = 0;
  o.max_depth = 0;
  o.cell_size = 0.005;
  // From 1.4 m plain faces and the floor match poorly: without this, a fifth of the points
  // lay over 15 mm nearer than any surface around them (4 % with it, the rendered pile).
  o.min_texture = 4;
  return o;
}

vision::SurfaceOptions with_cell_depth_range(vision::SurfaceOptions o,
                                             const cell::CellConfig& cell) {
  if (o.max_depth > 0) return o;
  // Piles stay below the walls' top; the margins hold the tilted overviews' far corners and
  // parts leaning out above the rim.
  constexpr double above_walls = 0.3, below_floor = 0.1;  // [m]
  const double floor = cell.poses.overview_height;
  o.min_depth = std::max(0.05, floor - cell.bin.wall_height - above_walls);
  o.max_depth = floor + below_floor;
  return o;
}

CandidateDetector::CandidateDetector(std::vector<OverviewModel> models, LeftCamera camera,
                                     sim::Bin bin, vision::SearchOptions search)
    : models_(std::move(models)),
      camera_(std::move(camera)),
      bin_(std::move(bin)),
      search_(std::move(search)) {
  if (models_.empty()) throw std::invalid_argument("CandidateDetector: no overview models");
  for (const auto& m : models_) {
    if (!(m.distance_m > 0)) {
      throw std::invalid_argument("CandidateDetector: model " + std::to_string(m.model_id) +
                                  " of " + m.part + " has no registration distance");
    }
    shapes_.push_back(m.model);
  }
}

Detection CandidateDetector::detect(const cv::Mat& image, const Eigen::Isometry3d& flange_pose) {
  const auto& cam = camera_.camera;
  if (image.cols != cam.width || image.rows != cam.height) {
    throw DetectError("the image is " + std::to_string(image.cols) + "x" +
                      std::to_string(image.rows) + ", the calibrated camera's " +
                      std::to_string(cam.width) + "x" + std::to_string(cam.height));
  }
  const Eigen::Isometry3d camera_pose = flange_pose * camera_.in_flange;
  Detection d;
  d.roi = bin_region(cam, camera_pose, bin_);
  vision::SearchOptions options = search_;
  options.roi = d.roi;
  const auto matches = matcher_.find(image, shapes_, options);
  d.candidates.reserve(matches.size());
  for (const auto& m : matches) {
    const auto& model = models_[static_cast<std::size_t>(m.model_id)];
    msg::Candidate c;
    c.id = static_cast<std::uint32_t>(d.candidates.size() + 1);
    c.part = model.part;
    c.model_id = model.model_id;
    c.image_px = {m.x_px, m.y_px};
    c.angle = m.angle_deg * std::numbers::pi / 180;
    c.scale = m.scale;
    c.score = m.score;
    const Eigen::Vector3d p =
        rough_position(cam, camera_pose, bin_, {m.x_px, m.y_px}, model.distance_m / m.scale);
    c.position = {p.x(), p.y(), p.z()};
    const Eigen::Vector3d n =
        seen_face_normal(model.part_in_camera, c.angle, m.transform, camera_pose);
    c.face_normal = {n.x(), n.y(), n.z()};
    d.candidates.push_back(std::move(c));
  }
  return d;
}

Eigen::Vector3d seen_face_normal(const std::optional<Eigen::Isometry3d>& part_in_camera,
                                 double angle, const cv::Matx22d& transform,
                                 const Eigen::Isometry3d& camera_pose) {
  Eigen::Vector3d n = -Eigen::Vector3d::UnitZ();
  if (part_in_camera) n = part_in_camera->linear().col(2);
  // The face towards the camera: its normal points back along the optical axis.
  if (n.z() > 0) n = -n;
  n = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()) * n;
  Eigen::Matrix2d a;
  a << transform(0, 0), transform(0, 1), transform(1, 0), transform(1, 1);
  const Eigen::JacobiSVD<Eigen::Matrix2d> svd(a, Eigen::ComputeFullU);
  const auto& s = svd.singularValues();
  if (s(0) > 0) {
    // A plane leaning by t looks cos(t) as long across the direction it keeps.
    const double lean = std::acos(std::clamp(s(1) / s(0), 0.0, 1.0));
    const Eigen::Vector2d kept = svd.matrixU().col(0);
    n = Eigen::AngleAxisd(lean, Eigen::Vector3d(kept.x(), kept.y(), 0)) * n;
  }
  return camera_pose.linear() * n;
}

void resolve_face_normals(std::vector<msg::Candidate>& candidates,
                          const std::vector<Eigen::Vector3d>& surface,
                          const Eigen::Isometry3d& camera_pose, double radius,
                          std::size_t min_points) {
  const Eigen::Vector3d axis = camera_pose.linear().col(2);
  const double min_lean = std::sin(5 * std::numbers::pi / 180);
  for (auto& c : candidates) {
    const Eigen::Vector3d n(c.face_normal.x, c.face_normal.y, c.face_normal.z);
    const Eigen::Vector3d across = n - n.dot(axis) * axis;
    if (across.norm() < min_lean) continue;
    const Eigen::Vector2d at(c.position.x, c.position.y);
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    std::vector<Eigen::Vector3d> near;
    for (const auto& p : surface) {
      if ((p.head<2>() - at).norm() <= radius) {
        near.push_back(p);
        mean += p;
      }
    }
    if (near.size() < min_points) continue;
    mean /= static_cast<double>(near.size());
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (const auto& p : near) scatter += (p - mean) * (p - mean).transpose();
    // The plane's normal: the direction of least spread (eigenvalues ascending).
    const Eigen::Vector3d plane =
        Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(scatter).eigenvectors().col(0);
    const Eigen::Vector3d mirrored = n - 2 * across;
    if (std::abs(mirrored.dot(plane)) > std::abs(n.dot(plane))) {
      c.face_normal = {mirrored.x(), mirrored.y(), mirrored.z()};
    }
    // A leaning face's match scale gives its depth only roughly: along the camera's ray, the
    // candidate goes to the height of the surface measured there.
    const Eigen::Vector3d p(c.position.x, c.position.y, c.position.z);
    const Eigen::Vector3d ray = (p - camera_pose.translation()).normalized();
    if (std::abs(ray.z()) > 1e-6) {
      const Eigen::Vector3d q = p + (mean.z() - p.z()) / ray.z() * ray;
      c.position = {q.x(), q.y(), q.z()};
    }
  }
}

cv::Rect bin_region(const geometry::CameraModel& camera, const Eigen::Isometry3d& camera_pose,
                    const sim::Bin& bin) {
  const Eigen::Isometry3d bin_in_camera = camera_pose.inverse() * bin.pose;
  double x0 = std::numeric_limits<double>::max(), y0 = x0;
  double x1 = std::numeric_limits<double>::lowest(), y1 = x1;
  for (const auto& corner : inner_corners(bin)) {
    const Eigen::Vector3d p = bin_in_camera * corner;
    if (p.z() <= 0) throw DetectError("the bin is not in front of the camera at this flange pose");
    const Eigen::Vector2d px = geometry::project(camera, p);
    x0 = std::min(x0, px.x());
    y0 = std::min(y0, px.y());
    x1 = std::max(x1, px.x());
    y1 = std::max(y1, px.y());
  }
  // Pixel centres at integers: the rectangle holds every pixel whose centre is inside.
  const auto column = [&](double x) {
    return static_cast<int>(std::clamp(x, 0.0, 1.0 * camera.width));
  };
  const auto row = [&](double y) {
    return static_cast<int>(std::clamp(y, 0.0, 1.0 * camera.height));
  };
  const cv::Rect roi(cv::Point(column(std::ceil(x0)), row(std::ceil(y0))),
                     cv::Point(column(std::floor(x1) + 1), row(std::floor(y1) + 1)));
  if (roi.empty()) throw DetectError("the bin is outside the image at this flange pose");
  return roi;
}

Eigen::Vector3d rough_position(const geometry::CameraModel& camera,
                               const Eigen::Isometry3d& camera_pose, const sim::Bin& bin,
                               const Eigen::Vector2d& pixel, double depth) {
  const Eigen::Vector2d n = vision::undistort_normalized(camera, pixel);
  // In the bin frame: the ray c + t d, t the depth along the optical axis.
  const Eigen::Isometry3d camera_in_bin = bin.pose.inverse() * camera_pose;
  const Eigen::Vector3d c = camera_in_bin.translation();
  const Eigen::Vector3d d = camera_in_bin.linear() * Eigen::Vector3d(n.x(), n.y(), 1);
  const Eigen::Vector3d lo(-bin.inner_size_x / 2, -bin.inner_size_y / 2, 0);
  const Eigen::Vector3d hi(bin.inner_size_x / 2, bin.inner_size_y / 2, bin.wall_height);
  // The depths where the ray is inside the volume (slabs).
  double t0 = 0, t1 = std::numeric_limits<double>::max();
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (c[i] < lo[i] || c[i] > hi[i]) t1 = -1;
      continue;
    }
    const double a = (lo[i] - c[i]) / d[i], b = (hi[i] - c[i]) / d[i];
    t0 = std::max(t0, std::min(a, b));
    t1 = std::min(t1, std::max(a, b));
  }
  Eigen::Vector3d p;
  if (t0 <= t1) {
    p = c + std::clamp(depth, t0, t1) * d;
  } else {
    p = (c + depth * d).cwiseMax(lo).cwiseMin(hi);
  }
  return bin.pose * p;
}

std::vector<OverviewModel> load_overview_models(const cell::CellData& data,
                                                const std::vector<std::string>& parts) {
  const auto names = parts.empty() ? data.registered_parts() : parts;
  if (names.empty()) {
    throw config::ConfigError((data.root() / "parts").string(), 0, "",
                              "no registered part (run binpick cell prepare for this cell)");
  }
  std::vector<OverviewModel> models;
  for (const auto& name : names) {
    const auto registration = cell::read_registration(data, name);
    const auto file = data.registration_file(name).string();
    if (registration.overview_models.empty()) {
      throw config::ConfigError(file, 0, "overview_models",
                                "part '" + name + "' has no overview model");
    }
    for (std::size_t i = 0; i < registration.overview_models.size(); ++i) {
      const auto& r = registration.overview_models[i];
      OverviewModel m;
      m.part = name;
      m.model_id = static_cast<std::uint32_t>(i);
      m.distance_m = r.distance;
      m.part_in_camera = r.part_in_camera;
      try {
        m.model = vision::load_shape_model((data.part_folder(name) / r.file).string());
      } catch (const vision::VisionError& e) {
        throw config::ConfigError(file, 0, "overview_models[" + std::to_string(i) + "].file",
                                  e.what());
      }
      models.push_back(std::move(m));
    }
  }
  return models;
}

LeftCamera load_left_camera(const cell::CellData& data) {
  LeftCamera left;
  left.camera = calib::read_stereo_file(data.stereo_file().string()).left;
  left.in_flange = calib::read_hand_eye_file(data.hand_eye_file().string());
  return left;
}

}  // namespace binpick::detector
