#include "binpick/vision/stereo_surface.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace binpick::vision {

namespace {
// A valid pixel's point in the rectified frame and the grid cell it falls in.
struct Sample {
  double x, y;
  float z;
  int cell;
};
}  // namespace

struct SurfaceMeasurer::Maps {
  SurfaceOptions options;
  cv::Size input, reduced;
  cv::Mat left_x, left_y, right_x, right_y;
  Eigen::Matrix3d rectified_to_left;  // R1 transposed
  double focal = 0, cx = 0, cy = 0, baseline = 0;
  int min_disparity = 0, disparities = 16;
  cv::Ptr<cv::StereoSGBM> matcher;
};

namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("SurfaceMeasurer: " + what);
}

cv::Matx33d intrinsics(const geometry::CameraModel& c) {
  return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1};
}

cv::Mat distortion(const geometry::CameraModel& c) {
  return cv::Mat(c.distortion.size(), 1, CV_64F, const_cast<double*>(c.distortion.data())).clone();
}

}  // namespace

SurfaceMeasurer::SurfaceMeasurer(const geometry::StereoRig& rig, const SurfaceOptions& options)
    : maps_(std::make_unique<Maps>()) {
  const SurfaceOptions& o = options;
  require(o.image_scale >= 0.25 && o.image_scale <= 1, "image_scale: expected 0.25..1");
  require(o.min_depth > 0 && o.min_depth < o.max_depth,
          "min_depth/max_depth: expected 0 < min_depth < max_depth");
  require(o.block_size >= 3 && o.block_size <= 11 && o.block_size % 2 == 1,
          "block_size: expected an odd number 3..11");
  require(o.cell_size > 0, "cell_size: expected > 0");
  require(o.presmooth_sigma_px > 0, "presmooth_sigma_px: expected > 0");
  require(o.min_patch_cells >= 1, "min_patch_cells: expected >= 1");
  require(o.neighbour_depth > 0, "neighbour_depth: expected > 0");
  require(o.min_cell_pixels >= 1, "min_cell_pixels: expected >= 1");
  require(rig.left.width == rig.right.width && rig.left.height == rig.right.height,
          "rig: the left and right images differ in size");
  auto& m = *maps_;
  m.options = o;
  m.input = cv::Size(rig.left.width, rig.left.height);
  m.reduced = cv::Size(static_cast<int>(std::lround(m.input.width * o.image_scale)),
                       static_cast<int>(std::lround(m.input.height * o.image_scale)));
  // OpenCV's (R, T) take left-camera points to right-camera ones.
  const Eigen::Isometry3d left_in_right = rig.right_in_left.inverse();
  const Eigen::Vector3d t = left_in_right.translation();
  require(std::abs(t.x()) > 2 * std::hypot(t.y(), t.z()),
          "rig.right_in_left: the right camera is not beside the left one");
  cv::Matx33d r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = left_in_right.linear()(i, j);
  }
  const cv::Vec3d tv(t.x(), t.y(), t.z());
  cv::Mat r1, r2, p1, p2, q;
  const cv::Matx33d k1 = intrinsics(rig.left), k2 = intrinsics(rig.right);
  const cv::Mat d1 = distortion(rig.left), d2 = distortion(rig.right);
  cv::stereoRectify(k1, d1, k2, d2, m.input, r, tv, r1, r2, p1, p2, q, cv::CALIB_ZERO_DISPARITY, 0,
                    m.reduced);
  cv::initUndistortRectifyMap(k1, d1, r1, p1, m.reduced, CV_16SC2, m.left_x, m.left_y);
  cv::initUndistortRectifyMap(k2, d2, r2, p2, m.reduced, CV_16SC2, m.right_x, m.right_y);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m.rectified_to_left(i, j) = r1.at<double>(j, i);
  }
  m.focal = p1.at<double>(0, 0);
  m.cx = p1.at<double>(0, 2);
  m.cy = p1.at<double>(1, 2);
  m.baseline = -p2.at<double>(0, 3) / p2.at<double>(0, 0);
  require(m.baseline > 0, "rig.right_in_left: the right camera is not to the left camera's right");
  const double near = m.focal * m.baseline / o.min_depth;
  const double far = m.focal * m.baseline / o.max_depth;
  m.min_disparity = static_cast<int>(std::floor(far));
  m.disparities = std::max(16, (static_cast<int>(std::ceil(near - far)) + 15) / 16 * 16);
  const int area = o.block_size * o.block_size;
  // Five paths: three (MODE_SGBM_3WAY) take half the time (7 against 15 ms on a fine pair
  // here), but their noisier surface cost the hub cell picks (94 of 100 -> 91 and 92).
  m.matcher =
      cv::StereoSGBM::create(m.min_disparity, m.disparities, o.block_size, 8 * area, 32 * area, 1,
                             0, o.uniqueness_percent, 100, 2, cv::StereoSGBM::MODE_SGBM);
}

SurfaceMeasurer::~SurfaceMeasurer() = default;
SurfaceMeasurer::SurfaceMeasurer(SurfaceMeasurer&&) noexcept = default;
SurfaceMeasurer& SurfaceMeasurer::operator=(SurfaceMeasurer&&) noexcept = default;

const SurfaceOptions& SurfaceMeasurer::options() const { return maps_->options; }

std::vector<Eigen::Vector3f> SurfaceMeasurer::measure(const cv::Mat& left,
                                                      const cv::Mat& right) const {
  const auto& m = *maps_;
  for (const auto& [image, name] : {std::pair{&left, "left"}, std::pair{&right, "right"}}) {
    if (image->type() != CV_8UC1 || image->size() != m.input) {
      throw std::invalid_argument(std::string("SurfaceMeasurer::measure: ") + name +
                                  ": expected CV_8UC1 of " + std::to_string(m.input.width) + "x" +
                                  std::to_string(m.input.height));
    }
  }
  // Smoothed first: the reduced images sample the full ones, and aliased noise would match.
  cv::Mat smooth_left, smooth_right, rl, rr, padded_left, padded_right, padded;
  const double sigma = m.options.presmooth_sigma_px;
  cv::GaussianBlur(left, smooth_left, cv::Size(), sigma);
  cv::GaussianBlur(right, smooth_right, cv::Size(), sigma);
  cv::remap(smooth_left, rl, m.left_x, m.left_y, cv::INTER_LINEAR);
  cv::remap(smooth_right, rr, m.right_x, m.right_y, cv::INTER_LINEAR);
  // SGBM leaves the first min + count disparity columns unmatched (their whole range would
  // reach past the right image's edge); disparities are a large share of the width here, so
  // both images are padded by that much and what falls in the padding fails uniqueness.
  const int pad = m.min_disparity + m.disparities;
  cv::copyMakeBorder(rl, padded_left, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::copyMakeBorder(rr, padded_right, 0, 0, pad, 0, cv::BORDER_CONSTANT, cv::Scalar(0));
  m.matcher->compute(padded_left, padded_right, padded);
  const cv::Mat disparity = padded.colRange(pad, padded.cols);
  // Where the left image has no texture, the match is the smoothness term's guess.
  const auto min_texture = static_cast<float>(m.options.min_texture);
  cv::Mat texture;
  if (min_texture > 0) {
    cv::Mat gx, gy;
    cv::Sobel(rl, gx, CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(rl, gy, CV_32F, 0, 1, 3, 1.0 / 8);
    cv::magnitude(gx, gy, texture);
    cv::boxFilter(texture, texture, -1, cv::Size(m.options.block_size, m.options.block_size));
  }

  // Each valid pixel's point (rectified frame) and the grid cell it falls in. The grid spans
  // what the depth range lets the reduced image see, so a cell is an index, not a key.
  const double fb = m.focal * m.baseline;
  const double cell = m.options.cell_size;
  // Cells from the image's edge to its centre at the depth range's ends, a cell to spare.
  const auto cell_range = [&](double centre, int size, int& lowest) {
    double low = 0, high = 0;
    for (const double z : {m.options.min_depth, m.options.max_depth}) {
      for (const double edge : {0.0, static_cast<double>(size)}) {
        const double c = (edge - centre) * z / (m.focal * cell);
        low = std::min(low, c);
        high = std::max(high, c);
      }
    }
    lowest = static_cast<int>(std::floor(low)) - 1;
    return static_cast<int>(std::ceil(high)) - lowest + 2;
  };
  int i0 = 0, j0 = 0;
  const int columns = cell_range(m.cx, disparity.cols, i0);
  const int rows = cell_range(m.cy, disparity.rows, j0);
  const auto cells = static_cast<std::size_t>(columns) * static_cast<std::size_t>(rows);
  std::vector<Sample> samples;
  for (int v = 0; v < disparity.rows; ++v) {
    const auto* row = disparity.ptr<std::int16_t>(v);
    const auto* tex = min_texture > 0 ? texture.ptr<float>(v) : nullptr;
    for (int u = 0; u < disparity.cols; ++u) {
      if (tex != nullptr && tex[u] < min_texture) continue;
      const double d = row[u] / 16.0;
      // Invalid (below the range), or at either end of it (saturated), or matched into the
      // padding: no pixel of the right image is there.
      if (d <= m.min_disparity + 1 || d >= m.min_disparity + m.disparities - 1 || u - d < 0) {
        continue;
      }
      const double z = fb / d;
      if (z < m.options.min_depth || z > m.options.max_depth) continue;
      const double x = (u - m.cx) * z / m.focal, y = (v - m.cy) * z / m.focal;
      const int i = static_cast<int>(std::floor(x / cell)) - i0;
      const int j = static_cast<int>(std::floor(y / cell)) - j0;
      samples.push_back({x, y, static_cast<float>(z), j * columns + i});
    }
  }
  // The samples in cell order (a counting sort): each cell's depths lie together.
  std::vector<std::size_t> first(cells + 1, 0);
  for (const auto& p : samples) ++first[static_cast<std::size_t>(p.cell) + 1];
  for (std::size_t c = 0; c < cells; ++c) first[c + 1] += first[c];
  std::vector<float> z_sorted(samples.size());
  std::vector<double> sum_x(cells, 0), sum_y(cells, 0);
  {
    std::vector<std::size_t> next(first.begin(), first.end() - 1);
    for (const auto& p : samples) {
      const auto c = static_cast<std::size_t>(p.cell);
      z_sorted[next[c]++] = p.z;
      sum_x[c] += p.x;
      sum_y[c] += p.y;
    }
  }
  // Each cell's median depth, where its pixels agree (NaN: no depth).
  std::vector<float> cell_depth(cells, std::numeric_limits<float>::quiet_NaN());
  for (std::size_t c = 0; c < cells; ++c) {
    const std::size_t n = first[c + 1] - first[c];
    if (n < static_cast<std::size_t>(m.options.min_cell_pixels)) continue;
    float* z = z_sorted.data() + first[c];
    std::sort(z, z + n);
    if (z[3 * n / 4] - z[n / 4] > m.options.max_cell_spread) continue;
    cell_depth[c] = z[n / 2];
  }
  // Patches: cells joined to a neighbour of like depth. A patch smaller than min_patch_cells
  // is a mismatch (a surface the gripper could meet spans centimetres).
  std::vector<int> patch_of(cells, -1);
  std::vector<int> patch_size;
  std::vector<int> stack;
  for (std::size_t seed = 0; seed < cells; ++seed) {
    if (std::isnan(cell_depth[seed]) || patch_of[seed] >= 0) continue;
    const int patch = static_cast<int>(patch_size.size());
    patch_size.push_back(0);
    stack.assign(1, static_cast<int>(seed));
    patch_of[seed] = patch;
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      ++patch_size[static_cast<std::size_t>(patch)];
      const float z = cell_depth[static_cast<std::size_t>(c)];
      const int i = c % columns, j = c / columns;
      for (int dj = -1; dj <= 1; ++dj) {
        for (int di = -1; di <= 1; ++di) {
          if (i + di < 0 || i + di >= columns || j + dj < 0 || j + dj >= rows) continue;
          const auto next = static_cast<std::size_t>(j + dj) * static_cast<std::size_t>(columns) +
                            static_cast<std::size_t>(i + di);
          // NaN compares false: a cell without depth is never joined.
          if (patch_of[next] >= 0 ||
              !(std::abs(cell_depth[next] - z) < m.options.neighbour_depth)) {
            continue;
          }
          patch_of[next] = patch;
          stack.push_back(static_cast<int>(next));
        }
      }
    }
  }
  std::vector<Eigen::Vector3f> out;
  for (std::size_t c = 0; c < cells; ++c) {
    if (patch_of[c] < 0 ||
        patch_size[static_cast<std::size_t>(patch_of[c])] < m.options.min_patch_cells) {
      continue;
    }
    const double z = cell_depth[c];
    const auto n = static_cast<double>(first[c + 1] - first[c]);
    double mean_z = 0;
    for (std::size_t k = first[c]; k < first[c + 1]; ++k) mean_z += z_sorted[k];
    mean_z /= n;
    // The cell's mean ray at its median depth.
    const Eigen::Vector3d rectified(sum_x[c] / n * z / mean_z, sum_y[c] / n * z / mean_z, z);
    out.push_back((m.rectified_to_left * rectified).cast<float>());
  }
  return out;
}

}  // namespace binpick::vision
