// Calibration files for tests of services that read a cell data folder: the cell file's
// nominal rig written as if calibrated (link binpick_calib and binpick_cell).
#pragma once

#include <filesystem>
#include <string>

#include "binpick/calib/calib_io.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/testing/source_tree.hpp"

namespace binpick::testkit {

// <data_folder>/calibration/stereo.yaml from config/cell.yaml's nominal rig.
inline void write_nominal_stereo_calibration(const std::string& data_folder) {
  calib::StereoCalibration stereo;
  stereo.rig = cell::load_cell_config(source_path("config/cell.yaml")).nominal_rig;
  stereo.rig.left_in_flange = Eigen::Isometry3d::Identity();
  std::filesystem::create_directories(data_folder + "/calibration");
  calib::write_stereo_file(data_folder + "/calibration/stereo.yaml", stereo);
}

}  // namespace binpick::testkit
