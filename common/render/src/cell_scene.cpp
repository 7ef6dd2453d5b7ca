#include "binpick/render/cell_scene.hpp"

#include <cmath>

#include "binpick/sim/pile.hpp"

namespace binpick::render {

namespace {
constexpr double bin_albedo = 0.3;
}  // namespace

CellScene::CellScene(const cell::CellConfig& cell) : cell_(cell) {
  const auto boxes = sim::bin_boxes(cell_.bin);
  meshes_.reserve(boxes.size());  // the instances point into it
  for (const auto& box : boxes) meshes_.push_back(sim::box_mesh(box.half_extents));
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    bin_.push_back({&meshes_[i], cell_.bin.pose * boxes[i].pose, bin_render_id, bin_albedo});
  }
}

RenderOptions CellScene::options(const sim::Look& look, double floor_distance_m) const {
  RenderOptions o;
  o.supersampling = cell_.sim.supersampling;
  o.exposure = cell_.sim.exposure * std::pow(floor_distance_m / 0.5, 2);
  o.blur_sigma_px = cell_.sim.blur_sigma_px;
  o.noise_sigma = cell_.sim.image_noise_grey;
  o.specular = look.specular;
  o.shininess = look.shininess;
  return o;
}

CellScene::StereoImages CellScene::render_stereo(Renderer& renderer, const geometry::StereoRig& rig,
                                                 const Eigen::Isometry3d& flange,
                                                 const std::vector<MeshInstance>& meshes,
                                                 const sim::Look& look, std::uint64_t seed,
                                                 const std::vector<Chessboard>& boards,
                                                 bool with_right, double exposure) const {
  const Eigen::Isometry3d left_pose = flange * rig.left_in_flange;
  auto o = options(look, (left_pose.translation() - cell_.bin.pose.translation()).norm());
  o.exposure *= exposure;
  // The renderer's one highlight setting would wash a printed target's dark squares out.
  if (!boards.empty()) o.specular = 0;
  o.truth = false;
  StereoImages out;
  o.noise_seed = 2 * seed;
  out.left = renderer.render(rig.left, left_pose, meshes, boards, o).grey;
  if (with_right) {
    o.noise_seed = 2 * seed + 1;
    out.right = renderer.render(rig.right, left_pose * rig.right_in_left, meshes, boards, o).grey;
  }
  return out;
}

}  // namespace binpick::render
