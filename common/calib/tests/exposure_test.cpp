// The exposure check and its correction: on drawn images, and on the wheel hub as the cell's
// camera renders it at the fine view, where the base exposure clips its top faces.
#include "binpick/calib/exposure.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "binpick/cell/cell_config.hpp"
#include "binpick/render/cell_scene.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/testing/source_tree.hpp"

using namespace binpick;

namespace {

// A grey image with `bright` pixels of grey `bright_grey` in its first rows.
cv::Mat drawn(int bright, int bright_grey, int rest_grey = 100) {
  cv::Mat image(100, 100, CV_8UC1, cv::Scalar(rest_grey));
  for (int i = 0; i < bright; ++i) image.at<std::uint8_t>(i / 100, i % 100) = bright_grey;
  return image;
}

}  // namespace

TEST(Exposure, ClippedFacesStepTheExposureDown) {
  const auto check = calib::check_exposure({drawn(500, 255)});
  EXPECT_TRUE(check.clipped);
  EXPECT_NEAR(check.clipped_fraction, 0.05, 1e-12);
  EXPECT_EQ(check.bright_grey, 255);
  EXPECT_DOUBLE_EQ(calib::next_exposure(0.8, check), 0.8 * 0.6);
}

TEST(Exposure, AFewGlintsAreNoClippedFace) {
  // One pixel in 10000 at full scale, under the 2e-4 allowed.
  const auto check = calib::check_exposure({drawn(1, 255), drawn(0, 255)});
  EXPECT_FALSE(check.clipped);
  EXPECT_NEAR(check.clipped_fraction, 0.5e-4, 1e-12);
}

TEST(Exposure, UnclippedViewsScaleTheirBrightFacesToTheTarget) {
  // 1 % of the pixels at 150: the 99.9 % quantile is 150.
  const auto dim = calib::check_exposure({drawn(100, 150)});
  EXPECT_FALSE(dim.clipped);
  EXPECT_EQ(dim.bright_grey, 150);
  EXPECT_DOUBLE_EQ(calib::next_exposure(0.5, dim), 0.5 * 225 / 150);
  // Within 5 % of the target: kept.
  EXPECT_DOUBLE_EQ(calib::next_exposure(0.5, calib::check_exposure({drawn(100, 220)})), 0.5);
  // Limits: never above 4 x the base or below 1/64.
  EXPECT_DOUBLE_EQ(calib::next_exposure(3.5, dim), 4.0);
  EXPECT_DOUBLE_EQ(calib::next_exposure(1.0 / 64, calib::check_exposure({drawn(5000, 255)})),
                   1.0 / 64);
}

TEST(Exposure, BadInputIsNamed) {
  EXPECT_THROW(calib::check_exposure({}), std::invalid_argument);
  try {
    calib::check_exposure({drawn(0, 0), cv::Mat(4, 4, CV_32F)});
    FAIL() << "a float image was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("images[1]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(calib::next_exposure(0, calib::check_exposure({drawn(0, 0)})),
               std::invalid_argument);
}

TEST(Exposure, TheRenderedHubClipsAtTheBaseAndSettlesBelowIt) {
  const auto cell = cell::load_cell_config(testkit::source_path("config/cell.yaml"));
  const auto hub =
      sim::make_part_model(sim::load_part(testkit::source_path("config/parts/wheel_hub.yaml")));
  const auto rig =
      geometry::perturbed_rig(cell.nominal_rig, cell.sim.rig_perturbation, cell.sim.seed);
  render::CellScene scene(cell);
  auto meshes = scene.bin();
  meshes.push_back({&hub.mesh, cell.bin.pose, 1, hub.part.look.albedo});
  // The fine view: the left camera 0.5 m above the hub, looking down.
  Eigen::Isometry3d left = cell.bin.pose;
  left.translation() += cell.bin.pose.linear() * Eigen::Vector3d(0, 0, 0.5);
  left.linear() = left.linear() * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  const Eigen::Isometry3d flange = left * rig.left_in_flange.inverse();
  render::Renderer renderer;
  const auto check_at = [&](double exposure) {
    const auto pair =
        scene.render_stereo(renderer, rig, flange, meshes, hub.part.look, 7, {}, true, exposure);
    return calib::check_exposure({pair.left, pair.right});
  };

  const auto base = check_at(1);
  EXPECT_TRUE(base.clipped) << base.clipped_fraction;
  double exposure = 1;
  calib::ExposureCheck check = base;
  int views = 1;
  for (; views < 8; ++views) {
    const double next = calib::next_exposure(exposure, check);
    if (next == exposure) break;
    exposure = next;
    check = check_at(exposure);
  }
  EXPECT_LT(views, 8) << "no settled exposure";
  EXPECT_LT(exposure, 1);
  EXPECT_GT(exposure, 0.1);
  EXPECT_FALSE(check.clipped) << check.clipped_fraction;
  EXPECT_NEAR(check.bright_grey, 225, 0.05 * 225);
  std::cout << "exposure " << exposure << " after " << views << " views: " << check.bright_grey
            << " grey at the 99.9 % quantile, " << 100 * check.clipped_fraction << " % clipped\n";
}
