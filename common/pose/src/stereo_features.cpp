#include "stereo_features.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <thread>

#include "binpick/vision/triangulation.hpp"

namespace binpick::pose::detail {
namespace {

// A right set of features misses its images at the pose by tenths of a pixel (RMS up to
// 0.39 px over the 39 hub poses of a bin); three features one of which is off, the fit partly
// absorbing it, by more (0.79 px RMS, 0.94 px the worst, for a pose 13.7 deg wrong).
constexpr double kMaxReprojectionPx = 0.5;

}  // namespace

std::optional<std::string> image_problem(const cv::Mat& image, const geometry::CameraModel& camera,
                                         const char* name) {
  const std::string n(name);
  if (image.empty()) return n + " image: empty";
  if (image.type() != CV_8UC1) return n + " image: not 8-bit grey";
  if (image.cols != camera.width || image.rows != camera.height) {
    return n + " image: " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
           ", the calibration's camera is " + std::to_string(camera.width) + "x" +
           std::to_string(camera.height);
  }
  return std::nullopt;
}

std::vector<vision::PartFeature> part_features(const sim::Part& part) {
  std::vector<vision::PartFeature> out;
  out.reserve(part.features.size());
  for (const auto& f : part.features) out.push_back({f.id, f.position});
  return out;
}

namespace {

// Fits one circle in one camera; returns the problem or nullopt.
std::optional<std::string> fit(const cv::Mat& image, const geometry::CameraModel& camera,
                               const Eigen::Vector3d& centre, const Eigen::Vector3d& normal,
                               double radius, const vision::CircleFeatureOptions& options,
                               Eigen::Vector2d& centre_px, double& residual_px, double& radius_px) {
  // The hole's rim is seen only from the side its normal points to.
  if (normal.dot(-centre) <= 0) return "faces away from the camera";
  try {
    const auto search = vision::predicted_circle_search(camera, centre, normal, radius);
    const auto found = vision::find_circle_feature(image, camera, search, options);
    centre_px = found.centre_px;
    residual_px = found.residual_px;
    radius_px = std::max(found.ellipse.semi_axis_a, found.ellipse.semi_axis_b);
    return std::nullopt;
  } catch (const vision::VisionError& e) {
    return e.what();
  } catch (const cv::Exception& e) {
    // find_circle_feature lets OpenCV's fitEllipseDirect assertion out on degenerate edges.
    return std::string("ellipse fit: ") + e.err;
  }
}

}  // namespace

void for_each_feature(std::size_t n, int threads, const std::function<void(std::size_t)>& measure) {
  const auto workers = std::min<std::size_t>(std::max(1, threads), n);
  // A worker's exception reaches the caller as it would without threads (the first one).
  std::vector<std::exception_ptr> failed(workers);
  const auto run = [&](std::size_t t) {
    try {
      for (std::size_t i = t; i < n; i += workers) measure(i);
    } catch (...) {
      failed[t] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < workers; ++t) pool.emplace_back(run, t);
  run(0);
  for (auto& thread : pool) thread.join();
  for (const auto& e : failed) {
    if (e) std::rethrow_exception(e);
  }
}

std::vector<Measured> measure_predicted(const StereoView& view, const geometry::StereoRig& rig,
                                        const sim::Part& part,
                                        const Eigen::Isometry3d& part_in_left,
                                        const vision::CircleFeatureOptions& options, int threads) {
  const Eigen::Isometry3d left_in_right = rig.right_in_left.inverse();
  std::vector<Measured> out(part.features.size());
  for_each_feature(part.features.size(), threads, [&](std::size_t i) {
    const auto& f = part.features[i];
    Measured& m = out[i];
    m.result.id = f.id;
    if (f.kind != sim::FeatureKind::circle) {
      m.result.problem = "pattern features are not measured (circle features only)";
      return;
    }
    const Eigen::Vector3d c = part_in_left * f.position;
    const Eigen::Vector3d n = part_in_left.linear() * f.normal;
    double left_fit = 0, right_fit = 0, unused = 0;
    const auto left = fit(view.left, rig.left, c, n, f.radius, options, m.result.left_px, left_fit,
                          m.left_radius_px);
    // A feature is of use only in both images: the right one is not searched without the left.
    const auto right =
        left ? std::optional<std::string>("not searched")
             : fit(view.right, rig.right, left_in_right * c, left_in_right.linear() * n, f.radius,
                   options, m.result.right_px, right_fit, unused);
    m.result.found_left = !left;
    m.result.found_right = !right;
    m.result.fit_residual_px = std::sqrt(0.5 * (left_fit * left_fit + right_fit * right_fit));
    if (left) m.result.problem = "left: " + *left;
    if (right) m.result.problem += (left ? "; right: " : "right: ") + *right;
  });
  return out;
}

vision::ObjectPose solve(std::vector<Measured>& features,
                         const std::vector<vision::PartFeature>& part_features,
                         const geometry::StereoRig& rig, const Eigen::Isometry3d& flange_in_base,
                         const Eigen::Isometry3d& reference_in_base,
                         const vision::ObjectFrameOptions& options) {
  std::vector<vision::FeatureObservation> observations;
  for (auto& m : features) {
    auto& r = m.result;
    r.used = false;
    r.reprojection_residual_px = 0;
    if (!r.found_left || !r.found_right) continue;
    observations.push_back({r.id, r.left_px, r.right_px});
    try {
      r.position_in_camera = vision::triangulate(rig, r.left_px, r.right_px).position;
    } catch (const vision::VisionError& e) {
      r.problem = std::string("triangulation: ") + e.what();
    }
  }
  vision::ObjectPose pose;
  if (observations.size() < 3) {
    pose.status = vision::PoseStatus::too_few_features;
    pose.reason = std::to_string(observations.size()) + " features found in both images, 3 needed";
    return pose;
  }
  pose = vision::estimate_object_pose(part_features, observations, rig, flange_in_base,
                                      reference_in_base, options);
  // Three features whose distances agree can still hold a wrong one (a hole's inner wall
  // taken for its rim, or a rim fitted a pixel off): at the pose they then miss their images.
  if (pose.status == vision::PoseStatus::ok && pose.rms_reprojection_px > kMaxReprojectionPx) {
    pose.status = vision::PoseStatus::distances_disagree;
    pose.reason = "the features miss their images at the pose by " +
                  std::to_string(pose.rms_reprojection_px) + " px RMS";
  }
  for (auto& m : features) {
    auto& r = m.result;
    for (std::size_t i = 0; i < pose.features_used.size(); ++i) {
      if (pose.features_used[i] != r.id) continue;
      r.used = pose.status == vision::PoseStatus::ok;
      r.reprojection_residual_px = pose.reprojection_residual_px[i];
    }
    for (const auto& d : pose.dropped) {
      if (d.id == r.id) r.problem = d.reason;
    }
  }
  return pose;
}

bool better(const vision::ObjectPose& a, const vision::ObjectPose& b) {
  const bool a_ok = a.status == vision::PoseStatus::ok;
  const bool b_ok = b.status == vision::PoseStatus::ok;
  if (a_ok != b_ok) return a_ok;
  if (a.features_used.size() != b.features_used.size()) {
    return a.features_used.size() > b.features_used.size();
  }
  return a.rms_reprojection_px < b.rms_reprojection_px;
}

std::vector<FeatureResult> results(const std::vector<Measured>& measured) {
  std::vector<FeatureResult> out;
  out.reserve(measured.size());
  for (const auto& m : measured) out.push_back(m.result);
  return out;
}

}  // namespace binpick::pose::detail
