// Search: exhaustive over position, angle and scale on the model's coarsest level, then each
// candidate is followed down the pyramid in a small window and refined by least squares on
// the full-resolution edges (Steger 2001; Ulrich & Steger 2002).
#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <thread>

#include "binpick/vision/shape_model.hpp"
#include "gradients.hpp"

namespace binpick::vision {
namespace detail {

// A model point rotated and scaled for one (angle, scale), rounded to the level's grid.
struct Offset {
  int dx = 0, dy = 0;
  float mx = 0, my = 0;
  int index = 0;  // dy * row stride + dx in a direction field: one add per point, not a row lookup
  int response = 0;  // index + the plane of the direction's bin in DirectionField::responses
};

// A pose hypothesis on some pyramid level: position in that level's pixels.
struct Pose {
  double x = 0, y = 0, angle = 0, scale = 1, score = 0;
  int model = 0;
  cv::Matx22d affine;  // model offsets to image offsets, when fitted as a tilted plane
  int level = 0;       // the pyramid level x and y are on
};

// Unit gradient directions of one pyramid level of the search image, zero where the
// gradient is weaker than the minimum contrast and in a zero border of `pad` pixels (so that
// model points off the image score 0 and the inner loops need no bounds checks).
//
// On a level some model is searched exhaustively on, also the response maps (LINE-2D's,
// Hinterstoisser et al. 2012): per direction bin, every position's agreement with a model
// point of that direction, in the same layout, so that a pose's score is one load and add a
// point. The model's directions are quantised to response_bin_rad, the image's stay exact.
struct DirectionField {
  cv::Mat nx, ny;
  // One plane (nx's size) per bin, stacked: over 180 deg with polarity ignored, else 360.
  cv::Mat responses;
  int bins = 0;
  int pad = 0;
  int cols = 0, rows = 0;
  const float* at_x(int x, int y) const { return nx.ptr<float>(y + pad) + x + pad; }
  const float* at_y(int x, int y) const { return ny.ptr<float>(y + pad) + x + pad; }
  // Bin 0's; an Offset's `response` reaches its own bin's.
  const float* response_at(int x, int y) const { return responses.ptr<float>(y + pad) + x + pad; }
};

}  // namespace detail

namespace {

using detail::DirectionField;
using detail::Offset;
using detail::Pose;

constexpr double deg = CV_PI / 180;
// The coarse levels score on blurred images with rounded point offsets: a true pose scores
// a little lower there, so they keep candidates slightly below the final minimum.
constexpr double top_level_slack = 0.1;
constexpr double tracking_slack = 0.05;
// From this level up, tracking keeps candidates down to min_score - coarse_score_slack.
constexpr int coarse_tracking_level = 3;
// Coarse peaks this far below the best angle at their position are dropped.
constexpr float angle_peak_margin = 0.1f;
constexpr float max_rigid_radius_px = 32;
// The level from which the views of a group are told apart (SearchOptions::view_groups).
constexpr int view_level = 2;
constexpr int refined_views_per_position = 2;
// Matches whose origins are closer than this fraction of the model's narrow half-width are one
// part.
constexpr double duplicate_origin_fraction = 0.25;
// |cos| of the angle between an edge found by the refinement and the model's normal.
constexpr double min_edge_agreement = 0.9;
// A model with fewer points on its coarsest level has its coarse candidates discounted.
constexpr double sparse_top_points = 32;
// Response map bins: a model direction is off by at most half of this (cos 5.6 deg = 0.995).
constexpr double response_bin_rad = CV_PI / 16;
int response_bins(Polarity polarity) { return polarity == Polarity::ignore ? 16 : 32; }

void validate(const cv::Mat& image, const std::vector<ShapeModel>& models, const SearchOptions& o) {
  auto fail = [](const std::string& problem) {
    throw VisionError("find_shape_models: " + problem);
  };
  if (image.empty()) fail("image: empty");
  if (image.type() != CV_8UC1) fail("image: expected CV_8UC1 (8-bit grey)");
  if (models.empty()) fail("models: none given");
  for (std::size_t i = 0; i < models.size(); ++i) {
    if (models[i].levels.empty() || models[i].levels.front().points.empty()) {
      fail("models[" + std::to_string(i) + "]: has no points (not trained?)");
    }
  }
  if (!(o.angle_extent_deg > 0 && o.angle_extent_deg <= 360)) {
    fail("options.angle_extent_deg: expected (0, 360]");
  }
  if (!(o.scale_min > 0 && o.scale_min <= o.scale_max && o.scale_max <= 10)) {
    fail("options.scale_min/scale_max: expected 0 < scale_min <= scale_max <= 10");
  }
  if (!(o.min_score > 0 && o.min_score <= 1)) fail("options.min_score: expected (0, 1]");
  if (!(o.max_overlap >= 0 && o.max_overlap <= 1)) fail("options.max_overlap: expected [0, 1]");
  if (o.num_matches < 0) fail("options.num_matches: expected >= 0");
  if (o.max_candidates < 1) fail("options.max_candidates: expected >= 1");
  if (!(o.coarse_score_slack >= 0 && o.coarse_score_slack <= 0.5)) {
    fail("options.coarse_score_slack: expected [0, 0.5]");
  }
  if (!(o.greediness >= 0 && o.greediness <= 1)) fail("options.greediness: expected [0, 1]");
  if (o.min_contrast < 0) fail("options.min_contrast: expected >= 0");
  if (!(o.max_tilt_deg >= 0 && o.max_tilt_deg <= 60))
    fail("options.max_tilt_deg: expected [0, 60]");
  if (o.threads < 1) fail("options.threads: expected >= 1");
  std::vector<char> grouped(models.size(), 0);
  for (std::size_t g = 0; g < o.view_groups.size(); ++g) {
    const std::string name = "options.view_groups[" + std::to_string(g) + "]";
    if (o.view_groups[g].empty()) fail(name + ": empty");
    for (const int m : o.view_groups[g]) {
      if (m < 0 || static_cast<std::size_t>(m) >= models.size()) {
        fail(name + ": model " + std::to_string(m) + " is not among the " +
             std::to_string(models.size()) + " models");
      }
      if (grouped[static_cast<std::size_t>(m)]++) {
        fail(name + ": model " + std::to_string(m) + " is in two groups");
      }
    }
  }
  const cv::Rect whole(0, 0, image.cols, image.rows);
  if (!o.roi.empty() && (o.roi & whole) != o.roi) fail("options.roi: outside the image");
}

float min_contrast_of(const ShapeModel& model, const SearchOptions& o) {
  return static_cast<float>(o.min_contrast > 0 ? o.min_contrast : model.min_contrast);
}

// std::lround without the library call (half away from zero, as lround): called for every
// model point of every pose tried.
inline int round_to_int(double v) { return static_cast<int>(v + (v >= 0 ? 0.5 : -0.5)); }

// Point order for early termination: spread over the whole model, so that every partial sum
// stands for the whole model, not for one side of it that another part may cover. On a field
// with response maps, each point's bin too.
void make_offsets(const ModelLevel& level, double angle, double scale, const DirectionField& f,
                  std::vector<Offset>& out) {
  const int row = static_cast<int>(f.nx.step1());
  const int plane = f.nx.rows * row;
  const double c = std::cos(angle), s = std::sin(angle);
  const std::size_t n = level.points.size();
  // A stride near the golden ratio, coprime with n, visits the trained (row-major) points in an
  // order whose every prefix covers the model evenly.
  std::size_t stride = std::max<std::size_t>(1, static_cast<std::size_t>(0.618 * n));
  while (std::gcd(stride, n) != 1) ++stride;
  out.resize(n);
  std::size_t i = 0;
  for (std::size_t k = 0; k < n; ++k, i = i + stride >= n ? i + stride - n : i + stride) {
    const auto& p = level.points[i];
    const auto& d = level.directions[i];
    const int dx = round_to_int(scale * (c * p.x - s * p.y));
    const int dy = round_to_int(scale * (s * p.x + c * p.y));
    const auto mx = static_cast<float>(c * d.x - s * d.y),
               my = static_cast<float>(s * d.x + c * d.y);
    int bin = 0;
    if (f.bins > 0) {
      double direction = std::atan2(my, mx);
      if (direction < 0) direction += 2 * CV_PI;
      bin = static_cast<int>(std::lround(direction / response_bin_rad)) % f.bins;
    }
    out[k] = {dx, dy, mx, my, dy * row + dx, bin * plane + dy * row + dx};
  }
}

// Angles of a search range with at most `step` between them; the full circle without its
// end repeated.
void angle_grid(double start, double extent, double step, std::vector<double>& out) {
  out.clear();
  const bool full = extent >= 2 * CV_PI - 1e-9;
  const int n = std::max(1, static_cast<int>(std::ceil(extent / step - 1e-9)));
  const double used = extent / n;
  for (int i = 0; i < (full ? n : n + 1); ++i) out.push_back(start + i * used);
}

void scale_grid(double lo, double hi, double step, std::vector<double>& out) {
  out.clear();
  const int n = hi > lo ? std::max(1, static_cast<int>(std::ceil((hi - lo) / step - 1e-9))) : 0;
  for (int i = 0; i <= n; ++i) out.push_back(n == 0 ? lo : lo + (hi - lo) * i / n);
}

// Ignoring polarity, a point's agreement is |cos| of the angle between the model's and the
// image's direction, which is 2/pi on average over random directions (clutter); it is
// rescaled so that clutter scores 0, as with polarity used, and 1 stays a perfect fit. Where
// the image has no edge (`edge` 0) the agreement is 0 either way.
constexpr float random_abs_cos = static_cast<float>(2 / CV_PI);
inline float agreement(float cos_angle, float edge, bool ignore_polarity) {
  return ignore_polarity ? (std::abs(cos_angle) - random_abs_cos * edge) / (1 - random_abs_cos)
                         : cos_angle;
}

double level_angle_step(const ModelLevel& level, double scale_max) {
  return std::atan(1.0 / std::max(1.0, level.radius_px * scale_max));
}

// Early termination: once the points left cannot lift the mean to the threshold
// (greediness 0), or the mean so far is below it (greediness 1), a pose is given up.
class Termination {
 public:
  Termination(std::size_t points, float min_score, float greediness)
      : n_(static_cast<float>(points)),
        slope_((1 - greediness) / n_ + greediness * min_score / n_),
        offset_((1 - greediness) * (min_score - 1)) {}
  // `sum`: the agreements of the first `done` points.
  bool hopeless(float sum, std::size_t done) const {
    return sum / n_ < offset_ + slope_ * static_cast<float>(done);
  }

 private:
  float n_, slope_, offset_;
};

// Score of one pose with early termination, checked every 8 points (0 when given up).
float score_pose(const DirectionField& f, const std::vector<Offset>& offsets, int x, int y,
                 bool ignore_polarity, float min_score, float greediness) {
  const Termination termination(offsets.size(), min_score, greediness);
  const float* px = f.at_x(x, y);
  const float* py = f.at_y(x, y);
  float sum = 0;
  for (std::size_t j = 0; j < offsets.size(); ++j) {
    const auto& o = offsets[j];
    const float vx = px[o.index], vy = py[o.index];
    const float d = o.mx * vx + o.my * vy;
    sum += ignore_polarity ? agreement(d, vx * vx + vy * vy, true) : d;
    if ((j & 7) == 7 && termination.hopeless(sum, j + 1)) return 0.f;
  }
  return sum / static_cast<float>(offsets.size());
}

}  // namespace

struct detail::MatcherBuffers {
  std::vector<cv::Mat> pyramid;
  std::vector<DirectionField> fields;
  std::vector<cv::Mat> gx, gy;  // raw gradients per level, for the refinement
  detail::GradientScratch gradient_scratch;
  std::vector<double> angles, scales;
  std::vector<Pose> peaks, candidates, by_view, tracked, refined;
  cv::Mat explained;  // edges explained by the matches kept so far
  struct Worker {
    std::vector<float> acc, scores, best;  // best: over the poses done, per position
    std::vector<char> alive;               // per position of a row: still in the race
    std::vector<Offset> offsets;
    std::vector<Pose> candidates;
  };
  std::vector<Worker> workers;
};

namespace {
using Buffers = detail::MatcherBuffers;
}  // namespace

ShapeMatcher::ShapeMatcher() : buffers_(std::make_unique<Buffers>()) {}
ShapeMatcher::~ShapeMatcher() = default;
ShapeMatcher::ShapeMatcher(ShapeMatcher&&) noexcept = default;
ShapeMatcher& ShapeMatcher::operator=(ShapeMatcher&&) noexcept = default;

namespace {

// The field's response maps, `bins` of them.
void fill_responses(DirectionField& f, int bins, Polarity polarity) {
  f.bins = bins;
  if (bins == 0) return;
  f.responses.create(f.nx.rows * bins, f.nx.cols, CV_32F);
  const bool ignore = polarity == Polarity::ignore;
  const int n = f.nx.rows * f.nx.cols;  // continuous: created whole
  const float* nx = f.nx.ptr<float>();
  const float* ny = f.ny.ptr<float>();
  for (int bin = 0; bin < bins; ++bin) {
    const auto mx = static_cast<float>(std::cos(bin * response_bin_rad));
    const auto my = static_cast<float>(std::sin(bin * response_bin_rad));
    float* r = f.responses.ptr<float>(bin * f.nx.rows);
    for (int i = 0; i < n; ++i) {
      const float d = mx * nx[i] + my * ny[i];
      r[i] = ignore ? agreement(d, nx[i] * nx[i] + ny[i] * ny[i], true) : d;
    }
  }
}

// Builds the pyramid and its direction fields, padded for the largest model on each level.
void prepare(const cv::Mat& image, const std::vector<ShapeModel>& models, const SearchOptions& o,
             Buffers& b) {
  std::size_t levels = 0;
  for (const auto& m : models) levels = std::max(levels, m.levels.size());
  b.pyramid.resize(levels);
  b.fields.resize(levels);
  b.gx.resize(levels);
  b.gy.resize(levels);
  image.copyTo(b.pyramid[0]);
  for (std::size_t l = 1; l < levels; ++l) cv::pyrDown(b.pyramid[l - 1], b.pyramid[l]);
  for (std::size_t l = 0; l < levels; ++l) {
    int pad = 2;
    float min_contrast = static_cast<float>(o.min_contrast);
    for (const auto& m : models) {
      if (o.min_contrast <= 0) min_contrast = std::max(min_contrast, m.min_contrast);
      if (l < m.levels.size()) {
        pad = std::max(pad, static_cast<int>(std::ceil(m.levels[l].radius_px * o.scale_max)) + 3);
      }
    }
    const cv::Mat& grey = b.pyramid[l];
    cv::Mat& gx = b.gx[l];
    cv::Mat& gy = b.gy[l];
    detail::sobel_gradients(grey, gx, gy, b.gradient_scratch);
    // Full resolution is searched on directions only by one-level models; the refinement
    // and the final score read the raw gradients.
    const bool searched = l > 0 || std::any_of(models.begin(), models.end(),
                                               [](const auto& m) { return m.levels.size() == 1; });
    if (!searched) continue;
    auto& f = b.fields[l];
    f.pad = pad;
    f.cols = grey.cols;
    f.rows = grey.rows;
    // The right border also covers a whole SIMD register past the last column.
    const int width = grey.cols + 2 * pad + 16;
    f.nx.create(grey.rows + 2 * pad, width, CV_32F);
    f.ny.create(grey.rows + 2 * pad, width, CV_32F);
    f.nx.setTo(0);
    f.ny.setTo(0);
    const float min2 = std::max(min_contrast * min_contrast, 1e-6f);
    const int lanes = cv::v_float32::nlanes;
    for (int y = 0; y < grey.rows; ++y) {
      const float* px = gx.ptr<float>(y);
      const float* py = gy.ptr<float>(y);
      float* nx = f.nx.ptr<float>(y + pad) + pad;
      float* ny = f.ny.ptr<float>(y + pad) + pad;
      int x = 0;
      for (; x + lanes <= grey.cols; x += lanes) {
        const auto vx = cv::vx_load(px + x), vy = cv::vx_load(py + x);
        const auto m2 = cv::v_fma(vx, vx, vy * vy);
        const auto inv =
            cv::v_select(m2 >= cv::vx_setall_f32(min2), cv::v_invsqrt(m2), cv::vx_setzero_f32());
        cv::v_store(nx + x, vx * inv);
        cv::v_store(ny + x, vy * inv);
      }
      for (; x < grey.cols; ++x) {
        const float m2 = px[x] * px[x] + py[x] * py[x];
        const float inv = m2 >= min2 ? 1.f / std::sqrt(m2) : 0.f;
        nx[x] = px[x] * inv;
        ny[x] = py[x] * inv;
      }
    }
    const bool exhaustive = std::any_of(models.begin(), models.end(),
                                        [&](const auto& m) { return m.levels.size() == l + 1; });
    fill_responses(f, exhaustive ? response_bins(o.polarity) : 0, o.polarity);
  }
}

// Scores of one (angle, scale) over the window into w.scores (-1 where given up), from the
// field's response maps. Dense (SIMD over a row of positions) on the first quarter of the
// points; a position goes on with the rest only while it can still reach the threshold
// (Termination), which background positions rarely can: one by one, or, while a quarter of
// the row's positions go on, dense again (SIMD over all costs less than that many gathers).
void score_window(const DirectionField& f, const std::vector<Offset>& offsets, cv::Rect window,
                  float threshold, float greediness, Buffers::Worker& w) {
  const int width = window.width;
  const int lanes = cv::v_float32::nlanes;
  const int padded = (width + lanes - 1) / lanes * lanes;
  const std::size_t n = offsets.size();
  const std::size_t first = greediness > 0 ? std::min(n, std::max<std::size_t>(8, n / 4)) : n;
  const Termination termination(n, threshold, greediness);
  w.acc.resize(static_cast<std::size_t>(padded));
  w.alive.resize(static_cast<std::size_t>(width));
  float* acc = w.acc.data();
  for (int row = 0; row < window.height; ++row) {
    const int y = window.y + row;
    const auto accumulate = [&](std::size_t from, std::size_t to) {
      for (std::size_t k = from; k < to; ++k) {
        const float* r = f.response_at(window.x, y) + offsets[k].response;
        for (int i = 0; i < padded; i += lanes) {
          cv::v_store(acc + i, cv::vx_load(acc + i) + cv::vx_load(r + i));
        }
      }
    };
    std::fill(w.acc.begin(), w.acc.end(), 0.f);
    accumulate(0, first);
    int alive = 0;
    for (int i = 0; i < width; ++i) {
      const bool in_race = first == n || !termination.hopeless(acc[i], first);
      w.alive[static_cast<std::size_t>(i)] = in_race ? 1 : 0;
      alive += in_race ? 1 : 0;
    }
    const bool dense = 4 * alive >= width;
    if (dense) accumulate(first, n);
    float* scores = w.scores.data() + static_cast<std::size_t>(row) * width;
    for (int i = 0; i < width; ++i) {
      scores[i] = -1;
      if (!w.alive[static_cast<std::size_t>(i)]) continue;
      float sum = acc[i];
      if (!dense) {
        const float* r = f.response_at(window.x + i, y);
        for (std::size_t k = first; k < n; ++k) sum += r[offsets[k].response];
      }
      scores[i] = sum / static_cast<float>(n);
      float& best = w.best[static_cast<std::size_t>(row) * width + i];
      best = std::max(best, scores[i]);
    }
  }
}

// Exhaustive search on the model's coarsest level: the best (angle, scale) per position,
// then the local maxima of that map above the threshold.
void coarse_candidates(const ShapeModel& model, int model_id, const SearchOptions& o,
                       const cv::Rect& roi, Buffers& b) {
  const int top = static_cast<int>(model.levels.size()) - 1;
  const ModelLevel& level = model.levels[static_cast<std::size_t>(top)];
  const DirectionField& f = b.fields[static_cast<std::size_t>(top)];
  const double step = level_angle_step(level, o.scale_max);
  // A partial range is searched two steps wider on both sides, so that a part lying just
  // outside it wins its own peak (and is dropped at the end) instead of leaving a worse peak
  // at the range's edge to be taken for it.
  const double margin =
      o.angle_extent_deg < 360 ? std::min(2 * step, (2 * CV_PI - o.angle_extent_deg * deg) / 2) : 0;
  angle_grid(o.angle_start_deg * deg - margin, o.angle_extent_deg * deg + 2 * margin, step,
             b.angles);
  scale_grid(o.scale_min, o.scale_max, 1.0 / std::max(1.f, level.radius_px), b.scales);
  const int x0 = std::max(0, static_cast<int>(std::floor(detail::to_level(roi.x, top))) - 1);
  const int y0 = std::max(0, static_cast<int>(std::floor(detail::to_level(roi.y, top))) - 1);
  const int x1 = std::min(f.cols - 1, static_cast<int>(std::ceil(detail::to_level(
                                          static_cast<float>(roi.x + roi.width - 1), top))) +
                                          1);
  const int y1 = std::min(f.rows - 1, static_cast<int>(std::ceil(detail::to_level(
                                          static_cast<float>(roi.y + roi.height - 1), top))) +
                                          1);
  const cv::Rect window(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  const std::size_t area = static_cast<std::size_t>(window.area());
  const int poses = static_cast<int>(b.angles.size() * b.scales.size());
  const int threads = std::min(o.threads, poses);
  b.workers.resize(static_cast<std::size_t>(threads));
  const float threshold = static_cast<float>(std::max(0.3, o.min_score - top_level_slack));
  const int w = window.width, h = window.height;
  auto run = [&](int t) {
    auto& worker = b.workers[static_cast<std::size_t>(t)];
    worker.scores.resize(area);
    worker.best.assign(area, -1.f);
    worker.candidates.clear();
    for (int p = t; p < poses; p += threads) {
      const auto ai = static_cast<std::size_t>(p) % b.angles.size();
      const auto si = static_cast<std::size_t>(p) / b.angles.size();
      make_offsets(level, b.angles[ai], b.scales[si], f, worker.offsets);
      score_window(f, worker.offsets, window, threshold, static_cast<float>(o.greediness), worker);
      // Local maxima in position of this (angle, scale); those of neighbouring angles are
      // merged below. Ties go to the first in scan order.
      const float* map = worker.scores.data();
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          const float v = map[y * w + x];
          if (v < threshold) continue;
          bool peak = true;
          for (int dy = -1; dy <= 1 && peak; ++dy) {
            for (int dx = -1; dx <= 1 && peak; ++dx) {
              if ((dx == 0 && dy == 0) || x + dx < 0 || y + dy < 0 || x + dx >= w || y + dy >= h) {
                continue;
              }
              const float other = map[(y + dy) * w + x + dx];
              peak = other < v || (other == v && (dy > 0 || (dy == 0 && dx > 0)));
            }
          }
          if (peak) {
            worker.candidates.push_back({static_cast<double>(window.x + x),
                                         static_cast<double>(window.y + y),
                                         b.angles[ai],
                                         b.scales[si],
                                         v,
                                         model_id,
                                         {},
                                         top});
          }
        }
      }
    }
  };
  if (threads == 1) {
    run(0);
  } else {
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(run, t);
    run(0);
    for (auto& th : pool) th.join();
  }
  // A peak of one angle far below the best angle at its position is that part seen at a wrong
  // angle (a round outline fits at any); peaks close to the best are kept, since occlusion
  // can make the right angle the second best.
  auto& best = b.workers[0].best;
  for (std::size_t t = 1; t < b.workers.size(); ++t) {
    for (std::size_t i = 0; i < area; ++i) best[i] = std::max(best[i], b.workers[t].best[i]);
  }
  b.peaks.clear();
  for (const auto& worker : b.workers) {
    for (const Pose& p : worker.candidates) {
      const auto i = static_cast<std::size_t>((static_cast<int>(p.y) - window.y) * w +
                                              static_cast<int>(p.x) - window.x);
      if (p.score >= best[i] - angle_peak_margin) b.peaks.push_back(p);
    }
  }
  // One candidate per peak in (x, y, angle, scale): the best within a pixel and a step.
  std::sort(b.peaks.begin(), b.peaks.end(),
            [](const Pose& a, const Pose& c) { return a.score > c.score; });
  const double scale_step = b.scales.size() > 1 ? b.scales[1] - b.scales[0] : 1;
  const std::size_t first = b.candidates.size();
  for (const Pose& p : b.peaks) {
    const bool near_better =
        std::any_of(b.candidates.begin() + static_cast<std::ptrdiff_t>(first), b.candidates.end(),
                    [&](const Pose& k) {
                      return std::abs(k.x - p.x) <= 1 && std::abs(k.y - p.y) <= 1 &&
                             std::abs(std::remainder(k.angle - p.angle, 2 * CV_PI)) <= 1.5 * step &&
                             std::abs(k.scale - p.scale) <= 1.5 * scale_step;
                    });
    if (near_better) continue;
    b.candidates.push_back(p);
    if (b.candidates.size() - first == static_cast<std::size_t>(o.max_candidates)) break;
  }
}

// Best pose over a window of positions for one (angle, scale); raises `best` in place.
void best_in_window(const DirectionField& f, const std::vector<Offset>& offsets, cv::Rect window,
                    double angle, double scale, bool ignore, float threshold, float greediness,
                    Pose& best) {
  for (int y = std::max(0, window.y); y < std::min(f.rows, window.y + window.height); ++y) {
    for (int x = std::max(0, window.x); x < std::min(f.cols, window.x + window.width); ++x) {
      const float s = score_pose(f, offsets, x, y, ignore,
                                 std::max(threshold, static_cast<float>(best.score)), greediness);
      if (s > best.score) best = {double(x), double(y), angle, scale, s, best.model, {}, 0};
    }
  }
}

// Follows a pose from level+1 to `level`: the pixels it covers plus `reach` around them,
// angles within one coarse step, then scales within one coarse step at the best angle.
// Returns false when nothing there reaches the threshold.
bool track(const ShapeModel& model, int level, int reach, const SearchOptions& o, Pose& pose,
           const Buffers& b, std::vector<Offset>& offsets) {
  const ModelLevel& ml = model.levels[static_cast<std::size_t>(level)];
  const ModelLevel& coarser = model.levels[static_cast<std::size_t>(level + 1)];
  const DirectionField& f = b.fields[static_cast<std::size_t>(level)];
  const double step = level_angle_step(ml, o.scale_max);
  const int k_angle =
      static_cast<int>(std::ceil(level_angle_step(coarser, o.scale_max) / step - 1e-9));
  const double slack = level >= coarse_tracking_level ? o.coarse_score_slack : tracking_slack;
  const float threshold = static_cast<float>(std::max(0.3, o.min_score - slack));
  const auto greediness = static_cast<float>(o.greediness);
  const bool ignore = o.polarity == Polarity::ignore;
  const int cx = static_cast<int>(pose.x) * 2, cy = static_cast<int>(pose.y) * 2;
  const cv::Rect window(cx - reach, cy - reach, 2 + 2 * reach, 2 + 2 * reach);
  Pose best = pose;
  best.score = -1;
  for (int ka = -k_angle; ka <= k_angle; ++ka) {
    make_offsets(ml, pose.angle + ka * step, pose.scale, f, offsets);
    best_in_window(f, offsets, window, pose.angle + ka * step, pose.scale, ignore, threshold,
                   greediness, best);
  }
  if (o.scale_max > o.scale_min) {
    const double scale_step = 1.0 / std::max(1.f, ml.radius_px);
    const int k_scale =
        static_cast<int>(std::ceil((1.0 / std::max(1.f, coarser.radius_px)) / scale_step - 1e-9));
    const Pose at = best;
    const cv::Rect around(static_cast<int>(at.x) - 1, static_cast<int>(at.y) - 1, 3, 3);
    for (int ks = -k_scale; ks <= k_scale; ++ks) {
      const double scale = std::clamp(at.scale + ks * scale_step, o.scale_min, o.scale_max);
      if (ks == 0 || scale == at.scale) continue;
      make_offsets(ml, at.angle, scale, f, offsets);
      best_in_window(f, offsets, around, at.angle, scale, ignore, threshold, greediness, best);
    }
  }
  if (best.score < threshold) return false;
  pose = best;
  return true;
}

// Mean direction agreement at a sub-pixel pose, from the full-resolution gradients.
double fine_score(const ModelLevel& ml, const cv::Mat& gx, const cv::Mat& gy, float min_contrast,
                  double x0, double y0, const cv::Matx22d& a, bool ignore) {
  const cv::Matx22d normal_map = a.inv().t();
  double sum = 0;
  for (std::size_t i = 0; i < ml.points.size(); ++i) {
    const cv::Vec2d q = a * cv::Vec2d(ml.points[i].x, ml.points[i].y);
    cv::Vec2d n = normal_map * cv::Vec2d(ml.directions[i].x, ml.directions[i].y);
    n /= cv::norm(n);
    const float x = static_cast<float>(x0 + q[0]), y = static_cast<float>(y0 + q[1]);
    const cv::Vec2f g = detail::sample_gradient(gx, gy, x, y);
    const double g_x = g[0], g_y = g[1];
    const double magnitude = std::sqrt(g_x * g_x + g_y * g_y);
    if (magnitude < min_contrast || magnitude == 0) continue;
    sum += agreement(static_cast<float>((n[0] * g_x + n[1] * g_y) / magnitude), 1.f, ignore);
  }
  return sum / static_cast<double>(ml.points.size());
}

enum class Fit { rigid, similarity, affine };

// Least-squares refinement on one level's edges: each model point is moved along its normal
// to the strongest edge of the same direction nearby, and the pose is fitted to these
// point-to-line distances (rigid: x, y, angle; similarity: and scale; affine: x, y and the
// 2x2 map, a plane seen tilted). Returns the parameters' covariance in `covariance`.
bool refine_on_level(const ModelLevel& ml, const cv::Mat& gx, const cv::Mat& gy, Fit fit,
                     bool ignore, float min_contrast, Pose& pose, cv::Matx66d& covariance,
                     int& params) {
  params = fit == Fit::rigid ? 3 : (fit == Fit::similarity ? 4 : 6);
  double sigma = 1.0;
  cv::Matx66d normal;
  double rss = 0;
  int used = 0;
  for (int iteration = 0; iteration < 8; ++iteration) {
    const int reach = iteration == 0 ? 3 : 2;
    const double c = std::cos(pose.angle), s = std::sin(pose.angle);
    const cv::Matx22d a = fit == Fit::affine ? pose.affine : cv::Matx22d(c, -s, s, c) * pose.scale;
    // Normals follow the inverse transpose of the map.
    const cv::Matx22d normal_map = a.inv().t();
    normal = cv::Matx66d::zeros();
    cv::Vec6d rhs;
    rss = 0;
    used = 0;
    for (std::size_t i = 0; i < ml.points.size(); ++i) {
      const cv::Vec2d p(ml.points[i].x, ml.points[i].y);
      const cv::Vec2d q = cv::Vec2d(pose.x, pose.y) + a * p;
      cv::Vec2d n = normal_map * cv::Vec2d(ml.directions[i].x, ml.directions[i].y);
      n /= cv::norm(n);
      const float nx = static_cast<float>(n[0]), ny = static_cast<float>(n[1]);
      float values[7];
      int best = -1;
      for (int t = -reach; t <= reach; ++t) {
        const float x = static_cast<float>(q[0]) + t * nx, y = static_cast<float>(q[1]) + t * ny;
        const cv::Vec2f g = detail::sample_gradient(gx, gy, x, y);
        float v = nx * g[0] + ny * g[1];
        if (ignore) v = std::abs(v);
        values[t + reach] = v;
        if (best < 0 || v > values[best]) best = t + reach;
      }
      if (best == 0 || best == 2 * reach || values[best] < min_contrast) continue;
      const double t =
          best - reach + detail::parabola_peak(values[best - 1], values[best], values[best + 1]);
      // The edge found must run the model's way: a strong edge across the normal projects a
      // large gradient too, and belongs to something else.
      const auto ex = static_cast<float>(q[0] + t * n[0]), ey = static_cast<float>(q[1] + t * n[1]);
      const cv::Vec2f eg = detail::sample_gradient(gx, gy, ex, ey);
      const double egx = eg[0], egy = eg[1], along = n[0] * egx + n[1] * egy;
      // |along| < agreement * |eg|, squared.
      if (along * along < min_edge_agreement * min_edge_agreement * (egx * egx + egy * egy)) {
        continue;
      }
      if (iteration > 0 && std::abs(t) > 3 * sigma) continue;
      cv::Vec6d j;
      if (fit == Fit::affine) {
        j = cv::Vec6d(n[0], n[1], n[0] * p[0], n[0] * p[1], n[1] * p[0], n[1] * p[1]);
      } else {
        // d(q)/d(angle) = scale * R' p, d(q)/d(scale) = R p.
        const double rx = c * p[0] - s * p[1], ry = s * p[0] + c * p[1];
        j = cv::Vec6d(n[0], n[1], pose.scale * (-n[0] * ry + n[1] * rx), n[0] * rx + n[1] * ry, 0,
                      0);
      }
      for (int r = 0; r < params; ++r) {
        rhs[r] += j[r] * t;
        for (int k = 0; k < params; ++k) normal(r, k) += j[r] * j[k];
      }
      rss += t * t;
      ++used;
    }
    if (used < 2 * params + 2) return false;
    for (int r = params; r < 6; ++r) normal(r, r) = 1;
    const cv::Vec6d delta = normal.solve(rhs, cv::DECOMP_CHOLESKY);
    for (int r = 0; r < 6; ++r) {
      if (!std::isfinite(delta[r])) return false;
    }
    pose.x += delta[0];
    pose.y += delta[1];
    if (fit == Fit::affine) {
      pose.affine += cv::Matx22d(delta[2], delta[3], delta[4], delta[5]);
    } else {
      pose.angle += delta[2];
      if (fit == Fit::similarity) pose.scale += delta[3];
    }
    sigma = std::max(0.25, std::sqrt(rss / used));
    if (std::abs(delta[0]) + std::abs(delta[1]) < 1e-3 &&
        std::abs(delta[2]) + std::abs(delta[3]) + std::abs(delta[4]) + std::abs(delta[5]) < 1e-5) {
      break;
    }
  }
  const double variance = std::max(1e-8, rss / std::max(1, used - params));
  covariance = normal.inv(cv::DECOMP_CHOLESKY) * variance;
  for (int r = params; r < 6; ++r) covariance(r, r) = 0;
  return true;
}

// Refines a pose tracked down to `from_level` on that level and every finer one, and fills
// the match's pose, tilt and standard errors. False when the fit fails or leaves the range.
bool refine(const ShapeModel& model, int from_level, const SearchOptions& o, const Buffers& b,
            Pose& pose, Match& out) {
  const bool ignore = o.polarity == Polarity::ignore;
  const float min_contrast = min_contrast_of(model, o);
  const bool tilted = o.max_tilt_deg > 0;
  const Fit fit = tilted ? Fit::affine : (o.scale_max > o.scale_min ? Fit::similarity : Fit::rigid);
  cv::Matx66d cov;
  int params = 0;
  // Fit on every level from the one tracked to down to full resolution: the capture range
  // of the fit (a few pixels) is larger on coarser levels.
  for (int level = from_level; level >= 0; --level) {
    // Untilted, a pose from level 1 is within full-resolution reach: fit there only.
    const auto l = static_cast<std::size_t>(level);
    if (tilted && level == from_level) {
      // The affine map has two more degrees of freedom to go astray with: settle the pose
      // as a similarity first.
      if (!refine_on_level(model.levels[l], b.gx[l], b.gy[l], Fit::similarity, ignore, min_contrast,
                           pose, cov, params)) {
        return false;
      }
      const double c = std::cos(pose.angle), s = std::sin(pose.angle);
      pose.affine = cv::Matx22d(c, -s, s, c) * pose.scale;
    }
    if ((tilted || level == 0) && !refine_on_level(model.levels[l], b.gx[l], b.gy[l], fit, ignore,
                                                   min_contrast, pose, cov, params)) {
      return false;
    }
    // A pose that fits no better than this on a coarse level will not pass at the end.
    if (tilted && level > 0 &&
        fine_score(model.levels[l], b.gx[l], b.gy[l], min_contrast, pose.x, pose.y, pose.affine,
                   ignore) < o.min_score - tracking_slack) {
      return false;
    }
    if (level > 0) {
      pose.x = detail::from_level(static_cast<float>(pose.x), 1);
      pose.y = detail::from_level(static_cast<float>(pose.y), 1);
    }
  }
  // (x, y, angle, scale) and their covariance, from the fitted parameters.
  cv::Matx<double, 4, 6> jacobian = cv::Matx<double, 4, 6>::zeros();
  jacobian(0, 0) = jacobian(1, 1) = 1;
  if (tilted) {
    if (cv::determinant(pose.affine) <= 0) return false;
    // The angle is the model x axis' direction in the image; the scale is the plane's own,
    // the larger singular value (the smaller one is foreshortened by the tilt).
    const double a = pose.affine(0, 0), c = pose.affine(1, 0), r2 = a * a + c * c;
    pose.angle = std::atan2(c, a);
    jacobian(2, 2) = -c / r2;
    jacobian(2, 4) = a / r2;
    cv::Matx22d u, vt;
    cv::Vec2d w;
    cv::SVD::compute(pose.affine, w, u, vt);
    pose.scale = w[0];
    // d(w0) = u0^T d(A) v0.
    jacobian(3, 2) = u(0, 0) * vt(0, 0);
    jacobian(3, 3) = u(0, 0) * vt(0, 1);
    jacobian(3, 4) = u(1, 0) * vt(0, 0);
    jacobian(3, 5) = u(1, 0) * vt(0, 1);
    const double tilt = std::acos(std::clamp(w[1] / w[0], 0.0, 1.0));
    if (tilt > o.max_tilt_deg * deg) return false;
    out.tilt_deg = tilt / deg;
    out.transform = pose.affine;
  } else {
    jacobian(2, 2) = jacobian(3, 3) = 1;
    const double c = std::cos(pose.angle), s = std::sin(pose.angle);
    out.transform = cv::Matx22d(c, -s, s, c) * pose.scale;
  }
  if (pose.scale < o.scale_min * (1 - 0.02) || pose.scale > o.scale_max * (1 + 0.02)) return false;
  out.covariance = jacobian * cov * jacobian.t();
  out.sigma_x_px = std::sqrt(out.covariance(0, 0));
  out.sigma_y_px = std::sqrt(out.covariance(1, 1));
  out.sigma_angle_deg = std::sqrt(out.covariance(2, 2)) / deg;
  out.sigma_scale = std::sqrt(out.covariance(3, 3));
  return true;
}

// Overlap of a match with the ones kept before it: the fraction of its edge points lying on
// edges they already explain (within about a pixel). Two parts overlapping in the image share
// few edges; a second match on one part shares most of them.
double shared_edges(const std::vector<cv::Point2f>& points, const cv::Mat& explained) {
  if (points.empty()) return 0;
  int shared = 0;
  for (const auto& p : points) {
    const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
    if (x >= 0 && y >= 0 && x < explained.cols && y < explained.rows &&
        explained.at<std::uint8_t>(y, x)) {
      ++shared;
    }
  }
  return static_cast<double>(shared) / static_cast<double>(points.size());
}

void explain(const std::vector<cv::Point2f>& points, cv::Mat& explained) {
  for (const auto& p : points) {
    const int x = static_cast<int>(std::lround(p.x)), y = static_cast<int>(std::lround(p.y));
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (x + dx >= 0 && y + dy >= 0 && x + dx < explained.cols && y + dy < explained.rows) {
          explained.at<std::uint8_t>(y + dy, x + dx) = 1;
        }
      }
    }
  }
}

// Half the model's extent across its principal axis (its radius if round): two elongated parts
// crossing can lie with their origins well inside the radius, never inside this.
double narrow_half_width_px(const ModelLevel& level) {
  cv::Matx22d second_moment = cv::Matx22d::zeros();
  for (const auto& p : level.points) {
    second_moment += cv::Matx22d(p.x * p.x, p.x * p.y, p.x * p.y, p.y * p.y);
  }
  cv::Vec2d eigenvalues;
  cv::Matx22d eigenvectors;
  cv::eigen(second_moment, eigenvalues, eigenvectors);
  // Rows are eigenvectors, the larger eigenvalue first: the second row is the narrow axis.
  double extent = 0;
  for (const auto& p : level.points) {
    extent = std::max(extent, std::abs(eigenvectors(1, 0) * p.x + eigenvectors(1, 1) * p.y));
  }
  return extent;
}

// Runs body(i, worker) for every i in [0, n), spread over up to `threads` threads, each with
// its own worker's buffers. Each i writes only its own result, so the outcome does not depend
// on the number of threads.
template <class Body>
void for_each_parallel(int n, int threads, Buffers& b, const Body& body) {
  threads = std::max(1, std::min(threads, n));
  if (b.workers.size() < static_cast<std::size_t>(threads)) {
    b.workers.resize(static_cast<std::size_t>(threads));
  }
  const auto run = [&](int t) {
    for (int i = t; i < n; i += threads) body(i, b.workers[static_cast<std::size_t>(t)]);
  };
  if (threads == 1) {
    run(0);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(run, t);
  run(0);
  for (auto& th : pool) th.join();
}

// The angle as start + [0, 360): a match refined past the end of a partial range lies
// outside it (and is dropped by the caller).
double wrap_angle_deg(double angle_deg, const SearchOptions& o) {
  double a = std::fmod(angle_deg - o.angle_start_deg, 360.0);
  if (a < 0) a += 360;
  return o.angle_start_deg + a;
}

}  // namespace

std::vector<Match> ShapeMatcher::find(const cv::Mat& image, const std::vector<ShapeModel>& models,
                                      const SearchOptions& options) {
  validate(image, models, options);
  Buffers& b = *buffers_;
  prepare(image, models, options, b);
  const cv::Rect roi = options.roi.empty() ? cv::Rect(0, 0, image.cols, image.rows) : options.roi;

  // views_of: the views a group's first model's candidates are tracked with (null for every
  // other model); group_of: a model's group's first model, itself when in no group. The
  // coarse levels search only the models that stand for themselves.
  std::vector<const std::vector<int>*> views_of(models.size(), nullptr);
  std::vector<int> group_of(models.size());
  std::iota(group_of.begin(), group_of.end(), 0);
  for (const auto& group : options.view_groups) {
    for (const int m : group) group_of[static_cast<std::size_t>(m)] = group.front();
    if (group.size() > 1) views_of[static_cast<std::size_t>(group.front())] = &group;
  }
  b.candidates.clear();
  for (std::size_t m = 0; m < models.size(); ++m) {
    if (group_of[m] == static_cast<int>(m)) {
      coarse_candidates(models[m], static_cast<int>(m), options, roi, b);
    }
  }
  // The budget goes to the best candidates, a sparse model's discounted: on clutter a model's
  // coarse score spreads as 1 / sqrt(its points), so a model with few points on its top level
  // (a leaning view's) would fill the budget with clutter that outscores other models' true
  // poses. Among models with enough points the score alone ranks (ranking them all by
  // significance cost the brake discs 10 of 120 parts, measured).
  std::vector<double> significance(models.size());
  for (std::size_t m = 0; m < models.size(); ++m) {
    const auto points = static_cast<double>(models[m].levels.back().points.size());
    significance[m] = std::sqrt(std::min(1.0, points / sparse_top_points));
  }
  std::sort(b.candidates.begin(), b.candidates.end(), [&](const Pose& a, const Pose& c) {
    return a.score * significance[static_cast<std::size_t>(a.model)] >
           c.score * significance[static_cast<std::size_t>(c.model)];
  });
  const auto budget = static_cast<std::size_t>(options.max_candidates);
  if (b.candidates.size() > budget) b.candidates.resize(budget);

  // Each candidate is followed down the levels on its own (and in parallel): a candidate of
  // a group's first model down to the level its views are told apart on, where it becomes one
  // candidate per view, each followed on down (two passes; `first` marks the first).
  // The coarsest level localises least well, along an elongated part's axis worst (its ends
  // decide there): the first step down looks four pixels around. Tilted, the rigid model fits
  // coarse levels only: the least-squares fit takes over on the finest level of radius <=
  // max_rigid_radius_px.
  auto finest_tracked = [&](const ShapeModel& model) {
    const int top = static_cast<int>(model.levels.size()) - 1;
    int last = std::min(1, top);
    if (options.max_tilt_deg > 0) {
      while (last < top &&
             model.levels[static_cast<std::size_t>(last)].radius_px > max_rigid_radius_px) {
        ++last;
      }
    }
    return last;
  };
  auto views_from = [&](const Pose& p) {
    return std::min(view_level,
                    static_cast<int>(models[static_cast<std::size_t>(p.model)].levels.size()) - 2);
  };
  auto follow = [&](std::vector<Pose>& poses, bool first) {
    std::vector<char> alive(poses.size(), 0);
    for_each_parallel(
        static_cast<int>(poses.size()), options.threads, b, [&](int i, Buffers::Worker& worker) {
          Pose& pose = poses[static_cast<std::size_t>(i)];
          const ShapeModel& model = models[static_cast<std::size_t>(pose.model)];
          const bool grouped = views_of[static_cast<std::size_t>(pose.model)];
          const int top = static_cast<int>(model.levels.size()) - 1;
          const int last = finest_tracked(model);
          const int from = first ? top - 1 : pose.level - 1;
          const int to = first && grouped ? std::max(last, views_from(pose) + 1) : last;
          bool tracked = true;
          for (int level = from; level >= to && tracked; --level) {
            tracked =
                track(model, level, level == top - 1 ? 4 : 1, options, pose, b, worker.offsets);
            if (tracked) pose.level = level;
          }
          alive[static_cast<std::size_t>(i)] = tracked ? 1 : 0;
        });
    std::size_t n = 0;
    for (std::size_t i = 0; i < poses.size(); ++i) {
      if (alive[i]) poses[n++] = poses[i];
    }
    poses.resize(n);
  };
  follow(b.candidates, true);
  // Coarse peaks often converge on one pose: each is split into the views once.
  std::sort(b.candidates.begin(), b.candidates.end(), [](const Pose& a, const Pose& c) {
    return std::tie(a.model, a.level, a.x, a.y, a.angle, a.scale) <
           std::tie(c.model, c.level, c.x, c.y, c.angle, c.scale);
  });
  b.candidates.erase(std::unique(b.candidates.begin(), b.candidates.end(),
                                 [](const Pose& a, const Pose& c) {
                                   return a.model == c.model && a.level == c.level && a.x == c.x &&
                                          a.y == c.y && a.angle == c.angle && a.scale == c.scale;
                                 }),
                     b.candidates.end());
  b.tracked.clear();
  b.by_view.clear();
  for (const Pose& p : b.candidates) {
    const auto* views = views_of[static_cast<std::size_t>(p.model)];
    if (!views || p.level > views_from(p) + 1) {
      b.tracked.push_back(p);
      continue;
    }
    for (const int v : *views) {
      if (static_cast<int>(models[static_cast<std::size_t>(v)].levels.size()) <= p.level) continue;
      Pose q = p;
      q.model = v;
      b.by_view.push_back(q);
    }
  }
  follow(b.by_view, false);
  b.tracked.insert(b.tracked.end(), b.by_view.begin(), b.by_view.end());

  // Several coarse candidates often converge on one part (at each angle of a symmetric one):
  // refine the best of those at one position only; matches this close are one part anyway.
  // Of a group's views there, the best two: the view tracked best is not always the one
  // that fits best (on `binpick bench detector`'s piles, one lost 4 of the 64 parts two find).
  std::sort(b.tracked.begin(), b.tracked.end(),
            [](const Pose& a, const Pose& c) { return a.score > c.score; });
  b.refined.clear();
  for (const Pose& pose : b.tracked) {
    int same_model = 0, same_group = 0;
    for (const Pose& p : b.refined) {
      if (p.level != pose.level || std::abs(p.x - pose.x) > 1 || std::abs(p.y - pose.y) > 1)
        continue;
      same_model += p.model == pose.model ? 1 : 0;
      same_group += group_of[static_cast<std::size_t>(p.model)] ==
                            group_of[static_cast<std::size_t>(pose.model)]
                        ? 1
                        : 0;
    }
    if (same_model == 0 && same_group < refined_views_per_position) b.refined.push_back(pose);
  }

  const bool ignore = options.polarity == Polarity::ignore;
  std::vector<std::optional<Match>> refined(b.refined.size());
  for_each_parallel(
      static_cast<int>(b.refined.size()), options.threads, b, [&](int i, Buffers::Worker&) {
        Pose pose = b.refined[static_cast<std::size_t>(i)];
        const ShapeModel& model = models[static_cast<std::size_t>(pose.model)];
        Match m;
        if (!refine(model, pose.level, options, b, pose, m)) return;
        pose.score =
            fine_score(model.levels.front(), b.gx[0], b.gy[0], min_contrast_of(model, options),
                       pose.x, pose.y, m.transform, ignore);
        if (pose.score < options.min_score) return;
        if (!roi.contains(cv::Point2d(pose.x, pose.y))) return;
        m.x_px = pose.x;
        m.y_px = pose.y;
        m.angle_deg = wrap_angle_deg(pose.angle / deg, options);
        if (m.angle_deg >= options.angle_start_deg + options.angle_extent_deg) return;
        m.scale = pose.scale;
        m.score = pose.score;
        m.model_id = pose.model;
        refined[static_cast<std::size_t>(i)] = m;
      });
  std::vector<Match> found;
  for (const auto& m : refined) {
    if (m) found.push_back(*m);
  }
  std::sort(found.begin(), found.end(),
            [](const Match& a, const Match& c) { return a.score > c.score; });

  std::vector<double> half_width_px;
  half_width_px.reserve(models.size());
  for (const auto& model : models) {
    half_width_px.push_back(narrow_half_width_px(model.levels.front()));
  }
  std::vector<Match> kept;
  b.explained.create(image.size(), CV_8UC1);
  b.explained.setTo(0);
  for (const Match& m : found) {
    const ShapeModel& model = models[static_cast<std::size_t>(m.model_id)];
    // Two parts cannot lie with their origins this close; a second match there (say, a part
    // of the model on the other side of a symmetric part) is one on the same part.
    const double too_close_px =
        duplicate_origin_fraction * half_width_px[static_cast<std::size_t>(m.model_id)] * m.scale;
    const bool duplicate = std::any_of(kept.begin(), kept.end(), [&](const Match& k) {
      return std::hypot(k.x_px - m.x_px, k.y_px - m.y_px) < too_close_px;
    });
    if (duplicate) continue;
    const auto points = model_points_at(model, m);
    if (shared_edges(points, b.explained) > options.max_overlap) continue;
    kept.push_back(m);
    explain(points, b.explained);
    if (options.num_matches > 0 && static_cast<int>(kept.size()) == options.num_matches) break;
  }
  return kept;
}

std::vector<Match> find_shape_models(const cv::Mat& image, const std::vector<ShapeModel>& models,
                                     const SearchOptions& options) {
  ShapeMatcher matcher;
  return matcher.find(image, models, options);
}

}  // namespace binpick::vision
