#include "eval_chaos.hpp"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "cell_run.hpp"
#include "summary_stats.hpp"

namespace binpick::cli {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

struct EvalChaosOptions {
  CellRunOptions run;
  std::string json_path;
};

// The JSON from the run's summary (`cell run --json`).
json chaos_summary(const json& run) {
  const auto& f = run.at("faults");
  return {{"kills", f.at("kills")},
          {"parts", run.at("parts")},
          {"picked", run.at("picked")},
          {"left_in_bin", run.at("left_in_bin")},
          {"picks_lost", run.at("picks_lost")},
          {"picks_duplicated", run.at("picks_duplicated")},
          {"double_grasps", run.at("double_grasps")},
          {"collisions", run.at("collisions")},
          {"recovery_s", f.at("recovery_s")},
          {"unrecovered", f.at("unrecovered")},
          {"outcome", run.at("outcome")},
          {"detail", run.at("detail")},
          {"injected", f.at("injected")}};
}

int run(EvalChaosOptions o) {
  const fs::path folder = cell_data_folder(o.run) / "eval";
  fs::create_directories(folder);
  o.run.json_path = (folder / ("chaos-" + o.run.part + "-seed" + std::to_string(o.run.seed) +
                               "-kills" + std::to_string(o.run.chaos.kills) + ".json"))
                        .string();
  o.run.chaos.seed = o.run.seed;
  std::cout << "=== chaos: " << o.run.parts << " x " << o.run.part << ", seed " << o.run.seed
            << ", " << o.run.chaos.kills << " random kills\n"
            << std::flush;
  const int rc = run_cell_run(o.run);
  if (rc == 2) return 2;
  std::ifstream in(o.run.json_path);
  const json r = json::parse(in, nullptr, false);
  if (r.is_discarded() || !r.contains("faults")) {
    std::cerr << "binpick eval chaos: " << o.run.json_path << ": cannot read the run's summary\n";
    return 1;
  }
  const json s = chaos_summary(r);
  std::cout << "\n=== chaos: " << s.at("kills") << " kills; picked " << s.at("picked") << " of "
            << s.at("parts") << ", " << s.at("picks_lost") << " lost, " << s.at("picks_duplicated")
            << " duplicated, " << s.at("double_grasps") << " double grasps, " << s.at("collisions")
            << " collisions; recovery median " << fixed(s["recovery_s"]["median"], 2) << " s, max "
            << fixed(s["recovery_s"]["max"], 2) << " s (" << s.at("unrecovered")
            << " unrecovered)\n";
  if (!o.json_path.empty()) {
    std::ofstream out(o.json_path);
    out << s.dump(2) << "\n";
    if (!out) {
      std::cerr << "binpick eval chaos: " << o.json_path << ": cannot write the summary\n";
      return 1;
    }
  }
  const bool clean = s.at("picked") == s.at("parts") && s.at("picks_lost") == 0 &&
                     s.at("picks_duplicated") == 0 && s.at("double_grasps") == 0 &&
                     s.at("collisions") == 0;
  return rc == 0 && clean ? 0 : 1;
}

}  // namespace

int eval_chaos(config::ArgReader args) {
  EvalChaosOptions o;
  o.run.chaos.kills = 50;
  o.run.chaos.services = {"robot-gateway",  "camera",        "detector",
                          "pose-estimator", "grasp-planner", "sequencer"};
  while (args.next()) {
    if (args.is("--kills")) {
      o.run.chaos.kills = static_cast<int>(args.integer(1, 100000));
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (!read_cell_run_option(args, o.run)) {
      args.unknown();
    }
  }
  return run(std::move(o));
}

}  // namespace binpick::cli
