// Seeded scenes of the reference cell with their truth, for benchmarks and evaluations of the
// detector (issue 4's `binpick bench detector`, issue 7's evaluation): piles of one part kind
// rendered from the overview pose, the same parts' taught faces seen near-orthographically,
// and shape models taught from a rendered part.
//
// The taught face is the plane a part's pattern lies in: the face the hole circle opens into
// (stepped discs: the hub's flange, the brake disc's hat top), the top face of a rod. A rigid
// 2D pattern fits one plane only: edges of higher or lower steps shift against it by
// parallax off the optical axis, so the model keeps the face's own edges and the truth is
// that face's.
//
// Truth is for scoring only; nothing here may feed the pipeline.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/render/renderer.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"
#include "binpick/vision/shape_model.hpp"

namespace binpick::scenes {

// The plane a part's pattern is taught on, in the part frame: normal +z, x axis the part's x.
struct TaughtFace {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  // Rotations about the face normal that leave the face's look unchanged: n-fold (360°/n);
  // 0 means any angle (a plain ring).
  int symmetry = 1;
};
TaughtFace taught_face(const sim::Part& part);

// The wrapped difference a - b of two in-image angles under an n-fold symmetry, in
// [-180/n, 180/n) degrees; 0 for symmetry 0 (every angle is the same).
double angle_difference_deg(double a_deg, double b_deg, int symmetry);

struct PartTruth {
  int pile_id = 0;
  std::uint16_t render_id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // part frame in the base frame
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();     // taught face's centre, distorted
  // Of the face's x axis at its centre, from +x towards +y (the matcher's convention).
  double angle_deg = 0;
  // Share of the face's pixels (the part rendered alone on an image wide enough to hold it)
  // that the scene shows: occlusion by other parts or the bin and the image border count.
  double visible_fraction = 0;
  // Between the face's normal and the direction to the camera (the optical axis reversed):
  // 0 facing the camera, over 90 facing away.
  double tilt_deg = 0;
  // Of the face in the image against the taught one (the part on the bin floor): parts high
  // on a pile are nearer the camera and look up to ~10 % larger.
  double scale = 1;
};

// How a scene is imaged; the bench varies these per scene.
struct ImageConditions {
  double noise_sigma = 2;  // grey levels
  double blur_sigma_px = 0.7;
  double exposure = 1;  // times the cell's auto exposure for the bin floor
  std::uint64_t noise_seed = 0;
};

struct Scene {
  std::uint64_t seed = 0;
  std::string part;  // part name
  int requested_parts = 0;
  ImageConditions conditions;
  geometry::CameraModel camera;
  Eigen::Isometry3d camera_pose = Eigen::Isometry3d::Identity();
  render::RenderedView view;
  std::vector<PartTruth> parts;  // every part rendered, by pile id
};

// A shape model taught from a rendered part, with what the peers of a benchmark need of it.
struct TeachTilt {
  double tilt_deg = 0;
  double direction_deg = 0;
};

struct TrainedPattern {
  vision::ShapeModel model;  // origin: the taught face's centre
  cv::Mat image;             // the teach image, CV_8UC1
  cv::Mat mask;              // CV_8UC1 of the image's size: the face's own edges and area
  cv::Rect roi;              // the model's region in `image`
  cv::Point2f origin_px;     // the face centre in `image`
  // In-image angle of the part's x axis in the teach image: a part whose truth angle is a
  // is found at a - x_axis_angle_deg.
  double x_axis_angle_deg = 0;
  int symmetry = 1;
};

// One face in the planar set: a part lying flat, its taught face parallel to the image plane,
// seen from far away with a long lens at the overview's scale (perspective and lens
// distortion all but gone), at a seeded sub-pixel position and angle.
struct PlanarScene {
  std::uint64_t seed = 0;
  std::string part;
  cv::Mat image;
  PartTruth truth;
};

// Bench scenes are drawn from a seed: which part, how many, imaging conditions.
struct BinSceneSpec {
  std::uint64_t seed = 0;
  std::size_t part_index = 0;  // into the generator's parts
  int part_count = 0;
  ImageConditions conditions;
};

// Renders scenes of the cell `cell` with the true (seeded, perturbed) left camera at the
// overview pose, as the simulation twin does. Owns an OSMesa renderer: one per thread.
class SceneGenerator {
 public:
  SceneGenerator(const cell::CellConfig& cell, std::vector<sim::PartModel> parts);

  const std::vector<sim::PartModel>& parts() const { return parts_; }
  const geometry::CameraModel& camera() const { return camera_; }
  const Eigen::Isometry3d& camera_pose() const { return camera_pose_; }

  // Scene `seed` of the bench: part kind by seed modulo the number of parts, 5-25 parts,
  // noise 1-4 grey, blur 0.5-1.2 px and exposure x0.5-1.0 of the cell's drawn from the seed.
  BinSceneSpec bin_scene_spec(std::uint64_t seed) const;
  // Piles and renders a spec (Bullet: not from two threads at once).
  Scene bin_scene(const BinSceneSpec& spec);
  // Renders parts placed by hand (tests, evaluations); ids are pile id + 1.
  Scene render_parts(std::size_t part_index, const std::vector<sim::PilePart>& placed,
                     const ImageConditions& conditions, std::uint64_t seed = 0);

  PlanarScene planar_scene(std::size_t part_index, std::uint64_t seed);

  // The part alone, taught face up with its centre on the optical axis, rendered without
  // noise; the model's region and mask come from its instance ids and depth. With a tilt the
  // face is turned by tilt_deg about the axis in its plane at direction_deg from the part's
  // x axis (the part raised to clear the floor): one view of "multiple pattern registration"
  // (paper Fig. 7) for parts lying askew, whose side walls and heights a plane cannot show.
  TrainedPattern train_pattern(std::size_t part_index, const vision::ModelOptions& options = {},
                               const TeachTilt& tilt = {});

 private:
  struct RayMap {
    geometry::CameraModel camera;
    cv::Mat rays;  // CV_32FC2: undistorted normalised coordinates of each pixel
  };
  const RayMap& rays_for(const geometry::CameraModel& camera);
  // The taught face's centre on the optical axis with the part on the bin floor (world), and
  // its depth there: where train_pattern puts it.
  Eigen::Vector3d taught_centre(const TaughtFace& face) const;
  render::RenderOptions render_options(const sim::PartModel& part, double camera_height_m,
                                       const ImageConditions& conditions) const;
  // Pixels of the part's taught face in a view of `part` at `pose` (255 there, else 0).
  cv::Mat face_pixels(const sim::PartModel& part, const Eigen::Isometry3d& pose,
                      std::uint16_t render_id, const geometry::CameraModel& camera,
                      const Eigen::Isometry3d& camera_pose, const render::RenderedView& view);
  // `taught_depth_m`: the camera depth at which the face has the taught model's scale.
  PartTruth truth_of(const sim::PartModel& part, const sim::PilePart& placed,
                     const geometry::CameraModel& camera, const Eigen::Isometry3d& camera_pose,
                     const render::RenderedView& scene, double taught_depth_m);

  cell::CellConfig cell_;
  std::vector<sim::PartModel> parts_;
  geometry::CameraModel camera_;
  Eigen::Isometry3d camera_pose_ = Eigen::Isometry3d::Identity();
  render::CellScene scene_;
  std::deque<RayMap> ray_maps_;  // references stay valid as maps are added
  render::Renderer renderer_;
};

}  // namespace binpick::scenes
