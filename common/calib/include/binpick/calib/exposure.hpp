// The camera's exposure for sub-pixel edges: a rim whose bright side clips at full scale is
// found off its true place (the gradient peaks where the clipped ramp ends, towards the dark
// side), so the exposure is set where no face of the part saturates, with some headroom.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

namespace binpick::calib {

struct ExposureOptions {
  int clipped_grey = 254;              // a pixel at or above this is taken as clipped
  double max_clipped_fraction = 2e-4;  // of all pixels: a few specks of glint are no face
  double bright_quantile = 0.999;      // the grey the brightest faces sit at
  double target_grey = 225;            // where the exposure puts them
  double step_down = 0.6;              // the exposure's factor after a clipped view
  double max_exposure = 4;             // multiples of the base, either way
  double min_exposure = 1.0 / 64;
  double tolerance = 0.05;  // a correction smaller than this is not made
};

// What a view at some exposure shows of it.
struct ExposureCheck {
  double clipped_fraction = 0;  // of the pixels, at or above options.clipped_grey
  double bright_grey = 0;       // the options.bright_quantile of the pixels' grey
  bool clipped = false;         // clipped_fraction > options.max_clipped_fraction
};

// `images`: CV_8UC1, non-empty (throws std::invalid_argument naming the one that is not).
ExposureCheck check_exposure(const std::vector<cv::Mat>& images,
                             const ExposureOptions& options = {});

// The exposure to take the next view at, after one at `exposure` checked as `check`; equal to
// `exposure` when that one is right (not clipped, its bright faces within tolerance of the
// target, or at a limit).
double next_exposure(double exposure, const ExposureCheck& check,
                     const ExposureOptions& options = {});

}  // namespace binpick::calib
