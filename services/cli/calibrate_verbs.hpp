// `binpick calibrate camera|stereo|hand-eye`: the preparatory stage's calibrations from
// image files (chessboard views) and, for hand-eye, the robot's flange poses, written as
// validated calibration YAML (common/calib) and optionally as JSON figures.
#pragma once

#include "binpick/config/args.hpp"

namespace binpick::cli {

// Each reads its options from `args` (the words after the verb); a wrong option, a glob that
// matches nothing, an unreadable file or data that cannot be calibrated (no board found,
// too few stations, degenerate motions) is one line on stderr and exit code 2.
int calibrate_camera(config::ArgReader args);
int calibrate_stereo(config::ArgReader args);
int calibrate_hand_eye(config::ArgReader args);

}  // namespace binpick::cli
