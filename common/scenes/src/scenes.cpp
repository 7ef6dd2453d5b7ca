#include "binpick/scenes/scenes.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <variant>

#include "binpick/sim/random.hpp"

namespace binpick::scenes {
namespace {

// The bin in id images, as `binpick sim render` writes it; parts are pile id + 1.
// A pixel lies on the taught face when its surface point is this close to the face's plane.
constexpr double face_tolerance_m = 0.5e-3;
// The part rendered alone for its visible fraction gets this border around the image, so
// that the part of it outside the image is counted too (the brake disc is ~330 px wide).
constexpr int alone_margin_px = 256;
// The teach mask reaches this far past the face (its outline's gradient lies half outside)
// and stays this far from surfaces of the part above the face (their edges move against the
// face by parallax).
constexpr int mask_margin_px = 3;
// The planar set's camera: far (the renderer's far plane is at 20 m) and the face near the
// optical axis, so that the walls of bores and holes below the face's edges stay hidden: at
// 10 m and 40 mm off-axis the brake disc's 67 mm deep bore would show 67 * 40 / 10000 mm
// (~0.3 px) of its wall.
constexpr double planar_distance_m = 19;
constexpr double planar_offset_m = 0.01;  // of the face centre from the optical axis, each axis
constexpr double planar_exposure = 0.7;
// Bench exposure, times the cell's. The renderer gives the floor the parts' specular
// highlight: at the cell's exposure 1 a part facing the camera near the image centre
// saturates and the floor around it nearly does (white on white); a camera's auto exposure
// would keep the parts below white, so scenes vary below that.
constexpr double min_exposure = 0.5, max_exposure = 1.0;
// The teach image: unclipped, in the middle of that range.
constexpr double teach_exposure = 0.75;

constexpr double deg(double rad) { return rad * 180 / M_PI; }

// In-image angle of `axis_world` at `point_world`: the direction a 1 mm step along it takes
// in the distorted image.
double image_angle_deg(const geometry::CameraModel& camera,
                       const Eigen::Isometry3d& world_to_camera, const Eigen::Vector3d& point_world,
                       const Eigen::Vector3d& axis_world) {
  const auto a = geometry::project(camera, world_to_camera * point_world);
  const auto b = geometry::project(camera, world_to_camera * (point_world + 1e-3 * axis_world));
  return deg(std::atan2(b.y() - a.y(), b.x() - a.x()));
}

bool same_camera(const geometry::CameraModel& a, const geometry::CameraModel& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

}  // namespace

TaughtFace taught_face(const sim::Part& part) {
  // The models' own face (their origin is its centre); a stepped disc's hole circle gives it
  // its angle, a plain ring has none, a rod's shape repeats under no turn about z.
  TaughtFace face;
  face.centre = sim::taught_face_centre(part);
  if (const auto* disc = std::get_if<sim::SteppedDisc>(&part.shape)) {
    face.symmetry = disc->hole_circle ? disc->hole_circle->count : 0;
  }
  return face;
}

double angle_difference_deg(double a_deg, double b_deg, int symmetry) {
  if (symmetry == 0) return 0;
  const double period = 360.0 / symmetry;
  double d = std::fmod(a_deg - b_deg + period / 2, period);
  if (d < 0) d += period;
  return d - period / 2;
}

SceneGenerator::SceneGenerator(const cell::CellConfig& cell, std::vector<sim::PartModel> parts)
    : cell_(cell), parts_(std::move(parts)), scene_(cell) {
  if (parts_.empty()) throw std::invalid_argument("SceneGenerator: no parts");
  // The robot is commanded with the nominal hand-eye; the camera really sits where the
  // cell's true (perturbed) rig puts it (as `binpick sim render` renders it).
  const auto rig =
      geometry::perturbed_rig(cell_.nominal_rig, cell_.sim.rig_perturbation, cell_.sim.seed);
  camera_ = rig.left;
  camera_pose_ = cell::overview_camera_pose(cell_) * cell_.nominal_rig.left_in_flange.inverse() *
                 rig.left_in_flange;
}

render::RenderOptions SceneGenerator::render_options(const sim::PartModel& part,
                                                     double camera_height_m,
                                                     const ImageConditions& c) const {
  // The cell's camera, with the scene's own imaging conditions.
  auto o = scene_.options(part.part.look, camera_height_m);
  o.exposure *= c.exposure;
  o.blur_sigma_px = c.blur_sigma_px;
  o.noise_sigma = c.noise_sigma;
  o.noise_seed = c.noise_seed;
  return o;
}

const SceneGenerator::RayMap& SceneGenerator::rays_for(const geometry::CameraModel& camera) {
  for (const auto& m : ray_maps_) {
    if (same_camera(m.camera, camera)) return m;
  }
  std::vector<cv::Point2f> pixels;
  pixels.reserve(static_cast<std::size_t>(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) pixels.emplace_back(u, v);
  }
  const cv::Matx33d K(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  std::vector<cv::Point2f> normalised;
  cv::undistortPoints(pixels, normalised, K, camera.distortion, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 1e-9));
  RayMap map{camera, cv::Mat(normalised, true).reshape(2, camera.height)};
  ray_maps_.push_back(std::move(map));
  return ray_maps_.back();
}

cv::Mat SceneGenerator::face_pixels(const sim::PartModel& part, const Eigen::Isometry3d& pose,
                                    std::uint16_t render_id, const geometry::CameraModel& camera,
                                    const Eigen::Isometry3d& camera_pose,
                                    const render::RenderedView& view) {
  const auto& rays = rays_for(camera).rays;
  const double face_z = taught_face(part.part).centre.z();
  const Eigen::Isometry3d camera_to_part = pose.inverse() * camera_pose;
  // The face's normal in the camera frame: a face turned away is not seen, whatever surface
  // of the part happens to cross its plane.
  const Eigen::Vector3d normal = camera_to_part.linear().transpose().col(2);
  cv::Mat face(view.ids.size(), CV_8U, cv::Scalar(0));
  for (int v = 0; v < view.ids.rows; ++v) {
    for (int u = 0; u < view.ids.cols; ++u) {
      if (view.ids.at<std::uint16_t>(v, u) != render_id) continue;
      const auto r = rays.at<cv::Vec2f>(v, u);
      const double z = view.depth_m.at<float>(v, u);
      const Eigen::Vector3d ray(r[0], r[1], 1);
      if (normal.dot(ray) >= 0) continue;
      const Eigen::Vector3d p = camera_to_part * (z * ray);
      if (std::abs(p.z() - face_z) < face_tolerance_m) face.at<std::uint8_t>(v, u) = 255;
    }
  }
  return face;
}

PartTruth SceneGenerator::truth_of(const sim::PartModel& part, const sim::PilePart& placed,
                                   const geometry::CameraModel& camera,
                                   const Eigen::Isometry3d& camera_pose,
                                   const render::RenderedView& scene, double taught_depth_m) {
  const TaughtFace face = taught_face(part.part);
  const Eigen::Isometry3d world_to_camera = camera_pose.inverse();
  PartTruth t;
  t.pile_id = placed.id;
  t.render_id = static_cast<std::uint16_t>(placed.id + 1);
  t.pose = placed.pose;
  const Eigen::Vector3d centre = placed.pose * face.centre;
  const Eigen::Vector3d centre_in_camera = world_to_camera * centre;
  t.centre_px = geometry::project(camera, centre_in_camera);
  t.scale = taught_depth_m / centre_in_camera.z();
  t.angle_deg =
      image_angle_deg(camera, world_to_camera, centre, placed.pose.linear().col(0).normalized());
  const Eigen::Vector3d normal = placed.pose.linear().col(2).normalized();
  const Eigen::Vector3d to_camera = -camera_pose.linear().col(2).normalized();
  t.tilt_deg = deg(std::acos(std::clamp(normal.dot(to_camera), -1.0, 1.0)));

  geometry::CameraModel wide = camera;
  wide.width += 2 * alone_margin_px;
  wide.height += 2 * alone_margin_px;
  wide.cx += alone_margin_px;
  wide.cy += alone_margin_px;
  render::RenderOptions ids_only;
  ids_only.supersampling = 1;  // ids and depth come from a single-sample pass anyway
  const auto alone = renderer_.render(
      wide, camera_pose, {{&part.mesh, placed.pose, t.render_id, part.part.look.albedo}}, {},
      ids_only);
  const cv::Mat alone_face = face_pixels(part, placed.pose, t.render_id, wide, camera_pose, alone);
  int total = 0, seen = 0;
  for (int v = 0; v < alone_face.rows; ++v) {
    for (int u = 0; u < alone_face.cols; ++u) {
      if (!alone_face.at<std::uint8_t>(v, u)) continue;
      ++total;
      const int su = u - alone_margin_px, sv = v - alone_margin_px;
      if (su >= 0 && sv >= 0 && su < scene.ids.cols && sv < scene.ids.rows &&
          scene.ids.at<std::uint16_t>(sv, su) == t.render_id) {
        ++seen;
      }
    }
  }
  t.visible_fraction = total > 0 ? static_cast<double>(seen) / total : 0;
  return t;
}

Eigen::Vector3d SceneGenerator::taught_centre(const TaughtFace& face) const {
  // Where the optical axis meets the face's plane with the part on the floor: there every
  // height of the part projects along one line, as a teach image wants it.
  const Eigen::Isometry3d& bin_to_world = cell_.bin.pose;
  const Eigen::Vector3d c = bin_to_world.inverse() * camera_pose_.translation();
  const Eigen::Vector3d d = bin_to_world.linear().transpose() * camera_pose_.linear().col(2);
  return bin_to_world * (c + (face.centre.z() - c.z()) / d.z() * d);
}

BinSceneSpec SceneGenerator::bin_scene_spec(std::uint64_t seed) const {
  sim::Random random(seed);
  BinSceneSpec s;
  s.seed = seed;
  s.part_index = static_cast<std::size_t>(seed % parts_.size());
  s.part_count = 5 + static_cast<int>(random.next() % 21);
  s.conditions.noise_sigma = random.uniform(1, 4);
  s.conditions.blur_sigma_px = random.uniform(0.5, 1.2);
  s.conditions.exposure = random.uniform(min_exposure, max_exposure);
  s.conditions.noise_seed = random.next();
  return s;
}

Scene SceneGenerator::bin_scene(const BinSceneSpec& spec) {
  if (spec.part_index >= parts_.size()) throw std::invalid_argument("bin_scene: part_index");
  sim::PileOptions options;
  options.part_count = spec.part_count;
  options.seed = spec.seed;
  const auto pile = sim::make_pile(parts_[spec.part_index], cell_.bin, options);
  auto scene = render_parts(spec.part_index, pile.parts, spec.conditions, spec.seed);
  scene.requested_parts = spec.part_count;
  return scene;
}

Scene SceneGenerator::render_parts(std::size_t part_index, const std::vector<sim::PilePart>& placed,
                                   const ImageConditions& conditions, std::uint64_t seed) {
  if (part_index >= parts_.size()) throw std::invalid_argument("render_parts: part_index");
  const auto& part = parts_[part_index];
  auto meshes = scene_.bin();
  for (const auto& p : placed) {
    meshes.push_back(
        {&part.mesh, p.pose, static_cast<std::uint16_t>(p.id + 1), part.part.look.albedo});
  }
  const double floor_distance = (camera_pose_.translation() - cell_.bin.pose.translation()).norm();
  Scene scene;
  scene.seed = seed;
  scene.part = part.part.name;
  scene.requested_parts = static_cast<int>(placed.size());
  scene.conditions = conditions;
  scene.camera = camera_;
  scene.camera_pose = camera_pose_;
  scene.view = renderer_.render(camera_, camera_pose_, meshes, {},
                                render_options(part, floor_distance, conditions));
  const double taught_depth = (camera_pose_.inverse() * taught_centre(taught_face(part.part))).z();
  for (const auto& p : placed) {
    scene.parts.push_back(truth_of(part, p, camera_, camera_pose_, scene.view, taught_depth));
  }
  return scene;
}

PlanarScene SceneGenerator::planar_scene(std::size_t part_index, std::uint64_t seed) {
  if (part_index >= parts_.size()) throw std::invalid_argument("planar_scene: part_index");
  const auto& part = parts_[part_index];
  const TaughtFace face = taught_face(part.part);
  sim::Random random(seed);

  // The overview's scale on the face plane, from ten times as far.
  const double overview_distance = cell_.poses.overview_height - face.centre.z();
  geometry::CameraModel camera = camera_;
  camera.fx *= planar_distance_m / overview_distance;
  camera.fy *= planar_distance_m / overview_distance;
  camera.distortion = {};
  Eigen::Isometry3d camera_in_bin = Eigen::Isometry3d::Identity();
  camera_in_bin.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // looking down, as the overview
  camera_in_bin.translation() = Eigen::Vector3d(0, 0, face.centre.z() + planar_distance_m);
  const Eigen::Isometry3d camera_pose = cell_.bin.pose * camera_in_bin;

  const double angle = random.uniform(-M_PI, M_PI);
  const Eigen::Vector2d at(random.uniform(-planar_offset_m, planar_offset_m),
                           random.uniform(-planar_offset_m, planar_offset_m));
  const Eigen::Rotation2Dd rotation(angle);
  const Eigen::Vector2d origin = at - rotation * face.centre.head<2>();
  sim::PilePart placed;
  placed.pose = cell_.bin.pose * Eigen::Translation3d(origin.x(), origin.y(), 0) *
                Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ());

  auto meshes = scene_.bin();
  meshes.push_back({&part.mesh, placed.pose, 1, part.part.look.albedo});
  ImageConditions conditions;
  // From far away the light at the lens makes every flat face a mirror highlight; at the
  // overview's exposure part and floor would both saturate.
  conditions.exposure = planar_exposure;
  conditions.noise_sigma = cell_.sim.image_noise_grey;
  conditions.blur_sigma_px = cell_.sim.blur_sigma_px;
  conditions.noise_seed = random.next();
  PlanarScene out;
  out.seed = seed;
  out.part = part.part.name;
  const auto view =
      renderer_.render(camera, camera_pose, meshes, {},
                       render_options(part, planar_distance_m + face.centre.z(), conditions));
  out.image = view.grey;
  // The camera's focal length gives the face the overview's scale at this distance.
  out.truth = truth_of(part, placed, camera, camera_pose, view, planar_distance_m);
  return out;
}

TrainedPattern SceneGenerator::train_pattern(std::size_t part_index,
                                             const vision::ModelOptions& options,
                                             const TeachTilt& tilt) {
  if (part_index >= parts_.size()) throw std::invalid_argument("train_pattern: part_index");
  if (!(tilt.tilt_deg >= 0 && tilt.tilt_deg < 90)) {
    throw std::invalid_argument("train_pattern: tilt_deg: expected [0, 90)");
  }
  const auto& part = parts_[part_index];
  const TaughtFace face = taught_face(part.part);

  const Eigen::Vector3d hit = cell_.bin.pose.inverse() * taught_centre(face);
  // Turned about the face's centre, then raised until its lowest point is on the floor.
  const double direction = tilt.direction_deg * M_PI / 180;
  const Eigen::Vector3d axis(std::cos(direction), std::sin(direction), 0);
  const Eigen::Isometry3d turned = Eigen::Translation3d(face.centre) *
                                   Eigen::AngleAxisd(tilt.tilt_deg * M_PI / 180, axis) *
                                   Eigen::Translation3d(-face.centre);
  double lowest = 0;
  for (const auto& v : part.mesh.vertices) lowest = std::min(lowest, (turned * v).z());
  sim::PilePart placed;
  placed.pose =
      cell_.bin.pose *
      Eigen::Translation3d(hit.x() - face.centre.x(), hit.y() - face.centre.y(), -lowest) * turned;

  auto meshes = scene_.bin();
  meshes.push_back({&part.mesh, placed.pose, 1, part.part.look.albedo});
  ImageConditions conditions;
  conditions.noise_sigma = 0;  // a teach image is an average of many frames
  conditions.exposure = teach_exposure;
  conditions.blur_sigma_px = cell_.sim.blur_sigma_px;
  const double floor_distance = (camera_pose_.translation() - cell_.bin.pose.translation()).norm();
  const auto view = renderer_.render(camera_, camera_pose_, meshes, {},
                                     render_options(part, floor_distance, conditions));

  const cv::Mat on_face = face_pixels(part, placed.pose, 1, camera_, camera_pose_, view);
  // Pixels of the part above the face: their edges are not the face's.
  const auto& rays = rays_for(camera_).rays;
  const Eigen::Isometry3d camera_to_part = placed.pose.inverse() * camera_pose_;
  cv::Mat above(view.ids.size(), CV_8U, cv::Scalar(0));
  for (int v = 0; v < view.ids.rows; ++v) {
    for (int u = 0; u < view.ids.cols; ++u) {
      if (view.ids.at<std::uint16_t>(v, u) != 1) continue;
      const auto r = rays.at<cv::Vec2f>(v, u);
      const double z = view.depth_m.at<float>(v, u);
      const Eigen::Vector3d p = camera_to_part * Eigen::Vector3d(r[0] * z, r[1] * z, z);
      if (p.z() > face.centre.z() + face_tolerance_m) above.at<std::uint8_t>(v, u) = 255;
    }
  }
  const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                                 {2 * mask_margin_px + 1, 2 * mask_margin_px + 1});
  cv::Mat grown_face, grown_above;
  cv::dilate(on_face, grown_face, disc);
  cv::dilate(above, grown_above, disc);
  TrainedPattern out;
  out.mask = grown_face & ~grown_above;
  out.roi = cv::boundingRect(out.mask);
  if (out.roi.empty()) {
    throw std::runtime_error("train_pattern: the taught face of " + part.part.name +
                             " is not in the overview image");
  }
  out.image = view.grey;
  const Eigen::Isometry3d world_to_camera = camera_pose_.inverse();
  const Eigen::Vector3d centre = placed.pose * face.centre;
  const auto origin = geometry::project(camera_, world_to_camera * centre);
  out.origin_px = cv::Point2f(static_cast<float>(origin.x()), static_cast<float>(origin.y()));
  out.x_axis_angle_deg =
      image_angle_deg(camera_, world_to_camera, centre, placed.pose.linear().col(0));
  out.symmetry = face.symmetry;
  vision::ModelOptions model_options = options;
  if (model_options.name.empty()) model_options.name = part.part.name;
  model_options.origin = out.origin_px - cv::Point2f(out.roi.tl());
  out.model = vision::create_shape_model(out.image, out.roi, out.mask, model_options);
  return out;
}

}  // namespace binpick::scenes
