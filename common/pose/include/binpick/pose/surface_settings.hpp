// The `surface:` section of a service's settings file, shared by the services that measure a
// stereo pair's surface for the grasp planner (the detector on the overview, the pose
// estimator on the fine views):
//   surface:
//     measure: true          # false: no surface
//     image_scale: 0.5       # of the images block-matched (0.25..1)
//     depth_mm: [300, 700]   # from the left camera, the range searched
//     cell_mm: 4             # one point per cell of this grid
//     min_texture: 0         # grey/px of gradient a block needs (0: every block)
#pragma once

#include <optional>

#include "binpick/config/config.hpp"
#include "binpick/vision/stereo_surface.hpp"

namespace binpick::pose {

// `defaults` with what the section sets; nullopt for measure: false. Throws
// config::ConfigError naming the key (an unknown one, a value out of range, an empty range).
std::optional<vision::SurfaceOptions> parse_surface_settings(const config::Value& section,
                                                             vision::SurfaceOptions defaults);

}  // namespace binpick::pose
