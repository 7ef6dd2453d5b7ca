// The totals of `binpick eval bins`: the bins' summaries (each as `cell run --json` writes
// it, with "seed") summed into cell run's summary, plus "pickable", "picked_of_pickable",
// "compute_ms", "bins" (one line each) and "picks" (every pick, with its bin's seed).
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

namespace binpick::cli {

// A part the cell reported not pickable for a stated reason does not lie pickable; one no
// candidate named ("not_detected") does. A bin counts no more such parts than the sim says
// are left in it.
nlohmann::json bins_totals(const std::vector<nlohmann::json>& bins);

}  // namespace binpick::cli
