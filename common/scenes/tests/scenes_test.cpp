// Truth of bench scenes: where the taught face's centre projects, its in-image angle, how
// much of it is seen and how far it is tilted, checked against the rendered images; scenes
// are repeatable per seed; a model taught from a rendered part has its origin on the face.
#include "binpick/scenes/scenes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <opencv2/imgproc.hpp>
#include <string>

#include "binpick/cell/cell_config.hpp"
#include "binpick/testing/source_tree.hpp"

namespace binpick::scenes {
namespace {

using testkit::source_path;

sim::PartModel part_model(const std::string& name) {
  return sim::make_part_model(sim::load_part(source_path("config/parts/" + name + ".yaml")));
}

// One generator for the whole test: each owns an OSMesa context and ray maps.
SceneGenerator& generator() {
  static SceneGenerator g(
      cell::load_cell_config(source_path("config/cell.yaml")),
      {part_model("wheel_hub"), part_model("brake_disc"), part_model("connecting_rod")});
  return g;
}

constexpr std::size_t hub = 0;

// A part lying flat on the bin floor at (x, y) of the bin frame, turned by `angle` about z.
sim::PilePart flat_part(int id, double x, double y, double z, double angle_rad) {
  const auto cell = cell::load_cell_config(source_path("config/cell.yaml"));
  sim::PilePart p;
  p.id = id;
  p.pose = cell.bin.pose * Eigen::Translation3d(x, y, z) *
           Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitZ());
  return p;
}

ImageConditions clean() {
  ImageConditions c;
  c.noise_sigma = 0;
  return c;
}

TEST(TaughtFace, IsTheFaceTheHolesOpenIntoOrTheRodsTop) {
  const auto& parts = generator().parts();
  const auto hub_face = taught_face(parts[0].part);
  EXPECT_NEAR(hub_face.centre.z(), 0.012, 1e-9);  // the flange, not the hub above it
  EXPECT_EQ(hub_face.symmetry, 5);
  const auto disc_face = taught_face(parts[1].part);
  EXPECT_NEAR(disc_face.centre.z(), 0.067, 1e-9);  // the hat's top
  EXPECT_EQ(disc_face.symmetry, 5);
  const auto rod_face = taught_face(parts[2].part);
  // Between the eyes, where the models' origin is (sim::taught_face_centre).
  EXPECT_NEAR(rod_face.centre.x(), (150.0 * 150 - 29 * 29) / 300 * 1e-3, 1e-9);
  EXPECT_NEAR(rod_face.centre.z(), 0.020, 1e-9);
  EXPECT_EQ(rod_face.symmetry, 1);
}

TEST(AngleDifference, WrapsIntoTheSymmetryPeriod) {
  EXPECT_NEAR(angle_difference_deg(71, -1, 5), 0, 1e-9);
  EXPECT_NEAR(angle_difference_deg(10, 350, 1), 20, 1e-9);
  EXPECT_NEAR(angle_difference_deg(-170, 170, 1), 20, 1e-9);
  EXPECT_NEAR(angle_difference_deg(35, 0, 5), 35, 1e-9);
  EXPECT_NEAR(angle_difference_deg(37, 0, 5), -35, 1e-9);
  EXPECT_EQ(angle_difference_deg(123, 4, 0), 0);
}

TEST(SceneTruth, SingleFlatPartProjectsOntoItsRenderedRegion) {
  auto scene = generator().render_parts(hub, {flat_part(0, 0.08, -0.05, 0, 0.3)}, clean());
  ASSERT_EQ(scene.parts.size(), 1u);
  const auto& t = scene.parts[0];
  EXPECT_NEAR(t.visible_fraction, 1, 0.02);
  EXPECT_LT(t.tilt_deg, 0.5);      // the true camera is a little off the nominal's vertical
  EXPECT_NEAR(t.scale, 1, 0.002);  // on the floor, as taught
  // The silhouette is the flange's outline: its centroid is the face centre, up to the
  // parallax of the flange's 12 mm thickness and the hub inside it (well under a pixel here).
  const cv::Mat region = scene.view.ids == t.render_id;
  const auto m = cv::moments(region, true);
  ASSERT_GT(m.m00, 1000);
  EXPECT_NEAR(m.m10 / m.m00, t.centre_px.x(), 1.0);
  EXPECT_NEAR(m.m01 / m.m00, t.centre_px.y(), 1.0);
}

TEST(SceneTruth, AngleFollowsARotationAboutTheFaceNormal) {
  const double step = 0.5;  // rad
  auto a = generator().render_parts(hub, {flat_part(0, -0.1, 0.06, 0, 0.2)}, clean());
  auto b = generator().render_parts(hub, {flat_part(0, -0.1, 0.06, 0, 0.2 + step)}, clean());
  // The camera looks down with image y against the bin's y: a turn about +z (anticlockwise
  // from above) turns the image the other way.
  EXPECT_NEAR(angle_difference_deg(b.parts[0].angle_deg, a.parts[0].angle_deg, 1),
              -step * 180 / M_PI, 0.3);
  EXPECT_NEAR((b.parts[0].centre_px - a.parts[0].centre_px).norm(), 0, 1e-6);
}

TEST(SceneTruth, CoveredPartIsPartlyVisibleAndTheOneOnTopFully) {
  // The second hub lies above the first, 80 mm aside.
  auto scene = generator().render_parts(
      hub, {flat_part(0, 0, 0, 0, 0), flat_part(1, 0.08, 0, 0.048, 0.4)}, clean());
  ASSERT_EQ(scene.parts.size(), 2u);
  EXPECT_LT(scene.parts[0].visible_fraction, 0.9);
  EXPECT_GT(scene.parts[0].visible_fraction, 0.2);
  EXPECT_NEAR(scene.parts[1].visible_fraction, 1, 0.02);
  // 48 mm nearer a camera 1.39 m above the flange's face.
  EXPECT_NEAR(scene.parts[1].scale, 1.388 / (1.388 - 0.048), 0.003);
}

TEST(SceneTruth, PartOutsideTheImageIsNotVisibleAndAnUpsideDownOneIsTilted) {
  // The bin's corner region is in view; 1 m away from it is not.
  auto scene = generator().render_parts(hub, {flat_part(0, 1.0, 0, 0, 0)}, clean());
  EXPECT_EQ(scene.parts[0].visible_fraction, 0);
  sim::PilePart flipped = flat_part(0, 0, 0, 0.047, 0);
  flipped.pose = flipped.pose * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX());
  auto upside_down = generator().render_parts(hub, {flipped}, clean());
  EXPECT_GT(upside_down.parts[0].tilt_deg, 179);
  EXPECT_EQ(upside_down.parts[0].visible_fraction, 0);  // the face points at the floor
}

TEST(BinScenes, AreRepeatablePerSeed) {
  auto& g = generator();
  const auto spec = g.bin_scene_spec(11);
  EXPECT_EQ(spec.part_index, 11u % 3);
  EXPECT_GE(spec.part_count, 5);
  EXPECT_LE(spec.part_count, 25);
  const auto again = g.bin_scene_spec(11);
  EXPECT_EQ(again.part_count, spec.part_count);
  EXPECT_EQ(again.conditions.noise_sigma, spec.conditions.noise_sigma);
  EXPECT_NE(g.bin_scene_spec(12).conditions.noise_seed, spec.conditions.noise_seed);

  const auto a = g.bin_scene(spec);
  const auto b = g.bin_scene(spec);
  ASSERT_FALSE(a.parts.empty());
  ASSERT_EQ(a.parts.size(), b.parts.size());
  EXPECT_EQ(cv::norm(a.view.grey, b.view.grey, cv::NORM_INF), 0);
  int counting = 0;
  for (std::size_t i = 0; i < a.parts.size(); ++i) {
    EXPECT_EQ(a.parts[i].centre_px, b.parts[i].centre_px);
    EXPECT_EQ(a.parts[i].visible_fraction, b.parts[i].visible_fraction);
    if (a.parts[i].visible_fraction >= 0.7 && a.parts[i].tilt_deg <= 30) ++counting;
  }
  EXPECT_GT(counting, 0);  // a pile has parts on top
}

TEST(PlanarScenes, PutTheFaceCentreNearTheImageCentreAtASubPixelPose) {
  auto& g = generator();
  const auto a = g.planar_scene(hub, 3);
  const auto b = g.planar_scene(hub, 4);
  EXPECT_EQ(a.image.size(), cv::Size(640, 480));
  EXPECT_NEAR(a.truth.visible_fraction, 1, 0.02);
  EXPECT_LT(a.truth.tilt_deg, 0.5);
  EXPECT_NEAR(a.truth.scale, 1, 1e-3);
  EXPECT_LT((a.truth.centre_px - Eigen::Vector2d(320, 240)).norm(), 80);
  EXPECT_GT((a.truth.centre_px - b.truth.centre_px).norm(), 0.1);
}

TEST(TrainPattern, PutsTheOriginOnTheFaceCentre) {
  auto& g = generator();
  const auto p = g.train_pattern(hub);
  EXPECT_EQ(p.symmetry, 5);
  EXPECT_TRUE(p.roi.contains(cv::Point(p.origin_px)));
  EXPECT_NEAR(p.model.origin.x, p.origin_px.x - static_cast<float>(p.roi.x), 1e-3);
  EXPECT_NEAR(p.model.origin.y, p.origin_px.y - static_cast<float>(p.roi.y), 1e-3);
  // The flange's 130 mm at the overview's ~1.2 px/mm: the region holds it and little more.
  EXPECT_NEAR(p.roi.width, 130e-3 * g.camera().fx / 1.388, 12);
  EXPECT_NEAR(p.roi.height, 130e-3 * g.camera().fy / 1.388, 12);
  EXPECT_FALSE(p.model.levels.empty());
  // The taught image puts the face centre on the optical axis, near the principal point.
  EXPECT_NEAR(p.origin_px.x, g.camera().cx, 1);
  EXPECT_NEAR(p.origin_px.y, g.camera().cy, 1);
}

TEST(TrainPattern, ATiltedViewIsForeshortenedAcrossItsAxis) {
  auto& g = generator();
  const auto flat = g.train_pattern(hub);
  // Turned 24 deg about the part's x axis, which the teach image shows along its rows.
  const auto tilted = g.train_pattern(hub, {}, {24, 0});
  ASSERT_LT(std::abs(flat.x_axis_angle_deg), 2);
  EXPECT_NEAR(tilted.x_axis_angle_deg, flat.x_axis_angle_deg, 2);
  EXPECT_NEAR(tilted.roi.width, flat.roi.width, 4);
  EXPECT_NEAR(tilted.roi.height, flat.roi.height * std::cos(24 * M_PI / 180), 4);
  EXPECT_TRUE(tilted.roi.contains(cv::Point(tilted.origin_px)));
  EXPECT_THROW(g.train_pattern(hub, {}, {90, 0}), std::invalid_argument);
  EXPECT_THROW(g.train_pattern(hub, {}, {-1, 0}), std::invalid_argument);
}

}  // namespace
}  // namespace binpick::scenes
