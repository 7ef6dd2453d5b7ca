#include "binpick/pose/surface_settings.hpp"

namespace binpick::pose {

std::optional<vision::SurfaceOptions> parse_surface_settings(const config::Value& section,
                                                             vision::SurfaceOptions defaults) {
  const auto m = section.as_map({"measure", "image_scale", "depth_mm", "cell_mm", "min_texture"});
  if (!m.get("measure", true)) return std::nullopt;
  auto& o = defaults;
  o.image_scale = m.get("image_scale", o.image_scale, 0.25, 1.0);
  if (const auto depth = m.optional("depth_mm")) {
    const auto range = depth->as_numbers(2, 10, 10000);
    if (range[0] >= range[1]) depth->fail("expected [near, far] with near < far");
    o.min_depth = range[0] * 1e-3;
    o.max_depth = range[1] * 1e-3;
  }
  o.cell_size = m.get("cell_mm", o.cell_size * 1e3, 0.5, 100.0) * 1e-3;
  o.min_texture = m.get("min_texture", o.min_texture, 0.0, 255.0);
  return o;
}

}  // namespace binpick::pose
