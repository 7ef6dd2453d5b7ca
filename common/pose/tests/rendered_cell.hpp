// A rendered reference cell for the fine search's tests: images from the true rig (the
// nominal one perturbed by the cell's seed, as the camera's sim backend renders), measured
// with a "calibrated" rig: the true one perturbed again by what stereo and hand-eye
// calibration leave (0.3 px focal and principal point, 0.0005 k1, 0.01°, 0.05 mm).
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/config/config.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/render/renderer.hpp"

namespace binpick::pose::test_cell {

inline constexpr double kDeg = std::numbers::pi / 180;

struct Placed {
  const sim::PartModel* model;
  Eigen::Isometry3d pose;
};

class Cell {
 public:
  // `calibration_error`: false measures with the true rig itself (the algorithm's own error).
  explicit Cell(bool calibration_error = true)
      : cell_(cell::load_cell_config(config::default_config_path("cell.yaml"))),
        hub_(sim::make_part_model(
            sim::load_part(config::default_config_path("parts/wheel_hub.yaml")))),
        true_rig_(
            geometry::perturbed_rig(cell_.nominal_rig, cell_.sim.rig_perturbation, cell_.sim.seed)),
        calibrated_(!calibration_error ? true_rig_
                                       : geometry::perturbed_rig(true_rig_,
                                                                 {.focal_px = 0.3,
                                                                  .principal_px = 0.3,
                                                                  .distortion_k1 = 0.0005,
                                                                  .extrinsic_rad = 0.01 * kDeg,
                                                                  .extrinsic_m = 0.05e-3},
                                                                 99)),
        scene_(cell_) {}

  const cell::CellConfig& cell() const { return cell_; }
  const sim::PartModel& hub() const { return hub_; }
  const geometry::StereoRig& calibrated() const { return calibrated_; }

  // The flange pose that puts the rig's midpoint `distance` above `target` looking down, as
  // the sequencer commands it through the calibrated hand-eye transform.
  Eigen::Isometry3d flange_above(const Eigen::Vector3d& target, double distance = 0.5) const {
    Eigen::Isometry3d left = Eigen::Isometry3d::Identity();
    left.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
    const double half_baseline = 0.5 * calibrated_.right_in_left.translation().norm();
    left.translation() = target + Eigen::Vector3d(-half_baseline, 0, distance);
    return left * calibrated_.left_in_flange.inverse();
  }

  StereoView render(const Eigen::Isometry3d& flange, const std::vector<Placed>& parts,
                    std::uint64_t seed) {
    auto pair =
        scene_.render_stereo(renderer_, true_rig_, flange, meshes(parts), hub_.part.look, seed);
    StereoView view;
    view.flange_in_base = flange;
    view.left = std::move(pair.left);
    view.right = std::move(pair.right);
    return view;
  }

  // The true left camera's exact depth (m, camera z; 0 where nothing is hit): for scoring.
  cv::Mat true_left_depth(const Eigen::Isometry3d& flange, const std::vector<Placed>& parts) {
    return renderer_
        .render(true_rig_.left, flange * true_rig_.left_in_flange, meshes(parts), {},
                scene_.options(hub_.part.look, 0.5))
        .depth_m;
  }

 private:
  std::vector<render::MeshInstance> meshes(const std::vector<Placed>& parts) const {
    auto out = scene_.bin();
    std::uint16_t id = 1;
    for (const auto& p : parts)
      out.push_back({&p.model->mesh, p.pose, id++, p.model->part.look.albedo});
    return out;
  }

  cell::CellConfig cell_;
  sim::PartModel hub_;
  geometry::StereoRig true_rig_;
  geometry::StereoRig calibrated_;
  render::CellScene scene_;
  render::Renderer renderer_;
};

inline Eigen::Isometry3d on_floor(const Cell& c, double x, double y, double turn_deg) {
  return c.cell().bin.pose * Eigen::Translation3d(x, y, 0) *
         Eigen::AngleAxisd(turn_deg * kDeg, Eigen::Vector3d::UnitZ());
}

// Rotation error under the part's n-fold symmetry about its z axis [deg].
inline double rotation_error_deg(const Eigen::Isometry3d& truth, const Eigen::Isometry3d& estimate,
                                 int symmetry) {
  double best = 180;
  for (int k = 0; k < std::max(1, symmetry); ++k) {
    const Eigen::Matrix3d turned =
        truth.linear() * Eigen::AngleAxisd(2 * std::numbers::pi * k / std::max(1, symmetry),
                                           Eigen::Vector3d::UnitZ())
                             .toRotationMatrix();
    best = std::min(best, Eigen::AngleAxisd(turned.transpose() * estimate.linear()).angle() / kDeg);
  }
  return best;
}

}  // namespace binpick::pose::test_cell
