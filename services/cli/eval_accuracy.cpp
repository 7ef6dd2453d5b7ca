#include "eval_accuracy.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/sim/random.hpp"
#include "binpick/vision/object_frame.hpp"
#include "plot.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
constexpr double kDeg = std::numbers::pi / 180;

// A run of §7.1: the camera moved along (translation) or about (rotation, through the
// reference part's origin) one axis of the reference flange frame, `step` apart from
// -steps * step to +steps * step (mm or degrees).
struct Run {
  const char* name;
  int axis;
  bool rotation;
  double step;
  int steps;
};
constexpr Run kRuns[] = {{"X", 0, false, 5, 10}, {"Y", 1, false, 5, 10}, {"Z", 2, false, 5, 10},
                         {"RX", 0, true, 1, 20}, {"RY", 1, true, 1, 20}, {"RZ", 2, true, 1, 20}};
// --quick: the halves and quarters of every run (at the ends the hub leaves the fine view).
constexpr double kQuickFractions[] = {-0.5, -0.25, 0.25, 0.5};

constexpr const char* kAxes[] = {"X", "Y", "Z", "RX", "RY", "RZ"};
using Six = std::array<double, 6>;  // X, Y, Z [mm], RX, RY, RZ [deg]

// The paper's Tables 1 and 2 (mean, standard deviation, max).
struct TableFigures {
  Six mean, std, max;
};
constexpr TableFigures kPaperTable1 = {{0.4958, 0.5081, 0.4446, 0.2944, 0.1248, 0.0364},
                                       {0.4454, 0.5918, 0.5186, 0.3690, 0.0781, 0.0326},
                                       {2.2278, 2.3663, 2.2479, 1.4844, 0.3792, 0.1178}};
constexpr TableFigures kPaperTable2 = {{0.4101, 0.4555, 0.9756, 0.2953, 0.1035, 0.0571},
                                       {0.3384, 0.2909, 0.4361, 0.2178, 0.0917, 0.0430},
                                       {1.3968, 1.161, 1.9171, 0.8106, 0.4755, 0.1686}};

enum class Method { best, paper3 };

struct Options {
  std::string cell_file = config::default_config_path("cell.yaml");
  std::string data_dir;  // empty: the cell file's data_folder
  std::string part = "wheel_hub";
  std::uint64_t seed = 1;
  Method method = Method::best;
  std::vector<const Run*> runs;  // empty: all six
  bool quick = false;
  std::string json_path;
  std::string plot_path;
};

struct Station {
  const Run* run = nullptr;
  double amount = 0;                                         // mm or degrees
  Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();  // commanded, E_ref H E_i
};

struct StationResult {
  Station station;
  bool ok = false;
  std::string reason;
  Six error{};  // estimated - commanded per component (signed; the tables take |error|)
  double pose_ms = 0;
};

// X, Y, Z [mm] and RX, RY, RZ [deg] of a motion (R = Rz Ry Rx, as the 6-DOF offset).
Six components(const Eigen::Isometry3d& motion) {
  const Eigen::Vector3d t = motion.translation() * 1e3;
  const Eigen::Vector3d r = geometry::rpy_from_rotation(motion.rotation()) / kDeg;
  return {t.x(), t.y(), t.z(), r.x(), r.y(), r.z()};
}

// Eq. 13 with the station's object pose taken modulo the part's symmetry: its features repeat
// every 360°/n about its z, so the fine search may name them one turn on. Of the equivalent
// poses the one whose motion is nearest the commanded one is scored, as the robot, which knows
// how far it moved, would take it.
Eigen::Isometry3d seen_motion(const Eigen::Isometry3d& object_in_reference,
                              const Eigen::Isometry3d& object_in_station, int symmetry,
                              const Eigen::Isometry3d& commanded) {
  Eigen::Isometry3d best = Eigen::Isometry3d::Identity();
  double best_angle = 4;
  for (int k = 0; k < symmetry; ++k) {
    const Eigen::Isometry3d turned =
        object_in_station *
        Eigen::AngleAxisd(2 * std::numbers::pi * k / symmetry, Eigen::Vector3d::UnitZ());
    const Eigen::Isometry3d motion = vision::estimated_flange_motion(object_in_reference, turned);
    const double angle =
        Eigen::AngleAxisd(commanded.linear().transpose() * motion.linear()).angle();
    if (angle < best_angle) {
      best_angle = angle;
      best = motion;
    }
  }
  return best;
}

std::vector<Station> stations(const Options& o, const Eigen::Vector3d& part_in_flange) {
  std::vector<Station> out;
  for (const Run* run : o.runs) {
    std::vector<double> amounts;
    if (o.quick) {
      for (const double f : kQuickFractions) amounts.push_back(f * run->steps * run->step);
    } else {
      for (int i = -run->steps; i <= run->steps; ++i) amounts.push_back(i * run->step);
    }
    const Eigen::Vector3d axis = Eigen::Vector3d::Unit(run->axis);
    for (const double a : amounts) {
      Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
      if (run->rotation) {
        // The camera orbits the part: a turn about the axis through the part's origin.
        m = Eigen::Translation3d(part_in_flange) * Eigen::AngleAxisd(a * kDeg, axis) *
            Eigen::Translation3d(-part_in_flange);
      } else {
        m.translation() = axis * a * 1e-3;
      }
      out.push_back({run, a, m});
    }
  }
  return out;
}

// Where the flange comes to rest when commanded to `commanded`: off by the cell's
// repeatability as binpick-sim's controller draws it (a position uniform in a ball of that
// radius, a turn uniform up to that angle about a random axis, in the flange frame).
Eigen::Isometry3d reached(const Eigen::Isometry3d& commanded, const cell::SimErrorModel& model,
                          sim::Random& random) {
  const auto in_ball = [&] {
    for (;;) {
      Eigen::Vector3d v(random.uniform(-1, 1), random.uniform(-1, 1), random.uniform(-1, 1));
      if (v.squaredNorm() <= 1 && v.squaredNorm() > 1e-12) return v;
    }
  };
  Eigen::Isometry3d out = commanded;
  out.translation() += model.robot_repeatability * in_ball();
  out.linear() =
      commanded.linear() *
      Eigen::AngleAxisd(model.robot_repeatability_rad * random.uniform(), in_ball().normalized())
          .toRotationMatrix();
  return out;
}

// The cell's simulated stereo camera as the camera service's sim backend renders it: the bin
// and the part from the true (perturbed) rig, with the cell's blur and noise, at the exposure
// the cell was prepared with.
class SimCamera {
 public:
  SimCamera(const cell::CellConfig& cell, const sim::PartModel& part,
            const Eigen::Isometry3d& part_in_base, double exposure)
      : rig_(geometry::perturbed_rig(cell.nominal_rig, cell.sim.rig_perturbation, cell.sim.seed)),
        part_(part),
        exposure_(exposure),
        scene_(cell) {
    meshes_ = scene_.bin();
    meshes_.push_back({&part_.mesh, part_in_base, 1, part_.part.look.albedo});
  }
  const geometry::StereoRig& true_rig() const { return rig_; }

  // The pair with the flange truly at `flange`, stamped with the flange pose `reported`.
  pose::StereoView capture(const Eigen::Isometry3d& flange, const Eigen::Isometry3d& reported,
                           std::uint64_t seed) {
    auto pair = scene_.render_stereo(renderer_, rig_, flange, meshes_, part_.part.look, seed, {},
                                     true, exposure_);
    pose::StereoView view;
    view.flange_in_base = reported;
    view.left = std::move(pair.left);
    view.right = std::move(pair.right);
    return view;
  }

 private:
  geometry::StereoRig rig_;
  const sim::PartModel& part_;
  double exposure_;  // the camera's, as the cell was prepared
  render::CellScene scene_;
  std::vector<render::MeshInstance> meshes_;
  render::Renderer renderer_;
};

struct Stats {
  int stations = 0;
  int failed = 0;
  TableFigures figures{};
};

Stats table(const std::vector<StationResult>& results, bool rotation) {
  Stats s;
  std::array<std::vector<double>, 6> values;
  for (const auto& r : results) {
    if (r.station.run->rotation != rotation) continue;
    ++s.stations;
    if (!r.ok) {
      ++s.failed;
      continue;
    }
    for (std::size_t k = 0; k < 6; ++k) values[k].push_back(std::abs(r.error[k]));
  }
  for (std::size_t k = 0; k < 6; ++k) {
    const auto& v = values[k];
    const auto n = static_cast<double>(v.size());
    double sum = 0, squares = 0, max = 0;
    for (const double x : v) {
      sum += x;
      max = std::max(max, x);
    }
    const double mean = v.empty() ? NAN : sum / n;
    for (const double x : v) squares += (x - mean) * (x - mean);
    s.figures.mean[k] = mean;
    s.figures.std[k] = v.size() > 1 ? std::sqrt(squares / (n - 1)) : NAN;
    s.figures.max[k] = v.empty() ? NAN : max;
  }
  return s;
}

std::string fixed(double v, int width, int precision = 4) {
  char text[32];
  std::snprintf(text, sizeof text, "%*.*f", width, precision, v);
  return text;
}

void print_table(const char* title, const Stats& s, const TableFigures& paper) {
  std::cout << "\n" << title << ": " << s.stations << " stations";
  if (s.failed > 0) std::cout << ", " << s.failed << " without a pose (left out)";
  std::cout << "\n                X [mm]   Y [mm]   Z [mm]   RX [°]   RY [°]   RZ [°]\n";
  const auto row = [](const char* name, const Six& v) {
    std::cout << name;
    for (const double x : v) std::cout << fixed(x, 9);
    std::cout << "\n";
  };
  const std::pair<const char*, const Six*> rows[] = {
      {"mean   ours  ", &s.figures.mean}, {"       paper ", &paper.mean},
      {"std    ours  ", &s.figures.std},  {"       paper ", &paper.std},
      {"max    ours  ", &s.figures.max},  {"       paper ", &paper.max}};
  for (const auto& [name, values] : rows) row(name, *values);
}

json figures_json(const Stats& s) {
  if (s.stations == 0) return nullptr;
  json out;
  for (std::size_t k = 0; k < 6; ++k) {
    const auto value = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    out[kAxes[k]] = {{"mean", value(s.figures.mean[k])},
                     {"std", value(s.figures.std[k])},
                     {"max", value(s.figures.max[k])}};
  }
  out["stations"] = s.stations;
  out["failed"] = s.failed;
  return out;
}

// ---------------------------------------------------------------------------------------
// The figure: per station, the position error |(X, Y, Z)| and the rotation error
// |(RX, RY, RZ)|, translation runs on the left, rotation runs on the right.

void write_plot(const std::string& path, const std::vector<StationResult>& results) {
  const int w = 560, h = 330;
  cv::Mat image(2 * h, 2 * w, CV_8UC3, cv::Scalar(255, 255, 255));
  for (const bool rotation_runs : {false, true}) {
    for (const bool rotation_error : {false, true}) {
      const std::size_t k = rotation_error ? 3 : 0;
      std::vector<plot::Series> series;
      double x_range = 1;
      for (const Run& run : kRuns) {
        if (run.rotation != rotation_runs) continue;
        x_range = std::max(x_range, run.steps * run.step);
        plot::Series s{.name = run.name, .colour = plot::colour(series.size())};
        for (const auto& r : results) {
          if (r.station.run != &run) continue;
          if (r.ok) {
            s.points.emplace_back(r.station.amount,
                                  std::hypot(r.error[k], r.error[k + 1], r.error[k + 2]));
          } else {
            s.missing_x.push_back(r.station.amount);
          }
        }
        series.push_back(std::move(s));
      }
      plot::draw(
          image, {rotation_runs ? w : 0, rotation_error ? h : 0, w, h},
          {.title = std::string(rotation_error ? "rotation error" : "position error") +
                    (rotation_runs ? ", rotation runs (Table 2)" : ", translation runs (Table 1)"),
           .x_label = rotation_runs ? "commanded rotation [deg]" : "commanded translation [mm]",
           .y_label = rotation_error ? "deg" : "mm",
           .x_min = -x_range,
           .x_max = x_range},
          series);
    }
  }
  plot::save(path, image);
}

// ---------------------------------------------------------------------------------------

[[noreturn]] void usage_error(const std::string& problem) {
  config::usage_error("binpick", problem);
}

Options parse(config::ArgReader& args) {
  Options o;
  while (args.next()) {
    if (args.is("--config")) {
      o.cell_file = args.value();
    } else if (args.is("--data")) {
      o.data_dir = args.value();
    } else if (args.is("--part")) {
      o.part = args.value();
    } else if (args.is("--seed")) {
      o.seed = static_cast<std::uint64_t>(args.integer(0, std::int64_t{1} << 40));
    } else if (args.is("--method")) {
      const auto& m = args.value();
      if (m == "best") {
        o.method = Method::best;
      } else if (m == "paper3") {
        o.method = Method::paper3;
      } else {
        args.fail("--method: expected best or paper3, got '" + m + "'");
      }
    } else if (args.is("--stations")) {
      std::stringstream s(args.value());
      for (std::string item; std::getline(s, item, ',');) {
        const auto run = std::find_if(std::begin(kRuns), std::end(kRuns),
                                      [&](const Run& r) { return item == r.name; });
        if (run == std::end(kRuns)) {
          args.fail("--stations: expected runs of X, Y, Z, RX, RY, RZ, got '" + item + "'");
        }
        o.runs.push_back(run);
      }
      if (o.runs.empty()) args.fail("--stations: expected RUN[,RUN...] of X, Y, Z, RX, RY, RZ");
    } else if (args.is("--quick")) {
      o.quick = true;
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--plot")) {
      o.plot_path = args.value();
    } else {
      args.unknown();
    }
  }
  if (o.runs.empty()) {
    for (const Run& r : kRuns) o.runs.push_back(&r);
  }
  std::error_code ec;
  for (const auto& [flag, path] : {std::pair{"--json", o.json_path}, {"--plot", o.plot_path}}) {
    const auto dir = std::filesystem::path(path).parent_path();
    if (!path.empty() && !dir.empty() && !std::filesystem::is_directory(dir, ec)) {
      usage_error(std::string(flag) + ": " + path + ": no directory " + dir.string());
    }
  }
  return o;
}

void print_error_model(const cell::CellConfig& cell, const geometry::StereoRig& true_rig,
                       double exposure) {
  const auto& m = cell.sim;
  std::cout << "error model (config/cell.yaml sim:, unchanged): image noise sigma "
            << m.image_noise_grey << " grey, blur sigma " << m.blur_sigma_px << " px, "
            << m.supersampling << "x" << m.supersampling
            << " supersampling; lens distortion k1 left " << true_rig.left.distortion[0]
            << ", right " << true_rig.right.distortion[0] << "; true rig and hand-eye perturbed "
            << "(seed " << m.seed << ") by focal " << m.rig_perturbation.focal_px
            << " px, principal " << m.rig_perturbation.principal_px << " px, k1 "
            << m.rig_perturbation.distortion_k1 << ", extrinsics "
            << m.rig_perturbation.extrinsic_rad / kDeg << " deg / "
            << m.rig_perturbation.extrinsic_m * 1e3 << " mm; robot repeatability "
            << m.robot_repeatability * 1e3 << " mm / " << m.robot_repeatability_rad / kDeg
            << " deg at every stop\n"
            << "camera exposure " << exposure << " x its base (sim.exposure " << m.exposure
            << "), as cell prepare set it so that the part's faces do not clip\n";
}

}  // namespace

int eval_accuracy(config::ArgReader args) {
  const auto start = Clock::now();
  const Options o = parse(args);
  const auto cell = cell::load_cell_config(o.cell_file);
  const auto part = sim::make_part_model(
      sim::load_part(config::default_config_path("parts/" + o.part + ".yaml")));
  const cell::CellData data(o.data_dir.empty() ? cell.data_folder : o.data_dir);
  // The preparatory stage is not run from here: it starts the sim, the gateway and the camera
  // and takes minutes, and what it measured is what is being evaluated.
  const std::string prepare =
      "binpick cell prepare --data " + data.root().string() + " --parts " + o.part;
  for (const auto& file :
       {data.stereo_file(), data.hand_eye_file(), data.registration_file(o.part)}) {
    if (!std::filesystem::is_regular_file(file)) {
      throw config::ConfigError(file.string(), 0, "", "missing: run `" + prepare + "` first");
    }
  }
  const auto rig = pose::load_rig(data);
  const auto registration = cell::read_registration(data, o.part);
  pose::FineSearchOptions fine;
  if (o.method == Method::paper3) {
    // The paper's frame (eq. 9-11 on three features) without the least-squares fit and the
    // stereo reprojection refinement. The ellipse fits stay as they are: from the 2D matches
    // alone the hub's bore, 35 mm above the holes' plane, is often missed, and without it the
    // faces cannot be told apart.
    fine.frame.method = vision::FrameMethod::paper_three_features;
  }
  pose::PartPoseEstimator estimator(part, registration, pose::load_fine_models(data, registration),
                                    fine);

  // The reference part lies where it was registered; the robot starts from the registration's
  // fine view.
  const Eigen::Isometry3d& reference_flange = registration.reference_flange;
  const Eigen::Vector3d part_in_flange =
      reference_flange.inverse() * registration.reference_pose.translation();
  const double exposure = cell::read_camera_settings(data).exposure;
  SimCamera camera(cell, part, registration.reference_pose, exposure);
  const pose::PoseHint hint{registration.reference_pose.translation(), std::nullopt};
  const auto plan = stations(o, part_in_flange);
  // 0 (features all on the axis) leaves the turn about z unmeasured: not scored modulo a turn.
  const int symmetry = std::max(1, pose::feature_symmetry(part.part));

  std::cout << "eval accuracy: " << o.part << ", method "
            << (o.method == Method::best
                    ? "best (stereo-refined frame, pose-predicted ellipses)"
                    : "paper3 (three-feature frame, no least squares or refinement)")
            << ", " << plan.size() << " stations, seed " << o.seed << "\n"
            << "calibration and registration: " << data.root().string()
            << "; views rendered in-process with the sim's true rig\n";
  print_error_model(cell, camera.true_rig(), exposure);

  sim::Random random(o.seed ^ 0x5eedacc0ULL);
  std::uint64_t view_seed = o.seed * 100000;
  const auto measure = [&](const Eigen::Isometry3d& commanded) {
    const auto view = camera.capture(reached(commanded, cell.sim, random), commanded, ++view_seed);
    return estimator.estimate(view, rig, hint);
  };
  const auto in_flange = [&](const pose::PartPose& p) {
    return Eigen::Isometry3d(rig.left_in_flange * p.object.in_camera);
  };
  const auto reference = measure(reference_flange);
  if (!reference.ok) {
    std::cerr << "binpick: eval accuracy: no pose at the reference station: " << reference.reason
              << "\n";
    return 1;
  }
  const Eigen::Isometry3d object_in_reference = in_flange(reference);

  std::vector<StationResult> results;
  std::vector<double> pose_ms = {reference.stage_ms};
  for (std::size_t i = 0; i < plan.size();) {
    const Run* run = plan[i].run;
    const auto run_start = Clock::now();
    int failed = 0;
    for (; i < plan.size() && plan[i].run == run; ++i) {
      StationResult r{plan[i]};
      const auto p = measure(reference_flange * plan[i].motion);
      r.pose_ms = p.stage_ms;
      pose_ms.push_back(p.stage_ms);
      r.ok = p.ok;
      r.reason = p.reason;
      if (p.ok) {
        const Six est =
            components(seen_motion(object_in_reference, in_flange(p), symmetry, plan[i].motion));
        const Six ground = components(plan[i].motion);
        for (std::size_t k = 0; k < 6; ++k) r.error[k] = est[k] - ground[k];
      } else {
        ++failed;
      }
      results.push_back(std::move(r));
    }
    std::cout << "  run " << run->name << ": " << (run->rotation ? "rotations" : "translations")
              << " of " << plan[i - 1].amount << (run->rotation ? " deg" : " mm") << " max, done"
              << (failed ? ", " + std::to_string(failed) + " without a pose" : std::string())
              << " ("
              << fixed(std::chrono::duration<double>(Clock::now() - run_start).count(), 1, 1)
              << " s)" << std::endl;
    for (const auto& r : results) {
      if (r.station.run == run && !r.ok) {
        std::cout << "    " << r.station.amount << ": " << r.reason << "\n";
      }
    }
  }

  const Stats table1 = table(results, false), table2 = table(results, true);
  if (table1.stations > 0) {
    print_table("Table 1, translation runs (X, Y, Z)", table1, kPaperTable1);
  }
  if (table2.stations > 0) {
    print_table("Table 2, rotation runs (RX, RY, RZ)", table2, kPaperTable2);
  }
  std::sort(pose_ms.begin(), pose_ms.end());
  const double median_ms = pose_ms[pose_ms.size() / 2];
  std::cout << "\npose estimate: median " << fixed(median_ms, 1, 1) << " ms, max "
            << fixed(pose_ms.back(), 1, 1) << " ms; "
            << fixed(std::chrono::duration<double>(Clock::now() - start).count(), 1, 1)
            << " s in all" << std::endl;

  if (!o.json_path.empty()) {
    json stations_json = json::array();
    for (const auto& r : results) {
      json s = {{"run", r.station.run->name}, {"amount", r.station.amount}, {"ok", r.ok}};
      if (r.ok) {
        s["error"] = r.error;
      } else {
        s["reason"] = r.reason;
      }
      stations_json.push_back(std::move(s));
    }
    const json report = {{"part", o.part},
                         {"method", o.method == Method::best ? "best" : "paper3"},
                         {"seed", o.seed},
                         {"table1", figures_json(table1)},
                         {"table2", figures_json(table2)},
                         {"units", "X, Y, Z mm; RX, RY, RZ deg"},
                         {"pose_ms_median", median_ms},
                         {"error_model",
                          {{"image_noise_grey", cell.sim.image_noise_grey},
                           {"blur_sigma_px", cell.sim.blur_sigma_px},
                           {"robot_repeatability_mm", cell.sim.robot_repeatability * 1e3},
                           {"robot_repeatability_deg", cell.sim.robot_repeatability_rad / kDeg}}},
                         {"exposure", exposure},
                         {"stations", stations_json}};
    std::ofstream out(o.json_path);
    out << report.dump(2) << "\n";
    if (!out) throw std::runtime_error(o.json_path + ": cannot write");
  }
  if (!o.plot_path.empty()) write_plot(o.plot_path, results);
  return 0;
}

}  // namespace binpick::cli
