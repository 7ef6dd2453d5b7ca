// `binpick cell prepare`: the paper's preparatory stage in a simulated cell, with the tools a
// user runs on a real one — calibration stations, stereo and hand-eye calibration, pattern
// and reference registration, taught grasps — written to the cell's data folder
// (cell/cell_data.hpp). Reads nothing of the simulation's truth: what it knows comes from the
// cell file's nominal values (to plan motions) and from its own captures.
#pragma once

#include "binpick/config/args.hpp"

namespace binpick::cli {

// The options after `cell prepare`; the exit code (2 for bad options or files, 1 when the
// preparation fails, with one line saying why).
int cell_prepare(config::ArgReader args);

}  // namespace binpick::cli
