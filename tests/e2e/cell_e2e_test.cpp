// End to end (issue 6): `binpick cell prepare` once on the simulated reference cell, then
// `binpick cell run` empties a 5-part wheel-hub bin with every service its own process —
// all of one DDS flavour, or split across the two (camera, pose estimator and robot gateway on
// Fast DDS, the rest on Cyclone DDS). ctest runs the prepare test first (a fixture) and each
// run on its own DDS domain (BINPICK_E2E_DOMAIN). Scored here against the sim's truth (the
// parts left in the bin); the cell never sees it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "e2e_support.hpp"

namespace {

using e2e::binpick;
using e2e::common_args;
using e2e::env;

TEST(CellEndToEnd, Prepare) {
  std::filesystem::remove_all(env("BINPICK_E2E_DATA"));
  std::filesystem::create_directories(env("BINPICK_E2E_DATA"));
  const auto r = binpick("cell prepare " + common_args() + " --time-scale 50",
                         env("BINPICK_E2E_DATA") + "-prepare.log");
  std::cout << r.output;
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // The camera's exposure, measured on the reference part: its top faces clip at the base.
  std::ifstream file(env("BINPICK_E2E_DATA") + "/calibration/camera.yaml");
  std::string line;
  double exposure = 0;
  while (std::getline(file, line)) {
    if (line.starts_with("exposure: ")) exposure = std::stod(line.substr(10));
  }
  EXPECT_LT(exposure, 0.9);
  EXPECT_GT(exposure, 0.2);
}

TEST(CellEndToEnd, FivePartBinEmptied) {
  const auto json = env("BINPICK_E2E_DATA") + "-run-" + env("BINPICK_E2E_DOMAIN") + ".json";
  std::string flavours;
  if (const char* f = std::getenv("BINPICK_E2E_FLAVOURS")) flavours = f;
  const auto r = binpick("cell run " + common_args() + " --parts 5 --seed 3 --time-scale 20" +
                             " --timeout 600 --json " + json +
                             (flavours.empty() ? "" : " --flavour " + flavours),
                         json + ".log");
  std::cout << r.output;
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto s = nlohmann::json::parse(std::ifstream(json));
  EXPECT_EQ(s["collisions"], 0);
  // This pile's 5 hubs, 3 of them upside down (taken inside the bore from their underside),
  // all lie pickable: the bin is emptied.
  EXPECT_EQ(s["picked"], 5) << s.dump(2);
  EXPECT_EQ(s["left_in_bin"], 0) << s.dump(2);
  EXPECT_EQ(s["outcome"], "bin_empty") << s.dump(2);
  EXPECT_LT(s["pose_error_mm"]["median"].get<double>(), 1.0) << s.dump(2);
  EXPECT_LT(s["pose_error_deg"]["median"].get<double>(), 0.5) << s.dump(2);
}

// `binpick eval bins` (issue 7): two small bins one after the other, totals and per-pick
// figures; the full five 20-part bins are a benchmark.
TEST(CellEndToEnd, EvalBinsReportsEveryBinAndPick) {
  const auto out = env("BINPICK_E2E_DATA") + "-eval-" + env("BINPICK_E2E_DOMAIN");
  const auto r = binpick("eval bins " + common_args() +
                             " --bins 2 --parts 2 --seed 5 --time-scale 20 --timeout 300 --json " +
                             out + ".json --plot " + out + ".png",
                         out + ".log");
  std::cout << r.output;
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const auto t = nlohmann::json::parse(std::ifstream(out + ".json"));
  ASSERT_EQ(t["bins"].size(), 2u) << t.dump(2);
  EXPECT_EQ(t["bins"][0]["seed"], 5);
  EXPECT_EQ(t["bins"][1]["seed"], 6);
  EXPECT_EQ(t["parts"], 4);
  EXPECT_EQ(t["collisions"], 0);
  int picked = 0, left = 0;
  for (const auto& b : t["bins"]) {
    picked += b["picked"].get<int>();
    left += b["left_in_bin"].get<int>();
  }
  EXPECT_EQ(picked, t["picked"]);
  EXPECT_EQ(picked + left, 4) << t.dump(2);
  EXPECT_GE(picked, 2) << t.dump(2);
  int scored = 0;
  for (const auto& p : t["picks"]) {
    if (!p["ok"].get<bool>()) continue;
    ASSERT_TRUE(p.contains("pose_error_mm")) << p.dump();
    EXPECT_LT(p["pose_error_mm"].get<double>(), 2.0) << p.dump();
    EXPECT_LT(p["pose_error_deg"].get<double>(), 5.0) << p.dump();
    EXPECT_GT(p["finished_s"].get<double>(), p["started_s"].get<double>()) << p.dump();
    ++scored;
  }
  EXPECT_EQ(scored, picked);
  const double compute = t["compute_ms"]["median"];
  EXPECT_GT(compute, 0);
  EXPECT_LT(compute, 2000);
  EXPECT_LE(t["picked_of_pickable"].get<double>(), 1.0);
  // The figure: a PNG of the plot's size.
  std::ifstream png(out + ".png", std::ios::binary);
  char magic[8] = {};
  png.read(magic, sizeof magic);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

}  // namespace
