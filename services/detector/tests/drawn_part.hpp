// The detector's process tests: a cell data folder with the nominal calibration and a drawn
// ring registered as the part, and overview frames of that ring for binpick-detector.
#pragma once

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/calib/calib_io.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/vision/shape_model.hpp"

namespace binpick::detector::testing {

inline void use_source_config() {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
}

inline std::string detector_binary(const std::string& vendor = bus::Participant::vendor()) {
  return testkit::binary_path(vendor, "bin", "binpick-detector");
}

inline cell::CellConfig reference_cell() {
  return cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml");
}

// Draws a ring with a notch (so that its angle is defined) at `centre`.
inline void draw_part(cv::Mat& image, cv::Point centre, double angle_deg) {
  cv::circle(image, centre, 40, cv::Scalar(200), -1, cv::LINE_AA);
  cv::circle(image, centre, 15, cv::Scalar(60), -1, cv::LINE_AA);
  const double a = angle_deg * CV_PI / 180;
  const cv::Point tip(centre.x + static_cast<int>(std::lround(40 * std::cos(a))),
                      centre.y + static_cast<int>(std::lround(40 * std::sin(a))));
  cv::line(image, centre, tip, cv::Scalar(60), 8, cv::LINE_AA);
}

// An overview image (640x480) of one ring at `centre`.
inline cv::Mat drawn_part(cv::Point centre, double angle_deg) {
  cv::Mat image(480, 640, CV_8UC1, cv::Scalar(60));
  draw_part(image, centre, angle_deg);
  return image;
}

// Calibration from the nominal rig and, unless `model` is false, the drawn part registered.
inline cell::CellData write_data(const std::string& root, bool calibration, bool model) {
  const auto cell = reference_cell();
  cell::CellData data(root);
  if (calibration) {
    calib::StereoCalibration stereo;
    stereo.rig = cell.nominal_rig;
    std::filesystem::create_directories(data.stereo_file().parent_path());
    calib::write_stereo_file(data.stereo_file().string(), stereo);
    calib::HandEyeCalibration hand_eye;
    hand_eye.camera_in_flange = cell.nominal_rig.left_in_flange;
    calib::write_hand_eye_file(data.hand_eye_file().string(), hand_eye, calib::HandEyeMethod::park);
  }
  cell::PartRegistration registration;
  registration.part = "ring";
  registration.overview_models.push_back({.file = "overview_0.yml", .distance = 1.4});
  cell::write_registration(data, registration);
  if (model) {
    vision::save_shape_model(
        vision::create_shape_model(drawn_part({320, 240}, 0), cv::Rect(270, 190, 101, 101)),
        (data.part_folder("ring") / "overview_0.yml").string());
  }
  return data;
}

// The overview frame of `image` (mono, 640x480) at the cell's overview pose.
inline msg::StereoFrame overview_frame(const cell::CellConfig& cell, std::uint64_t request_id,
                                       const cv::Mat& image) {
  msg::StereoFrame f;
  f.header = {.cell_id = cell.cell_id, .source = "test", .request_id = request_id};
  f.purpose = msg::CapturePurpose::overview;
  f.flange_pose = geometry::to_msg(cell::overview_camera_pose(cell) *
                                   cell.nominal_rig.left_in_flange.inverse());
  f.left = {.width = static_cast<std::uint32_t>(image.cols),
            .height = static_cast<std::uint32_t>(image.rows),
            .step = static_cast<std::uint32_t>(image.step),
            .encoding = msg::ImageEncoding::mono8,
            .data = {image.datastart, image.dataend}};
  return f;
}

}  // namespace binpick::detector::testing
