// How far an estimated part pose is from the truth, the way the issues score the pipeline:
// the part frame's origin distance, and the smallest rotation between the two frames over
// the part's rotational symmetry about its z axis (a hub turned by 72° is the same hub).
// For scoring only: the truth comes from the simulation, never into the pipeline.
#pragma once

#include <Eigen/Geometry>
#include <optional>

namespace binpick::scenes {

struct PoseError {
  double position = 0;  // [m]
  double angle = 0;     // [rad]
};

// `symmetry`: n-fold about the part's z (1: none); 0: any angle about z (only the tilt of the
// axis counts). `turned_over` (sim::turned_over_symmetry): the part frame's turn onto the same
// solid upside down; the estimate is then scored against whichever of the truth and the
// truth turned over is nearer in rotation.
PoseError pose_error(const Eigen::Isometry3d& estimated, const Eigen::Isometry3d& truth,
                     int symmetry,
                     const std::optional<Eigen::Isometry3d>& turned_over = std::nullopt);

}  // namespace binpick::scenes
