// The cell's data folder: what `binpick cell prepare` measures and registers (the paper's
// preparatory stage: calibration, pattern registration, reference pose, taught grasps) and
// what the services read at start-up. Nothing in it comes from the simulation's truth.
//
//   <root>/calibration/stereo.yaml          binpick calibrate stereo (calib_io's format)
//   <root>/calibration/hand_eye.yaml        binpick calibrate hand-eye
//   <root>/calibration/camera.yaml          the camera's exposure (CameraSettings, below)
//   <root>/parts/<part>/registration.yaml   PartRegistration, below
//   <root>/parts/<part>/<model>.yml         the shape models it names (vision::save_shape_model)
//   <root>/journal/                         the sequencer's pick journal
//   <root>/failures/<pick_id>-<attempt>/    frames and results of a failed attempt
//
// The root is cell.yaml's `data_folder` (relative paths from the working directory), or a
// service's --data flag.
#pragma once

#include <Eigen/Geometry>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "binpick/config/config.hpp"

namespace binpick::cell {

class CellData {
 public:
  explicit CellData(std::filesystem::path root) : root_(std::move(root)) {}
  const std::filesystem::path& root() const { return root_; }
  std::filesystem::path stereo_file() const { return root_ / "calibration" / "stereo.yaml"; }
  std::filesystem::path hand_eye_file() const { return root_ / "calibration" / "hand_eye.yaml"; }
  std::filesystem::path camera_file() const { return root_ / "calibration" / "camera.yaml"; }
  std::filesystem::path part_folder(const std::string& part) const {
    return root_ / "parts" / part;
  }
  std::filesystem::path registration_file(const std::string& part) const {
    return part_folder(part) / "registration.yaml";
  }
  std::filesystem::path journal_folder() const { return root_ / "journal"; }
  std::filesystem::path failures_folder() const { return root_ / "failures"; }
  // The parts registered so far (folders with a registration.yaml), sorted.
  std::vector<std::string> registered_parts() const;

 private:
  std::filesystem::path root_;
};

// Where a feature of the part lies in a registered model's template: relative to the model's
// origin, in the pixels of the image the model was trained on (so a match's transform maps it
// into a search image).
struct FeatureInModel {
  std::string id;  // the part file's feature id
  Eigen::Vector2d offset_px = Eigen::Vector2d::Zero();
  double radius_px = 0;  // circle features: the circle's radius in the trained image; else 0
};

// A shape model of the whole part, registered from a captured image of the reference part.
struct RegisteredModel {
  std::string file;  // relative to the part folder
  // Distance from the camera centre to the part frame's origin, along the optical axis, when
  // the model was trained: a match at scale s puts the part at about distance / s [m].
  double distance = 0;
  std::vector<FeatureInModel> features;
  // The part in the camera frame when the model was trained (a match turns it about the
  // optical axis). Files without it: the reference pose, seen from the reference flange.
  std::optional<Eigen::Isometry3d> part_in_camera;
  // An overview model of the part standing on its edge (sim::on_edge), whose faces' features
  // a view from above does not see: its fine search is pose::fit_edge_stance.
  bool on_edge = false;
};

// A taught grasp, as stored by the preparatory stage: the tool pose on the reference part in
// the robot base frame (the paper's reference grasp; the 6-DOF offset moves it).
struct TaughtGrasp {
  std::string id;  // the part file's grasp id
  Eigen::Isometry3d tool_in_base = Eigen::Isometry3d::Identity();
  double opening = 0;      // [m]
  int symmetry_order = 1;  // rotational symmetry about the part's z (1: none)
};

struct PartRegistration {
  std::string part;                              // config/parts/<part>.yaml
  std::vector<RegisteredModel> overview_models;  // the part in the overview image (detector)
  std::vector<RegisteredModel> fine_models;      // the part in the fine left image (pose)
  Eigen::Isometry3d reference_pose = Eigen::Isometry3d::Identity();    // part frame in base
  Eigen::Isometry3d reference_flange = Eigen::Isometry3d::Identity();  // at its fine view
  // The fine views' distance: the rig's centre from the taught face's centre [m], at which
  // the face's features lie whole in both images (pose::fine_view_distance). Absent in files
  // from before it was recorded: the cell file's poses.fine_distance.
  std::optional<double> fine_distance;
  std::vector<TaughtGrasp> grasps;
};

// registration.yaml, with units in the key names (distance_m, offset_px, t_m/rvec_rad poses as
// in calib_io). write_registration creates the folder; read_registration throws
// config::ConfigError naming the file, key and problem (missing file, bad value, a model file
// that does not exist).
void write_registration(const CellData& data, const PartRegistration& registration);
PartRegistration read_registration(const CellData& data, const std::string& part);

// How the cell's camera takes its pictures, as binpick cell prepare set it up.
struct CameraSettings {
  // A multiple of the camera's base exposure at which no registered part's brightest face
  // clips: a rim whose bright side saturates is found off its true place (up to 0.8 px here).
  double exposure = 1;
};

// camera.yaml: written whole, then renamed. read_camera_settings gives the defaults when the
// file does not exist (a cell not prepared yet) and throws config::ConfigError on a bad one.
void write_camera_settings(const CellData& data, const CameraSettings& settings);
CameraSettings read_camera_settings(const CellData& data);

}  // namespace binpick::cell
