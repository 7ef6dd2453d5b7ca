#include "sim_backend.hpp"

#include <cmath>

#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/sim/pile.hpp"

namespace binpick::camera {
namespace {

// The bin in instance ids (as `binpick sim render` writes it); parts are their id + 1.
constexpr std::uint16_t kBinRenderId = 65000;
constexpr double kBinAlbedo = 0.3;  // dull painted steel

}  // namespace

SimBackend::SimBackend(bus::Participant& participant, const cell::CellConfig& cell)
    : cell_(cell),
      rig_(geometry::perturbed_rig(cell.nominal_rig, cell.sim.rig_perturbation, cell.sim.seed)),
      world_in_(participant, bus::topics::sim_world, {.on_data = [this](const msg::sim::World& w) {
                  if (w.header.cell_id != cell_.cell_id) return;
                  const std::lock_guard lock(mutex_);
                  world_ = w;
                }}) {
  const auto boxes = sim::bin_boxes(cell_.bin);
  bin_meshes_.reserve(boxes.size());  // instances point into it
  for (const auto& box : boxes) bin_meshes_.push_back(sim::box_mesh(box.half_extents));
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    bin_instances_.push_back(
        {&bin_meshes_[i], cell_.bin.pose * boxes[i].pose, kBinRenderId, kBinAlbedo});
  }
}

const sim::PartModel& SimBackend::model(const std::string& part) {
  auto it = models_.find(part);
  if (it != models_.end()) return it->second;
  try {
    auto m = sim::make_part_model(
        sim::load_part(config::default_config_path("parts/" + part + ".yaml")));
    return models_.emplace(part, std::move(m)).first->second;
  } catch (const config::ConfigError& e) {
    throw CaptureError(std::string("sim/World names part '") + part + "': " + e.what());
  }
}

Images SimBackend::capture(const Eigen::Isometry3d& flange, bool stereo, std::uint64_t seed) {
  std::optional<msg::sim::World> world;
  {
    const std::lock_guard lock(mutex_);
    world = world_;
  }
  if (!world) throw CaptureError("no sim/World from binpick-sim yet");

  auto meshes = bin_instances_;
  const sim::PartModel* look = nullptr;
  for (const auto& p : world->parts) {
    const auto& m = model(p.part);
    look = &m;
    meshes.push_back({&m.mesh, geometry::from_msg(p.pose), static_cast<std::uint16_t>(p.id + 1),
                      m.part.look.albedo});
  }
  const Eigen::Isometry3d left_pose = flange * rig_.left_in_flange;
  const Eigen::Isometry3d right_pose = left_pose * rig_.right_in_left;

  render::RenderOptions options;
  options.supersampling = cell_.sim.supersampling;
  // Like a camera's auto exposure: the bin floor as bright at any distance as at 0.5 m (light
  // falls off as 1/r^2), times the cell's exposure setting.
  const double floor_distance = (left_pose.translation() - cell_.bin.pose.translation()).norm();
  options.exposure = cell_.sim.exposure * std::pow(floor_distance / 0.5, 2);
  options.blur_sigma_px = cell_.sim.blur_sigma_px;
  options.noise_sigma = cell_.sim.image_noise_grey;
  if (look) {
    options.specular = look->part.look.specular;
    options.shininess = look->part.look.shininess;
  }
  if (!renderer_) renderer_ = std::make_unique<render::Renderer>();
  Images out;
  try {
    options.noise_seed = seed * 2;
    out.left = renderer_->render(rig_.left, left_pose, meshes, {}, options).grey;
    if (stereo) {
      options.noise_seed = seed * 2 + 1;
      out.right = renderer_->render(rig_.right, right_pose, meshes, {}, options).grey;
    }
  } catch (const std::invalid_argument& e) {
    throw CaptureError(std::string("render: ") + e.what());
  }
  return out;
}

}  // namespace binpick::camera
