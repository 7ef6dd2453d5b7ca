// `binpick bench detector` (issue 4): the geometric pattern matcher against OpenCV's
// GeneralizedHoughGuil and a rotated matchTemplate bank on seeded bin scenes of the reference
// cell, plus the matcher's precision floor on the planar set.
#pragma once

#include <cstdint>
#include <string>

namespace binpick::cli {

struct DetectorBenchOptions {
  int scenes = 30;
  std::uint64_t seed = 1;  // scenes are seeds seed, seed + 1, ...; the part cycles with them
  int threads = 1;         // of the matcher's search and of OpenCV
  // The peers are slow (Guil 11-42 s, the matchTemplate bank 3-10 s an image here): they run
  // on the first scenes only; -1: all.
  int guil_scenes = 3;
  int template_scenes = 9;
  int planar_per_part = 10;
  double min_score = 0.5;  // of gpm: a part 70 % visible scores at most ~0.7
  // gpm's tilt and polarity. Rigid with polarity used measured best here (12 scenes: recall
  // 0.36 / precision 0.92, against 0.26 / 0.89 tilted up to 30 deg with polarity ignored).
  double max_tilt_deg = 0;
  bool ignore_polarity = false;
  double template_threshold = 0.5;  // TM_CCOEFF_NORMED peak
  std::string cell_path;
  std::string json_path;
  std::string save_dir;  // scene images with truth and matches drawn
};

int run_detector_bench(const DetectorBenchOptions& options);

}  // namespace binpick::cli
