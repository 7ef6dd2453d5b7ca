// Ground truth of a rendered view, for scoring only (never for the pipeline): where each
// feature of each part projects, and how much of it the camera really sees.
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "binpick/geometry/camera.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::render {

struct PlacedPart {
  std::uint16_t render_id = 0;                             // its id in RenderedView::ids
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // part frame in world
};

struct FeatureTruth {
  std::uint16_t render_id = 0;
  std::string feature_id;
  Eigen::Vector2d image_px = Eigen::Vector2d::Zero();  // projected centre, distortion included
  // Of a ring just outside a circle's rim (a pattern: its centre point), the fraction that
  // is in the image, faces the camera and is not hidden by anything nearer.
  double visible_fraction = 0;
};

std::vector<FeatureTruth> feature_truth(const sim::PartModel& model,
                                        const std::vector<PlacedPart>& parts,
                                        const geometry::CameraModel& camera,
                                        const Eigen::Isometry3d& camera_pose,
                                        const RenderedView& view);

}  // namespace binpick::render
