// Calibration files read back what was written, and every wrong file is one ConfigError
// line naming file, key and problem; ViSP's files are read as they are.
#include "binpick/calib/calib_io.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "binpick/testing/source_tree.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;

namespace {

calib::StereoCalibration sample_stereo() {
  calib::StereoCalibration s;
  s.rig.left.fx = 1621.25;
  s.rig.left.fy = 1622.5;
  s.rig.left.cx = 320.125;
  s.rig.left.cy = 238.75;
  s.rig.left.distortion = {-0.1, 0.01, 1e-4, -2e-4, 0};
  s.rig.right = s.rig.left;
  s.rig.right.fx = 1618.0;
  s.rig.right_in_left =
      calib::pose_from_rotation_vector({0.0998, 0.0004, -0.0012}, {0.001, -0.003, 0.002});
  s.rms_px = 0.05;
  return s;
}

std::string expect_error(const std::string& text, const std::string& what) {
  try {
    calib::parse_stereo_file(config::load_string(text, "stereo.yaml"));
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    return e.what();
  }
  ADD_FAILURE() << "no error for " << what;
  return {};
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void replace(std::string& text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  ASSERT_NE(at, std::string::npos) << from;
  text.replace(at, from.size(), to);
}

TEST(CalibFiles, StereoFileReadsBackExactly) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/stereo.yaml";
  const auto s = sample_stereo();
  calib::write_stereo_file(path, s);
  const auto rig = calib::read_stereo_file(path);
  EXPECT_EQ(rig.left.fx, s.rig.left.fx);
  EXPECT_EQ(rig.right.fx, s.rig.right.fx);
  EXPECT_EQ(rig.left.distortion, s.rig.left.distortion);
  EXPECT_LT((rig.right_in_left.matrix() - s.rig.right_in_left.matrix()).norm(), 1e-14);
  const auto text = slurp(path);
  for (const char* key :
       {"fx_px:", "cy_px:", "t_m:", "rvec_rad:", "baseline_mm:", "kind: stereo"}) {
    EXPECT_NE(text.find(key), std::string::npos) << key << " in\n" << text;
  }
  // A stereo file is also intrinsics for hand-eye: its left camera.
  EXPECT_EQ(calib::read_intrinsics(path).fx, s.rig.left.fx);
}

TEST(CalibFiles, WrongStereoFilesNameKeyAndProblem) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/stereo.yaml";
  calib::write_stereo_file(path, sample_stereo());
  const auto good = slurp(path);
  auto edit = [&](const std::string& from, const std::string& to) {
    auto t = good;
    replace(t, from, to);
    return t;
  };
  expect_error(edit("fx_px", "fx_mm"), "left.fx_mm: unknown key (expected one of width_px");
  expect_error(edit("  fy_px:", "  #fy_px:"), "left.fy_px: required key is missing");
  expect_error(edit("width_px: 640", "width_px: wide"), "left.width_px: expected an integer");
  expect_error(edit("distortion: [", "distortion: [1, "), "left.distortion: expected a list of 5");
  expect_error(edit("t_m: [", "t_m: [1, "), "right_in_left.t_m: expected a list of 3");
  expect_error(edit("baseline_mm: ", "baseline_mm: 1"), "baseline_mm: disagrees with");
  expect_error(edit("kind: stereo", "kind: camera"), "kind: this is a camera file");
  expect_error(edit("version: 1", "version: 2"), "version: expected version 1");
  const auto e = expect_error(edit("cx_px: ", "cx_px: -"), "left.cx_px: expected a number in");
  EXPECT_EQ(e.rfind("stereo.yaml:", 0), 0u) << e;
}

TEST(CalibFiles, CameraAndHandEyeFilesReadBack) {
  const testkit::TempDir dir;
  const auto camera_path = dir.path() + "/camera.yaml";
  const auto s = sample_stereo();
  calib::write_camera_file(camera_path, s.rig.left, {0.05, 12});
  const auto c = calib::read_camera_file(camera_path);
  EXPECT_EQ(c.cy, s.rig.left.cy);
  EXPECT_EQ(calib::read_intrinsics(camera_path).fy, s.rig.left.fy);

  calib::HandEyeCalibration h;
  h.camera_in_flange =
      calib::pose_from_rotation_vector({0.0577, -0.0339, -0.0423}, {0.0018, 0.0092, 1.5818});
  h.stations_used = 8;
  const auto hand_eye_path = dir.path() + "/hand_eye.yaml";
  calib::write_hand_eye_file(hand_eye_path, h, calib::HandEyeMethod::horaud);
  EXPECT_LT(
      (calib::read_hand_eye_file(hand_eye_path).matrix() - h.camera_in_flange.matrix()).norm(),
      1e-14);
  try {
    calib::read_camera_file(hand_eye_path);
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("unknown key"), std::string::npos) << e.what();
  }
}

TEST(CalibFiles, ViSPFilesAreReadAsTheyAre) {
  const std::string dir = testkit::source_path("../shared/data/visp-eye-in-hand");
  const auto c = calib::read_intrinsics(dir + "/franka_camera.xml");
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_DOUBLE_EQ(c.fx, 607.5931396484375);
  EXPECT_DOUBLE_EQ(c.cy, 243.25529479980469);
  EXPECT_EQ(c.distortion[0], 0);
  const auto pose = calib::read_visp_pose(dir + "/franka_pose_rPe_1.yaml");
  EXPECT_NEAR(pose.translation().x(), 0.335091, 1e-12);
  EXPECT_NEAR(calib::rotation_vector(pose.linear()).z(), -0.451343, 1e-9);

  try {
    calib::parse_visp_pose(
        config::load_string("rows: 3\ncols: 1\ndata: [[1], [2], [3]]\n", "p.yaml"));
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_STREQ(e.what(), "p.yaml:1: rows: expected 6 (tx, ty, tz, tux, tuy, tuz)");
  }
  const testkit::TempDir tmp;
  auto xml = slurp(dir + "/franka_camera.xml");
  replace(xml, "<px>607.5931396484375</px>", "<px>six hundred</px>");
  const auto bad = tmp.write("camera.xml", xml);
  try {
    calib::read_visp_camera(bad);
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("camera.xml:19: camera.model.px: expected a number, got "
                                         "\"six hundred\""),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
