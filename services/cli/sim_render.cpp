#include "sim_render.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <stdexcept>

#include "binpick/cell/cell_config.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/render/truth.hpp"
#include "binpick/sim/pile.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// Depth images are 16-bit PNGs in this unit (0.1 mm: up to 6.5 m).
constexpr double depth_png_unit_m = 1e-4;
// The bin in ids_left.png; parts are their pile id + 1.

json pose_json(const Eigen::Isometry3d& pose) {
  const auto m = geometry::to_msg(pose);
  return {{"position", {m.position.x, m.position.y, m.position.z}},
          {"orientation", {m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w}}};
}

json camera_json(const geometry::CameraModel& c, const Eigen::Isometry3d& pose) {
  return {{"pose", pose_json(pose)},
          {"width", c.width},
          {"height", c.height},
          {"fx", c.fx},
          {"fy", c.fy},
          {"cx", c.cx},
          {"cy", c.cy},
          {"distortion", c.distortion}};
}

json features_json(const std::vector<render::FeatureTruth>& truth) {
  json out = json::array();
  for (const auto& t : truth) {
    out.push_back({{"render_id", t.render_id},
                   {"feature", t.feature_id},
                   {"image_px", {t.image_px.x(), t.image_px.y()}},
                   {"visible_fraction", t.visible_fraction}});
  }
  return out;
}

geometry::CameraModel resized(geometry::CameraModel c, int width, int height) {
  if (width == 0) return c;
  const double sx = static_cast<double>(width) / c.width;
  const double sy = static_cast<double>(height) / c.height;
  c.fx *= sx;
  c.fy *= sy;
  c.cx = (c.cx + 0.5) * sx - 0.5;
  c.cy = (c.cy + 0.5) * sy - 0.5;
  c.width = width;
  c.height = height;
  return c;
}

void write_png(const std::filesystem::path& path, const cv::Mat& image) {
  if (!cv::imwrite(path.string(), image)) throw std::runtime_error("cannot write " + path.string());
}

std::string part_path(const std::string& part) {
  if (part.size() > 5 && part.substr(part.size() - 5) == ".yaml") return part;
  return config::default_config_path("parts/" + part + ".yaml");
}

// A --pose other than "overview": where the left camera is, as a JSON object inline or in a
// file, in the robot base frame: {"xyz": [x, y, z], "rpy_deg": [rx, ry, rz]} (metres; degrees,
// R = Rz Ry Rx as in cell.yaml) or {"position": [x, y, z], "orientation": [qx, qy, qz, qw]}
// (truth.json's form, so that a camera of one render places the next exactly there). JSON is
// YAML, so the config loader reads it and names the key of any mistake.
Eigen::Isometry3d camera_pose_from_json(const std::string& pose) {
  const auto first = pose.find_first_not_of(" \t\n");
  const bool inline_json = first != std::string::npos && pose[first] == '{';
  const auto document = inline_json ? config::load_string(pose, "--pose") : config::load_file(pose);
  const auto m = document.as_map({"xyz", "rpy_deg", "position", "orientation"});
  const bool euler = m.has("xyz") || m.has("rpy_deg");
  if (euler == (m.has("position") || m.has("orientation"))) {
    m.fail(
        "expected 'overview', {\"xyz\": [x, y, z], \"rpy_deg\": [rx, ry, rz]} or "
        "{\"position\": [x, y, z], \"orientation\": [qx, qy, qz, qw]}");
  }
  const auto vector3 = [](const config::Value& v, double limit) {
    const auto n = v.as_numbers(3, -limit, limit);
    return Eigen::Vector3d(n[0], n[1], n[2]);
  };
  if (euler) {
    const Eigen::Vector3d xyz = vector3(m.required("xyz"), 100);
    const Eigen::Vector3d rpy = vector3(m.required("rpy_deg"), 360) * std::numbers::pi / 180;
    return geometry::pose_from_xyz_rpy(xyz, rpy);
  }
  const auto orientation = m.required("orientation");
  const auto q = orientation.as_numbers(4, -1.01, 1.01);
  const Eigen::Quaterniond rotation(q[3], q[0], q[1], q[2]);
  if (std::abs(rotation.norm() - 1) > 1e-3) {
    orientation.fail("expected a unit quaternion [qx, qy, qz, qw], its norm is " +
                     std::to_string(rotation.norm()));
  }
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = rotation.normalized().toRotationMatrix();
  out.translation() = vector3(m.required("position"), 100);
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int run_sim_render(const SimRenderOptions& o) {
  const auto cell = cell::load_cell_config(
      o.cell_path.empty() ? config::default_config_path("cell.yaml") : o.cell_path);
  // Before the pile, which takes a while: a bad --pose fails at once.
  const std::optional<Eigen::Isometry3d> placed_camera =
      o.pose == "overview" ? std::nullopt : std::optional(camera_pose_from_json(o.pose));
  const auto model = sim::make_part_model(sim::load_part(part_path(o.part)));

  std::cerr << "sim render: piling " << o.parts << " x " << model.part.name << " (seed " << o.seed
            << ")...\n";
  sim::PileOptions pile_options;
  pile_options.part_count = o.parts;
  pile_options.seed = o.seed;
  const auto pile = sim::make_pile(model, cell.bin, pile_options);
  if (!pile.all_inside()) {
    std::cerr << "sim render: warning: " << pile.escaped.size()
              << " part(s) fell out of the bin and are not rendered\n";
  }

  // The robot is commanded with the nominal hand-eye; the camera really sits where the
  // cell's true (perturbed) rig puts it.
  const auto rig =
      geometry::perturbed_rig(cell.nominal_rig, cell.sim.rig_perturbation, cell.sim.seed);
  // A JSON pose places the true camera there instead.
  const Eigen::Isometry3d flange =
      placed_camera ? *placed_camera * rig.left_in_flange.inverse()
                    : cell::overview_camera_pose(cell) * cell.nominal_rig.left_in_flange.inverse();
  const Eigen::Isometry3d left_pose = flange * rig.left_in_flange;
  const Eigen::Isometry3d right_pose = left_pose * rig.right_in_left;
  const auto left = resized(rig.left, o.width, o.height);
  const auto right = resized(rig.right, o.width, o.height);

  // The bin too: a camera sees its floor and walls around the parts.
  const render::CellScene scene(cell);
  std::vector<render::MeshInstance> meshes = scene.bin();
  std::vector<render::PlacedPart> placed;
  for (const auto& p : pile.parts) {
    const auto render_id = static_cast<std::uint16_t>(p.id + 1);
    meshes.push_back({&model.mesh, p.pose, render_id, model.part.look.albedo});
    placed.push_back({render_id, p.pose});
  }
  auto options = scene.options(model.part.look,
                               (left_pose.translation() - cell.bin.pose.translation()).norm());
  if (o.supersampling > 0) options.supersampling = o.supersampling;

  std::cerr << "sim render: rendering " << left.width << "x" << left.height << " stereo pair"
            << (o.repeat > 1 ? " x " + std::to_string(o.repeat) : "") << ", "
            << options.supersampling << "x" << options.supersampling << " samples a pixel...\n";
  render::Renderer renderer;
  render::RenderedView left_view, right_view;
  std::vector<double> pair_ms;
  for (int i = 0; i < o.repeat; ++i) {
    const auto t0 = Clock::now();
    options.noise_seed = o.seed * 2;
    left_view = renderer.render(left, left_pose, meshes, {}, options);
    options.noise_seed = o.seed * 2 + 1;
    right_view = renderer.render(right, right_pose, meshes, {}, options);
    pair_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  }

  const std::filesystem::path out(o.out_dir);
  std::filesystem::create_directories(out);
  write_png(out / "left.png", left_view.grey);
  write_png(out / "right.png", right_view.grey);
  cv::Mat depth16;
  left_view.depth_m.convertTo(depth16, CV_16U, 1.0 / depth_png_unit_m);
  write_png(out / "depth_left.png", depth16);
  write_png(out / "ids_left.png", left_view.ids);

  json parts = json::array();
  for (const auto& p : pile.parts) {
    parts.push_back(
        {{"id", p.id}, {"render_id", p.id + 1}, {"pose", pose_json(p.pose)}, {"inside", p.inside}});
  }
  const json timing = {{"settle_ms", pile.settle_wall_ms},
                       {"settle_simulated_s", pile.settle_time},
                       {"render_pair_ms_median", median(pair_ms)},
                       {"renders", o.repeat},
                       {"supersampling", options.supersampling}};
  const json truth = {
      {"units", "metres, radians; poses child-in-parent, quaternion x y z w; base frame"},
      {"cell_id", cell.cell_id},
      {"part", model.part.name},
      {"seed", o.seed},
      {"flange_pose", pose_json(flange)},
      {"cameras",
       {{"left", camera_json(left, left_pose)}, {"right", camera_json(right, right_pose)}}},
      {"hand_eye_true", pose_json(rig.left_in_flange)},
      {"right_in_left_true", pose_json(rig.right_in_left)},
      {"parts", parts},
      {"escaped", pile.escaped},
      {"at_rest", pile.at_rest},
      {"features",
       {{"left", features_json(render::feature_truth(model, placed, left, left_pose, left_view))},
        {"right",
         features_json(render::feature_truth(model, placed, right, right_pose, right_view))}}},
      {"depth_left_png_unit_m", depth_png_unit_m},
      {"ids_left_png", "16-bit render_id per pixel, 0 = background, 65000 = bin"},
      {"timing", timing}};
  std::ofstream(out / "truth.json") << truth.dump(2) << "\n";

  std::cout << "wrote " << (out / "left.png").string() << ", right.png, depth_left.png, "
            << "ids_left.png, truth.json\n"
            << "pile: " << pile.parts.size() << " parts, settled in " << pile.settle_wall_ms
            << " ms (" << pile.settle_time << " s simulated)"
            << (pile.at_rest ? "" : ", NOT at rest") << "\nrender: " << left.width << "x"
            << left.height << " stereo pair at " << options.supersampling << "x"
            << options.supersampling << " samples a pixel in " << median(pair_ms)
            << " ms (median of " << o.repeat << ")\n";
  if (!o.json_path.empty()) {
    std::ofstream json_out(o.json_path);
    json_out << json{{"part", model.part.name},
                     {"parts", pile.parts.size()},
                     {"width", left.width},
                     {"height", left.height},
                     {"timing", timing}}
                    .dump(2)
             << "\n";
    if (!json_out) throw std::runtime_error("cannot write " + o.json_path);
  }
  return 0;
}

}  // namespace binpick::cli
