#include "bins_totals.hpp"

#include <algorithm>
#include <string>

#include "summary_stats.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;

void add_counts(json& total, const json& counts) {
  for (const auto& [reason, count] : counts.items()) {
    total[reason] = total.value(reason, 0) + count.get<int>();
  }
}

}  // namespace

json bins_totals(const std::vector<json>& bins) {
  json t = {{"bins", json::array()}, {"picks", json::array()}};
  int parts = 0, picked = 0, attempts = 0, collisions = 0, unpickable = 0;
  json not_pickable = json::object(), failures = json::object();
  std::vector<double> error_mm, error_deg, detect, pose, grasp, compute, cycle;
  for (const json& b : bins) {
    parts += b.at("parts").get<int>();
    picked += b.at("picked").get<int>();
    attempts += b.at("attempts").get<int>();
    collisions += b.at("collisions").get<int>();
    add_counts(not_pickable, b.at("not_pickable"));
    // Parts the cell saw and could not pick for a stated reason do not lie pickable; a part no
    // candidate named does (the detector missed it). No more than the sim says are left: a
    // reason the cell gave twice for one part, or for no part, counts once or not at all.
    int reported = 0;
    for (const auto& [reason, count] : b.at("not_pickable").items()) {
      if (reason != "not_detected") reported += count.get<int>();
    }
    unpickable += std::min(reported, b.at("left_in_bin").get<int>());
    add_counts(failures, b.at("failures"));
    t["bins"].push_back({{"seed", b.at("seed")},
                         {"parts", b.at("parts")},
                         {"picked", b.at("picked")},
                         {"left_in_bin", b.at("left_in_bin")},
                         {"left", b.at("left")},
                         {"not_pickable", b.at("not_pickable")},
                         {"collisions", b.at("collisions")},
                         {"outcome", b.at("outcome")},
                         {"detail", b.at("detail")}});
    for (json p : b.at("picks")) {
      p["seed"] = b.at("seed");
      if (p.at("ok").get<bool>()) {
        const auto& ms = p.at("stage_ms");
        detect.push_back(ms.at("detect"));
        pose.push_back(ms.at("pose"));
        grasp.push_back(ms.at("grasp"));
        compute.push_back(ms.at("detect").get<double>() + ms.at("pose").get<double>() +
                          ms.at("grasp").get<double>());
        cycle.push_back(p.at("finished_s").get<double>() - p.at("started_s").get<double>());
        if (p.contains("pose_error_mm")) {
          error_mm.push_back(p.at("pose_error_mm"));
          error_deg.push_back(p.at("pose_error_deg"));
        }
      }
      t["picks"].push_back(std::move(p));
    }
  }
  const int pickable = parts - unpickable;
  t.update(
      {{"parts", parts},
       {"picked", picked},
       {"pickable", pickable},
       {"picked_of_pickable", pickable > 0 ? static_cast<double>(picked) / pickable : 0.0},
       {"not_pickable", not_pickable},
       {"attempts", attempts},
       {"failures", failures},
       {"collisions", collisions},
       {"pose_error_mm", {{"median", median(error_mm)}, {"max", max_of(error_mm)}}},
       {"pose_error_deg", {{"median", median(error_deg)}, {"max", max_of(error_deg)}}},
       {"stage_ms", {{"detect", median(detect)}, {"pose", median(pose)}, {"grasp", median(grasp)}}},
       {"compute_ms", {{"median", median(compute)}, {"max", max_of(compute)}}},
       {"cycle_s", {{"median", median(cycle)}}}});
  return t;
}

}  // namespace binpick::cli
