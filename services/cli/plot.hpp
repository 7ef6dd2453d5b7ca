// Line charts for the eval verbs' --plot figures (OpenCV drawing, PNG): people would rather
// look than read.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace binpick::cli::plot {

struct Series {
  std::string name;  // in the legend; empty: not listed
  cv::Scalar colour;
  std::vector<cv::Point2d> points;  // drawn joined, in order, with a dot on each
  std::vector<double> missing_x;    // x values without a y: a cross on the x axis
};

struct Axes {
  std::string title;
  std::string x_label;
  std::string y_label;
  double x_min = 0;
  double x_max = 1;
  double y_max = 0;  // 0: the series' largest y rounded up to 1, 2 or 5 times a power of ten
};

// Distinct colours for series 0, 1, 2, ... (they repeat after a dozen).
cv::Scalar colour(std::size_t index);

// The chart into `area` of `image` (CV_8UC3): frame, grid, ticks, labels, series, legend.
void draw(cv::Mat& image, const cv::Rect& area, const Axes& axes,
          const std::vector<Series>& series);

// cv::imwrite, or std::runtime_error naming the path.
void save(const std::string& path, const cv::Mat& image);

}  // namespace binpick::cli::plot
