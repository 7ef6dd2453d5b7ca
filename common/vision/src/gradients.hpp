// Image gradients shared by training and search: both must use the same operator so that
// the small biases of sub-pixel edge location cancel between model and image.
#pragma once

#include <cmath>
#include <opencv2/core.hpp>

namespace binpick::vision::detail {

struct GradientScratch {
  cv::Mat dx, dy;
};

// 3x3 Sobel scaled to grey levels per pixel (CV_32F), borders replicated.
void sobel_gradients(const cv::Mat& grey, cv::Mat& gx, cv::Mat& gy, GradientScratch& scratch);

// Bilinear sample of a CV_32F image; 0 outside.
inline float sample_bilinear(const cv::Mat& m, float x, float y) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  if (x0 < 0 || y0 < 0 || x0 + 1 >= m.cols || y0 + 1 >= m.rows) return 0.f;
  const float ax = x - fx, ay = y - fy;
  const float* r0 = m.ptr<float>(y0) + x0;
  const float* r1 = m.ptr<float>(y0 + 1) + x0;
  return (1 - ay) * ((1 - ax) * r0[0] + ax * r0[1]) + ay * ((1 - ax) * r1[0] + ax * r1[1]);
}

// Bilinear samples of the gradient's two parts (CV_32F, one size) at one point: the weights
// and addresses are worked out once for both. 0 outside.
inline cv::Vec2f sample_gradient(const cv::Mat& gx, const cv::Mat& gy, float x, float y) {
  const float fx = std::floor(x), fy = std::floor(y);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  if (x0 < 0 || y0 < 0 || x0 + 1 >= gx.cols || y0 + 1 >= gx.rows) return {0.f, 0.f};
  const float ax = x - fx, ay = y - fy;
  // As sample_bilinear's arithmetic, so that both give the same values.
  const auto mix = [&](const cv::Mat& m) {
    const float* r0 = m.ptr<float>(y0) + x0;
    const float* r1 = m.ptr<float>(y0 + 1) + x0;
    return (1 - ay) * ((1 - ax) * r0[0] + ax * r0[1]) + ay * ((1 - ax) * r1[0] + ax * r1[1]);
  };
  return {mix(gx), mix(gy)};
}

// Sub-pixel offset of the peak of three samples (-1, 0, +1) of a parabola, in [-0.5, 0.5].
inline float parabola_peak(float before, float at, float after) {
  const float curvature = before - 2 * at + after;
  if (curvature >= 0) return 0.f;
  const float t = 0.5f * (before - after) / curvature;
  return t < -0.5f ? -0.5f : (t > 0.5f ? 0.5f : t);
}

// Pixel coordinate on pyramid level `level` of a point at `x0` on level 0 (pixel centres at
// integers; one level-l pixel covers 2^l level-0 pixels) and back.
inline float to_level(float x0, int level) { return std::ldexp(x0 + 0.5f, -level) - 0.5f; }
inline float from_level(float xl, int level) { return std::ldexp(xl + 0.5f, level) - 0.5f; }

}  // namespace binpick::vision::detail
