// `binpick eval bins`: K fresh seeded bins emptied by the whole cell (`binpick cell run`, every
// service its own process), one after the other; totals as the demo's JSON summary, per-reason
// failure counts and every pick's pose error against the sim's truth (scored only, never fed
// back). The bins of seed S, S+1, ..., S+K-1.
#pragma once

#include "binpick/config/args.hpp"

namespace binpick::cli {

// 0: every bin finished (empty, or only unpickable parts left) without a collision; 1 else;
// 2 a usage or setup error.
int eval_bins(config::ArgReader args);

}  // namespace binpick::cli
