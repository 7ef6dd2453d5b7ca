// The reference cell of the detector's tests: the simulated bin seen from the overview pose
// (common/scenes renders it as the twin does), the wheel hub registered from a rendered
// reference part, and a calibration that is exact (the true rig of the twin), as a perfect
// `binpick cell prepare` would measure. Truth of the scenes is for scoring only.
#pragma once

#include <Eigen/Geometry>
#include <string>

#include "binpick/cell/cell_config.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/scenes/scenes.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/testing/source_tree.hpp"
#include "detector.hpp"

namespace binpick::detector::testing {

struct ReferenceCell {
  cell::CellConfig config = cell::load_cell_config(testkit::source_path("config/cell.yaml"));
  // The twin's true rig: the "calibration" here.
  geometry::StereoRig rig =
      geometry::perturbed_rig(config.nominal_rig, config.sim.rig_perturbation, config.sim.seed);
  scenes::SceneGenerator generator{
      config,
      {sim::make_part_model(sim::load_part(testkit::source_path("config/parts/wheel_hub.yaml")))}};
  scenes::TrainedPattern hub = generator.train_pattern(0);
  // The flange at the overview, as the robot reports it: the camera really is where the
  // generator renders from.
  Eigen::Isometry3d flange = generator.camera_pose() * rig.left_in_flange.inverse();

  LeftCamera calibrated_camera() const { return {rig.left, rig.left_in_flange}; }

  // What the preparatory stage registers with the teach image: the distance along the optical
  // axis from the camera to the reference part's frame. train_pattern puts the part on the
  // floor (bin frame z = 0) with its taught face's centre on the optical axis.
  double registration_distance() const {
    const auto face = scenes::taught_face(generator.parts()[0].part);
    const Eigen::Isometry3d camera_in_bin = config.bin.pose.inverse() * generator.camera_pose();
    const Eigen::Vector3d c = camera_in_bin.translation();
    const Eigen::Vector3d d = camera_in_bin.linear().col(2);
    const Eigen::Vector3d hit = c + (face.centre.z() - c.z()) / d.z() * d;
    const Eigen::Vector3d origin(hit.x() - face.centre.x(), hit.y() - face.centre.y(), 0);
    return (camera_in_bin.inverse() * origin).z();
  }

  OverviewModel hub_model() const {
    return {.part = "wheel_hub",
            .model_id = 0,
            .model = hub.model,
            .distance_m = registration_distance()};
  }
};

// One for the whole test program: it owns an OSMesa context.
inline ReferenceCell& reference_cell() {
  static ReferenceCell cell;
  return cell;
}

}  // namespace binpick::detector::testing
