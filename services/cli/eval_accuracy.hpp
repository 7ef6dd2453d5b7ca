// `binpick eval accuracy`: the paper's §7.1 measurement (Tables 1 and 2) on the simulated
// reference cell. The robot moves the camera by known amounts from the reference flange pose
// (translations along, rotations about the flange's X, Y, Z through the reference part's
// origin); at every station the fine search measures the part, and the motion it sees (eq. 13)
// is compared with the commanded one (eq. 12).
//
// Calibration and registration come from a folder `binpick cell prepare` wrote; the views are
// rendered in-process with the sim's true rig and error model (no DDS, no services).
#pragma once

#include "binpick/config/args.hpp"

namespace binpick::cli {

// The options after `eval accuracy`; the exit code (2 for bad options or a data folder that
// is not prepared, with one line saying which file and the command that makes it).
int eval_accuracy(config::ArgReader args);

}  // namespace binpick::cli
