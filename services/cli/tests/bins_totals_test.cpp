// eval bins' totals: the bins' summaries summed, and the share of the parts lying pickable.
#include "bins_totals.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

using binpick::cli::bins_totals;
using json = nlohmann::json;

namespace {

// A bin's summary as `cell run --json` writes it, with the keys the totals read.
json bin(int seed, int parts, int picked, int left, json not_pickable, json picks) {
  return {{"seed", seed},
          {"parts", parts},
          {"picked", picked},
          {"attempts", picked + 1},
          {"collisions", 0},
          {"left_in_bin", left},
          {"left", json::array()},
          {"not_pickable", std::move(not_pickable)},
          {"failures", {{"pose_failed", 1}}},
          {"outcome", left == 0 ? "bin_empty" : "none_pickable"},
          {"detail", ""},
          {"picks", std::move(picks)}};
}

json pick(double detect_ms, double pose_ms, double error_mm) {
  return {{"ok", true},
          {"stage_ms", {{"detect", detect_ms}, {"pose", pose_ms}, {"grasp", 2.0}}},
          {"started_s", 1.0},
          {"finished_s", 1.5},
          {"pose_error_mm", error_mm},
          {"pose_error_deg", 0.1}};
}

}  // namespace

TEST(BinsTotals, SumTheBinsAndCountThePartsLyingPickable) {
  // Seed 1 emptied; seed 2 left 3: two reported with a reason, one no candidate named.
  const auto t =
      bins_totals({bin(1, 2, 2, 0, json::object(), {pick(60, 70, 0.05), pick(80, 70, 0.07)}),
                   bin(2, 5, 2, 3, {{"on_edge", 1}, {"pose_failed", 1}, {"not_detected", 1}},
                       {pick(70, 90, 0.06), {{"ok", false}}})});
  EXPECT_EQ(t["parts"], 7);
  EXPECT_EQ(t["picked"], 4);
  EXPECT_EQ(t["pickable"], 5) << "the not-detected part lies pickable";
  EXPECT_DOUBLE_EQ(t["picked_of_pickable"].get<double>(), 4.0 / 5);
  EXPECT_EQ(t["not_pickable"], (json{{"on_edge", 1}, {"pose_failed", 1}, {"not_detected", 1}}));
  EXPECT_EQ(t["failures"]["pose_failed"], 2);
  EXPECT_EQ(t["attempts"], 6);
  EXPECT_DOUBLE_EQ(t["compute_ms"]["median"].get<double>(), 152);  // of 132, 152, 162: picked only
  EXPECT_DOUBLE_EQ(t["pose_error_mm"]["max"].get<double>(), 0.07);
  ASSERT_EQ(t["picks"].size(), 4u);
  EXPECT_EQ(t["picks"][3]["seed"], 2);
  ASSERT_EQ(t["bins"].size(), 2u);
  EXPECT_EQ(t["bins"][1]["left_in_bin"], 3);
}

TEST(BinsTotals, ABinCountsNoMoreUnpickablePartsThanAreLeft) {
  // The cell named 3 unpickable places where the sim has 2 parts left (one part named twice).
  const auto t = bins_totals(
      {bin(1, 10, 8, 2, {{"collision_surface", 2}, {"pose_failed", 1}}, {pick(60, 70, 0.05)})});
  EXPECT_EQ(t["pickable"], 8);
  EXPECT_DOUBLE_EQ(t["picked_of_pickable"].get<double>(), 1.0);
}
