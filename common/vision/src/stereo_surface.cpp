#include "binpick/vision/stereo_surface.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <unordered_map>

namespace binpick::vision {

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

std::int64_t cell_key(std::int64_t i, std::int32_t j) {
  return (i << 32) ^ static_cast<std::uint32_t>(j);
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

  // Per cell of the grid (rectified frame x, y): the depths of its pixels.
  struct Cell {
    std::vector<float> z;
    double x = 0, y = 0;
  };
  std::unordered_map<std::int64_t, Cell> cells;
  const double fb = m.focal * m.baseline;
  const double cell = m.options.cell_size;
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
      auto& c = cells[cell_key(static_cast<std::int64_t>(std::floor(x / cell)),
                               static_cast<std::int32_t>(std::floor(y / cell)))];
      c.z.push_back(static_cast<float>(z));
      c.x += x;
      c.y += y;
    }
  }
  // Each cell's median depth, where its pixels agree.
  std::unordered_map<std::int64_t, float> cell_depth;
  for (auto& [key, c] : cells) {
    const auto n = c.z.size();
    if (n < static_cast<std::size_t>(m.options.min_cell_pixels)) continue;
    std::sort(c.z.begin(), c.z.end());
    if (c.z[3 * n / 4] - c.z[n / 4] > m.options.max_cell_spread) continue;
    cell_depth[key] = c.z[n / 2];
  }
  // Patches: cells joined to a neighbour of like depth. A patch smaller than min_patch_cells
  // is a mismatch (a surface the gripper could meet spans centimetres).
  std::unordered_map<std::int64_t, int> patch_of;
  std::vector<int> patch_size;
  for (const auto& [seed, seed_z] : cell_depth) {
    if (patch_of.contains(seed)) continue;
    const int patch = static_cast<int>(patch_size.size());
    patch_size.push_back(0);
    std::vector<std::int64_t> stack{seed};
    patch_of[seed] = patch;
    while (!stack.empty()) {
      const std::int64_t key = stack.back();
      stack.pop_back();
      ++patch_size[static_cast<std::size_t>(patch)];
      const float z = cell_depth.at(key);
      const std::int64_t i = key >> 32;
      const auto j = static_cast<std::int32_t>(key & 0xffffffff);
      for (int di = -1; di <= 1; ++di) {
        for (int dj = -1; dj <= 1; ++dj) {
          const auto next = cell_key(i + di, j + dj);
          const auto it = cell_depth.find(next);
          if (it == cell_depth.end() || patch_of.contains(next) ||
              std::abs(it->second - z) >= m.options.neighbour_depth) {
            continue;
          }
          patch_of[next] = patch;
          stack.push_back(next);
        }
      }
    }
  }
  const auto supported = [&](std::int64_t key, float) {
    return patch_size[static_cast<std::size_t>(patch_of.at(key))] >= m.options.min_patch_cells;
  };
  std::vector<Eigen::Vector3f> out;
  out.reserve(cell_depth.size());
  for (const auto& [key, z] : cell_depth) {
    if (!supported(key, z)) continue;
    const Cell& c = cells.at(key);
    const auto n = static_cast<double>(c.z.size());
    double mean_z = 0;
    for (const float zi : c.z) mean_z += zi;
    mean_z /= n;
    // The cell's mean ray at its median depth.
    const Eigen::Vector3d rectified(c.x / n * z / mean_z, c.y / n * z / mean_z, z);
    out.push_back((m.rectified_to_left * rectified).cast<float>());
  }
  return out;
}

}  // namespace binpick::vision
