// Drawn images with exact sub-pixel truth for the geometry tests: filled outlines (circles
// projected through a camera model, distortion included) at 8x with sub-pixel vertices,
// averaged down (anti-aliased), then blurred and noised as the twin's error model says.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "binpick/geometry/camera.hpp"

namespace binpick::vision::testing {

// A circle in a camera's frame [m]; `normal` is the unit normal of its plane.
struct Circle3d {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double radius = 0;

  Eigen::Vector3d point(double t) const {
    const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
    return centre + radius * (std::cos(t) * e1 + std::sin(t) * e2);
  }
  std::vector<Eigen::Vector2d> outline_px(const geometry::CameraModel& camera, int n) const {
    std::vector<Eigen::Vector2d> out;
    for (int i = 0; i < n; ++i) out.push_back(geometry::project(camera, point(2 * M_PI * i / n)));
    return out;
  }
};

class Canvas {
 public:
  static constexpr int supersampling = 8;
  static constexpr int shift_bits = 4;  // fillPoly's vertex precision at 8x: 1/128 px

  Canvas(const geometry::CameraModel& camera, double background_grey)
      : camera_(camera),
        big_(camera.height * supersampling, camera.width * supersampling, CV_8UC1,
             cv::Scalar(background_grey)) {}

  // Fills the polygon of image-pixel vertices.
  void fill(const std::vector<Eigen::Vector2d>& outline_px, double grey) {
    std::vector<cv::Point> big;
    for (const auto& p : outline_px) big.push_back(big_point(p));
    cv::fillPoly(big_, std::vector<std::vector<cv::Point>>{big}, cv::Scalar(grey), cv::LINE_8,
                 shift_bits);
  }
  void fill(const Circle3d& circle, double grey) { fill(circle.outline_px(camera_, 4000), grey); }
  // A 2x2 px square covering image pixels from `p` (on the 1/8 px grid) to p + (2, 2).
  void speck(const Eigen::Vector2d& p, double grey) {
    const cv::Point corner(static_cast<int>(std::floor(supersampling * p.x())),
                           static_cast<int>(std::floor(supersampling * p.y())));
    cv::rectangle(big_, cv::Rect(corner, cv::Size(2 * supersampling, 2 * supersampling)),
                  cv::Scalar(grey), cv::FILLED);
  }

  // Averaged down, blurred (sigma px) and noised (sigma grey levels, seeded cv::RNG).
  cv::Mat image(double blur_sigma_px, double noise_grey, std::uint64_t seed) const {
    cv::Mat small;
    cv::resize(big_, small, cv::Size(camera_.width, camera_.height), 0, 0, cv::INTER_AREA);
    cv::Mat f;
    small.convertTo(f, CV_32F);
    cv::GaussianBlur(f, f, cv::Size(0, 0), blur_sigma_px);
    cv::Mat noise(f.size(), CV_32F);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0, noise_grey);
    f += noise;
    cv::Mat out;
    f.convertTo(out, CV_8UC1);
    return out;
  }

 private:
  // Pixel centres: x_big = k (x + 0.5) - 0.5, then fixed point with `shift_bits`.
  static cv::Point big_point(const Eigen::Vector2d& p) {
    const double scale = 1 << shift_bits;
    return {static_cast<int>(std::lround((supersampling * (p.x() + 0.5) - 0.5) * scale)),
            static_cast<int>(std::lround((supersampling * (p.y() + 0.5) - 0.5) * scale))};
  }

  geometry::CameraModel camera_;
  cv::Mat big_;
};

}  // namespace binpick::vision::testing
