// Synthetic scenes with exact sub-pixel truth for the matcher's tests: parts are polygons
// whose pixel coverage is computed exactly along scanlines (32 per pixel row), so an edge
// lands where its geometry says to within 1/64 px, whatever the pose.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <opencv2/core.hpp>
#include <vector>

namespace binpick::vision::testing {

// Where a part lies: model point p maps to (x, y) + scale * R(angle) * p, as a Match.
struct Pose {
  double x = 0, y = 0, angle_deg = 0, scale = 1;
};

// Polygons in part coordinates (pixels at scale 1, y down), each filled as part (solid) or
// cut back to background (a hole, a notch), in order.
struct Shape {
  struct Polygon {
    std::vector<cv::Point2d> points;
    bool solid = true;
  };
  std::vector<Polygon> polygons;

  Shape mirrored() const {
    Shape m = *this;
    for (auto& polygon : m.polygons) {
      for (auto& p : polygon.points) p.y = -p.y;
    }
    return m;
  }
};

inline std::vector<cv::Point2d> circle(cv::Point2d centre, double radius, int vertices = 720) {
  std::vector<cv::Point2d> out;
  for (int i = 0; i < vertices; ++i) {
    const double t = 2 * std::numbers::pi * i / vertices;
    out.push_back(centre + radius * cv::Point2d(std::cos(t), std::sin(t)));
  }
  return out;
}

// A flanged disc like a small brake disc, with nothing that maps it onto itself under a
// rotation: a bore, an off-centre hole at 0 deg, a rim notch at 90 deg and a flat at 200 deg.
inline Shape disc_part() {
  constexpr double radius = 40, flat_distance = 34, flat_deg = 200;
  Shape s;
  std::vector<cv::Point2d> outline;
  const double flat = flat_deg * std::numbers::pi / 180;
  for (int i = 0; i < 1440; ++i) {
    const double t = 2 * std::numbers::pi * i / 1440;
    const double c = std::cos(t - flat);
    // The flat is the chord at flat_distance; vertices on it keep it exactly straight.
    const double r = c > flat_distance / radius ? flat_distance / c : radius;
    outline.push_back(r * cv::Point2d(std::cos(t), std::sin(t)));
  }
  s.polygons.push_back({outline, true});
  s.polygons.push_back({{{-5, 31}, {5, 31}, {5, 46}, {-5, 46}}, false});  // notch at +y
  s.polygons.push_back({circle({0, 0}, 12), false});                      // bore
  s.polygons.push_back({circle({24, 0}, 5), false});                      // hole
  return s;
}

// The radius that bounds disc_part(), for placing parts apart.
inline constexpr double disc_part_radius = 40;

namespace detail {

// Covered stretches of one scanline, sorted and disjoint: [first, second).
using Spans = std::vector<std::pair<double, double>>;

// a | b (solid) or a & !b (cut) by sweeping the end points of both.
inline Spans combine(const Spans& a, const Spans& b, bool solid) {
  std::vector<std::pair<double, int>> events;  // x, which set changes (+/-1 for a, +/-2 for b)
  for (const auto& [x0, x1] : a) events.insert(events.end(), {{x0, 1}, {x1, -1}});
  for (const auto& [x0, x1] : b) events.insert(events.end(), {{x0, 2}, {x1, -2}});
  std::sort(events.begin(), events.end());
  Spans out;
  int in_a = 0, in_b = 0;
  bool inside = false;
  for (const auto& [x, which] : events) {
    (std::abs(which) == 1 ? in_a : in_b) += which > 0 ? 1 : -1;
    const bool now = solid ? (in_a > 0 || in_b > 0) : (in_a > 0 && in_b == 0);
    if (now && !inside) out.push_back({x, x});
    if (!now && inside) out.back().second = x;
    inside = now;
  }
  std::erase_if(out, [](const auto& s) { return s.second <= s.first; });
  return out;
}

}  // namespace detail

// Sub-rows per pixel row; along a row coverage is exact, so an edge is placed to within
// 1/64 px in y and exactly in x.
inline constexpr int subrows = 32;

// Coverage of `parts` in [0, 1] (CV_32F) on an image of `size`, computed exactly per scanline
// (cv::fillPoly rounds vertices to whole pixels of its canvas, 1/8 px even at 8x).
inline cv::Mat coverage(cv::Size size, const std::vector<std::pair<Shape, Pose>>& parts) {
  std::vector<detail::Spans> lines(static_cast<std::size_t>(size.height) * subrows);
  auto line_y = [](std::size_t k) { return (k + 0.5) / subrows - 0.5; };
  for (const auto& [shape, pose] : parts) {
    const double a = pose.angle_deg * std::numbers::pi / 180;
    const double c = std::cos(a) * pose.scale, s = std::sin(a) * pose.scale;
    for (const auto& polygon : shape.polygons) {
      std::vector<cv::Point2d> q;
      for (const auto& p : polygon.points) {
        q.emplace_back(pose.x + c * p.x - s * p.y, pose.y + s * p.x + c * p.y);
      }
      std::vector<std::vector<double>> crossings(lines.size());
      for (std::size_t i = 0; i < q.size(); ++i) {
        const auto& p0 = q[i];
        const auto& p1 = q[(i + 1) % q.size()];
        const double y_lo = std::min(p0.y, p1.y), y_hi = std::max(p0.y, p1.y);
        // Half-open in y, so a vertex on a scanline counts once.
        const auto k0 = static_cast<long>(std::ceil((y_lo + 0.5) * subrows - 0.5));
        for (long k = std::max(k0, 0L); k < static_cast<long>(lines.size()); ++k) {
          const double y = line_y(static_cast<std::size_t>(k));
          if (y >= y_hi) break;
          if (y < y_lo) continue;
          crossings[static_cast<std::size_t>(k)].push_back(p0.x + (y - p0.y) / (p1.y - p0.y) *
                                                                      (p1.x - p0.x));
        }
      }
      for (std::size_t k = 0; k < lines.size(); ++k) {
        auto& x = crossings[k];
        if (x.empty()) continue;
        std::sort(x.begin(), x.end());
        detail::Spans spans;
        for (std::size_t i = 0; i + 1 < x.size(); i += 2) spans.push_back({x[i], x[i + 1]});
        lines[k] = detail::combine(lines[k], spans, polygon.solid);
      }
    }
  }
  cv::Mat out(size, CV_32F, cv::Scalar(0));
  for (std::size_t k = 0; k < lines.size(); ++k) {
    auto* row = out.ptr<float>(static_cast<int>(k / subrows));
    for (const auto& [x0, x1] : lines[k]) {
      const int u0 = std::max(0, static_cast<int>(std::floor(x0 + 0.5)));
      const int u1 = std::min(size.width - 1, static_cast<int>(std::floor(x1 + 0.5)));
      for (int u = u0; u <= u1; ++u) {
        const double overlap = std::min(x1, u + 0.5) - std::max(x0, u - 0.5);
        if (overlap > 0) row[u] += static_cast<float>(overlap / subrows);
      }
    }
  }
  return out;
}

// `parts` in grey `part` over grey `background` (both CV_32F images or scalars).
inline cv::Mat compose(const cv::Mat& cover, const cv::Mat& background, const cv::Mat& part) {
  cv::Mat out = background.mul(1 - cover) + part.mul(cover);
  return out;
}

inline cv::Mat to_u8(const cv::Mat& grey) {
  cv::Mat out;
  grey.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

// The usual scene: parts of grey 190 on a background of 60.
inline cv::Mat draw(cv::Size size, const std::vector<std::pair<Shape, Pose>>& parts,
                    double background = 60, double part = 190) {
  const cv::Mat cover = coverage(size, parts);
  return to_u8(compose(cover, cv::Mat(size, CV_32F, cv::Scalar(background)),
                       cv::Mat(size, CV_32F, cv::Scalar(part))));
}

inline cv::Mat with_noise(const cv::Mat& image, double sigma, std::uint64_t seed) {
  cv::Mat noise(image.size(), CV_32F);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, sigma);
  cv::Mat grey;
  image.convertTo(grey, CV_32F);
  return to_u8(grey + noise);
}

}  // namespace binpick::vision::testing
