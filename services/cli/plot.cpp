#include "plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace binpick::cli::plot {
namespace {

// 1, 2 or 5 times a power of ten, at least `value`.
double round_up(double value) {
  double top = std::pow(10, std::floor(std::log10(std::max(value, 1e-6))));
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * top >= value) return m * top;
  }
  return 10 * top;
}

std::string tick_text(double v, double span) {
  char text[32];
  const int decimals = span >= 10 ? 0 : span >= 1 ? 1 : span >= 0.1 ? 2 : 3;
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

}  // namespace

cv::Scalar colour(std::size_t index) {
  static const cv::Scalar palette[] = {
      {40, 40, 220}, {40, 160, 40},  {200, 90, 20}, {160, 40, 160}, {20, 160, 200}, {120, 120, 120},
      {0, 90, 160},  {150, 150, 20}, {90, 20, 90},  {60, 200, 120}, {200, 60, 120}, {20, 20, 20}};
  return palette[index % std::size(palette)];
}

void draw(cv::Mat& image, const cv::Rect& area, const Axes& axes,
          const std::vector<Series>& series) {
  const cv::Scalar ink(30, 30, 30), grid(220, 220, 220);
  const cv::Rect frame(area.x + 60, area.y + 30, area.width - 80, area.height - 75);
  double y_max = axes.y_max;
  if (y_max <= 0) {
    for (const auto& s : series) {
      for (const auto& p : s.points) y_max = std::max(y_max, p.y);
    }
    y_max = round_up(y_max);
  }
  const double x_span = axes.x_max > axes.x_min ? axes.x_max - axes.x_min : 1;
  const auto at = [&](double x, double y) {
    return cv::Point(
        frame.x + static_cast<int>(std::lround((x - axes.x_min) / x_span * frame.width)),
        frame.y + frame.height -
            static_cast<int>(std::lround(std::clamp(y, 0.0, y_max) / y_max * frame.height)));
  };
  const auto text = [&](const std::string& s, cv::Point where, double size) {
    cv::putText(image, s, where, cv::FONT_HERSHEY_SIMPLEX, size, ink, 1, cv::LINE_AA);
  };
  for (int i = 0; i <= 4; ++i) {
    const double y = y_max * i / 4;
    cv::line(image, at(axes.x_min, y), at(axes.x_max, y), grid, 1);
    text(tick_text(y, y_max), at(axes.x_min, y) + cv::Point(-52, 4), 0.4);
  }
  for (int i = 0; i <= 4; ++i) {
    const double x = axes.x_min + x_span * i / 4;
    cv::line(image, at(x, 0), at(x, 0) + cv::Point(0, 4), ink, 1);
    text(tick_text(x, x_span), at(x, 0) + cv::Point(-10, 18), 0.4);
  }
  cv::rectangle(image, frame, ink, 1);
  text(axes.title, {area.x + 60, area.y + 20}, 0.5);
  text(axes.x_label, {frame.x + frame.width / 2 - 90, frame.y + frame.height + 38}, 0.45);
  text(axes.y_label, {area.x + 4, area.y + 20}, 0.4);
  int legend = 0;
  for (const auto& s : series) {
    for (const double x : s.missing_x) {
      cv::drawMarker(image, at(x, 0), s.colour, cv::MARKER_TILTED_CROSS, 8, 1);
    }
    std::vector<cv::Point> line;
    for (const auto& p : s.points) {
      line.push_back(at(p.x, p.y));
      cv::circle(image, line.back(), 2, s.colour, cv::FILLED, cv::LINE_AA);
    }
    if (!line.empty()) cv::polylines(image, line, false, s.colour, 1, cv::LINE_AA);
    if (s.name.empty()) continue;
    const cv::Point key(frame.x + frame.width - 90, frame.y + 14 + 16 * legend++);
    cv::line(image, key, key + cv::Point(18, 0), s.colour, 2, cv::LINE_AA);
    cv::putText(image, s.name, key + cv::Point(24, 5), cv::FONT_HERSHEY_PLAIN, 1.0, ink, 1,
                cv::LINE_AA);
  }
}

void save(const std::string& path, const cv::Mat& image) {
  if (!cv::imwrite(path, image)) throw std::runtime_error(path + ": cannot write the plot");
}

}  // namespace binpick::cli::plot
