// Fine search (paper §4-§6): the part's 6-DOF pose from the fine stereo pair, and the
// preparatory stage's reference registration that the fine search builds on. One algorithm
// serves both: features predicted in both images, refined by ellipse fitting, triangulated,
// turned into a validated object frame (binpick/vision). Circle features only for now: a
// part's `pattern` features are reported as not measured.
//
// Usage, `binpick cell prepare` (reference part alone on the empty bin floor):
//   const auto rig = pose::load_rig(data);  // stereo.yaml + hand_eye.yaml
//   auto fine = pose::register_fine_view({left, right, flange}, rig, part, cell.bin.pose,
//                                        rough_position_in_base, "fine_0.yml");
//   if (!fine.ok) fail(fine.reason);
//   save_shape_model(fine.model, data.part_folder(name) / fine.registered.file);
//   registration.fine_models.push_back(fine.registered);
//   registration.reference_pose = fine.reference_pose;
//   registration.reference_flange = fine.reference_flange;
//   // more fine models (paper Fig. 7), each saved and pushed back like the first: the taught
//   // face foreshortened as if tilted (the fine search needs them for tilts above ~8°) ...
//   for (const auto& t : pose::tilted_fine_models(fine, left, 18, {0, 12, 24})) { ... }
//   // ... and other views of the unmoved reference part:
//   auto extra = pose::train_fine_model({left2, right2, flange2}, rig, part,
//                                       fine.reference_pose, "fine_1.yml");
//   auto overview = pose::register_overview_model(overview_left, rig, overview_flange, part,
//                                                 fine.reference_pose, "overview_0.yml");
//
// Usage, the pose estimator (per fine stereo frame):
//   pose::PartPoseEstimator estimator(part, registration, pose::load_fine_models(data, reg));
//   const auto result = estimator.estimate({left, right, flange}, rig, {hint_position});
//   if (result.ok) use(result.object.in_base, result.object.offset);
//
// Metres and radians; poses as in geometry/pose.hpp; pixels raw (distorted) image pixels.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "binpick/cell/cell_data.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"
#include "binpick/vision/circle_feature.hpp"
#include "binpick/vision/object_frame.hpp"
#include "binpick/vision/shape_model.hpp"

namespace binpick::pose {

class EdgeStance;

// The calibrated rig of a cell folder: stereo.yaml's cameras and right_in_left with
// hand_eye.yaml's left_in_flange. Throws config::ConfigError naming the file and problem.
geometry::StereoRig load_rig(const cell::CellData& data);

// The shape models a registration names (fine_models, in order), read from the part folder.
// Throws config::ConfigError naming the model file and the problem.
std::vector<vision::ShapeModel> load_fine_models(const cell::CellData& data,
                                                 const cell::PartRegistration& registration);

// The face of the part a model was trained on: bottom when the part's z pointed away from
// the camera (lying upside down); top for models without their training pose (older files).
sim::Face model_face(const cell::RegisteredModel& model);
// The face a camera sees of a part at `part_in_camera`: the top when the part's z points
// back at the camera.
sim::Face face_seen(const Eigen::Isometry3d& part_in_camera);

// The part's rotational symmetry about its z axis as the features see it: n holes on a
// circle give n, a rod 1; 0 means any angle (no off-axis feature).
int feature_symmetry(const sim::Part& part);

// A stereo pair as captured, with the flange pose at the capture instant.
struct StereoView {
  cv::Mat left;   // CV_8UC1
  cv::Mat right;  // CV_8UC1
  Eigen::Isometry3d flange_in_base = Eigen::Isometry3d::Identity();
};

// One feature as the fine search saw it.
struct FeatureResult {
  std::string id;
  bool found_left = false;
  bool found_right = false;
  bool used = false;    // in the validated object frame
  std::string problem;  // why not found or not used
  Eigen::Vector2d left_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d right_px = Eigen::Vector2d::Zero();
  Eigen::Vector3d position_in_camera = Eigen::Vector3d::Zero();  // triangulated, left camera
  double fit_residual_px = 0;           // RMS of the ellipse fits (left, right)
  double reprojection_residual_px = 0;  // of the model feature at the final pose
};

// ---------------------------------------------------------------------------------------
// (A) Fine search

// Where the candidate is: from the detector's overview match.
struct PoseHint {
  Eigen::Vector3d position_in_base = Eigen::Vector3d::Zero();  // rough part position
  // In-image angle of the registered fine model expected from the overview match; used
  // only when FineSearchOptions::angle_window_deg > 0.
  std::optional<double> angle;  // [rad]
  // The face the overview match showed (model_face of the winning overview model): the fine
  // models of that face are searched first, the others only when none of them is found.
  std::optional<sim::Face> face;
  // The overview model that found it is of the part standing on its edge
  // (cell::RegisteredModel::on_edge): the pose is fit_edge_stance's, no face's features.
  bool on_edge = false;
};

struct FineSearchOptions {
  // The left match's origin is searched within this distance of the hint (in the plane
  // through the hint parallel to the image), and at a scale within ±depth_tolerance
  // (relative) of the hint's depth.
  double search_radius = 0.05;  // [m]
  double depth_tolerance = 0.15;
  double angle_window_deg = 0;  // 0: the full circle; else hint angle ± half of it
  // The right match's angle (modulo the part's symmetry) within this of the left's.
  double right_angle_window_deg = 20;
  double max_tilt_deg = 30;
  // A tilted face catches the light differently: brighter than the floor flat, darker tilted,
  // so the edges' polarity flips between the teach image and the part.
  vision::Polarity polarity = vision::Polarity::ignore;
  // Parts at the border of the fine view lose part of their outline in one image.
  double min_score = 0.35;
  // The right image sees the part from 100 mm aside: it is cut off at the other image border
  // than in the left image the model was trained in. The right search is narrow (position
  // from the left match's depth), so a lower score is safe.
  double right_min_score = 0.35;
  int refinement_passes = 2;  // ellipse fits predicted from the pose after the first one
  // Of the matcher (vision::SearchOptions::threads) and of the features' ellipse fits.
  int threads = 2;
  vision::CircleFeatureOptions circle;
  vision::ObjectFrameOptions frame;
  // The cell's bin: a part standing on its edge stands on its floor, inside its walls
  // (EdgeStanceFitOptions::floor_half_size). Unset: on the floor the reference part lay on.
  std::optional<sim::Bin> bin;
};

struct PartPose {
  bool ok = false;
  std::string reason;  // why not ok: "part not found in left image", "feature set failed ..."
  vision::ObjectPose object;  // in_camera, in_base, offset from the reference pose, dropped
  vision::Match left_match;
  vision::Match right_match;
  std::vector<FeatureResult> features;  // in the part's feature order
  double distance_residual = 0;         // worst pairwise-distance disagreement [m]
  double stage_ms = 0;                  // wall time of estimate()
};

// The fine search of one registered part. Holds the matcher's buffers: one per thread.
class PartPoseEstimator {
 public:
  // Throws vision::VisionError when the registration has no fine model, the models and the
  // registration differ in number, or a registered feature is not one of the part's.
  PartPoseEstimator(sim::PartModel part, cell::PartRegistration registration,
                    std::vector<vision::ShapeModel> fine_models, FineSearchOptions options = {});

  const sim::PartModel& part() const { return part_; }
  const cell::PartRegistration& registration() const { return registration_; }

  // The fine models are matched in the left image around the hint's projection; the right
  // match is sought where the left match's depth puts it and turned by whole symmetry steps
  // to the left's angle (one feature identity in both images). Circle features are fitted
  // where the matches' transforms put the registered offsets (or, when the right match fails,
  // where a PnP pose from the left fits predicts them), triangulated and validated; then
  // `refinement_passes` times fitted again from the pose's predicted ellipses (perspective-
  // corrected centres). A part whose file declares bottom-face features (`face: bottom`) is
  // measured as lying either way up: its bottom face's features predicted from the first
  // pose turned over (one pass decides; its refinement passes follow only if it is the
  // part's face), and the face whose validated features include one that tells the faces
  // apart (the hub's bore; not its hole circle) taken, part z pointing down when upside down;
  // for a part none of whose features does (a brake disc's bore and holes lie in one plane
  // either way up), the face the fine model that matched shows, if the hint's face (the
  // overview model's) is the same; else, and when both do, the reason is "face ambiguous:
  // ...", never a mirrored pose.
  // `rig`: the calibrated rig with its hand-eye transform. Bad images
  // (empty, not CV_8UC1, not the rig's size) are a reason ("left image: ..."), not an
  // exception; so are a part not found and a feature set that fails validation.
  PartPose estimate(const StereoView& view, const geometry::StereoRig& rig, const PoseHint& hint);

 private:
  sim::PartModel part_;
  cell::PartRegistration registration_;
  std::vector<vision::ShapeModel> models_;
  // Fine models searched together, with their indices in models_.
  struct ModelGroup {
    std::vector<vision::ShapeModel> models;
    std::vector<std::size_t> index;
  };
  std::array<ModelGroup, 2> face_models_;  // top, bottom: a search with a hinted face
  ModelGroup all_models_;                  // a search without
  std::vector<std::vector<vision::ShapeModel>> single_models_;  // the right image's search
  FineSearchOptions options_;
  std::vector<vision::PartFeature> part_features_;
  int symmetry_ = 1;                     // of the features about the part's z (feature_symmetry)
  bool faces_told_by_features_ = false;  // some feature tells the faces apart (the hub's bore)
  // Else, the face whose rim lies inside the other's outline (the brake disc's hat), if any:
  // an edge along it shows that face looks up (face_rim.hpp).
  std::optional<std::pair<sim::Face, sim::Rim>> inner_rim_;
  // The stances on its edge, for a part registered standing so (an overview model on_edge).
  std::shared_ptr<const EdgeStance> edge_stance_;
  vision::ShapeMatcher matcher_;
};

// ---------------------------------------------------------------------------------------
// (B) Reference registration (no ground truth: the part lies flat on the bin floor)

struct RegistrationOptions {
  double rotation_step_deg = 4;  // of the scan about the part's z (within its symmetry)
  // The rough position is tried on a grid of this half-width and step in the floor plane.
  double position_search = 0.008;  // [m]
  double position_step = 0.004;    // [m]
  double scan_margin_px = 12;      // radial search of the scan's ellipse fits
  double face_margin_px = 3;       // around the projected taught face: the model's region
  // The face that looks up. bottom: the part lies upside down (on its top), its bottom
  // face's features are measured and its bottom face is taught (a model of that face).
  sim::Face face = sim::Face::top;
  // How the part lies on the floor for register_fine_view's scan: its pose in the floor's frame
  // up to a turn about the floor's normal (sim::tipped_over: leaning on its rim, `face` the one
  // that looks up). Unset: flat on `face`'s opposite (sim::upside_down for the bottom).
  std::optional<Eigen::Isometry3d> lying;
  // Leaning, the direction its face that looks up leans towards (degrees in the floor's xy
  // plane from its x), when known, within lean_azimuth_range_deg; unset: all round.
  std::optional<double> lean_azimuth_deg;
  double lean_azimuth_range_deg = 20;
  vision::ModelOptions model;  // name and origin are set by the registration
  vision::CircleFeatureOptions circle;
  vision::ObjectFrameOptions frame;
};

// The fine views' distance for the part: the least one from `least_distance` up (the cell
// file's poses.fine_distance), in 5 mm steps, at which the whole of each face it is
// registered with (sim::taught_face_radius about the face's centre, turned any way) lies in
// both images of `rig`, `margin_px` inside their borders, with the rig's centre straight
// above the face's centre. The reference rig's images share only ~100 mm across at 0.5 m:
// a hub's hole circle (113 mm) needs ~0.58 m, a connecting rod's eyes ~0.77 m. Throws
// vision::VisionError when none up to 5 m fits.
double fine_view_distance(const sim::Part& part, const geometry::StereoRig& rig,
                          double least_distance, double margin_px = 20);

// A model trained on a view of a part at a known pose, on the edges of its taught face only:
// the plane (normal +z) most features lie in (hub: the flange's top, 12 mm up), since a 2D
// model fits one plane and the match's affine map follows that plane when the part is tilted.
// Its origin is the image of the features' centroid moved into that plane (hub: on the axis),
// so a match's (x, y) is that point's image; `distance` is the part origin's depth.
struct TrainedModel {
  bool ok = false;
  std::string reason;
  vision::ShapeModel model;
  cell::RegisteredModel registered;     // file as given, distance, feature offsets
  std::vector<FeatureResult> features;  // measured in the view
  cv::Rect region;                      // of the model in the left image
  cv::Mat mask;                         // of the model's edges, the image's size (CV_8UC1)
};

struct FineRegistration : TrainedModel {
  Eigen::Isometry3d reference_pose = Eigen::Isometry3d::Identity();  // part in base
  Eigen::Isometry3d reference_flange = Eigen::Isometry3d::Identity();
  vision::ObjectPose object;  // the validated frame the reference pose comes from
};

// The reference part alone on the bin floor (`floor_in_base`: cell.yaml's bin pose, z up)
// with the centre of its outline (of the part's bounding box in its xy plane: the centroid of
// the segmented part, back-projected) near `rough_position_in_base` (only the position along
// the floor is used), seen by the fine
// stereo pair: scans the rotation about z (symmetry-aware) and the position near the rough
// one for the hypothesis whose circle features are found in both images and validate,
// refines it into the reference pose, then trains the fine model on the left image with
// the features' measured positions. `model_file` is stored in `registered.file`.
FineRegistration register_fine_view(const StereoView& view, const geometry::StereoRig& rig,
                                    const sim::PartModel& part,
                                    const Eigen::Isometry3d& floor_in_base,
                                    const Eigen::Vector3d& rough_position_in_base,
                                    const std::string& model_file,
                                    const RegistrationOptions& options = {});

// Another fine model of the same, unmoved part from another view (paper Fig. 7: several
// models, e.g. slightly tilted): features predicted from `part_in_base`, measured by ellipse
// fits in both images, and the model trained on the left image.
TrainedModel train_fine_model(const StereoView& view, const geometry::StereoRig& rig,
                              const sim::PartModel& part, const Eigen::Isometry3d& part_in_base,
                              const std::string& model_file,
                              const RegistrationOptions& options = {});

// More fine models from a trained one (paper Fig. 7): its teach image foreshortened as the
// taught face looks when tilted by `tilt_deg` about axes at `axes_deg` (in the image, through
// the model's origin, from +x towards +y). The matcher's coarse levels search rotation and
// scale only, so a part tilted by more than ~10° is found by the model nearest its tilt; the
// fine levels then fit the affine map. Files: `<file stem>_tilt<i>.yml` beside `trained`'s.
// A 5-fold face needs axes 0°, 12° and 24° only (the rotation search covers the rest).
std::vector<TrainedModel> tilted_fine_models(const TrainedModel& trained, const cv::Mat& image,
                                             double tilt_deg, const std::vector<double>& axes_deg,
                                             const RegistrationOptions& options = {});

// An overview model of the part at `part_in_base` (the reference pose) from the overview's
// left image taken at `flange_in_base`: region = its projected outline; features empty.
TrainedModel register_overview_model(const cv::Mat& overview_left, const geometry::StereoRig& rig,
                                     const Eigen::Isometry3d& flange_in_base,
                                     const sim::PartModel& part,
                                     const Eigen::Isometry3d& part_in_base,
                                     const std::string& model_file,
                                     const RegistrationOptions& options = {});

}  // namespace binpick::pose
