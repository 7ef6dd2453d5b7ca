// The cell's configuration (config/cell.yaml): bin, nominal stereo rig, working poses and
// the simulation twin's error model. Loading validates every key (ConfigError, exit 2).
#pragma once

#include <cstdint>
#include <string>

#include "binpick/config/config.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/sim/pile.hpp"

namespace binpick::cell {

struct WorkingPoses {
  double overview_height = 1.4;  // left camera above the bin floor [m]
  double fine_distance = 0.5;    // left camera above a candidate [m]
};

struct SimErrorModel {
  std::uint64_t seed = 1;
  geometry::RigPerturbation rig_perturbation;
  double image_noise_grey = 2;
  double blur_sigma_px = 0.7;
  int supersampling = 4;
  double exposure = 1.0;
  double robot_repeatability = 0.05e-3;  // [m]
  double robot_repeatability_rad = 0.01 * 3.14159265358979 / 180;
};

// The robot controller the gateway talks to.
struct ControllerLink {
  bool sim = true;                 // binpick-sim, started by `binpick cell run` and `cell prepare`
  std::string host = "127.0.0.1";  // TCP (sim: the port is chosen when it starts)
  int port = 30700;
  std::string serial;  // non-empty: this serial device instead of TCP
  int baud = 460800;
};

struct CellConfig {
  std::string cell_id;
  // The cell data folder (cell_data.hpp): calibration, registrations, journal; a relative
  // path is taken from the working directory.
  std::string data_folder = "cell-data";
  ControllerLink controller;
  sim::Bin bin;
  geometry::StereoRig nominal_rig;
  WorkingPoses poses;
  SimErrorModel sim;
};

CellConfig load_cell_config(const std::string& path);
CellConfig parse_cell_config(const config::Value& document);

// The left camera's pose in the base frame for the overview: above the bin floor's centre,
// looking down (camera z along -z of the bin), image x along the bin's x.
Eigen::Isometry3d overview_camera_pose(const CellConfig& cell);

}  // namespace binpick::cell
