#include "calibrate_verbs.hpp"

#include <glob.h>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "binpick/calib/calib_io.hpp"
#include "binpick/calib/calibration.hpp"
#include "binpick/calib/hand_eye.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;

[[noreturn]] void usage_error(const std::string& problem) {
  config::usage_error("binpick", problem);
}

// Options every calibrate verb shares.
struct Common {
  std::string out_path;
  std::string json_path;
  calib::BoardSpec board{0, 0, 0};
  calib::CalibrationOptions calibration;

  // True when the current option was one of these.
  bool read(config::ArgReader& args) {
    if (args.is("--board")) {
      const auto& v = args.value();
      const auto x = v.find('x');
      if (x == std::string::npos) {
        args.fail("--board: expected COLSxROWS inner corners (e.g. 9x6), got '" + v + "'");
      }
      board.inner_cols = static_cast<int>(args.integer(v.substr(0, x), 2, 1000));
      board.inner_rows = static_cast<int>(args.integer(v.substr(x + 1), 2, 1000));
      if (board.inner_cols == board.inner_rows) {
        args.fail("--board: " + v +
                  ": a board with as many rows as columns has no unique orientation");
      }
    } else if (args.is("--square")) {
      board.square_m = args.number(0.1, 10000) * 1e-3;
    } else if (args.is("--out")) {
      out_path = args.value();
    } else if (args.is("--json")) {
      json_path = args.value();
    } else if (args.is("--radial")) {
      calibration.radial_terms = static_cast<int>(args.integer(1, 3));
    } else if (args.is("--tangential")) {
      calibration.tangential = true;
    } else {
      return false;
    }
    return true;
  }

  void require(const std::string& verb) const {
    if (board.inner_cols == 0) usage_error(verb + ": --board COLSxROWS is required");
    if (board.square_m == 0) usage_error(verb + ": --square MM is required");
    if (out_path.empty()) usage_error(verb + ": --out FILE.yaml is required");
    for (const auto& [option, path] : {std::pair{"--out", out_path}, {"--json", json_path}}) {
      if (path.empty()) continue;
      const auto dir = std::filesystem::path(path).parent_path();
      std::error_code ec;
      if (!dir.empty() && !std::filesystem::is_directory(dir, ec)) {
        usage_error(std::string(option) + ": " + path + ": no directory " + dir.string());
      }
    }
  }
};

// Files matching `pattern` (glob(3)), sorted by name; a usage error when there are none.
std::vector<std::string> expand(const std::string& option, const std::string& pattern) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
  std::vector<std::string> files;
  if (rc == 0) files.assign(g.gl_pathv, g.gl_pathv + g.gl_pathc);
  ::globfree(&g);
  if (rc == GLOB_NOMATCH || (rc == 0 && files.empty())) {
    usage_error(option + ": '" + pattern + "' matches no file");
  }
  if (rc != 0) usage_error(option + ": '" + pattern + "': cannot read the folders it names");
  return files;
}

// 8-bit grey images, all of one size; a usage error naming the file that is not.
std::vector<cv::Mat> read_images(const std::string& option, const std::vector<std::string>& files) {
  std::vector<cv::Mat> images;
  for (const auto& f : files) {
    cv::Mat image = cv::imread(f, cv::IMREAD_GRAYSCALE);
    if (image.empty()) usage_error(option + ": " + f + ": not an image OpenCV can read");
    if (!images.empty() && image.size() != images.front().size()) {
      usage_error(option + ": " + f + " is " + std::to_string(image.cols) + "x" +
                  std::to_string(image.rows) + ", " + files.front() + " is " +
                  std::to_string(images.front().cols) + "x" + std::to_string(images.front().rows));
    }
    images.push_back(image);
  }
  return images;
}

std::vector<std::vector<cv::Point2f>> find_all(const std::vector<cv::Mat>& images,
                                               const Common& c) {
  std::vector<std::vector<cv::Point2f>> corners;
  for (const auto& image : images) {
    auto found = calib::find_corners(image, c.board, c.calibration.corners);
    corners.push_back(found ? std::move(*found) : std::vector<cv::Point2f>{});
  }
  return corners;
}

json camera_json(const geometry::CameraModel& c) {
  return {{"fx", c.fx},
          {"fy", c.fy},
          {"cx", c.cx},
          {"cy", c.cy},
          {"dist", std::vector<double>(c.distortion.begin(), c.distortion.end())}};
}

void print_camera(const char* name, const geometry::CameraModel& c) {
  std::cout << name << ": fx " << c.fx << " fy " << c.fy << " cx " << c.cx << " cy " << c.cy
            << " px, distortion " << c.distortion[0] << " " << c.distortion[1] << " "
            << c.distortion[2] << " " << c.distortion[3] << " " << c.distortion[4] << "\n";
}

void write_json(const std::string& path, const json& j) {
  if (path.empty()) return;
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw std::runtime_error(path + ": cannot write");
}

// Data that cannot be calibrated is bad input: one line and exit code 2, like a bad option.
int calibration_failed(const std::string& verb, const calib::CalibrationError& e) {
  const std::string what = e.what();
  const bool named = what.rfind(verb + ": ", 0) == 0;  // "hand-eye: ..." names its verb
  std::cerr << "binpick: calibrate " << (named ? "" : verb + ": ") << what << "\n";
  return 2;
}

}  // namespace

int calibrate_camera(config::ArgReader args) {
  Common c;
  std::string pattern;
  while (args.next()) {
    if (args.is("--images")) {
      pattern = args.value();
    } else if (!c.read(args)) {
      args.unknown();
    }
  }
  if (pattern.empty()) usage_error("calibrate camera: --images 'GLOB' is required");
  c.require("calibrate camera");
  const auto files = expand("--images", pattern);
  const auto images = read_images("--images", files);
  try {
    const auto r =
        calib::calibrate_camera(find_all(images, c), images.front().size(), c.board, c.calibration);
    std::cout << std::fixed << std::setprecision(4);
    json rejected = json::array();
    for (const auto& v : r.rejected) {
      std::cout << files[v.index] << ": skipped, " << v.reason << "\n";
      rejected.push_back({{"image", files[v.index]}, {"reason", v.reason}});
    }
    for (const auto& v : r.views) std::cout << files[v.index] << ": " << v.rms_px << " px\n";
    print_camera("camera", r.camera);
    std::cout << "rms " << r.rms_px << " px over " << r.views.size() << " views\n";
    calib::write_camera_file(c.out_path, r.camera, {r.rms_px, static_cast<int>(r.views.size())});
    write_json(c.json_path, {{"rms_px", r.rms_px},
                             {"views_used", r.views.size()},
                             {"views_rejected", rejected},
                             {"camera", camera_json(r.camera)}});
  } catch (const calib::CalibrationError& e) {
    return calibration_failed("camera", e);
  }
  return 0;
}

int calibrate_stereo(config::ArgReader args) {
  Common c;
  std::string left_pattern, right_pattern;
  while (args.next()) {
    if (args.is("--left")) {
      left_pattern = args.value();
    } else if (args.is("--right")) {
      right_pattern = args.value();
    } else if (!c.read(args)) {
      args.unknown();
    }
  }
  if (left_pattern.empty()) usage_error("calibrate stereo: --left 'GLOB' is required");
  if (right_pattern.empty()) usage_error("calibrate stereo: --right 'GLOB' is required");
  c.require("calibrate stereo");
  const auto left_files = expand("--left", left_pattern);
  const auto right_files = expand("--right", right_pattern);
  if (left_files.size() != right_files.size()) {
    usage_error("--right: '" + right_pattern + "' matches " + std::to_string(right_files.size()) +
                " files, --left '" + left_pattern + "' " + std::to_string(left_files.size()) +
                ": pairs are made by sorted file name");
  }
  const auto left = read_images("--left", left_files);
  const auto right = read_images("--right", right_files);
  try {
    const auto r =
        calib::calibrate_stereo(find_all(left, c), find_all(right, c), left.front().size(),
                                right.front().size(), c.board, c.calibration);
    std::cout << std::fixed << std::setprecision(4);
    json rejected = json::array();
    for (const auto& v : r.rejected) {
      std::cout << left_files[v.index] << " + " << right_files[v.index] << ": skipped, " << v.reason
                << "\n";
      rejected.push_back(
          {{"left", left_files[v.index]}, {"right", right_files[v.index]}, {"reason", v.reason}});
    }
    for (const auto& v : r.pairs) {
      std::cout << left_files[v.index] << " + " << right_files[v.index] << ": " << v.rms_px
                << " px\n";
    }
    print_camera("left", r.rig.left);
    print_camera("right", r.rig.right);
    const Eigen::Isometry3d left_in_right = r.rig.right_in_left.inverse();
    const double baseline_mm = r.rig.right_in_left.translation().norm() * 1e3;
    std::cout << "baseline " << baseline_mm << " mm; rms " << r.rms_px << " px over "
              << r.pairs.size() << " pairs (mono: left " << r.left.rms_px << " px, "
              << r.left.views.size() << " views; right " << r.right.rms_px << " px, "
              << r.right.views.size() << " views)\n";
    calib::write_stereo_file(c.out_path, r);
    // R, T as cv::stereoCalibrate gives them: a left-camera point x maps to R x + T in the
    // right camera's frame.
    std::vector<double> rotation, translation;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) rotation.push_back(left_in_right.linear()(i, j));
      translation.push_back(left_in_right.translation()(i) * 1e3);
    }
    write_json(c.json_path, {{"rms_px", r.rms_px},
                             {"pairs_used", r.pairs.size()},
                             {"pairs_rejected", rejected},
                             {"left", camera_json(r.rig.left)},
                             {"right", camera_json(r.rig.right)},
                             {"R", rotation},
                             {"T_mm", translation},
                             {"baseline_mm", baseline_mm}});
  } catch (const calib::CalibrationError& e) {
    return calibration_failed("stereo", e);
  }
  return 0;
}

int calibrate_hand_eye(config::ArgReader args) {
  Common c;
  std::string image_pattern, pose_pattern, intrinsics_path;
  calib::HandEyeOptions options;
  while (args.next()) {
    if (args.is("--images")) {
      image_pattern = args.value();
    } else if (args.is("--poses")) {
      pose_pattern = args.value();
    } else if (args.is("--intrinsics")) {
      intrinsics_path = args.value();
    } else if (args.is("--method")) {
      const auto m = calib::parse_method(args.value());
      if (!m) args.fail("--method: expected park, horaud, tsai, andreff or daniilidis");
      options.method = *m;
    } else if (!c.read(args)) {
      args.unknown();
    }
  }
  if (image_pattern.empty()) usage_error("calibrate hand-eye: --images 'GLOB' is required");
  if (pose_pattern.empty()) usage_error("calibrate hand-eye: --poses 'GLOB' is required");
  if (intrinsics_path.empty()) usage_error("calibrate hand-eye: --intrinsics FILE is required");
  c.require("calibrate hand-eye");
  std::error_code ec;
  if (!std::filesystem::is_regular_file(intrinsics_path, ec)) {
    usage_error("--intrinsics: " + intrinsics_path + ": no such file");
  }
  const auto camera = calib::read_intrinsics(intrinsics_path);
  const auto image_files = expand("--images", image_pattern);
  const auto pose_files = expand("--poses", pose_pattern);
  if (image_files.size() != pose_files.size()) {
    usage_error("--poses: '" + pose_pattern + "' matches " + std::to_string(pose_files.size()) +
                " files, --images '" + image_pattern + "' " + std::to_string(image_files.size()) +
                ": stations are made by sorted file name");
  }
  const auto images = read_images("--images", image_files);
  if (images.front().cols != camera.width || images.front().rows != camera.height) {
    usage_error("--intrinsics: " + intrinsics_path + " is for " + std::to_string(camera.width) +
                "x" + std::to_string(camera.height) + " images, " + image_files.front() + " is " +
                std::to_string(images.front().cols) + "x" + std::to_string(images.front().rows));
  }
  std::vector<calib::HandEyeStation> stations;
  json rejected = json::array();
  std::cout << std::fixed << std::setprecision(4);
  for (std::size_t i = 0; i < images.size(); ++i) {
    const auto pose = calib::read_visp_pose(pose_files[i]);
    const auto corners = calib::find_corners(images[i], c.board, c.calibration.corners);
    if (!corners) {
      std::cout << image_files[i] << ": skipped, board not found\n";
      rejected.push_back({{"image", image_files[i]}, {"reason", "board not found"}});
      continue;
    }
    std::cout << image_files[i] << " + " << pose_files[i] << ": station " << stations.size() + 1
              << "\n";
    stations.push_back({pose, *corners});
  }
  try {
    const auto r = calib::calibrate_hand_eye(stations, camera, c.board, options);
    const Eigen::Vector3d t = r.camera_in_flange.translation();
    const Eigen::Vector3d rvec = calib::rotation_vector(r.camera_in_flange.linear());
    std::cout << "camera in flange (" << calib::method_name(options.method) << ", refined): t "
              << t.transpose() << " m, rvec " << rvec.transpose() << " rad\n"
              << "residual " << r.residual_mm << " mm " << r.residual_deg << " deg; reprojection "
              << r.reprojection_rms_px << " px (closed form " << r.closed_form_reprojection_rms_px
              << " px); " << r.stations_used << " stations\n";
    calib::write_hand_eye_file(c.out_path, r, options.method);
    const Eigen::Vector3d to = r.target_in_base.translation();
    write_json(c.json_path, {{"method", std::string(calib::method_name(options.method))},
                             {"t_m", {t.x(), t.y(), t.z()}},
                             {"rvec_rad", {rvec.x(), rvec.y(), rvec.z()}},
                             {"residual_mm", r.residual_mm},
                             {"residual_deg", r.residual_deg},
                             {"stations_used", r.stations_used},
                             {"stations_rejected", rejected},
                             {"reprojection_rms_px", r.reprojection_rms_px},
                             {"target_in_base_t_m", {to.x(), to.y(), to.z()}}});
  } catch (const calib::CalibrationError& e) {
    return calibration_failed("hand-eye", e);
  }
  return 0;
}

}  // namespace binpick::cli
