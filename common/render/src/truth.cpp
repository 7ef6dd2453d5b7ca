#include "binpick/render/truth.hpp"

#include <cmath>

namespace binpick::render {
namespace {

constexpr int rim_samples = 64;
// Samples sit on the face around the hole, a little outside its edge: on the edge itself a
// pixel may show the hole's far side.
constexpr double ring_factor = 1.2;
// A sample is seen when the rendered surface there is this close to it along the ray.
constexpr double depth_tolerance_m = 0.002;

bool seen(const Eigen::Vector3d& point_world, std::uint16_t render_id,
          const geometry::CameraModel& camera, const Eigen::Isometry3d& world_to_camera,
          const RenderedView& view) {
  const Eigen::Vector3d p = world_to_camera * point_world;
  if (p.z() <= 0) return false;
  const auto px = geometry::project(camera, p);
  const int u = static_cast<int>(std::lround(px.x()));
  const int v = static_cast<int>(std::lround(px.y()));
  if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) return false;
  return view.ids.at<std::uint16_t>(v, u) == render_id &&
         std::abs(view.depth_m.at<float>(v, u) - p.z()) < depth_tolerance_m;
}

}  // namespace

std::vector<FeatureTruth> feature_truth(const sim::PartModel& model,
                                        const std::vector<PlacedPart>& parts,
                                        const geometry::CameraModel& camera,
                                        const Eigen::Isometry3d& camera_pose,
                                        const RenderedView& view) {
  const Eigen::Isometry3d world_to_camera = camera_pose.inverse();
  std::vector<FeatureTruth> out;
  for (const auto& part : parts) {
    for (const auto& f : model.part.features) {
      FeatureTruth t;
      t.render_id = part.render_id;
      t.feature_id = f.id;
      const Eigen::Vector3d centre = part.pose * f.position;
      const Eigen::Vector3d centre_in_camera = world_to_camera * centre;
      if (centre_in_camera.z() > 0) t.image_px = geometry::project(camera, centre_in_camera);
      // A feature facing away from the camera is not seen, whatever the pixels say.
      const Eigen::Vector3d normal = part.pose.linear() * f.normal;
      const bool faces_camera = normal.dot(camera_pose.translation() - centre) > 0;
      if (!faces_camera) {
        out.push_back(t);
        continue;
      }
      if (f.kind == sim::FeatureKind::pattern) {
        t.visible_fraction = seen(centre, part.render_id, camera, world_to_camera, view) ? 1 : 0;
        out.push_back(t);
        continue;
      }
      // Two directions spanning the feature's plane.
      const Eigen::Vector3d n = f.normal.normalized();
      const Eigen::Vector3d a = n.unitOrthogonal();
      const Eigen::Vector3d b = n.cross(a);
      int visible = 0;
      for (int i = 0; i < rim_samples; ++i) {
        const double phi = 2 * M_PI * i / rim_samples;
        const Eigen::Vector3d local =
            f.position + ring_factor * f.radius * (std::cos(phi) * a + std::sin(phi) * b);
        if (seen(part.pose * local, part.render_id, camera, world_to_camera, view)) ++visible;
      }
      t.visible_fraction = static_cast<double>(visible) / rim_samples;
      out.push_back(t);
    }
  }
  return out;
}

}  // namespace binpick::render
