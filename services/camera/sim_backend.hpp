// The simulation twin's camera: renders the latest sim/World (the only production-side reader
// of sim/*, DESIGN §2) with common/render, from the flange pose it is given (RobotState's,
// never sim/World's). The cameras sit where the cell's true rig puts them: the nominal rig of
// config/cell.yaml perturbed by the twin's seed, as binpick-sim and `binpick sim render` do.
#pragma once

#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "backend.hpp"
#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::camera {

class SimBackend : public Backend {
 public:
  SimBackend(bus::Participant& participant, const cell::CellConfig& cell);
  Images capture(const Eigen::Isometry3d& flange, bool stereo, double exposure) override;

 private:
  const sim::PartModel& model(const std::string& part);
  // The twin's sensor noise for a shot: the same view of the same pile gives the same images
  // in every run (eval bins repeat), and each repeat of that shot within a run new noise.
  std::uint64_t shot_seed(const msg::sim::World& world, const Eigen::Isometry3d& flange);

  cell::CellConfig cell_;
  geometry::StereoRig rig_;  // the true one
  render::CellScene scene_;
  std::map<std::string, sim::PartModel> models_;
  std::map<std::uint64_t, std::uint64_t> shots_;  // shots taken of a scene, by its hash
  // Made on the capturing thread: an OSMesa context is current on the thread that renders.
  std::unique_ptr<render::Renderer> renderer_;

  std::mutex mutex_;
  std::condition_variable world_arrived_;
  std::optional<msg::sim::World> world_;
  bus::Subscriber<msg::sim::World> world_in_;  // last: its callback uses the members above
};

}  // namespace binpick::camera
