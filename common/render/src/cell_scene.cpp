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

}  // namespace binpick::render
