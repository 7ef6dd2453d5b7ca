// `binpick eval chaos` (issue 8): one full bin emptied by the whole cell (`cell run`) while K
// random SIGKILLs hit random services (camera, detector, pose estimator, grasp planner,
// sequencer, robot gateway) at random moments; the supervisor restarts each. The summary says
// whether the faults cost a part, a duplicated or lost PickRecord, a second grasp or a
// collision, and how long the cell took from each restart to its next completed step.
#pragma once

#include "binpick/config/args.hpp"

namespace binpick::cli {

// 0: every part picked with nothing lost, duplicated or grasped twice and no collision; 1
// else; 2 a usage or setup error.
int eval_chaos(config::ArgReader args);

}  // namespace binpick::cli
