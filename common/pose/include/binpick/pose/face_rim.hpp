// Which face of a part looks up, told by a rim that only one face shows. A brake disc's bore and
// holes lie alike on both faces, so its features fit upright and upside down; but upright its
// hat's rim steps down to the friction ring inside the outline where, upside down, the flat
// underside shows plain face.
#pragma once

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <optional>

#include "binpick/geometry/camera.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::pose {

// The share of `rim` (in the part frame), projected into `image` (8-bit grey) from
// `part_in_camera`, along which the image steps by at least `min_step_grey` across the rim
// within `search_px` of it; nullopt when less than `min_in_image` of the rim projects inside
// the image. std::invalid_argument for an image that is not 8-bit grey, a rim of no radius or
// a part behind the camera.
std::optional<double> rim_edge_share(const cv::Mat& image, const geometry::CameraModel& camera,
                                     const Eigen::Isometry3d& part_in_camera, const sim::Rim& rim,
                                     double min_step_grey = 12, double search_px = 2,
                                     double min_in_image = 0.3);

}  // namespace binpick::pose
