// The binpick tool as a user meets it: help, version, and clear errors with exit code 2.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;

namespace {

struct Run {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs this flavour's binpick with `args` (shell words), capturing both streams.
Run run_binpick(const std::string& args) {
  const testkit::TempDir dir;
  const auto tool = testkit::binary_path(bus::Participant::vendor(), "bin", "binpick");
  const auto command = tool + " " + args + " >" + dir.path() + "/out 2>" + dir.path() + "/err";
  const int status = std::system(command.c_str());
  auto slurp = [&](const char* name) {
    std::ifstream in(dir.path() + "/" + name);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp("out"), slurp("err")};
}

TEST(Cli, HelpListsTheVerbsAndExitsZero) {
  const auto r = run_binpick("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("bench transport"), std::string::npos);
  EXPECT_NE(r.out.find("--json FILE"), std::string::npos);
  // After a verb too, where the verb's options are wanted.
  const auto verb = run_binpick("cell run --help");
  EXPECT_EQ(verb.exit_code, 0) << verb.err;
  EXPECT_NE(verb.out.find("options of cell run"), std::string::npos) << verb.out;
}

TEST(Cli, VersionNamesTheVendor) {
  const auto r = run_binpick("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find(bus::Participant::vendor()), std::string::npos) << r.out;
}

TEST(Cli, UnknownVerbOrOptionIsAUsageErrorWithExitCode2) {
  EXPECT_EQ(run_binpick("frobnicate").exit_code, 2);
  const auto r = run_binpick("bench transport --samples many");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--samples: expected an integer"), std::string::npos) << r.err;
}

TEST(Cli, BadQosFileIsOneLineNamingFileKeyAndLineWithExitCode2) {
  const testkit::TempDir dir;
  std::ifstream shipped(testkit::source_dir() + "/config/qos.yaml");
  std::stringstream text;
  text << shipped.rdbuf();
  auto yaml = text.str();
  const auto at = yaml.find("    depth: 2");
  ASSERT_NE(at, std::string::npos);
  yaml.replace(at, 12, "    depth: two");
  const auto path = dir.write("qos.yaml", yaml);
  const auto r = run_binpick("bench transport --qos " + path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(path + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("profiles.image.depth: expected an integer"), std::string::npos) << r.err;
}

TEST(Cli, SimRenderWritesImagesAndTruthThatAgree) {
  const testkit::TempDir dir;
  const auto out = dir.path() + "/scene";
  const auto r = run_binpick("sim render --part connecting_rod --parts 6 --seed 6 --out " + out +
                             " --json " + dir.path() + "/timing.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto ids = cv::imread(out + "/ids_left.png", cv::IMREAD_UNCHANGED);
  const auto depth = cv::imread(out + "/depth_left.png", cv::IMREAD_UNCHANGED);
  const auto left = cv::imread(out + "/left.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(ids.type(), CV_16UC1);
  ASSERT_EQ(depth.type(), CV_16UC1);
  ASSERT_EQ(left.type(), CV_8UC1);
  EXPECT_EQ(left.size(), cv::Size(640, 480));
  const auto truth = nlohmann::json::parse(std::ifstream(out + "/truth.json"));
  ASSERT_EQ(truth["parts"].size(), 6u);
  const double unit = truth["depth_left_png_unit_m"];
  const auto& camera = truth["cameras"]["left"];
  const Eigen::Vector3d camera_position(
      camera["pose"]["position"][0], camera["pose"]["position"][1], camera["pose"]["position"][2]);
  for (const auto& part : truth["parts"]) {
    EXPECT_TRUE(part["inside"].get<bool>());
    const int id = part["render_id"];
    // Every part is seen, at a depth that fits its distance from the camera.
    const cv::Mat mask = ids == id;
    ASSERT_GT(cv::countNonZero(mask), 50) << "part " << id << " not in the image";
    const Eigen::Vector3d position(part["pose"]["position"][0], part["pose"]["position"][1],
                                   part["pose"]["position"][2]);
    const double mean_depth_m = cv::mean(depth, mask)[0] * unit;
    EXPECT_NEAR(mean_depth_m, (position - camera_position).norm(), 0.1) << "part " << id;
  }
  // Features: visible fractions are fractions, and fully visible ones project into the image.
  int visible = 0;
  for (const auto& f : truth["features"]["left"]) {
    const double fraction = f["visible_fraction"];
    EXPECT_GE(fraction, 0.0);
    EXPECT_LE(fraction, 1.0);
    if (fraction == 1.0) {
      ++visible;
      const double u = f["image_px"][0], v = f["image_px"][1];
      // (Its centre is a hole: what the pixel there shows is not checked.)
      EXPECT_GE(u, 0);
      EXPECT_LT(u, 640);
      EXPECT_GE(v, 0);
      EXPECT_LT(v, 480);
    }
  }
  EXPECT_GT(visible, 0);
  const auto timing = nlohmann::json::parse(std::ifstream(dir.path() + "/timing.json"));
  EXPECT_GT(timing["timing"]["render_pair_ms_median"].get<double>(), 0.0);
  EXPECT_EQ(timing["timing"]["supersampling"], 4);  // the shipped cell's
}

TEST(Cli, SimRenderTakesTheSupersamplingAskedFor) {
  const testkit::TempDir dir;
  const auto r = run_binpick("sim render --part wheel_hub --parts 2 --supersampling 1 --out " +
                             dir.path() + "/scene --json " + dir.path() + "/timing.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("at 1x1 samples a pixel"), std::string::npos) << r.out;
  const auto timing = nlohmann::json::parse(std::ifstream(dir.path() + "/timing.json"));
  EXPECT_EQ(timing["timing"]["supersampling"], 1);
  const auto bad = run_binpick("sim render --supersampling 3 --out " + dir.path());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--supersampling: expected 1, 2, 4, 6 or 8, got 3"), std::string::npos)
      << bad.err;
}

TEST(Cli, SimRenderOfAnUnknownPartSaysWhichFile) {
  const testkit::TempDir dir;
  const auto r = run_binpick("sim render --part no_such_part --out " + dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no_such_part.yaml"), std::string::npos) << r.err;
}

// A flanged disc with a bore, an off-centre hole and a rim notch (nothing maps it onto itself
// under a rotation), centred at `centre` and turned by `angle_deg`, grey 190 on 60.
void draw_disc(cv::Mat& image, cv::Point2d centre, double angle_deg) {
  constexpr int shift = 4;
  auto fixed = [](cv::Point2d p) { return cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)); };
  const double a = angle_deg * CV_PI / 180;
  auto at = [&](double x, double y) {
    return centre +
           cv::Point2d(std::cos(a) * x - std::sin(a) * y, std::sin(a) * x + std::cos(a) * y);
  };
  cv::circle(image, fixed(centre), 40 * 16, cv::Scalar(190), cv::FILLED, cv::LINE_AA, shift);
  const std::vector<cv::Point> notch{fixed(at(-5, 31)), fixed(at(5, 31)), fixed(at(5, 46)),
                                     fixed(at(-5, 46))};
  cv::fillConvexPoly(image, notch, cv::Scalar(60), cv::LINE_AA, shift);
  cv::circle(image, fixed(centre), 12 * 16, cv::Scalar(60), cv::FILLED, cv::LINE_AA, shift);
  cv::circle(image, fixed(at(24, 0)), 5 * 16, cv::Scalar(60), cv::FILLED, cv::LINE_AA, shift);
}

// Writes a training image of one disc at (100, 90) and a scene of two turned ones.
struct PatternFiles {
  testkit::TempDir dir;
  std::string train, scene, model;
  PatternFiles() {
    cv::Mat train_image(180, 200, CV_8UC1, cv::Scalar(60));
    draw_disc(train_image, {100, 90}, 0);
    cv::Mat scene_image(240, 400, CV_8UC1, cv::Scalar(60));
    draw_disc(scene_image, {110.5, 120.25}, 40);
    draw_disc(scene_image, {290.25, 110.5}, -125);
    train = dir.path() + "/train.png";
    scene = dir.path() + "/scene.png";
    model = dir.path() + "/disc.yml.gz";
    cv::imwrite(train, train_image);
    cv::imwrite(scene, scene_image);
  }
};

TEST(Cli, RegisterPatternThenMatchFindsBothDiscsAndWritesJsonAndDrawing) {
  const PatternFiles f;
  const auto reg = run_binpick("register pattern --image " + f.train +
                               " --roi 50,40,101,101 --out " + f.model + " --name disc");
  ASSERT_EQ(reg.exit_code, 0) << reg.err;
  EXPECT_NE(reg.out.find(f.model + ": model 'disc'"), std::string::npos) << reg.out;
  const auto json_path = f.dir.path() + "/matches.json";
  const auto draw_path = f.dir.path() + "/matches.png";
  const auto r = run_binpick("match --model " + f.model + " --image " + f.scene + " --json " +
                             json_path + " --draw " + draw_path);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // A header line, one line per match, a summary.
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 4) << r.out;
  EXPECT_NE(r.out.find("2 matches"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(std::ifstream(json_path));
  ASSERT_EQ(j["matches"].size(), 2u) << j.dump();
  const struct { double x, y, angle; } truth[] = {{110.5, 120.25, 40}, {290.25, 110.5, -125}};
  for (const auto& t : truth) {
    int found = 0;
    for (const auto& m : j["matches"]) {
      if (std::hypot(m["x_px"].get<double>() - t.x, m["y_px"].get<double>() - t.y) > 0.5) continue;
      ++found;
      EXPECT_NEAR(m["angle_deg"].get<double>(), t.angle, 0.5) << m.dump();
      EXPECT_NEAR(m["scale"].get<double>(), 1.0, 1e-9) << m.dump();
      EXPECT_GT(m["score"].get<double>(), 0.9) << m.dump();
      EXPECT_EQ(m["model"], f.model);
      EXPECT_EQ(m["name"], "disc");
      EXPECT_GT(m["sigma_x_px"].get<double>(), 0.0);
      // The text line of the match says the same.
      char line[64];
      std::snprintf(line, sizeof line, " %.3f %.3f ", m["x_px"].get<double>(),
                    m["y_px"].get<double>());
      EXPECT_NE(r.out.find(f.model + line), std::string::npos) << r.out;
    }
    EXPECT_EQ(found, 1) << "disc at " << t.x << ", " << t.y;
  }
  const auto drawn = cv::imread(draw_path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(drawn.type(), CV_8UC3);
  EXPECT_EQ(drawn.size(), cv::Size(400, 240));

  // Options reach the matcher: a ROI around the first disc, the best one only, the scale range.
  const auto roi = run_binpick("match --model " + f.model + " --image " + f.scene +
                               " --roi 60,70,100,100 --scale 0.9,1.1 --angle -180,360 --num 1 "
                               "--polarity ignore --min-score 0.8 --max-overlap 0.3");
  ASSERT_EQ(roi.exit_code, 0) << roi.err;
  EXPECT_NE(roi.out.find("1 match "), std::string::npos) << roi.out;
  EXPECT_NE(roi.out.find(f.model + " 110."), std::string::npos) << roi.out;
}

// --max-tilt reaches the matcher: a disc squeezed to cos(35°) across, as a plane tilted 35°
// shows it, is missed rigidly and found with the tilt allowed.
TEST(Cli, MatchWithMaxTiltFindsAForeshortenedPart) {
  const PatternFiles f;
  ASSERT_EQ(
      run_binpick("register pattern --image " + f.train + " --roi 50,40,101,101 --out " + f.model)
          .exit_code,
      0);
  cv::Mat flat(240, 400, CV_8UC1, cv::Scalar(60));
  draw_disc(flat, {200, 120}, 30);
  const double squeeze = std::cos(35 * CV_PI / 180);
  const cv::Matx23d warp(squeeze, 0, 200 * (1 - squeeze), 0, 1, 0);
  cv::Mat tilted;
  cv::warpAffine(flat, tilted, warp, flat.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const auto scene = f.dir.path() + "/tilted.png";
  cv::imwrite(scene, tilted);
  const auto match = "match --model " + f.model + " --image " + scene + " --min-score 0.5";
  const auto rigid = run_binpick(match);
  ASSERT_EQ(rigid.exit_code, 0) << rigid.err;
  EXPECT_NE(rigid.out.find("0 matches"), std::string::npos) << rigid.out;
  const auto json_path = f.dir.path() + "/tilted.json";
  const auto affine = run_binpick(match + " --max-tilt 40 --json " + json_path);
  ASSERT_EQ(affine.exit_code, 0) << affine.err;
  const auto j = nlohmann::json::parse(std::ifstream(json_path));
  ASSERT_EQ(j["matches"].size(), 1u) << j.dump();
  const auto& m = j["matches"][0];
  EXPECT_NEAR(m["x_px"].get<double>(), 200, 0.1) << m.dump();
  EXPECT_NEAR(m["y_px"].get<double>(), 120, 0.1) << m.dump();
  EXPECT_GT(m["score"].get<double>(), 0.95) << m.dump();
}

// Exit code 2 and one line on stderr that contains `says`.
void expect_usage_error(const std::string& args, const std::string& says) {
  const auto r = run_binpick(args);
  EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\n" << r.err;
  EXPECT_NE(r.err.find(says), std::string::npos) << args << "\n" << r.err;
}

TEST(Cli, PatternVerbsNameTheBadOptionOrFileWithExitCode2) {
  const PatternFiles f;
  const auto reg = "register pattern --image " + f.train + " --out " + f.model;
  expect_usage_error(reg, "--roi x,y,w,h is required");
  expect_usage_error(reg + " --roi 1,2,3", "--roi: expected x,y,w,h, got '1,2,3'");
  expect_usage_error(reg + " --roi 1,2,0,5", "--roi: expected an integer in [1, ");
  expect_usage_error(reg + " --roi 150,40,101,101",
                     "--roi: 150,40,101,101 is not inside the 200x180 image");
  expect_usage_error(reg + " --roi 50,40,101,101 --levels 9", "--levels: expected an integer");
  expect_usage_error(reg + " --roi 50,40,101,101 --frobnicate", "unknown option '--frobnicate'");
  expect_usage_error(
      "register pattern --image " + f.train + " --roi 50,40,101,101 --out " + f.dir.path() +
          "/none/m.yml",
      "--out: " + f.dir.path() + "/none/m.yml: no directory " + f.dir.path() + "/none");
  expect_usage_error(
      "register pattern --image " + f.dir.path() + "/none.png --roi 0,0,10,10 --out " + f.model,
      "--image: " + f.dir.path() + "/none.png: no such file");
  const auto text = f.dir.write("text.png", "not a png");
  expect_usage_error("register pattern --image " + text + " --roi 0,0,10,10 --out " + f.model,
                     "--image: " + text + ": not an image");
  expect_usage_error(reg + " --roi 50,40,101,101 --mask " + f.scene,
                     "--mask: " + f.scene + " is 400x240");
  cv::imwrite(f.dir.path() + "/flat.png", cv::Mat(100, 100, CV_8UC1, cv::Scalar(128)));
  expect_usage_error(
      "register pattern --image " + f.dir.path() + "/flat.png --roi 10,10,50,50 --out " + f.model,
      "roi");

  ASSERT_EQ(run_binpick(reg + " --roi 50,40,101,101").exit_code, 0);
  const auto match = "match --model " + f.model + " --image " + f.scene;
  expect_usage_error("match --image " + f.scene, "--model MODEL is required");
  expect_usage_error("match --model " + f.model, "--image F is required");
  expect_usage_error(match + " --min-score 2", "--min-score: expected a number in");
  expect_usage_error(match + " --angle 0", "--angle: expected start,extent in degrees, got '0'");
  expect_usage_error(match + " --angle 0,400", "--angle: the extent must be in (0, 360]");
  expect_usage_error(match + " --scale 1.1,0.9", "--scale: expected 0 < min <= max <= 10");
  expect_usage_error(match + " --scale 1,x", "--scale: expected min,max, got '1,x'");
  expect_usage_error(match + " --polarity sideways", "--polarity: expected use or ignore");
  expect_usage_error(match + " --max-tilt 70", "--max-tilt: expected a number in");
  expect_usage_error(match + " --num -1", "--num: expected an integer");
  expect_usage_error(match + " --roi 300,200,200,100", "--roi: 300,200,200,100 is not inside");
  expect_usage_error("match --model " + f.dir.path() + "/none.yml --image " + f.scene,
                     f.dir.path() + "/none.yml: no such file");
  expect_usage_error("match --model " + f.model + ", --image " + f.scene,
                     "--model: expected MODEL[,MODEL...]");

  // A model file of another version names the file and both versions.
  const auto plain = f.dir.path() + "/disc.yml";
  ASSERT_EQ(run_binpick(reg.substr(0, reg.find(" --out")) + " --roi 50,40,101,101 --out " + plain)
                .exit_code,
            0);
  std::stringstream text_in;
  text_in << std::ifstream(plain).rdbuf();
  auto yaml = text_in.str();
  const auto at = yaml.find("version: 1");
  ASSERT_NE(at, std::string::npos) << yaml.substr(0, 200);
  yaml.replace(at, 10, "version: 7");
  const auto other = f.dir.write("other.yml", yaml);
  expect_usage_error("match --model " + other + " --image " + f.scene,
                     other + ": model file version 7, expected version 1");
}

TEST(Cli, HelpListsThePatternVerbs) {
  const auto r = run_binpick("--help");
  EXPECT_NE(r.out.find("register pattern"), std::string::npos);
  EXPECT_NE(r.out.find("--model MODEL[,MODEL...]"), std::string::npos);
}

const std::string visp = testkit::source_dir() + "/../shared/data/visp-eye-in-hand";

TEST(Cli, CalibrateVerbsNameTheBadOptionOrFileWithExitCode2) {
  const testkit::TempDir dir;
  const auto out = " --out " + dir.path() + "/c.yaml";
  const std::string board = " --board 9x6 --square 23.6";
  expect_usage_error("calibrate stereo --right 'x*'" + board + out,
                     "calibrate stereo: --left 'GLOB' is required");
  expect_usage_error("calibrate stereo --left 'x*' --right 'x*' --square 20" + out,
                     "calibrate stereo: --board COLSxROWS is required");
  expect_usage_error("calibrate stereo --left 'x*' --right 'x*' --board 9" + out,
                     "--board: expected COLSxROWS inner corners (e.g. 9x6), got '9'");
  expect_usage_error("calibrate stereo --left 'x*' --right 'x*' --board 6x6" + out,
                     "--board: 6x6: a board with as many rows as columns");
  expect_usage_error("calibrate stereo --left 'x*' --right 'x*' --board 9x6 --square 0" + out,
                     "--square: expected a number in");
  expect_usage_error(
      "calibrate stereo --left '" + dir.path() + "/none*.png' --right 'x*'" + board + out,
      "--left: '" + dir.path() + "/none*.png' matches no file");
  expect_usage_error(
      "calibrate stereo --left 'x*' --right 'x*'" + board + " --out " + dir.path() + "/no/c.yaml",
      "--out: " + dir.path() + "/no/c.yaml: no directory");
  // No board in any image: one line naming the problem, exit code 2.
  for (const char* name : {"l1.png", "l2.png", "l3.png", "r1.png", "r2.png", "r3.png"}) {
    cv::imwrite(dir.path() + "/" + name, cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  }
  expect_usage_error("calibrate stereo --left '" + dir.path() + "/l*.png' --right '" + dir.path() +
                         "/r*.png'" + board + out,
                     "binpick: calibrate stereo: chessboard 9x6 found in 0 of 3 views of the left "
                     "image: calibration needs at least 3");
  expect_usage_error("calibrate stereo --left '" + dir.path() + "/l*.png' --right '" + dir.path() +
                         "/r[12].png'" + board + out,
                     "--right: '" + dir.path() + "/r[12].png' matches 2 files, --left");
  expect_usage_error("calibrate camera --images '" + dir.path() + "/l*.png'" + board + out,
                     "binpick: calibrate camera: chessboard 9x6 found in 0 of 3 views");

  const auto he = "calibrate hand-eye --images '" + visp + "/franka_image-*.png' --poses '" + visp +
                  "/franka_pose_rPe_*.yaml' --intrinsics " + visp + "/franka_camera.xml" + board +
                  out;
  expect_usage_error(he + " --method fastest",
                     "--method: expected park, horaud, tsai, andreff or daniilidis");
  expect_usage_error("calibrate hand-eye --images '" + visp + "/franka_image-*.png' --poses '" +
                         visp + "/franka_pose_rPe_1.yaml' --intrinsics " + visp +
                         "/franka_camera.xml" + board + out,
                     "franka_pose_rPe_1.yaml' matches 1 files, --images");
  expect_usage_error("calibrate hand-eye --images '" + visp + "/franka_image-[12].png' --poses '" +
                         visp + "/franka_pose_rPe_[12].yaml' --intrinsics " + visp +
                         "/franka_camera.xml" + board + out,
                     "binpick: calibrate hand-eye: 2 stations; AX = XB needs at least 3");
  expect_usage_error("calibrate hand-eye --images '" + visp + "/franka_image-*.png' --poses '" +
                         visp + "/franka_pose_rPe_*.yaml' --intrinsics " + dir.path() +
                         "/none.xml" + board + out,
                     "--intrinsics: " + dir.path() + "/none.xml: no such file");
  const auto bad_pose = dir.write("pose.yaml", "rows: 6\ncols: 2\ndata: []\n");
  expect_usage_error("calibrate hand-eye --images '" + visp + "/franka_image-1.png' --poses '" +
                         bad_pose + "' --intrinsics " + visp + "/franka_camera.xml" + board + out,
                     bad_pose + ":2: cols: expected 1");
}

// ViSP's real stations through the tool: the JSON lands near ViSP's published eMc.
TEST(Cli, CalibrateHandEyeOnViSPsStationsWritesTheCalibrationAndJson) {
  const testkit::TempDir dir;
  const auto r =
      run_binpick("calibrate hand-eye --images '" + visp + "/franka_image-*.png' --poses '" + visp +
                  "/franka_pose_rPe_*.yaml' --intrinsics " + visp +
                  "/franka_camera.xml --board 9x6 --square 23.6 --method horaud --out " +
                  dir.path() + "/hand_eye.yaml --json " + dir.path() + "/he.json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(dir.path() + "/he.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("method"), "horaud");
  EXPECT_EQ(j.at("stations_used"), 8);
  const Eigen::Vector3d t(j.at("t_m")[0], j.at("t_m")[1], j.at("t_m")[2]);
  const Eigen::Vector3d rvec(j.at("rvec_rad")[0], j.at("rvec_rad")[1], j.at("rvec_rad")[2]);
  EXPECT_LT((t - Eigen::Vector3d(0.057715, -0.033925, -0.042277)).norm(), 0.005) << t.transpose();
  EXPECT_LT((rvec - Eigen::Vector3d(0.0017835, 0.0091737, 1.5817824)).norm(), 0.5 * M_PI / 180)
      << rvec.transpose();
  EXPECT_GT(j.at("residual_mm").get<double>(), 0);
  std::ifstream yaml(dir.path() + "/hand_eye.yaml");
  std::stringstream text;
  text << yaml.rdbuf();
  EXPECT_NE(text.str().find("camera_in_flange:"), std::string::npos) << text.str();
}

TEST(Cli, HelpListsTheCalibrateVerbs) {
  const auto r = run_binpick("--help");
  for (const char* verb : {"calibrate camera", "calibrate stereo", "calibrate hand-eye"}) {
    EXPECT_NE(r.out.find(verb), std::string::npos) << verb;
  }
}

}  // namespace
