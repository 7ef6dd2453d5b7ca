// The binpick tool as a user meets it: help, version, and clear errors with exit code 2.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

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
}

TEST(Cli, SimRenderOfAnUnknownPartSaysWhichFile) {
  const testkit::TempDir dir;
  const auto r = run_binpick("sim render --part no_such_part --out " + dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("no_such_part.yaml"), std::string::npos) << r.err;
}

}  // namespace
