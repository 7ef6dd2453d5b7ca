// The fine search and the reference registration on rendered stereo pairs of the reference
// cell (wheel hubs, f ≈ 1622 px, B = 100 mm, 0.5 m; see rendered_cell.hpp for the rigs).
// Truth is used only to place parts, to simulate the detector's rough hint and to score.
// POSE_TRUE_RIG=1 in the environment measures with the true rig instead of the calibrated one:
// the pipeline's own error, without the calibration's (the bounds hold for both).
#include "binpick/pose/part_pose.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <numbers>

#include "binpick/pose/face_rim.hpp"
#include "binpick/vision/stereo_surface.hpp"
#include "rendered_cell.hpp"

namespace binpick::pose {
namespace {

using test_cell::Cell;
using test_cell::kDeg;
using test_cell::on_floor;
using test_cell::Placed;
using test_cell::rotation_error_deg;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const auto n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

class PartPoseTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cell_ = new Cell(std::getenv("POSE_TRUE_RIG") == nullptr);
    // The reference part, alone on the floor, 17° turned; the rough position is the
    // segmentation's, a few millimetres off.
    reference_truth_ = on_floor(*cell_, 0.02, -0.01, 17);
    const Eigen::Vector3d rough = reference_truth_ * Eigen::Vector3d(0.003, -0.004, 0);
    const auto flange = cell_->flange_above(rough);
    const auto view = cell_->render(flange, {{&cell_->hub(), reference_truth_}}, 1);
    fine_ = new FineRegistration(register_fine_view(view, cell_->calibrated(), cell_->hub(),
                                                    cell_->cell().bin.pose, rough, "fine_0.yml"));
    tilted_ = new std::vector<TrainedModel>(tilted_fine_models(*fine_, view.left, 18, {0, 12, 24}));
  }
  static void TearDownTestSuite() {
    delete tilted_;
    delete fine_;
    delete cell_;
  }

  static cell::PartRegistration registration() {
    cell::PartRegistration r;
    r.part = "wheel_hub";
    r.fine_models = {fine_->registered};
    for (const auto& t : *tilted_) r.fine_models.push_back(t.registered);
    r.reference_pose = fine_->reference_pose;
    r.reference_flange = fine_->reference_flange;
    return r;
  }

  static Cell* cell_;
  static Eigen::Isometry3d reference_truth_;
  static FineRegistration* fine_;
  static std::vector<TrainedModel>* tilted_;

  static std::vector<vision::ShapeModel> models() {
    std::vector<vision::ShapeModel> m = {fine_->model};
    for (const auto& t : *tilted_) m.push_back(t.model);
    return m;
  }
};

Cell* PartPoseTest::cell_ = nullptr;
Eigen::Isometry3d PartPoseTest::reference_truth_ = Eigen::Isometry3d::Identity();
FineRegistration* PartPoseTest::fine_ = nullptr;
std::vector<TrainedModel>* PartPoseTest::tilted_ = nullptr;

TEST(FeatureSymmetry, FollowsTheFeatures) {
  const auto hub = sim::load_part(config::default_config_path("parts/wheel_hub.yaml"));
  const auto rod = sim::load_part(config::default_config_path("parts/connecting_rod.yaml"));
  EXPECT_EQ(feature_symmetry(hub), 5);
  EXPECT_EQ(feature_symmetry(rod), 1);
  auto bore_only = hub;
  bore_only.features.resize(1);
  EXPECT_EQ(feature_symmetry(bore_only), 0);
}

// Whether every point of `radius` about the rig's centre at `distance` lies `margin_px`
// inside both images.
bool whole_in_both(const geometry::StereoRig& rig, double radius, double distance,
                   double margin_px) {
  for (int i = 0; i < 360; ++i) {
    const Eigen::Vector3d p =
        rig.right_in_left.translation() / 2 +
        Eigen::Vector3d(radius * std::cos(i * kDeg), radius * std::sin(i * kDeg), distance);
    for (const auto& [camera, q] :
         {std::pair{&rig.left, p}, {&rig.right, rig.right_in_left.inverse() * p}}) {
      const Eigen::Vector2d px = geometry::project(*camera, q);
      if (px.x() < margin_px || px.y() < margin_px || px.x() > camera->width - 1 - margin_px ||
          px.y() > camera->height - 1 - margin_px) {
        return false;
      }
    }
  }
  return true;
}

// A brake disc's bore and holes fit either face; its hat's rim does not. Upright, the image
// steps along the rim where the hat meets the friction ring; upside down, the same circle (the
// top-face pose its features give) lies on the plain underside.
TEST(FaceRim, TheDiscsHatRimShowsOnlyWhenItLiesUpright) {
  Cell cell;
  const auto disc =
      sim::make_part_model(sim::load_part(config::default_config_path("parts/brake_disc.yaml")));
  const auto hat = sim::face_rim(disc.part, sim::Face::top);
  const auto underside = sim::face_rim(disc.part, sim::Face::bottom);
  ASSERT_TRUE(hat && underside);
  EXPECT_NEAR(hat->radius, 0.080, 1e-9);
  EXPECT_NEAR(hat->centre.z(), 0.067, 1e-9);
  EXPECT_NEAR(underside->radius, 0.140, 1e-9);
  EXPECT_NEAR(underside->centre.z(), 0, 1e-9);
  EXPECT_FALSE(sim::face_rim(
      sim::load_part(config::default_config_path("parts/connecting_rod.yaml")), sim::Face::top));

  std::uint64_t seed = 70;
  for (const auto& [x, y, turn_deg] :
       {std::array{0.0, 0.0, 0.0}, {0.04, -0.03, 40.0}, {-0.05, 0.02, 75.0}}) {
    const Eigen::Isometry3d upright = on_floor(cell, x, y, turn_deg);
    const Eigen::Isometry3d flipped =
        cell.cell().bin.pose * Eigen::Translation3d(x, y, 0.067) *
        Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()) *
        Eigen::AngleAxisd(turn_deg * kDeg, Eigen::Vector3d::UnitZ());
    const Eigen::Isometry3d flange =
        cell.flange_above(cell.cell().bin.pose * Eigen::Vector3d(x, y, 0.067), 0.62);
    const Eigen::Isometry3d base_in_left = (flange * cell.calibrated().left_in_flange).inverse();
    for (const auto& truth : {upright, flipped}) {
      const auto view = cell.render(flange, {{&disc, truth}}, ++seed);
      const auto share =
          rim_edge_share(view.left, cell.calibrated().left, base_in_left * upright, *hat);
      ASSERT_TRUE(share);
      std::cout << (truth.linear()(2, 2) > 0 ? "upright" : "upside down") << " at " << x << ", "
                << y << ": the hat's rim steps along " << *share * 100 << " % of it\n";
      if (truth.linear()(2, 2) > 0) {
        EXPECT_GT(*share, 0.45);  // the hat and the ring look alike in places
      } else {
        EXPECT_LT(*share, 0.1);
      }
    }
  }

  const auto view = cell.render(cell.flange_above(cell.cell().bin.pose.translation()), {}, 1);
  const Eigen::Isometry3d far_aside = Eigen::Isometry3d(Eigen::Translation3d(2, 0, 0.5));
  EXPECT_FALSE(rim_edge_share(view.left, cell.calibrated().left, far_aside, *hat));
  EXPECT_THROW(rim_edge_share(cv::Mat(), cell.calibrated().left, far_aside, *hat),
               std::invalid_argument);
  EXPECT_THROW(rim_edge_share(view.left, cell.calibrated().left, far_aside, sim::Rim{}),
               std::invalid_argument);
}

TEST(FineViewDistance, IsTheNearestThatSeesEveryFeatureInBothImages) {
  const auto cell = cell::load_cell_config(config::default_config_path("cell.yaml"));
  const auto& rig = cell.nominal_rig;
  const double least = cell.poses.fine_distance;
  for (const char* name : {"wheel_hub", "brake_disc", "connecting_rod"}) {
    const auto part =
        sim::load_part(config::default_config_path(std::string("parts/") + name + ".yaml"));
    const double radius = sim::taught_face_radius(part);
    const double d = fine_view_distance(part, rig, least, 20);
    std::cout << name << ": features " << radius * 1e3
              << " mm about the face's centre, fine views from " << d * 1e3 << " mm\n";
    EXPECT_GE(d, least) << name;
    EXPECT_TRUE(whole_in_both(rig, radius, d, 20)) << name;
    EXPECT_FALSE(whole_in_both(rig, radius, d - 0.005, 20)) << name << ": not the nearest";
  }
  // At 0.5 m the images share less than a hub's hole circle.
  const auto hub = sim::load_part(config::default_config_path("parts/wheel_hub.yaml"));
  EXPECT_GT(fine_view_distance(hub, rig, least), least);
  // A small part is seen from the cell file's distance.
  auto small = hub;
  for (auto& f : small.features) f.position.head<2>() *= 0.3;
  EXPECT_DOUBLE_EQ(fine_view_distance(small, rig, least), least);
  EXPECT_THROW(fine_view_distance(hub, rig, least, 400), vision::VisionError);
}

TEST_F(PartPoseTest, RegistersTheReferencePartWithoutTruth) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  const double position_mm =
      (fine_->reference_pose.translation() - reference_truth_.translation()).norm() * 1e3;
  const double rotation_deg = rotation_error_deg(reference_truth_, fine_->reference_pose, 5);
  std::cout
      << "reference pose error: " << position_mm << " mm ("
      << ((fine_->reference_pose.translation() - reference_truth_.translation()) * 1e3).transpose()
      << "), " << rotation_deg << " deg; " << fine_->object.features_used.size()
      << " features, model " << fine_->model.levels.front().points.size() << " points, distance "
      << fine_->registered.distance << " m\n";
  EXPECT_LT(position_mm, 1.0);  // nearly all depth, from the calibration's error
  EXPECT_LT(rotation_deg, 0.1);
  EXPECT_GE(fine_->registered.features.size(), 4U);
  EXPECT_NEAR(fine_->registered.distance, 0.5, 0.01);
  for (const auto& f : fine_->registered.features) EXPECT_GT(f.radius_px, 15) << f.id;
}

TEST_F(PartPoseTest, FineSearchMeetsTheAccuracyTargets) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  PartPoseEstimator estimator(cell_->hub(), registration(), models());
  struct Case {
    double x, y, turn_deg, tilt_deg, tilt_axis_deg;
  };
  // Flat and tilted parts anywhere on the floor, neighbours around each. Tilts of 12° and
  // more are not in the set: there the first pass finds too few holes (see the report).
  const std::vector<Case> cases = {{-0.10, 0.05, 5, 0, 0},
                                   {0.12, -0.08, 133, 0, 0},
                                   {0.0, 0.1, 250, 8, 30},
                                   {0.08, 0.06, 300, 5, 200},
                                   {-0.12, -0.1, 199, 10, 300}};
  std::vector<double> position_mm, rotation_deg, offset_mm;
  std::uint64_t seed = 10;
  for (const auto& c : cases) {
    const Eigen::Vector3d tilt_axis(std::cos(c.tilt_axis_deg * kDeg),
                                    std::sin(c.tilt_axis_deg * kDeg), 0);
    // Tilted parts rest on something under their low rim.
    const double lift = 0.065 * std::sin(c.tilt_deg * kDeg) + 0.002;
    const Eigen::Isometry3d truth = cell_->cell().bin.pose * Eigen::Translation3d(c.x, c.y, lift) *
                                    Eigen::AngleAxisd(c.tilt_deg * kDeg, tilt_axis) *
                                    Eigen::AngleAxisd(c.turn_deg * kDeg, Eigen::Vector3d::UnitZ());
    const std::vector<Placed> parts = {
        {&cell_->hub(), truth},
        {&cell_->hub(), on_floor(*cell_, c.x + 0.14, c.y + 0.03, 40)},
        {&cell_->hub(), on_floor(*cell_, c.x - 0.05, c.y - 0.135, 10)}};
    // The detector's hint: a back-projection at the floor, centimetres off for a raised part.
    const Eigen::Vector3d hint = truth.translation() + Eigen::Vector3d(0.006, -0.004, -lift);
    const auto view = cell_->render(cell_->flange_above(hint), parts, ++seed);
    const auto result = estimator.estimate(view, cell_->calibrated(), {hint, std::nullopt});
    ASSERT_TRUE(result.ok) << "tilt " << c.tilt_deg << " at " << c.x << ", " << c.y << ": "
                           << result.reason;
    position_mm.push_back((result.object.in_base.translation() - truth.translation()).norm() * 1e3);
    rotation_deg.push_back(rotation_error_deg(truth, result.object.in_base, 5));
    // What the grasp uses: the offset from the reference applied to the true reference.
    const Eigen::Isometry3d moved =
        result.object.in_base * fine_->reference_pose.inverse() * reference_truth_;
    offset_mm.push_back((moved.translation() - truth.translation()).norm() * 1e3);
    const Eigen::Vector3d error = (result.object.in_base.translation() - truth.translation()) * 1e3;
    std::cout << "tilt " << c.tilt_deg << ": " << position_mm.back() << " mm (" << error.transpose()
              << "), offset-moved " << offset_mm.back() << " mm, " << rotation_deg.back()
              << " deg, " << result.object.features_used.size() << " features, " << result.stage_ms
              << " ms, left score " << result.left_match.score << "\n";
    for (const auto& f : result.features) {
      if (f.used) {
        EXPECT_LT(f.reprojection_residual_px, 1.0) << f.id;
      }
    }
  }
  std::cout << "median " << median(position_mm) << " mm (max "
            << *std::max_element(position_mm.begin(), position_mm.end()) << "), "
            << median(rotation_deg) << " deg (max "
            << *std::max_element(rotation_deg.begin(), rotation_deg.end())
            << "); the reference's truth moved by the 6-DOF offset: median " << median(offset_mm)
            << " mm\n";
  // In the base frame the calibration's errors count (0.6-0.9 mm, nearly all depth, with the
  // calibration error of rendered_cell.hpp; 0.2-0.45 mm with the true rig); moved by the
  // offset from the reference, which shares them, 0.1-0.3 mm remain.
  EXPECT_LT(median(position_mm), 1.0);
  EXPECT_LT(*std::max_element(position_mm.begin(), position_mm.end()), 1.5);
  EXPECT_LT(median(offset_mm), 0.4);
  EXPECT_LT(median(rotation_deg), 0.15);
  EXPECT_LT(*std::max_element(rotation_deg.begin(), rotation_deg.end()), 0.3);
}

// The camera 25-35 mm aside along the image's y (issue 7's translation runs): the right image
// cuts off the holes the left one still has, the first pass finds fewer than 3 features in
// both, and the left image alone (PnP from the match's pose) predicts them; a near-planar set
// also fits mirrored, which predicted nothing where the features are.
TEST_F(PartPoseTest, PartNearTheViewsBorderIsMeasuredFromTheLeftImage) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  PartPoseEstimator estimator(cell_->hub(), registration(), models());
  const Eigen::Vector3d hint = reference_truth_.translation();
  std::uint64_t seed = 40;
  for (const double aside : {-0.035, -0.03, -0.025}) {
    const auto flange = cell_->flange_above(hint + Eigen::Vector3d(0, aside, 0));
    const auto view = cell_->render(flange, {{&cell_->hub(), reference_truth_}}, ++seed);
    const auto result = estimator.estimate(view, cell_->calibrated(), {hint, std::nullopt});
    ASSERT_TRUE(result.ok) << "camera " << aside * 1e3 << " mm aside: " << result.reason;
    EXPECT_LT((result.object.in_base.translation() - reference_truth_.translation()).norm(), 1.5e-3)
        << aside;
    EXPECT_LT(rotation_error_deg(reference_truth_, result.object.in_base, 5), 0.3) << aside;
  }
}

// The fine frame's surface (what the planner keeps the gripper out of) against the renderer's
// exact depth: a hub on the floor and one lying 80 mm higher across the view's edge, as a
// neighbour the overview missed would. A point well nearer than the depth is a false obstacle
// (a refused grasp); one farther, a gap. Block matching blurs depth edges over a few pixels,
// and the textureless floor is often out of range, so the bounds are on what matters.
TEST_F(PartPoseTest, SurfaceOfTheFineFrameLiesOnTheRenderedDepth) {
  const Eigen::Isometry3d below = on_floor(*cell_, 0.0, 0.0, 10);
  const Eigen::Isometry3d above = cell_->cell().bin.pose * Eigen::Translation3d(0.0, 0.075, 0.08);
  const std::vector<Placed> parts = {{&cell_->hub(), below}, {&cell_->hub(), above}};
  const auto flange = cell_->flange_above(below.translation());
  const auto view = cell_->render(flange, parts, 7);
  const cv::Mat depth = cell_->true_left_depth(flange, parts);
  const auto& rig = cell_->calibrated();
  const vision::SurfaceMeasurer measurer(rig);
  const auto points = measurer.measure(view.left, view.right);
  int on_depth = 0, false_obstacle = 0, on_raised_hub = 0;
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector2d px = geometry::project(rig.left, p.cast<double>());
    const int u = static_cast<int>(std::lround(px.x())), v = static_cast<int>(std::lround(px.y()));
    ASSERT_TRUE(u >= 0 && v >= 0 && u < depth.cols && v < depth.rows) << px.transpose();
    const float truth = depth.at<float>(v, u);
    const float error = p.z() - truth;
    on_depth += std::abs(error) < 0.01f;
    false_obstacle += error < -0.01f;
    // The raised hub is 80 mm nearer than the lower one (0.5 m): nearer than 0.44 m.
    on_raised_hub += std::abs(error) < 0.01f && truth > 0 && truth < 0.44f;
  }
  const double false_share =
      static_cast<double>(false_obstacle) / static_cast<double>(points.size());
  std::cout << points.size() << " surface points: " << on_depth << " within 10 mm of the depth ("
            << on_raised_hub << " on the raised hub), " << false_obstacle
            << " more than 10 mm nearer\n";
  EXPECT_GT(on_depth, 120);
  EXPECT_GT(on_raised_hub, 50);
  EXPECT_LT(false_share, 0.08);
  EXPECT_THROW(measurer.measure(view.left, cv::Mat()), std::invalid_argument);
}

// A hub lying on its top face, as about half of a pile does.
Eigen::Isometry3d upside_down(const Cell& c, double x, double y, double turn_deg) {
  return c.cell().bin.pose * Eigen::Translation3d(x, y, 0.047) *
         Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(turn_deg * kDeg, Eigen::Vector3d::UnitZ());
}

// Upside down the hub shows its flange's bottom face, whose holes the top face's fine model
// matches mirrored; the bore in their plane tells the bottom face from the top. Nearer to the
// camera by 35 mm, the flange's holes at the far side are cut off by the 640 x 480 image
// borders more often than an upright part's: a part measured without the bore is no pose, but
// what is reported is never the mirrored pose (z up).
TEST_F(PartPoseTest, UpsideDownHubsAreMeasuredWithTheirZDown) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  PartPoseEstimator estimator(cell_->hub(), registration(), models());
  struct Case {
    double x, y, turn_deg;
  };
  const std::vector<Case> cases = {{-0.08, 0.04, 15},  {0.1, -0.06, 140}, {0.02, 0.09, 260},
                                   {-0.03, -0.05, 50}, {0.06, 0.02, 200}, {0.0, 0.0, 330}};
  const Eigen::Vector3d floor_up = cell_->cell().bin.pose.linear().col(2);
  std::vector<double> position_mm, rotation_deg;
  std::uint64_t seed = 40;
  for (const auto& c : cases) {
    const Eigen::Isometry3d truth = upside_down(*cell_, c.x, c.y, c.turn_deg);
    const std::vector<Placed> parts = {{&cell_->hub(), truth},
                                       {&cell_->hub(), on_floor(*cell_, c.x + 0.14, c.y, 70)}};
    // The detector's hint: back-projected at the floor, 47 mm below the face it sees.
    const Eigen::Vector3d hint = truth.translation() + Eigen::Vector3d(0.006, -0.004, -0.047);
    const auto view = cell_->render(cell_->flange_above(hint), parts, ++seed);
    const auto result = estimator.estimate(view, cell_->calibrated(), {hint, std::nullopt});
    std::string problems;
    for (const auto& f : result.features) {
      problems += "\n  " + f.id + (f.used ? " used " : ": ") + f.problem +
                  (f.used ? std::to_string(f.reprojection_residual_px) + " px" : "");
    }
    if (!result.ok) {
      std::cout << "upside down at " << c.x << ", " << c.y << ": " << result.reason << "\n";
      continue;
    }
    position_mm.push_back((result.object.in_base.translation() - truth.translation()).norm() * 1e3);
    rotation_deg.push_back(rotation_error_deg(truth, result.object.in_base, 5));
    const double z_up = result.object.in_base.linear().col(2).dot(floor_up);
    std::cout << "upside down at " << c.x << ", " << c.y << ": " << position_mm.back() << " mm, "
              << rotation_deg.back() << " deg, part z . floor z " << z_up << ", "
              << result.object.features_used.size() << " features, " << result.stage_ms << " ms\n";
    EXPECT_LT(z_up, -0.99) << problems;
    const auto bore = std::find_if(result.features.begin(), result.features.end(),
                                   [](const FeatureResult& f) { return f.id == "bore_bottom"; });
    ASSERT_NE(bore, result.features.end());
    EXPECT_TRUE(bore->used) << bore->problem;
  }
  ASSERT_GE(position_mm.size(), 5U);
  std::cout << "upside down: " << position_mm.size() << " of " << cases.size()
            << " measured, median " << median(position_mm) << " mm, " << median(rotation_deg)
            << " deg\n";
  // With bore and four or five holes as upright parts; from the bore and two holes alone
  // (the bore 15 mm from the line through them) the tilt is weak: 2 mm, 5 deg measured.
  EXPECT_LT(median(position_mm), 1.0);
  EXPECT_LT(median(rotation_deg), 0.25);
  EXPECT_LT(*std::max_element(position_mm.begin(), position_mm.end()), 2.5);
  EXPECT_LT(*std::max_element(rotation_deg.begin(), rotation_deg.end()), 6.0);
}

// The reference part turned over (binpick-sim's reference-upside-down scene) is registered
// from its bottom face's features alone. That face's model finds the upside-down parts of
// the test above that the top face's model, matched mirrored, misses (the last poses come
// from the same ellipse fits either way: as exact, calibration-limited; in about half the
// time, measured here).
TEST_F(PartPoseTest, TheUpsideDownFaceRegisteredHasItsOwnModel) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  const Eigen::Isometry3d laid = upside_down(*cell_, -0.01, 0.02, 33);
  // The segmentation's point on the floor, a few millimetres off.
  const Eigen::Vector3d rough = laid.translation() + Eigen::Vector3d(0.003, -0.002, -0.047);
  const auto view = cell_->render(cell_->flange_above(rough), {{&cell_->hub(), laid}}, 7);
  RegistrationOptions options;
  options.face = sim::Face::bottom;
  const auto bottom = register_fine_view(view, cell_->calibrated(), cell_->hub(),
                                         cell_->cell().bin.pose, rough, "fine_u.yml", options);
  ASSERT_TRUE(bottom.ok) << bottom.reason;
  const double position_mm =
      (bottom.reference_pose.translation() - laid.translation()).norm() * 1e3;
  const double rotation_deg = rotation_error_deg(laid, bottom.reference_pose, 5);
  std::cout << "upside-down registration: " << position_mm << " mm, " << rotation_deg << " deg, "
            << bottom.registered.features.size() << " features\n";
  // Its pose only places the model's features (the taught grasps are the upright part's):
  // 0.63 mm and 0.29 deg measured, the depth from the calibration as for the upright part.
  EXPECT_LT(position_mm, 1.0);
  EXPECT_LT(rotation_deg, 0.5);
  ASSERT_GE(bottom.registered.features.size(), 4U);
  for (const auto& f : bottom.registered.features) {
    EXPECT_NE(f.id.find("_bottom"), std::string::npos) << f.id;
  }
  EXPECT_EQ(model_face(bottom.registered), sim::Face::bottom);
  EXPECT_EQ(model_face(fine_->registered), sim::Face::top);

  auto r = registration();
  r.fine_models.push_back(bottom.registered);
  auto m = models();
  m.push_back(bottom.model);
  PartPoseEstimator estimator(cell_->hub(), r, m);
  const Eigen::Vector3d floor_up = cell_->cell().bin.pose.linear().col(2);
  std::vector<double> errors_mm, errors_deg;
  std::uint64_t seed = 40;
  for (const auto& [x, y, turn] : std::vector<std::array<double, 3>>{{-0.08, 0.04, 15},
                                                                     {0.1, -0.06, 140},
                                                                     {0.02, 0.09, 260},
                                                                     {-0.03, -0.05, 50},
                                                                     {0.06, 0.02, 200},
                                                                     {0.0, 0.0, 330}}) {
    const Eigen::Isometry3d truth = upside_down(*cell_, x, y, turn);
    const std::vector<Placed> parts = {{&cell_->hub(), truth},
                                       {&cell_->hub(), on_floor(*cell_, x + 0.14, y, 70)}};
    const Eigen::Vector3d hint = truth.translation() + Eigen::Vector3d(0.006, -0.004, -0.047);
    const auto pair = cell_->render(cell_->flange_above(hint), parts, ++seed);
    const auto result = estimator.estimate(pair, cell_->calibrated(),
                                           {.position_in_base = hint, .face = sim::Face::bottom});
    if (!result.ok) {
      std::cout << "upside down at " << x << ", " << y << ": " << result.reason << "\n";
      continue;
    }
    EXPECT_LT(result.object.in_base.linear().col(2).dot(floor_up), -0.99);
    errors_mm.push_back((result.object.in_base.translation() - truth.translation()).norm() * 1e3);
    errors_deg.push_back(rotation_error_deg(truth, result.object.in_base, 5));
    std::cout << "upside down at " << x << ", " << y << " (bottom model): " << errors_mm.back()
              << " mm, " << errors_deg.back() << " deg, " << result.object.features_used.size()
              << " features, " << result.stage_ms << " ms\n";
    // The bore and two holes only (a part at the view's border): its tilt is weak, 5-6 deg
    // measured; with more, as exact as the upright part.
    if (result.object.features_used.size() >= 4) {
      EXPECT_LT(errors_mm.back(), 1.0);
      EXPECT_LT(errors_deg.back(), 0.5);
    }
  }
  EXPECT_EQ(errors_mm.size(), 6U);
  EXPECT_LT(median(errors_mm), 1.0);
}

// The reference part tipped over onto its rim (binpick-sim's reference-tipped scene, as hubs
// lean on a wall in the pile) is measured from its bottom face's features, 49 degrees askew,
// in a view tilted 40 degrees towards where that face leans, known to some degrees: the
// scan turns the way it leans about that.
TEST_F(PartPoseTest, TheTippedOverPartIsMeasuredAlongItsFace) {
  const Eigen::Isometry3d lying = sim::tipped_over(cell_->hub().mesh);
  const Eigen::Isometry3d laid = cell_->cell().bin.pose * Eigen::Translation3d(0.012, -0.02, 0) *
                                 Eigen::AngleAxisd(110 * kDeg, Eigen::Vector3d::UnitZ()) * lying;
  // The segmentation's point on the floor below the outline's middle, a few millimetres off.
  const Eigen::Vector3d rough(laid.translation().x() + 0.004, laid.translation().y() - 0.003,
                              cell_->cell().bin.pose.translation().z());
  const Eigen::Vector3d face_centre =
      laid * sim::taught_face_centre(cell_->hub().part, sim::Face::bottom);
  const Eigen::Vector3d normal = laid.linear() * -Eigen::Vector3d::UnitZ();
  const double azimuth_deg = std::atan2(normal.y(), normal.x()) / kDeg + 9;
  const Eigen::Vector3d towards(std::sin(40 * kDeg) * std::cos(azimuth_deg * kDeg),
                                std::sin(40 * kDeg) * std::sin(azimuth_deg * kDeg),
                                std::cos(40 * kDeg));
  // The rig's centre 0.58 m out along `towards`, the left camera half a baseline beside it.
  const Eigen::Vector3d z = -towards;
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized();
  Eigen::Isometry3d left = Eigen::Isometry3d::Identity();
  left.linear() << x, z.cross(x), z;
  left.translation() = face_centre + 0.58 * towards -
                       x * 0.5 * cell_->calibrated().right_in_left.translation().norm();
  const auto view = cell_->render(left * cell_->calibrated().left_in_flange.inverse(),
                                  {{&cell_->hub(), laid}}, 9);
  RegistrationOptions options;
  options.face = sim::Face::bottom;
  options.lying = lying;
  options.lean_azimuth_deg = azimuth_deg;
  const auto t0 = std::chrono::steady_clock::now();
  const auto tipped = register_fine_view(view, cell_->calibrated(), cell_->hub(),
                                         cell_->cell().bin.pose, rough, "fine_t.yml", options);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(tipped.ok) << tipped.reason;
  const double position_mm =
      (tipped.reference_pose.translation() - laid.translation()).norm() * 1e3;
  const double rotation_deg = rotation_error_deg(laid, tipped.reference_pose, 5);
  std::cout << "tipped registration: " << position_mm << " mm, " << rotation_deg << " deg, "
            << tipped.object.features_used.size() << " features, " << ms << " ms\n";
  EXPECT_LT(position_mm, 1.0);
  EXPECT_LT(rotation_deg, 0.5);
  EXPECT_EQ(model_face(tipped.registered), sim::Face::bottom);
}

// Without the bore both faces show five coplanar holes on a circle: either face fits. The hub's
// rim (its Ø 70 mm hub on the Ø 130 mm flange) still tells them apart; a part without it (here
// the same estimator on a flat flange) is not guessed: the fine search says so (upright or
// upside down) unless the overview's model shows the face the fine model does.
TEST_F(PartPoseTest, FacesNoFeatureTellsApartAreToldByTheRimOrAmbiguousUnlessBothModelsShowOne) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  const auto is_bore = [](const std::string& id) { return id.rfind("bore", 0) == 0; };
  auto part = cell_->hub().part;
  std::erase_if(part.features, [&](const sim::Feature& f) { return is_bore(f.id); });
  auto r = registration();
  for (auto& m : r.fine_models) {
    std::erase_if(m.features, [&](const cell::FeatureInModel& f) { return is_bore(f.id); });
  }
  PartPoseEstimator with_rim(sim::make_part_model(part), r, models());
  std::get<sim::SteppedDisc>(part.shape).steps.resize(1);
  PartPoseEstimator flat(sim::make_part_model(part), r, models());
  const Eigen::Isometry3d poses[] = {on_floor(*cell_, 0.05, 0.02, 30),
                                     upside_down(*cell_, -0.04, -0.03, 100)};
  std::uint64_t seed = 50;
  for (const auto& truth : poses) {
    const Eigen::Vector3d floor = cell_->cell().bin.pose.inverse() * truth.translation();
    const Eigen::Vector3d hint =
        cell_->cell().bin.pose * Eigen::Vector3d(floor.x() + 0.005, floor.y(), 0);
    const auto view = cell_->render(cell_->flange_above(hint), {{&cell_->hub(), truth}}, ++seed);
    const bool upright = truth.linear()(2, 2) > 0;
    const auto told = with_rim.estimate(view, cell_->calibrated(), {hint, std::nullopt});
    ASSERT_TRUE(told.ok) << told.reason;
    EXPECT_LT((told.object.in_base.translation() - truth.translation()).norm(), 1e-3);
    EXPECT_LT(rotation_error_deg(truth, told.object.in_base, 5), 0.5);  // holes only

    const auto result = flat.estimate(view, cell_->calibrated(), {hint, std::nullopt});
    EXPECT_FALSE(result.ok);
    EXPECT_EQ(result.reason.rfind("face ambiguous", 0), 0U) << result.reason;
    // The overview's face decides when the fine model (here one of the top face) shows the
    // same: the upright part is measured; for the one upside down they disagree.
    const auto hinted = flat.estimate(view, cell_->calibrated(),
                                      {.position_in_base = hint,
                                       .angle = std::nullopt,
                                       .face = upright ? sim::Face::top : sim::Face::bottom});
    EXPECT_EQ(hinted.ok, upright) << hinted.reason;
    if (upright) {
      EXPECT_LT((hinted.object.in_base.translation() - truth.translation()).norm(), 1e-3);
      EXPECT_LT(rotation_error_deg(truth, hinted.object.in_base, 5), 0.5);
    } else {
      EXPECT_EQ(hinted.reason.rfind("face ambiguous", 0), 0U) << hinted.reason;
    }
  }
}

TEST_F(PartPoseTest, MoreModelsFromOtherViewsAndTheOverview) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  // Another fine view of the unmoved reference part, 25 mm aside along the image's y.
  const auto flange = Eigen::Translation3d(0, 0.025, 0) * fine_->reference_flange;
  const auto view = cell_->render(flange, {{&cell_->hub(), reference_truth_}}, 21);
  const auto extra = train_fine_model(view, cell_->calibrated(), cell_->hub(),
                                      fine_->reference_pose, "fine_1.yml");
  ASSERT_TRUE(extra.ok) << extra.reason;
  EXPECT_GE(extra.registered.features.size(), 4U);
  EXPECT_EQ(extra.registered.file, "fine_1.yml");
  ASSERT_EQ(tilted_->size(), 3U);
  EXPECT_EQ(tilted_->front().registered.file, "fine_0_tilt0.yml");

  // The overview model, found again in an overview with the part moved and turned: its
  // origin is the image of the taught face's centre.
  const Eigen::Isometry3d overview_left = cell::overview_camera_pose(cell_->cell());
  const Eigen::Isometry3d overview_flange =
      overview_left * cell_->calibrated().left_in_flange.inverse();
  const auto overview = cell_->render(overview_flange, {{&cell_->hub(), reference_truth_}}, 22);
  const auto model = register_overview_model(overview.left, cell_->calibrated(), overview_flange,
                                             cell_->hub(), fine_->reference_pose, "overview.yml");
  ASSERT_TRUE(model.ok) << model.reason;
  EXPECT_TRUE(model.registered.features.empty());
  EXPECT_NEAR(model.registered.distance, 1.4, 0.01);
  const Eigen::Isometry3d moved = on_floor(*cell_, -0.12, 0.08, 50);
  const auto scene = cell_->render(overview_flange, {{&cell_->hub(), moved}}, 23);
  const auto matches = vision::find_shape_models(scene.left, {model.model});
  ASSERT_FALSE(matches.empty());
  const Eigen::Isometry3d left_in_base = overview_flange * cell_->calibrated().left_in_flange;
  const Eigen::Vector2d expected = geometry::project(
      cell_->calibrated().left, left_in_base.inverse() * (moved * Eigen::Vector3d(0, 0, 0.012)));
  EXPECT_LT((Eigen::Vector2d(matches[0].x_px, matches[0].y_px) - expected).norm(), 1.0);
}

TEST_F(PartPoseTest, AbsentPartIsAFailureWithItsReason) {
  ASSERT_TRUE(fine_->ok) << fine_->reason;
  PartPoseEstimator estimator(cell_->hub(), registration(), models());
  const Eigen::Vector3d hint = cell_->cell().bin.pose * Eigen::Vector3d(0.05, 0.05, 0);
  // Only a neighbour, well outside the search region around the hint.
  const auto view = cell_->render(cell_->flange_above(hint),
                                  {{&cell_->hub(), on_floor(*cell_, 0.05 + 0.16, 0.05, 0)}}, 3);
  const auto result = estimator.estimate(view, cell_->calibrated(), {hint, std::nullopt});
  EXPECT_FALSE(result.ok);
  EXPECT_EQ(result.reason, "part not found in left image");

  auto bad = view;
  bad.right = cv::Mat(100, 100, CV_8UC1, cv::Scalar(0));
  const auto rejected = estimator.estimate(bad, cell_->calibrated(), {hint, std::nullopt});
  EXPECT_FALSE(rejected.ok);
  EXPECT_EQ(rejected.reason.rfind("right image: ", 0), 0U) << rejected.reason;
}

TEST_F(PartPoseTest, RegistrationWithoutThePartFails) {
  const Eigen::Vector3d rough = cell_->cell().bin.pose * Eigen::Vector3d(0, 0, 0);
  const auto view = cell_->render(cell_->flange_above(rough), {}, 5);
  const auto fine = register_fine_view(view, cell_->calibrated(), cell_->hub(),
                                       cell_->cell().bin.pose, rough, "fine_0.yml");
  EXPECT_FALSE(fine.ok);
  EXPECT_NE(fine.reason.find("no turn of the part"), std::string::npos) << fine.reason;
  // What the hypothesis that found most saw of each feature, for the user to read.
  EXPECT_NE(fine.reason.find("0 features found in both images"), std::string::npos) << fine.reason;
  ASSERT_EQ(fine.features.size(), cell_->hub().part.features.size());
  for (const auto& f : fine.features) EXPECT_FALSE(f.problem.empty()) << f.id;
}

}  // namespace
}  // namespace binpick::pose
