// Training: sub-pixel edge points with gradient directions on each pyramid level.
#include "binpick/vision/shape_model.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "gradients.hpp"

namespace binpick::vision {
namespace detail {

void sobel_gradients(const cv::Mat& grey, cv::Mat& gx, cv::Mat& gy, GradientScratch& scratch) {
  // One pass for both derivatives in 16 bits, then scaled to floats: about twice as fast as
  // two float Sobel filters.
  cv::spatialGradient(grey, scratch.dx, scratch.dy, 3, cv::BORDER_REPLICATE);
  scratch.dx.convertTo(gx, CV_32F, 1.0 / 8);
  scratch.dy.convertTo(gy, CV_32F, 1.0 / 8);
}

}  // namespace detail

namespace {

constexpr int max_levels = 6;
constexpr int min_top_points = 16;
constexpr float coarse_contrast_decay = 0.75f;
constexpr float min_top_radius_px = 5.f;
constexpr int default_max_points_finest = 600;
constexpr int default_max_points_coarse = 160;

struct EdgePoint {
  cv::Point2f position;   // level pixels, crop frame
  cv::Point2f direction;  // unit gradient
  float magnitude = 0;
};

// Local maxima of the gradient magnitude along the gradient direction, located to sub-pixel
// precision by a parabola through the magnitudes one pixel before and after.
std::vector<EdgePoint> edge_points(const cv::Mat& grey, const cv::Mat& region, float contrast) {
  cv::Mat gx, gy, magnitude;
  detail::GradientScratch scratch;
  detail::sobel_gradients(grey, gx, gy, scratch);
  cv::magnitude(gx, gy, magnitude);
  std::vector<EdgePoint> edges;
  for (int y = 1; y + 1 < grey.rows; ++y) {
    const auto* m = magnitude.ptr<float>(y);
    const auto* r = region.ptr<std::uint8_t>(y);
    for (int x = 1; x + 1 < grey.cols; ++x) {
      if (!r[x] || m[x] < contrast) continue;
      const float dx = gx.at<float>(y, x) / m[x], dy = gy.at<float>(y, x) / m[x];
      const float before = detail::sample_bilinear(magnitude, x - dx, y - dy);
      const float after = detail::sample_bilinear(magnitude, x + dx, y + dy);
      if (m[x] < before || m[x] <= after) continue;
      const float t = detail::parabola_peak(before, m[x], after);
      edges.push_back({{x + t * dx, y + t * dy}, {dx, dy}, m[x]});
    }
  }
  return edges;
}

// Keeps the strongest point per grid cell, growing the cell until at most `max_points` are
// left: thinning that keeps every contour represented.
void thin_points(std::vector<EdgePoint>& points, int max_points) {
  if (static_cast<int>(points.size()) <= max_points) return;
  std::sort(points.begin(), points.end(),
            [](const EdgePoint& a, const EdgePoint& b) { return a.magnitude > b.magnitude; });
  for (float cell = 1.5f;; cell *= 1.2f) {
    std::vector<EdgePoint> kept;
    std::vector<std::pair<int, int>> taken;
    for (const auto& p : points) {
      const std::pair<int, int> key{static_cast<int>(std::floor(p.position.x / cell)),
                                    static_cast<int>(std::floor(p.position.y / cell))};
      if (std::find(taken.begin(), taken.end(), key) != taken.end()) continue;
      taken.push_back(key);
      kept.push_back(p);
    }
    if (static_cast<int>(kept.size()) <= max_points) {
      points = std::move(kept);
      return;
    }
  }
}

// The contrast threshold from the region's own edges: 30 % of the 90th percentile of the
// edge maxima, so that texture and noise stay out and weak real edges stay in.
float automatic_contrast(const cv::Mat& grey, const cv::Mat& region) {
  auto edges = edge_points(grey, region, 2.f);
  if (edges.empty()) return 0.f;
  std::vector<float> m;
  m.reserve(edges.size());
  for (const auto& e : edges) m.push_back(e.magnitude);
  const auto p90 = m.begin() + static_cast<std::ptrdiff_t>(0.9 * static_cast<double>(m.size() - 1));
  std::nth_element(m.begin(), p90, m.end());
  return std::max(6.f, 0.3f * *p90);
}

void require(bool ok, const std::string& problem) {
  if (!ok) throw VisionError("create_shape_model: " + problem);
}

}  // namespace

ShapeModel create_shape_model(const cv::Mat& image, const cv::Rect& roi, const cv::Mat& mask,
                              const ModelOptions& options) {
  require(!image.empty(), "image: empty");
  require(image.type() == CV_8UC1, "image: expected CV_8UC1 (8-bit grey)");
  require(roi.width >= 8 && roi.height >= 8, "roi: must be at least 8x8 pixels");
  require((roi & cv::Rect(0, 0, image.cols, image.rows)) == roi, "roi: outside the image");
  require(mask.empty() || (mask.size() == image.size() && mask.type() == CV_8UC1),
          "mask: expected CV_8UC1 of the image's size");
  require(options.pyramid_levels >= 0 && options.pyramid_levels <= max_levels,
          "options.pyramid_levels: expected 0 (automatic) to " + std::to_string(max_levels));
  require(options.contrast >= 0 && options.min_contrast >= 0 && options.angle_step_deg >= 0 &&
              options.max_points >= 0,
          "options: contrast, min_contrast, angle_step_deg and max_points must be >= 0");

  // The crop keeps a margin so that pyramid smoothing sees the real surroundings, not a
  // border made up at the region's edge.
  const int margin = 2 << max_levels;
  const cv::Rect with_margin =
      cv::Rect(roi.x - margin, roi.y - margin, roi.width + 2 * margin, roi.height + 2 * margin) &
      cv::Rect(0, 0, image.cols, image.rows);
  cv::Mat grey;
  cv::copyMakeBorder(image(with_margin), grey, with_margin.y - (roi.y - margin),
                     (roi.y + roi.height + margin) - (with_margin.y + with_margin.height),
                     with_margin.x - (roi.x - margin),
                     (roi.x + roi.width + margin) - (with_margin.x + with_margin.width),
                     cv::BORDER_REPLICATE);
  cv::Mat region = cv::Mat::zeros(grey.size(), CV_8UC1);
  const cv::Rect inner(margin, margin, roi.width, roi.height);
  if (mask.empty()) {
    region(inner).setTo(255);
  } else {
    mask(roi).copyTo(region(inner));
    // Silhouette edges lie on the mask's border: one pixel more keeps both of their sides.
    cv::dilate(region, region, cv::Mat());
    cv::Mat box = cv::Mat::zeros(grey.size(), CV_8UC1);
    box(inner).setTo(255);
    region &= box;
  }
  require(cv::countNonZero(region) > 0, "mask: no pixel of the roi is set");

  ShapeModel model;
  model.name = options.name;
  model.template_size = roi.size();
  model.origin = options.origin.x < 0 || options.origin.y < 0
                     ? cv::Point2f((roi.width - 1) * 0.5f, (roi.height - 1) * 0.5f)
                     : options.origin;
  model.contrast = options.contrast > 0 ? static_cast<float>(options.contrast)
                                        : automatic_contrast(grey, region);
  require(model.contrast > 0, "roi: no edges in the region");
  model.min_contrast = options.min_contrast > 0 ? static_cast<float>(options.min_contrast)
                                                : std::max(5.f, model.contrast / 3);

  const int wanted_levels = options.pyramid_levels > 0 ? options.pyramid_levels : max_levels;
  cv::Mat level_grey = grey, level_region = region;
  for (int level = 0; level < wanted_levels; ++level) {
    if (level > 0) {
      cv::pyrDown(level_grey, level_grey);
      cv::Mat area;
      cv::resize(level_region, area, level_grey.size(), 0, 0, cv::INTER_AREA);
      level_region = area > 0;
    }
    // Smoothing lowers the gradients of thin features on coarser levels: the threshold follows.
    const float level_contrast =
        std::max(model.min_contrast,
                 model.contrast * std::pow(coarse_contrast_decay, static_cast<float>(level)));
    auto edges = edge_points(level_grey, level_region, level_contrast);
    const cv::Point2f origin(detail::to_level(model.origin.x + static_cast<float>(margin), level),
                             detail::to_level(model.origin.y + static_cast<float>(margin), level));
    const int cap = level == 0
                        ? (options.max_points > 0 ? options.max_points : default_max_points_finest)
                        : default_max_points_coarse;
    thin_points(edges, cap);
    ModelLevel out;
    for (const auto& e : edges) {
      out.points.push_back(e.position - origin);
      out.directions.push_back(e.direction);
      out.radius_px = std::max(out.radius_px, static_cast<float>(cv::norm(out.points.back())));
    }
    const bool enough =
        static_cast<int>(out.points.size()) >= min_top_points && out.radius_px >= min_top_radius_px;
    if (options.pyramid_levels == 0 && level > 0 && !enough) break;
    require(!out.points.empty() && (level > 0 || out.points.size() >= 8),
            "roi: too few edge points (" + std::to_string(out.points.size()) + ") on level " +
                std::to_string(level) + " with contrast " + std::to_string(model.contrast));
    model.levels.push_back(std::move(out));
  }
  model.angle_step_deg = options.angle_step_deg > 0
                             ? options.angle_step_deg
                             : std::atan(1.0 / model.levels.front().radius_px) * 180 / CV_PI;
  return model;
}

std::vector<cv::Point2f> model_points_at(const ShapeModel& model, const Match& match) {
  std::vector<cv::Point2f> out;
  if (model.levels.empty()) return out;
  cv::Matx22d a = match.transform;
  if (a == cv::Matx22d::zeros()) {
    const double angle = match.angle_deg * CV_PI / 180;
    a = cv::Matx22d(std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle)) *
        match.scale;
  }
  for (const auto& p : model.levels.front().points) {
    out.emplace_back(static_cast<float>(match.x_px + a(0, 0) * p.x + a(0, 1) * p.y),
                     static_cast<float>(match.y_px + a(1, 0) * p.x + a(1, 1) * p.y));
  }
  return out;
}

}  // namespace binpick::vision
