// The reference cell of DESIGN §7 for the geometry tests: the nominal stereo rig and the fine
// search distance from config/cell.yaml, the wheel hub's features from its part file, and
// the error measures every test reports.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/testing/source_tree.hpp"
#include "binpick/vision/object_frame.hpp"

namespace binpick::vision::testing {

// A file of the source tree; ctest sets BINPICK_SOURCE_DIR (cmake/Binpick.cmake).
using testkit::source_path;

inline const cell::CellConfig& reference_cell() {
  static const cell::CellConfig cell = cell::load_cell_config(source_path("config/cell.yaml"));
  return cell;
}

// The wheel hub's features as the estimator takes them (no sim types).
inline std::vector<PartFeature> wheel_hub_features() {
  const sim::Part part = sim::load_part(source_path("config/parts/wheel_hub.yaml"));
  std::vector<PartFeature> out;
  for (const auto& f : part.features) out.push_back({f.id, f.position});
  return out;
}

inline double rotation_error_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

// Translation and rotation errors of estimated poses against truth: means and maxima.
struct Errors {
  double sum_mm = 0, max_mm = 0, sum_deg = 0, max_deg = 0;
  int n = 0;
  void add(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
    const double mm = (estimate.translation() - truth.translation()).norm() * 1e3;
    const double deg = rotation_error_deg(estimate.linear(), truth.linear());
    sum_mm += mm, sum_deg += deg, ++n;
    max_mm = std::max(max_mm, mm), max_deg = std::max(max_deg, deg);
  }
  double mean_mm() const { return sum_mm / n; }
  double mean_deg() const { return sum_deg / n; }
  void print(const char* name) const {
    std::printf("  %-22s mean %.3f mm %.3f deg   max %.3f mm %.3f deg\n", name, mean_mm(),
                mean_deg(), max_mm, max_deg);
  }
};

// Gaussian pixel noise from a fixed seed (std::normal_distribution's values may differ
// between standard libraries; the bounds below hold for any such stream).
class PixelNoise {
 public:
  PixelNoise(double sigma_px, unsigned seed) : engine_(seed), normal_(0, sigma_px) {}
  Eigen::Vector2d operator()() { return {normal_(engine_), normal_(engine_)}; }

 private:
  std::mt19937_64 engine_;
  std::normal_distribution<double> normal_;
};

}  // namespace binpick::vision::testing
