#include "sim_backend.hpp"

#include <cmath>

#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"

namespace binpick::camera {

SimBackend::SimBackend(bus::Participant& participant, const cell::CellConfig& cell)
    : cell_(cell),
      rig_(geometry::perturbed_rig(cell.nominal_rig, cell.sim.rig_perturbation, cell.sim.seed)),
      scene_(cell),
      world_in_(participant, bus::topics::sim_world, {.on_data = [this](const msg::sim::World& w) {
                  if (w.header.cell_id != cell_.cell_id) return;
                  {
                    const std::lock_guard lock(mutex_);
                    world_ = w;
                  }
                  world_arrived_.notify_all();
                }}) {}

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

namespace {

// FNV-1a over the bytes of a whole number ...
void mix_bytes(std::uint64_t& hash, std::uint64_t v) {
  for (int i = 0; i < 8; ++i, v >>= 8) hash = (hash ^ (v & 0xff)) * 0x100000001b3ULL;
}

// ... and of a value rounded to a micrometre (or a millionth of a unit quaternion).
void mix(std::uint64_t& hash, double value) {
  mix_bytes(hash, static_cast<std::uint64_t>(std::llround(value * 1e6)));
}

void mix(std::uint64_t& hash, const Eigen::Isometry3d& pose) {
  for (int i = 0; i < 3; ++i) mix(hash, pose.translation()(i));
  const Eigen::Quaterniond q(pose.linear());
  for (const double c : q.coeffs()) mix(hash, c);
}

}  // namespace

std::uint64_t SimBackend::shot_seed(const msg::sim::World& world, const Eigen::Isometry3d& flange) {
  std::uint64_t scene = 0xcbf29ce484222325ULL;
  mix_bytes(scene, cell_.sim.seed);
  mix(scene, flange);
  for (const auto& p : world.parts) {
    mix_bytes(scene, p.id);
    mix(scene, geometry::from_msg(p.pose));
  }
  std::uint64_t seed = scene;
  mix_bytes(seed, shots_[scene]++);
  return seed;
}

Images SimBackend::capture(const Eigen::Isometry3d& flange, bool stereo, double exposure) {
  std::optional<msg::sim::World> world;
  {
    // Right after start-up discovery may still be under way: the sim's (transient-local)
    // World arrives within moments.
    std::unique_lock lock(mutex_);
    world_arrived_.wait_for(lock, std::chrono::seconds(2), [&] { return world_.has_value(); });
    world = world_;
  }
  if (!world) throw CaptureError("no sim/World from binpick-sim yet");

  auto meshes = scene_.bin();
  const sim::PartModel* look = nullptr;
  for (const auto& p : world->parts) {
    const auto& m = model(p.part);
    look = &m;
    meshes.push_back({&m.mesh, geometry::from_msg(p.pose), static_cast<std::uint16_t>(p.id + 1),
                      m.part.look.albedo});
  }
  // binpick-sim's calibration scene: its chessboard lies in the bin.
  std::vector<render::Chessboard> boards;
  if (world->target_inner_cols > 0) {
    boards.push_back({.inner_cols = static_cast<int>(world->target_inner_cols),
                      .inner_rows = static_cast<int>(world->target_inner_rows),
                      .square_m = world->target_square,
                      .pose = geometry::from_msg(world->target_pose)});
  }
  if (!renderer_) renderer_ = std::make_unique<render::Renderer>();
  try {
    auto pair =
        scene_.render_stereo(*renderer_, rig_, flange, meshes, look ? look->part.look : sim::Look{},
                             shot_seed(*world, flange), boards, stereo, exposure);
    Images out;
    out.left = std::move(pair.left);
    out.right = std::move(pair.right);
    return out;
  } catch (const std::invalid_argument& e) {
    throw CaptureError(std::string("render: ") + e.what());
  }
}

}  // namespace binpick::camera
