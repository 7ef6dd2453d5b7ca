// The candidate detector's logic (paper §3, DESIGN §1 step 2): GPM over the overview image
// with every registered overview pattern, inside the bin's image region; the matches ranked
// by score become candidates, each with a rough 3D position in the base frame.
//
// The paper back-projects a candidate at the bin's known depth. Parts high in a pile are up to
// ~250 mm nearer than the floor, which moves a back-projected point by as much along the ray
// (and ~45 mm sideways at the bin's corners). Here the depth comes from the match itself: a
// pattern registered at distance D, found at scale s, lies at about D / s along the optical
// axis; the match origin is back-projected through the calibrated (undistorted) camera to that
// depth and kept inside the bin volume.
//
// No I/O here but load_overview_models and load_left_camera (the cell data folder), so that
// tests feed images and models directly.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/msg/types.hpp"
#include "binpick/sim/pile.hpp"
#include "binpick/vision/shape_model.hpp"
#include "binpick/vision/stereo_surface.hpp"

namespace binpick::detector {

// Why an overview cannot be searched (a bad image, a camera pose that does not see the bin):
// the frame's reply is FAILED with this reason.
class DetectError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One registered overview pattern of a part, as the detector searches it.
struct OverviewModel {
  std::string part;
  std::uint32_t model_id = 0;  // index into the part's overview_models (Candidate.model_id)
  vision::ShapeModel model;
  double distance_m = 0;  // cell::RegisteredModel::distance
  // The part in the camera when the model was trained (cell::RegisteredModel): the face the
  // model shows, and how it leans. Unset: taken as facing the camera.
  std::optional<Eigen::Isometry3d> part_in_camera;
};

// The left camera as calibrated: intrinsics from stereo.yaml, pose on the flange from
// hand_eye.yaml.
struct LeftCamera {
  geometry::CameraModel camera;
  Eigen::Isometry3d in_flange = Eigen::Isometry3d::Identity();
};

// The search of an overview. Full circle: piled parts lie at any angle. Scale 0.97-1.25 of the
// registration on the floor: parts on top of a 20-hub pile measure 1.02-1.21 (their face is up
// to ~240 mm nearer), and a part on the floor near a wall seen through the lens ~0.98-1.0.
// (On seeded 20-hub piles a fixed scale 1 found 0.6 candidates a scene, this range 2.8.)
// Min score 0.5 as `binpick bench detector`: no false positive there nor on the empty bin
// floor here. Rigid with polarity used measured best on the bench scenes. At most 40
// candidates. The region of interest is the detector's (the bin), whatever `roi` says.
vision::SearchOptions default_search();

// The overview pair's surface (DetectorNode): half-size images, one point per 5 mm, where the
// image has texture (4 grey/px); its depth range unset (0), for with_cell_depth_range.
vision::SurfaceOptions overview_surface_options();
// `o` with an unset depth range (max_depth 0) set to the cell's bin as its overview sees it:
// from 0.3 m above the walls' top to 0.1 m below the floor (config/cell.yaml's: 0.9-1.5 m from
// its 1.4 m overview; the brake-disc cell's 2.1 m: 1.6-2.2 m). A range given is kept.
vision::SurfaceOptions with_cell_depth_range(vision::SurfaceOptions o,
                                             const cell::CellConfig& cell);

struct Detection {
  std::vector<msg::Candidate> candidates;  // best first; ids 1, 2, ... in that order
  cv::Rect roi;                            // the bin's image region searched
};

class CandidateDetector {
 public:
  // Throws std::invalid_argument for no models or a model without a positive distance.
  CandidateDetector(std::vector<OverviewModel> models, LeftCamera camera, sim::Bin bin,
                    vision::SearchOptions search = default_search());

  // `image` (CV_8UC1) is the left camera's overview taken at `flange_pose` (flange in base).
  // Throws DetectError for an image of another size than the calibration's or a pose from
  // which the bin is not in view. Reuses its matcher's buffers: one caller at a time.
  Detection detect(const cv::Mat& image, const Eigen::Isometry3d& flange_pose);

  const std::vector<OverviewModel>& models() const { return models_; }
  const vision::SearchOptions& search() const { return search_; }

 private:
  std::vector<OverviewModel> models_;
  std::vector<vision::ShapeModel> shapes_;  // models_' shape models, as the matcher takes them
  LeftCamera camera_;
  sim::Bin bin_;
  vision::SearchOptions search_;
  vision::ShapeMatcher matcher_;
};

// The outward normal (base frame) of the face a match shows, seen by the camera at
// `camera_pose`: the normal of the model's face (`part_in_camera`, the part's z or its
// opposite, whichever looks at the camera; unset: straight at the camera) turned about the
// optical axis by the match's `angle` [rad], then leaned as far as the match's affine map
// `transform` (model to image offsets) foreshortens it, about the direction it keeps (which
// way is not told: resolve_face_normals).
Eigen::Vector3d seen_face_normal(const std::optional<Eigen::Isometry3d>& part_in_camera,
                                 double angle, const cv::Matx22d& transform,
                                 const Eigen::Isometry3d& camera_pose);

// A foreshortened face looks the same leaning either way across its squeezed axis: its
// candidate's normal (seen_face_normal) may be mirrored. Where at least `min_points` of the
// overview's surface (base frame) lie within `radius` of a candidate's position along the
// floor, the normal of the plane fitted through them picks the side: the candidate's face
// normal is mirrored about the camera's optical axis at `camera_pose` when the mirror lies
// nearer that plane's, and the candidate moves along its camera ray to those points' mean
// height (a leaning face's match scale gives its depth only roughly: ~100 mm off for a hub
// leaning 60° matched with a 49° model). Candidates without a normal, or leaning less than
// 5°, stay.
void resolve_face_normals(std::vector<msg::Candidate>& candidates,
                          const std::vector<Eigen::Vector3d>& surface,
                          const Eigen::Isometry3d& camera_pose, double radius = 0.05,
                          std::size_t min_points = 8);

// The bin's image region: the inner corners of the bin at floor and rim height projected
// through the camera (distortion included), their bounding rectangle clipped to the image.
// Throws DetectError when a corner is behind the camera or the region is empty.
cv::Rect bin_region(const geometry::CameraModel& camera, const Eigen::Isometry3d& camera_pose,
                    const sim::Bin& bin);

// The point that the raw pixel `pixel` sees at `depth` along the optical axis, in the base
// frame, moved along its ray into the bin volume (floor to rim) where the ray crosses it
// (the pixel is exact to a fraction of a pixel, the depth only to a few per cent), else
// clamped into the volume.
Eigen::Vector3d rough_position(const geometry::CameraModel& camera,
                               const Eigen::Isometry3d& camera_pose, const sim::Bin& bin,
                               const Eigen::Vector2d& pixel, double depth);

// Every overview model of `parts` (empty: every registered part) from the data folder.
// Throws config::ConfigError naming the file and the problem: no registered part, a part
// not registered, a part without overview models, a model file missing or unreadable.
std::vector<OverviewModel> load_overview_models(const cell::CellData& data,
                                                const std::vector<std::string>& parts);
// The calibrated left camera (stereo.yaml, hand_eye.yaml); ConfigError as calib_io's.
LeftCamera load_left_camera(const cell::CellData& data);

}  // namespace binpick::detector
