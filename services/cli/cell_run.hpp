// `binpick cell run`: the whole cell as separate processes (DESIGN §2, §6): binpick-sim when
// the cell's controller is the sim, the robot gateway, camera, detector, pose estimator,
// grasp planner and sequencer, each supervised (restarted with back-off when it exits); runs
// until the sequencer finishes the bin (empty, or parts left that none can be picked) or stops
// on a fault, prints a pick report and stops everything. In the sim, every pick is scored
// against the sim's truth (sim/World) — for the report only; nothing flows back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "binpick/config/args.hpp"
#include "fault_injection.hpp"

namespace binpick::cli {

struct CellRunOptions {
  std::string cell_path;    // default: config/cell.yaml of this installation
  std::string data_folder;  // default: the cell file's data_folder
  std::string part = "wheel_hub";
  int parts = 20;
  std::uint64_t seed = 1;
  double time_scale = 1;  // binpick-sim's motions this many times faster
  int domain = 0;
  std::string json_path;
  // Service (camera, detector, pose-estimator, grasp-planner, sequencer, robot-gateway, sim)
  // -> DDS flavour (fastdds, cyclonedds) of its executable; the rest: this binary's flavour.
  std::map<std::string, std::string> flavours;
  // Service -> network namespace it runs in (ip netns exec; root): the hosts of a cell
  // spread over several, on one machine. The rest: this process's namespace.
  std::map<std::string, std::string> netns;
  // Services run as a hot-standby pair (a second instance, "<service>-2"): detector,
  // pose-estimator.
  std::set<std::string> standby;
  std::string log_level = "info";  // of the services (their logs go to <data>/logs/)
  double timeout_s = 3600;         // the run is stopped after this long
  // Faults injected while it runs (issue 8): the summary then says what was injected, how
  // fast the cell recovered, and whether a pick was lost, duplicated or grasped twice.
  std::vector<FaultSpec> faults;
  ChaosSpec chaos;
  FaultTiming fault_timing;
};

// The cell data folder a run uses: --data, else the cell file's data_folder.
std::filesystem::path cell_data_folder(const CellRunOptions& options);

// 0: the bin was finished (empty, or only unpickable parts left); 1: stopped on a fault, a
// collision or the timeout; 2: a setup error (one line on stderr).
int run_cell_run(const CellRunOptions& options);
// One option of `cell run` into `options` (a bad value is a usage error, exit 2); false when
// `args`' current option is not one of them.
bool read_cell_run_option(config::ArgReader& args, CellRunOptions& options);
// The options after `cell run` (usage errors exit 2), then run_cell_run.
int cell_run(config::ArgReader args);

}  // namespace binpick::cli
