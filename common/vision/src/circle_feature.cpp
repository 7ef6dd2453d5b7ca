#include "binpick/vision/circle_feature.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>

#include "binpick/vision/triangulation.hpp"
#include "projection.hpp"

namespace binpick::vision {
namespace {

constexpr double sample_step_px = 0.25;  // along a search ray

// Signed distance of `p` from the conic, to first order (Sampson): x^T C x / |grad|.
double sampson_distance(const Eigen::Matrix3d& c, const Eigen::Vector2d& p) {
  const Eigen::Vector3d x(p.x(), p.y(), 1);
  const Eigen::Vector3d cx = c * x;
  const double gradient = 2 * cx.head<2>().norm();
  return gradient > 0 ? x.dot(cx) / gradient : std::numeric_limits<double>::infinity();
}

bool plausible(const Ellipse& e) {
  return std::isfinite(e.centre.x()) && std::isfinite(e.centre.y()) && e.semi_axis_a > 0.5 &&
         e.semi_axis_b > 0.5 && std::isfinite(e.angle);
}

Ellipse direct_fit(const std::vector<cv::Point2f>& points) {
  const cv::RotatedRect box = cv::fitEllipseDirect(points);
  return {{box.center.x, box.center.y},
          box.size.width / 2.0,
          box.size.height / 2.0,
          box.angle * M_PI / 180};
}

std::vector<bool> inliers_of(const Ellipse& e, const std::vector<Eigen::Vector2d>& points,
                             double threshold, int* count) {
  const Eigen::Matrix3d c = conic_from_ellipse(e);
  std::vector<bool> in(points.size());
  *count = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    in[i] = std::abs(sampson_distance(c, points[i])) <= threshold;
    *count += in[i];
  }
  return in;
}

// The inliers of `e` among `points`, counted only while they can still exceed `to_beat`:
// a draw that cannot is given up early (what it returns then is at most `to_beat`).
int count_inliers(const Ellipse& e, const std::vector<Eigen::Vector2d>& points, double threshold,
                  int to_beat) {
  const Eigen::Matrix3d c = conic_from_ellipse(e);
  const int n = static_cast<int>(points.size());
  int count = 0;
  for (int i = 0; i < n && count + (n - i) > to_beat; ++i) {
    count += std::abs(sampson_distance(c, points[static_cast<std::size_t>(i)])) <= threshold;
  }
  return count;
}

using EllipseParameters = Eigen::Matrix<double, 5, 1>;  // cx, cy, a, b, angle

Ellipse from_parameters(const EllipseParameters& p) { return {{p(0), p(1)}, p(2), p(3), p(4)}; }

Eigen::VectorXd distances(const EllipseParameters& p, const std::vector<Eigen::Vector2d>& points) {
  const Eigen::Matrix3d c = conic_from_ellipse(from_parameters(p));
  Eigen::VectorXd d(static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) {
    d(static_cast<Eigen::Index>(i)) = sampson_distance(c, points[i]);
  }
  return d;
}

// Gauss-Newton on the ellipse's five parameters minimising the geometric (Sampson) distances:
// the direct fit minimises an algebraic error, which biases centres on partial arcs.
Ellipse refine_geometric(const Ellipse& start, const std::vector<Eigen::Vector2d>& points) {
  EllipseParameters p;
  p << start.centre.x(), start.centre.y(), start.semi_axis_a, start.semi_axis_b, start.angle;
  Eigen::VectorXd r = distances(p, points);
  for (int it = 0; it < 15; ++it) {
    Eigen::MatrixXd j(r.size(), 5);
    for (int k = 0; k < 5; ++k) {
      const double h = k == 4 ? 1e-6 : 1e-5;
      EllipseParameters plus = p, minus = p;
      plus(k) += h;
      minus(k) -= h;
      j.col(k) = (distances(plus, points) - distances(minus, points)) / (2 * h);
    }
    const EllipseParameters step = (j.transpose() * j).ldlt().solve(-j.transpose() * r);
    bool improved = false;
    double scale = 1;
    for (int h = 0; h < 8 && !improved; ++h, scale /= 2) {
      const EllipseParameters candidate = p + scale * step;
      if (candidate(2) <= 0.5 || candidate(3) <= 0.5) continue;
      const Eigen::VectorXd rc = distances(candidate, points);
      if (rc.allFinite() && rc.squaredNorm() <= r.squaredNorm()) {
        p = candidate;
        r = rc;
        improved = true;
      }
    }
    if (!improved || step.head<4>().norm() < 1e-9) break;
  }
  return from_parameters(p);
}

// The gradient along the unit direction u at (x, y) inside the images, bilinear: the weights
// and addresses are worked out once for both parts.
float gradient_along(const cv::Mat& gx, const cv::Mat& gy, const Eigen::Vector2d& u, double x,
                     double y) {
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const auto mix = [&](const cv::Mat& image) {
    const float* r0 = image.ptr<float>(y0);
    const float* r1 = image.ptr<float>(y0 + 1);
    return (1 - fy) * ((1 - fx) * r0[x0] + fx * r0[x0 + 1]) +
           fy * ((1 - fx) * r1[x0] + fx * r1[x0 + 1]);
  };
  return static_cast<float>(u.x()) * mix(gx) + static_cast<float>(u.y()) * mix(gy);
}

// Distance along the unit direction u from the centre to the ellipse (same centre assumed
// within a few pixels: the search band absorbs the difference).
double ellipse_radius_along(const Ellipse& e, const Eigen::Vector2d& u) {
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  const double along = c * u.x() + s * u.y(), across = -s * u.x() + c * u.y();
  return 1 / std::sqrt(along * along / (e.semi_axis_a * e.semi_axis_a) +
                       across * across / (e.semi_axis_b * e.semi_axis_b));
}

struct Peak {
  double radius = 0;
  double strength = 0;  // signed directional derivative [grey/px]
};

// Sub-pixel position of the strongest rise (sign +1) or fall (-1) of the profile.
Peak strongest(const std::vector<float>& profile, double start, int sign) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < profile.size(); ++i) {
    if (sign * profile[i] > sign * profile[best]) best = i;
  }
  double offset = 0;
  if (best > 0 && best + 1 < profile.size()) {
    const double a = profile[best - 1], b = profile[best], c = profile[best + 1];
    const double curvature = a - 2 * b + c;
    if (curvature != 0) offset = std::clamp(0.5 * (a - c) / curvature, -0.5, 0.5);
  }
  return {start + (static_cast<double>(best) + offset) * sample_step_px, profile[best]};
}

// Fraction of the ellipse's perimeter (36 sectors of its parametric angle) with an inlier.
double edge_coverage(const Ellipse& e, const std::vector<Eigen::Vector2d>& points,
                     const std::vector<bool>& inliers) {
  constexpr int sectors = 36;
  std::array<bool, sectors> seen{};
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!inliers[i]) continue;
    const Eigen::Vector2d d = points[i] - e.centre;
    const double t = std::atan2((-s * d.x() + c * d.y()) / e.semi_axis_b,
                                (c * d.x() + s * d.y()) / e.semi_axis_a);
    seen[static_cast<std::size_t>(
        std::clamp(static_cast<int>((t + M_PI) / (2 * M_PI) * sectors), 0, sectors - 1))] = true;
  }
  return static_cast<double>(std::count(seen.begin(), seen.end(), true)) / sectors;
}

}  // namespace

Eigen::Matrix3d conic_from_ellipse(const Ellipse& e) {
  const double c = std::cos(e.angle), s = std::sin(e.angle);
  Eigen::Matrix3d t;  // pixel -> ellipse axes
  t << c, s, -(c * e.centre.x() + s * e.centre.y()), -s, c, s * e.centre.x() - c * e.centre.y(), 0,
      0, 1;
  const Eigen::Vector3d d(1 / (e.semi_axis_a * e.semi_axis_a), 1 / (e.semi_axis_b * e.semi_axis_b),
                          -1);
  return t.transpose() * d.asDiagonal() * t;
}

Eigen::Vector2d projected_circle_centre(const Eigen::Matrix3d& conic,
                                        const geometry::CameraModel& camera,
                                        const Eigen::Vector3d& plane_normal) {
  if (plane_normal.norm() == 0) {
    throw VisionError("projected_circle_centre: plane_normal is zero");
  }
  Eigen::Matrix3d k;
  k << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1;
  const Eigen::Vector3d vanishing_line = k.inverse().transpose() * plane_normal.normalized();
  const Eigen::Vector3d pole = conic.lu().solve(vanishing_line);
  // The pole is at infinity when the vanishing line passes through the conic's centre,
  // which happens only for a plane seen edge-on (its circles image to line segments).
  if (std::abs(pole.z()) < 1e-12 * pole.head<2>().norm()) {
    throw VisionError(
        "projected_circle_centre: plane_normal is perpendicular to the line of "
        "sight; the plane is seen edge-on");
  }
  return pole.head<2>() / pole.z();
}

CircleSearch predicted_circle_search(const geometry::CameraModel& camera,
                                     const Eigen::Vector3d& centre, const Eigen::Vector3d& normal,
                                     double radius) {
  if (!(radius > 0)) {
    throw VisionError("predicted_circle_search: radius must be > 0, got " + std::to_string(radius));
  }
  if (normal.norm() == 0) throw VisionError("predicted_circle_search: normal is zero");
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
  constexpr int outline_points = 360;
  std::vector<cv::Point2f> outline;
  for (int i = 0; i < outline_points; ++i) {
    const double t = 2 * M_PI * i / outline_points;
    const Eigen::Vector3d p = centre + radius * (std::cos(t) * e1 + std::sin(t) * e2);
    if (!(p.z() > 0)) {
      const std::string z = std::to_string(p.z());
      throw VisionError(
          "predicted_circle_search: the circle is not wholly in front of the camera "
          "(z = " +
          z + " m on its edge)");
    }
    const Eigen::Vector2d px = detail::project(camera, p);
    outline.emplace_back(static_cast<float>(px.x()), static_cast<float>(px.y()));
  }
  CircleSearch search;
  search.expected = direct_fit(outline);
  search.centre_px = detail::project(camera, centre);
  search.radius_px = (search.expected->semi_axis_a + search.expected->semi_axis_b) / 2;
  search.plane_normal = n;
  return search;
}

CircleFeature find_circle_feature(const cv::Mat& grey, const geometry::CameraModel& camera,
                                  const CircleSearch& search, const CircleFeatureOptions& options) {
  if (grey.empty() || grey.type() != CV_8UC1) {
    throw VisionError("find_circle_feature: grey must be a non-empty CV_8UC1 image");
  }
  if (!search.expected && !(search.radius_px > 0)) {
    const std::string radius = std::to_string(search.radius_px);
    throw VisionError(
        "find_circle_feature: search.radius_px must be > 0 without an expected "
        "ellipse, got " +
        radius);
  }
  if (search.expected && !plausible(*search.expected)) {
    throw VisionError("find_circle_feature: search.expected needs semi-axes > 0.5 px");
  }
  if (!(options.search_margin_px > 0)) {
    throw VisionError("find_circle_feature: options.search_margin_px must be > 0, got " +
                      std::to_string(options.search_margin_px));
  }
  const Eigen::Vector2d centre = search.expected ? search.expected->centre : search.centre_px;
  const double outer =
      (search.expected ? std::max(search.expected->semi_axis_a, search.expected->semi_axis_b)
                       : search.radius_px) +
      options.search_margin_px;
  const double mean_radius = search.expected
                                 ? (search.expected->semi_axis_a + search.expected->semi_axis_b) / 2
                                 : search.radius_px;
  const int rays = options.rays > 0
                       ? options.rays
                       : std::clamp(static_cast<int>(2 * M_PI * mean_radius), 32, 1440);

  // Gradients of the region the rays cover only; Sobel's 3x3 kernel sums to 8 x d/dx.
  const cv::Rect image_rect(0, 0, grey.cols, grey.rows);
  const int reach = static_cast<int>(std::ceil(outer)) + 3;
  const cv::Rect roi =
      cv::Rect(static_cast<int>(std::floor(centre.x())) - reach,
               static_cast<int>(std::floor(centre.y())) - reach, 2 * reach + 2, 2 * reach + 2) &
      image_rect;
  if (roi.area() == 0) {
    throw VisionError("find_circle_feature: the search region lies outside the image");
  }
  cv::Mat gx, gy;
  cv::Sobel(grey(roi), gx, CV_32F, 1, 0, 3, 1.0 / 8, 0, cv::BORDER_REPLICATE);
  cv::Sobel(grey(roi), gy, CV_32F, 0, 1, 3, 1.0 / 8, 0, cv::BORDER_REPLICATE);

  // Per ray the strongest rise and fall; the hole's polarity is the one that wins overall
  // (a dark hole in a bright part, or the reverse), the other is clutter.
  struct Ray {
    Eigen::Vector2d direction;
    Peak rise, fall;
  };
  std::vector<Ray> found;
  double rise_total = 0, fall_total = 0;
  std::vector<float> profile;
  for (int i = 0; i < rays; ++i) {
    const double theta = 2 * M_PI * i / rays;
    const Eigen::Vector2d u(std::cos(theta), std::sin(theta));
    const double expected =
        search.expected ? ellipse_radius_along(*search.expected, u) : search.radius_px;
    const double start = std::max(1.0, expected - options.search_margin_px);
    const double end = expected + options.search_margin_px;
    profile.clear();
    bool inside = true;
    for (double r = start; r <= end && inside; r += sample_step_px) {
      const double x = centre.x() + r * u.x() - roi.x, y = centre.y() + r * u.y() - roi.y;
      if (x < 0 || y < 0 || x >= roi.width - 1 || y >= roi.height - 1) {
        inside = false;
        break;
      }
      profile.push_back(gradient_along(gx, gy, u, x, y));
    }
    if (!inside || profile.size() < 3) continue;
    Ray ray{u, strongest(profile, start, +1), strongest(profile, start, -1)};
    rise_total += std::max(0.0, ray.rise.strength);
    fall_total += std::max(0.0, -ray.fall.strength);
    found.push_back(ray);
  }
  const bool rising = rise_total >= fall_total;

  CircleFeature out;
  std::vector<cv::Point2f> cv_points;
  for (const Ray& ray : found) {
    const Peak& peak = rising ? ray.rise : ray.fall;
    if (std::abs(peak.strength) < options.min_gradient) continue;
    const Eigen::Vector2d raw = centre + peak.radius * ray.direction;
    out.edge_points.push_back(undistort_pixel(camera, raw));
    cv_points.emplace_back(static_cast<float>(out.edge_points.back().x()),
                           static_cast<float>(out.edge_points.back().y()));
  }
  constexpr int min_points = 6;  // one RANSAC draw
  const int n = static_cast<int>(cv_points.size());
  if (n < min_points) {
    throw VisionError("find_circle_feature: only " + std::to_string(n) + " of " +
                      std::to_string(rays) + " rays found an edge around (" +
                      std::to_string(centre.x()) + ", " + std::to_string(centre.y()) + ")");
  }

  // RANSAC: six points per draw (the direct fit needs five; one more rejects degenerate draws).
  cv::RNG rng(options.seed);
  Ellipse best;
  int best_count = -1;
  std::vector<cv::Point2f> sample(6);
  for (int it = 0; it < options.ransac_iterations && best_count < n; ++it) {
    for (auto& s : sample) s = cv_points[static_cast<std::size_t>(rng.uniform(0, n))];
    const Ellipse e = direct_fit(sample);
    if (!plausible(e)) continue;
    const int count = count_inliers(e, out.edge_points, options.inlier_distance_px, best_count);
    if (count > best_count) {
      best = e;
      best_count = count;
    }
  }
  // Consensus, refit, refine; twice, because the refined ellipse may take back points the
  // draw's ellipse just missed.
  out.inliers = inliers_of(best, out.edge_points, options.inlier_distance_px, &out.inlier_count);
  for (int round = 0; round < 2; ++round) {
    std::vector<Eigen::Vector2d> in;
    std::vector<cv::Point2f> in_cv;
    for (std::size_t i = 0; i < out.edge_points.size(); ++i) {
      if (!out.inliers[i]) continue;
      in.push_back(out.edge_points[i]);
      in_cv.push_back(cv_points[i]);
    }
    const Ellipse direct = direct_fit(in_cv);
    best = refine_geometric(plausible(direct) ? direct : best, in);
    out.inliers = inliers_of(best, out.edge_points, options.inlier_distance_px, &out.inlier_count);
  }
  out.ellipse = best;
  out.edge_coverage = edge_coverage(best, out.edge_points, out.inliers);
  if (out.edge_coverage < options.min_edge_coverage) {
    char text[200];
    std::snprintf(text, sizeof text,
                  "find_circle_feature: %.0f %% of the edge around (%.1f, %.1f) found on one "
                  "ellipse, %.0f %% needed (occluded or cut by the image border)",
                  100 * out.edge_coverage, centre.x(), centre.y(), 100 * options.min_edge_coverage);
    throw VisionError(text);
  }

  const Eigen::Matrix3d conic = conic_from_ellipse(best);
  double sum = 0;
  for (std::size_t i = 0; i < out.edge_points.size(); ++i) {
    if (out.inliers[i]) sum += std::pow(sampson_distance(conic, out.edge_points[i]), 2);
  }
  out.residual_px = std::sqrt(sum / out.inlier_count);

  const auto to_raw = [&](const Eigen::Vector2d& ideal) {
    return detail::project(
        camera, {(ideal.x() - camera.cx) / camera.fx, (ideal.y() - camera.cy) / camera.fy, 1});
  };
  out.ellipse_centre_px = to_raw(best.centre);
  out.centre_px = out.ellipse_centre_px;
  if (search.plane_normal) {
    out.centre_px = to_raw(projected_circle_centre(conic, camera, *search.plane_normal));
    out.perspective_corrected = true;
  }
  return out;
}

}  // namespace binpick::vision
