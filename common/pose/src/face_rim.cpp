#include "binpick/pose/face_rim.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace binpick::pose {
namespace {

constexpr int kSamples = 180;
constexpr double kNormalStep = 1e-3;  // [m] along the rim's radius: its normal in the image
constexpr double kHalfWidthPx = 2;    // either side of the step: the blur is under 1 px

double grey_at(const cv::Mat& image, const Eigen::Vector2d& p) {
  const int x0 = static_cast<int>(std::floor(p.x())), y0 = static_cast<int>(std::floor(p.y()));
  const double fx = p.x() - x0, fy = p.y() - y0;
  const auto* r0 = image.ptr<std::uint8_t>(y0);
  const auto* r1 = image.ptr<std::uint8_t>(y0 + 1);
  return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) +
         fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
}

}  // namespace

std::optional<double> rim_edge_share(const cv::Mat& image, const geometry::CameraModel& camera,
                                     const Eigen::Isometry3d& part_in_camera, const sim::Rim& rim,
                                     double min_step_grey, double search_px, double min_in_image) {
  if (image.empty() || image.type() != CV_8UC1) {
    throw std::invalid_argument("rim_edge_share: image: expected 8-bit grey");
  }
  if (!(rim.radius > 0)) throw std::invalid_argument("rim_edge_share: rim.radius: must be > 0");
  if ((part_in_camera * rim.centre).z() <= 0) {
    throw std::invalid_argument("rim_edge_share: part_in_camera: the rim is behind the camera");
  }
  const double reach = search_px + kHalfWidthPx + 1;
  int inside = 0, stepped = 0;
  for (int i = 0; i < kSamples; ++i) {
    const double a = 2 * std::numbers::pi * i / kSamples;
    const Eigen::Vector3d radial(std::cos(a), std::sin(a), 0);
    const Eigen::Vector3d on_rim = part_in_camera * (rim.centre + rim.radius * radial);
    const Eigen::Vector3d beyond =
        part_in_camera * (rim.centre + (rim.radius + kNormalStep) * radial);
    if (on_rim.z() <= 0 || beyond.z() <= 0) continue;
    const Eigen::Vector2d p = geometry::project(camera, on_rim);
    const Eigen::Vector2d n = (geometry::project(camera, beyond) - p).normalized();
    if (!n.allFinite() || p.x() < reach || p.y() < reach || p.x() >= image.cols - 1 - reach ||
        p.y() >= image.rows - 1 - reach) {
      continue;
    }
    ++inside;
    double step = 0;
    for (double d = -search_px; d <= search_px + 1e-9; d += 0.5) {
      const Eigen::Vector2d c = p + d * n;
      step = std::max(step, std::abs(grey_at(image, c + kHalfWidthPx * n) -
                                     grey_at(image, c - kHalfWidthPx * n)));
    }
    if (step >= min_step_grey) ++stepped;
  }
  if (inside < min_in_image * kSamples) return std::nullopt;
  return static_cast<double>(stepped) / inside;
}

}  // namespace binpick::pose
