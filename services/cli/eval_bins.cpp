#include "eval_bins.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bins_totals.hpp"
#include "cell_run.hpp"
#include "plot.hpp"
#include "summary_stats.hpp"

namespace binpick::cli {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

struct EvalBinsOptions {
  CellRunOptions run;  // the first bin's; seed + k for the k-th
  int bins = 5;
  std::string json_path;
  std::string plot_path;
};

// Picks over time: each bin's picked parts against the time since its first pick started.
void write_plot(const std::string& path, const std::vector<json>& bins) {
  std::vector<plot::Series> series;
  double t_max = 1;
  for (std::size_t i = 0; i < bins.size(); ++i) {
    plot::Series s{.name = "seed " + std::to_string(bins[i].at("seed").get<std::uint64_t>()),
                   .colour = plot::colour(i)};
    s.points.emplace_back(0, 0);
    int picked = 0;
    for (const auto& p : bins[i].at("picks")) {
      if (!p.at("ok").get<bool>()) continue;
      s.points.emplace_back(p.at("finished_s").get<double>(), ++picked);
      t_max = std::max(t_max, s.points.back().x);
    }
    series.push_back(std::move(s));
  }
  cv::Mat image(420, 720, CV_8UC3, cv::Scalar(255, 255, 255));
  plot::draw(image, {0, 0, image.cols, image.rows},
             {.title = "parts picked over time, per bin",
              .x_label = "time since the first pick [s]",
              .y_label = "picked",
              .x_min = 0,
              .x_max = t_max},
             series);
  plot::save(path, image);
}

// Each bin's runs number their picks from 1: the failures a bin saved go beside its summary
// before the next bin's would overwrite them.
void keep_failures(const fs::path& failures, const fs::path& kept) {
  if (!fs::is_directory(failures)) return;
  fs::remove_all(kept);
  fs::rename(failures, kept);
}

int run(const EvalBinsOptions& o) {
  // Every bin's own summary stays in the cell folder beside the failures it saved.
  const fs::path folder = cell_data_folder(o.run) / "eval";
  fs::create_directories(folder);
  std::vector<json> bins;
  int status = 0;
  for (int k = 0; k < o.bins; ++k) {
    CellRunOptions run = o.run;
    run.seed = o.run.seed + static_cast<std::uint64_t>(k);
    run.json_path =
        (folder / ("bins-" + run.part + "-seed" + std::to_string(run.seed) + ".json")).string();
    std::cout << "=== bin " << k + 1 << " of " << o.bins << ": " << run.parts << " x " << run.part
              << ", seed " << run.seed << "\n"
              << std::flush;
    const int rc = run_cell_run(run);
    if (rc == 2) return 2;
    keep_failures(cell_data_folder(o.run) / "failures",
                  folder / ("failures-" + run.part + "-seed" + std::to_string(run.seed)));
    if (rc != 0) status = 1;
    std::ifstream in(run.json_path);
    json b = json::parse(in, nullptr, false);
    if (b.is_discarded()) {
      std::cerr << "binpick eval bins: " << run.json_path << ": cannot read the bin's summary\n";
      return 1;
    }
    b["seed"] = run.seed;
    bins.push_back(std::move(b));
  }
  const json t = bins_totals(bins);
  std::cout << "\n=== " << o.bins << " bins of " << o.run.parts << " x " << o.run.part << "\n";
  for (const auto& b : t.at("bins")) {
    std::cout << "seed " << b.at("seed") << ": picked " << b.at("picked") << " of " << b.at("parts")
              << ", " << b.at("collisions") << " collisions, " << b.at("outcome").get<std::string>()
              << ": " << b.at("detail").get<std::string>() << "\n";
  }
  std::cout << "picked " << t.at("picked") << " of " << t.at("parts") << " (" << t.at("pickable")
            << " pickable: " << fixed(100 * t.at("picked_of_pickable").get<double>(), 1) << " %), "
            << t.at("collisions") << " collisions\n"
            << "not pickable: " << t.at("not_pickable").dump()
            << "; failed attempts: " << t.at("failures").dump() << "\n"
            << "pose error: median " << fixed(t["pose_error_mm"]["median"], 3) << " mm / "
            << fixed(t["pose_error_deg"]["median"], 3) << " deg, max "
            << fixed(t["pose_error_mm"]["max"], 3) << " mm / "
            << fixed(t["pose_error_deg"]["max"], 3) << " deg\n"
            << "compute per pick (detect + pose + grasp): median "
            << fixed(t["compute_ms"]["median"], 1) << " ms (detect "
            << fixed(t["stage_ms"]["detect"], 1) << ", pose " << fixed(t["stage_ms"]["pose"], 1)
            << ", grasp " << fixed(t["stage_ms"]["grasp"], 1) << "); cycle median "
            << fixed(t["cycle_s"]["median"], 1) << " s\n";
  if (!o.json_path.empty()) {
    std::ofstream out(o.json_path);
    out << t.dump(2) << "\n";
    if (!out) {
      std::cerr << "binpick eval bins: " << o.json_path << ": cannot write the summary\n";
      return 1;
    }
  }
  if (!o.plot_path.empty()) write_plot(o.plot_path, bins);
  return status;
}

}  // namespace

int eval_bins(config::ArgReader args) {
  EvalBinsOptions o;
  while (args.next()) {
    if (args.is("--bins")) {
      o.bins = static_cast<int>(args.integer(1, 1000));
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--plot")) {
      o.plot_path = args.value();
    } else if (!read_cell_run_option(args, o.run)) {
      args.unknown();
    }
  }
  return run(o);
}

}  // namespace binpick::cli
