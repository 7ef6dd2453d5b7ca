#include "binpick/calib/exposure.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

namespace binpick::calib {

ExposureCheck check_exposure(const std::vector<cv::Mat>& images, const ExposureOptions& options) {
  if (images.empty()) throw std::invalid_argument("check_exposure: no images");
  std::array<double, 256> histogram{};
  double pixels = 0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& image = images[i];
    if (image.empty() || image.type() != CV_8UC1) {
      throw std::invalid_argument("check_exposure: images[" + std::to_string(i) +
                                  "] must be a non-empty CV_8UC1 image");
    }
    for (int y = 0; y < image.rows; ++y) {
      const auto* row = image.ptr<std::uint8_t>(y);
      for (int x = 0; x < image.cols; ++x) ++histogram[row[x]];
    }
    pixels += static_cast<double>(image.total());
  }
  ExposureCheck check;
  for (int g = std::clamp(options.clipped_grey, 0, 255); g < 256; ++g) {
    check.clipped_fraction += histogram[static_cast<std::size_t>(g)];
  }
  check.clipped_fraction /= pixels;
  check.clipped = check.clipped_fraction > options.max_clipped_fraction;
  double below = 0;
  for (int g = 0; g < 256; ++g) {
    below += histogram[static_cast<std::size_t>(g)];
    if (below >= options.bright_quantile * pixels) {
      check.bright_grey = g;
      break;
    }
  }
  return check;
}

double next_exposure(double exposure, const ExposureCheck& check, const ExposureOptions& options) {
  if (!(exposure > 0)) {
    throw std::invalid_argument("next_exposure: exposure must be > 0, got " +
                                std::to_string(exposure));
  }
  const double wanted = check.clipped ? exposure * options.step_down
                        : check.bright_grey > 0
                            ? exposure * options.target_grey / check.bright_grey
                            : options.max_exposure;  // a black view: as bright as allowed
  const double next = std::clamp(wanted, options.min_exposure, options.max_exposure);
  if (!check.clipped && std::abs(next / exposure - 1) <= options.tolerance) return exposure;
  return next;
}

}  // namespace binpick::calib
