// The cell as its simulated camera images it: the bin (dull painted steel, darker than the
// parts) and the imaging settings of the cell's error model. The camera service, `binpick sim
// render` and the bench scenes render through this, so they all see the same cell.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/sim/mesh.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::render {

inline constexpr std::uint16_t bin_render_id = 65000;

class CellScene {
 public:
  explicit CellScene(const cell::CellConfig& cell);
  CellScene(const CellScene&) = delete;  // the instances point into this object's meshes
  CellScene& operator=(const CellScene&) = delete;

  // The bin's floor and walls, id bin_render_id; valid while this object lives.
  const std::vector<MeshInstance>& bin() const { return bin_; }

  // The cell's supersampling, blur and noise, the part's look, and an auto exposure that
  // keeps the bin floor as bright at any distance as at 0.5 m (light falls off as 1/r^2),
  // times the cell's exposure setting.
  RenderOptions options(const sim::Look& look, double floor_distance_m) const;

  // What `rig` sees with its flange at `flange` (the left camera at flange × left_in_flange,
  // the right at left × right_in_left): grey images with options() for `look` at the left
  // camera's distance from the bin floor, noise seeds 2·seed and 2·seed + 1. The right image
  // is left empty unless `with_right`. A chessboard is matte: with boards, no highlight.
  // `exposure` multiplies options()'s: the camera's own setting.
  struct StereoImages {
    cv::Mat left, right;  // CV_8UC1
  };
  StereoImages render_stereo(Renderer& renderer, const geometry::StereoRig& rig,
                             const Eigen::Isometry3d& flange,
                             const std::vector<MeshInstance>& meshes, const sim::Look& look,
                             std::uint64_t seed, const std::vector<Chessboard>& boards = {},
                             bool with_right = true, double exposure = 1) const;

 private:
  cell::CellConfig cell_;
  std::vector<sim::Mesh> meshes_;
  std::vector<MeshInstance> bin_;
};

}  // namespace binpick::render
