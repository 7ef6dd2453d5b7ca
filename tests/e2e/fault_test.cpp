// Fault injection (issue 8, DESIGN §6): `binpick cell run` empties a 6-part bin of the
// cell_e2e_prepare fixture's cell while faults hit it, each triggered by the CycleEvent of a
// phase of a pick (not by a sleep). KillAtEveryPhase SIGKILLs one service
// (BINPICK_FAULT_SERVICE) at every phase of the first pick — capture, detect, pose, plan,
// approach, grasp, lift, place — and the supervisor restarts it each time. PeersFrozenAndLinkCut
// stops a DDS peer for 5 s (SIGSTOP, SIGCONT) and cuts the controller link mid-motion for
// 3 s. AStandbyPairLosesItsFirstInstanceMidRequest kills one of a hot-standby pair. Every
// way the bin is emptied with every part's PickRecord exactly once, no part
// grasped twice, no collision, and the cell recovered from every fault.
#include <gtest/gtest.h>

#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "e2e_support.hpp"

namespace {

using e2e::env;

// Six picks: a kill that finds its service still restarting from the last one (the
// supervisor's back-off reaches 1 s) waits for its phase in the next pick, and one service's
// eight phases then take up to five picks (four were one short on a loaded CI machine).
constexpr int kParts = 6;
const char* const kPhases[] = {"capture",  "detect", "pose", "plan",
                               "approach", "grasp",  "lift", "place"};

// A kParts-part run with `faults` (cell run options); its summary.
nlohmann::json run_with(const std::string& name, const std::string& faults) {
  const auto out = env("BINPICK_E2E_DATA") + "-fault-" + name + "-" + env("BINPICK_E2E_DOMAIN");
  // Time scale 5: a motion lasts long enough that a fault at its start lands in it.
  const auto r =
      e2e::binpick("cell run " + e2e::common_args() + " --parts " + std::to_string(kParts) +
                       " --seed 3 --time-scale 5 --timeout 400 --json " + out + ".json " + faults,
                   out + ".log");
  std::cout << r.output;
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return nlohmann::json::parse(std::ifstream(out + ".json"));
}

void expect_nothing_lost(const nlohmann::json& s) {
  EXPECT_EQ(s["outcome"], "bin_empty") << s.dump(2);
  EXPECT_EQ(s["picked"], kParts) << s.dump(2);
  EXPECT_EQ(s["left_in_bin"], 0) << s.dump(2);
  EXPECT_EQ(s["picks_lost"], 0) << s.dump(2);
  EXPECT_EQ(s["picks_duplicated"], 0) << s.dump(2);
  EXPECT_EQ(s["double_grasps"], 0) << s.dump(2);
  EXPECT_EQ(s["collisions"], 0) << s.dump(2);
  EXPECT_EQ(s["faults"]["unrecovered"], 0) << s.dump(2);
  // Recovered at once, not after a request's whole deadline (30 s for a motion).
  EXPECT_LT(s["faults"]["recovery_s"]["max"].get<double>(), 10.0) << s.dump(2);
}

TEST(FaultInjection, KillAtEveryPhase) {
  const auto service = env("BINPICK_FAULT_SERVICE");
  std::string kills;
  for (const char* phase : kPhases) kills += (kills.empty() ? "" : ",") + service + "@" + phase;
  const auto s = run_with("kill-" + service, "--kill " + kills);
  // A kill that finds the service still restarting waits for its phase in the next pick.
  EXPECT_EQ(s["faults"]["kills"], std::size(kPhases)) << s.dump(2);
  expect_nothing_lost(s);
}

TEST(FaultInjection, PeersFrozenAndLinkCut) {
  // The sequencer frozen in a motion: the gateway stops the robot, which goes on when the
  // sequencer is back. The pose estimator frozen while it works. The link cut in a lift.
  const auto s =
      run_with("freeze-cut", "--freeze sequencer@approach,pose-estimator@pose --cut-link lift");
  EXPECT_EQ(s["faults"]["freezes"], 2) << s.dump(2);
  EXPECT_EQ(s["faults"]["link_cuts"], 1) << s.dump(2);
  expect_nothing_lost(s);
}

TEST(FaultInjection, AStandbyPairLosesItsFirstInstanceMidRequest) {
  // Hot standby: two detectors and two pose estimators; the first instance of each is killed
  // while it works on a request, and the second's reply is used.
  const auto s = run_with("standby",
                          "--standby detector,pose-estimator --kill detector@detect,"
                          "pose-estimator@pose");
  EXPECT_EQ(s["faults"]["kills"], 2) << s.dump(2);
  expect_nothing_lost(s);
}

}  // namespace
