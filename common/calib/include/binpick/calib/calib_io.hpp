// Calibration files: YAML with units in the key names (fx_px, t_m, rvec_rad, baseline_mm),
// written by the `binpick calibrate` verbs and read back, validated, by every consumer.
// Poses are {t_m: [x, y, z], rvec_rad: [rx, ry, rz]} (translation, then a rotation vector as
// cv::Rodrigues). Every read error is a config::ConfigError naming file, line, key, problem.
//
// Also the readers of ViSP's files, so that data from ViSP's hand-eye tools can be used as
// they are: vpXmlParserCamera's camera XML and vpPoseVector YAML (t in metres, theta-u).
#pragma once

#include <Eigen/Geometry>
#include <string>

#include "binpick/calib/calibration.hpp"
#include "binpick/calib/hand_eye.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/camera.hpp"

namespace YAML {
class Emitter;
}

namespace binpick::calib {

// A pose as every binpick data file writes it: `key: {t_m: [x, y, z], rvec_rad: [rx, ry, rz]}`
// into an open map, and read back (ConfigError for a bad value).
void emit_pose(YAML::Emitter& out, const char* key, const Eigen::Isometry3d& pose);
Eigen::Isometry3d parse_pose(const config::Value& value);

// What a file says about how it was made; informative, not used by consumers.
struct CalibrationSummary {
  double rms_px = 0;  // reprojection RMS
  int views_used = 0;
};

void write_camera_file(const std::string& path, const geometry::CameraModel& camera,
                       const CalibrationSummary& summary);
void write_stereo_file(const std::string& path, const StereoCalibration& stereo);
void write_hand_eye_file(const std::string& path, const HandEyeCalibration& hand_eye,
                         HandEyeMethod method);

geometry::CameraModel read_camera_file(const std::string& path);
// The rig's cameras and right_in_left; left_in_flange identity (see read_hand_eye_file).
geometry::StereoRig read_stereo_file(const std::string& path);
// The camera's pose in the flange frame (eHc).
Eigen::Isometry3d read_hand_eye_file(const std::string& path);

// The same from a loaded document (config::load_file or load_string).
geometry::CameraModel parse_camera_file(const config::Value& document);
geometry::StereoRig parse_stereo_file(const config::Value& document);
Eigen::Isometry3d parse_hand_eye_file(const config::Value& document);

// A camera for hand-eye calibration: a camera file, a stereo file (its left camera), or a
// ViSP camera XML (a path ending in .xml).
geometry::CameraModel read_intrinsics(const std::string& path);

// ViSP's camera XML: the perspective model with distortion if the file has one (its kud is
// OpenCV's k1), else the one without.
geometry::CameraModel read_visp_camera(const std::string& path);
// ViSP's pose YAML (rows: 6, cols: 1, data: [[tx], [ty], [tz], [tux], [tuy], [tuz]]).
Eigen::Isometry3d read_visp_pose(const std::string& path);
Eigen::Isometry3d parse_visp_pose(const config::Value& document);

}  // namespace binpick::calib
