// The object frame against known truth on the reference cell: the wheel hub at the fine-search
// distance, its features projected through the nominal rig (distortion included) with 0.1 px
// noise; the paper's 3-feature frame, the least-squares fit and the stereo refinement
// measured side by side; validation by feature distances; the paper's eq. 12-13 evaluation.
#include "binpick/vision/object_frame.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "binpick/geometry/pose.hpp"
#include "reference_cell.hpp"

namespace binpick::vision {
namespace {

using testing::Errors;
using testing::PixelNoise;
using testing::reference_cell;

const geometry::StereoRig& rig() { return reference_cell().nominal_rig; }

// The left camera looking straight down (camera z = -base z) over the bin's centre.
Eigen::Isometry3d camera_in_base() {
  Eigen::Isometry3d c = Eigen::Isometry3d::Identity();
  c.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  c.translation() = reference_cell().bin.pose.translation() +
                    Eigen::Vector3d(0, 0, reference_cell().poses.fine_distance);
  return c;
}

Eigen::Isometry3d flange_in_base() { return camera_in_base() * rig().left_in_flange.inverse(); }

// The registered reference part: flat on the bin floor under the camera.
Eigen::Isometry3d reference_in_base() {
  Eigen::Isometry3d r = Eigen::Isometry3d::Identity();
  r.translation() = reference_cell().bin.pose.translation() + Eigen::Vector3d(0.05, 0, 0);
  return r;
}

bool visible(const geometry::CameraModel& c, const Eigen::Vector2d& p) {
  const double margin = 5;
  return p.x() > margin && p.y() > margin && p.x() < c.width - 1 - margin &&
         p.y() < c.height - 1 - margin;
}

struct Scene {
  Eigen::Isometry3d part_in_camera;
  std::vector<PartFeature> features;  // the ones both cameras see
  std::vector<FeatureObservation> observations;
};

FeatureObservation observe(const std::string& id, const Eigen::Vector3d& in_camera,
                           PixelNoise& noise) {
  return {id, geometry::project(rig().left, in_camera) + noise(),
          geometry::project(rig().right, rig().right_in_left.inverse() * in_camera) + noise()};
}

// A hub in a random pose at the fine-search distance, tilted up to 25°, centred between the
// cameras (where the fine search puts a candidate), with the first `count` features both
// cameras see. At 500 mm the common field of view is ~100 mm wide, so the 100 mm hole
// circle does not always fit: such poses are drawn again.
Scene random_scene(std::mt19937_64& engine, PixelNoise& noise, std::size_t count) {
  static const std::vector<PartFeature> hub = testing::wheel_hub_features();
  std::uniform_real_distribution<double> unit(-1, 1), angle(-M_PI, M_PI);
  for (int attempt = 0; attempt < 1000; ++attempt) {
    const Eigen::Vector3d axis = Eigen::Vector3d(unit(engine), unit(engine), 0).normalized();
    const double tilt = 25 * M_PI / 180 * std::abs(unit(engine));
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = camera_in_base().linear().transpose() *
                    Eigen::AngleAxisd(tilt, axis).toRotationMatrix() *
                    Eigen::AngleAxisd(angle(engine), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    pose.translation() =
        Eigen::Vector3d(0.05 + 0.01 * unit(engine), 0.02 * unit(engine),
                        reference_cell().poses.fine_distance + 0.01 * unit(engine));
    Scene s{pose, {}, {}};
    for (const PartFeature& f : hub) {
      const Eigen::Vector3d p = pose * f.position;
      if (s.features.size() < count && visible(rig().left, geometry::project(rig().left, p)) &&
          visible(rig().right, geometry::project(rig().right, rig().right_in_left.inverse() * p))) {
        s.features.push_back(f);
        s.observations.push_back(observe(f.id, p, noise));
      }
    }
    if (s.features.size() == count) return s;
  }
  ADD_FAILURE() << "no pose with " << count << " visible features in 1000 draws";
  return {};
}

ObjectPose estimate(const Scene& s, FrameMethod method) {
  return estimate_object_pose(s.features, s.observations, rig(), flange_in_base(),
                              reference_in_base(), {.method = method});
}

TEST(ThreeFeatureFrame, FollowsThePaper) {
  const Eigen::Vector3d f1(1, 2, 3), f2(1.2, 2, 3), f3(1.05, 2.1, 3.02);
  const Eigen::Isometry3d frame = three_feature_frame(f1, f2, f3);
  EXPECT_LT((frame.translation() - f1).norm(), 1e-12);
  EXPECT_LT((frame.linear().col(0) - Eigen::Vector3d::UnitX()).norm(), 1e-12);  // along F1F2
  EXPECT_NEAR(frame.linear().col(2).dot(f3 - f1), 0, 1e-12);  // F3 in the X-Y plane
  EXPECT_GT(frame.linear().col(1).dot(f3 - f1), 0);           // on the +Y side
  EXPECT_NEAR(frame.linear().determinant(), 1, 1e-12);
  try {
    three_feature_frame(f1, f2, f1 + 3 * (f2 - f1));
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("collinear"), std::string::npos) << e.what();
  }
}

TEST(FitModelPose, RecoversARigidTransformAndRefusesDegenerateInput) {
  const Eigen::Isometry3d truth = geometry::pose_from_xyz_rpy({0.1, -0.2, 0.5}, {0.3, -0.2, 1.2});
  std::vector<Eigen::Vector3d> model, measured;
  for (const auto& f : testing::wheel_hub_features()) {
    model.push_back(f.position);
    measured.push_back(truth * f.position);
  }
  const Eigen::Isometry3d fit = fit_model_pose(model, measured);
  EXPECT_LT((fit.matrix() - truth.matrix()).norm(), 1e-12);
  EXPECT_THROW(fit_model_pose({model[0], model[1]}, {measured[0], measured[1]}), VisionError);
  EXPECT_THROW(fit_model_pose(model, {measured[0]}), VisionError);
  const Eigen::Vector3d a(0, 0, 0), b(0.1, 0, 0);
  EXPECT_THROW(fit_model_pose({a, b, 2 * b}, {a, b, 2 * b}), VisionError);
}

TEST(SixDofOffset, IsEquation11InTheRpyConvention) {
  const Eigen::Isometry3d reference = geometry::pose_from_xyz_rpy({0.7, 0.1, 0.02}, {0, 0, 0.4});
  const Eigen::Vector3d t(0.012, -0.034, 0.005), rpy(0.05, -0.1, 0.7);
  const SixDofOffset offset =
      six_dof_offset(reference, reference * geometry::pose_from_xyz_rpy(t, rpy));
  EXPECT_LT((offset.translation - t).norm(), 1e-12);
  EXPECT_LT((offset.rpy - rpy).norm(), 1e-12);
}

// The bound: stereo-refined 5-feature pose mean <= 0.1 mm and <= 0.12° at the
// fine-search distance with 0.1 px noise; the paper's 3-feature frame is measured alongside
// and must be worse. Measured here: refined mean 0.063 mm / 0.040°, max 0.27 mm / 0.10°.
TEST(ObjectFrame, FiveFeaturesWithNoiseAgainstTruth) {
  std::mt19937_64 engine(11);
  PixelNoise noise(0.1, 13);
  Errors paper, least_squares, refined;
  double offset_sum_mm = 0;
  double seconds = 0;
  const int trials = 300;
  for (int i = 0; i < trials; ++i) {
    const Scene s = random_scene(engine, noise, 5);
    ASSERT_EQ(s.features.size(), 5u);
    const Eigen::Isometry3d truth_in_base =
        flange_in_base() * rig().left_in_flange * s.part_in_camera;
    paper.add(estimate(s, FrameMethod::paper_three_features).in_camera, s.part_in_camera);
    least_squares.add(estimate(s, FrameMethod::least_squares).in_camera, s.part_in_camera);
    const auto start = std::chrono::steady_clock::now();
    const ObjectPose r = estimate(s, FrameMethod::stereo_refined);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_EQ(r.status, PoseStatus::ok) << r.reason;
    ASSERT_EQ(r.features_used.size(), 5u);
    EXPECT_TRUE(r.dropped.empty());
    refined.add(r.in_camera, s.part_in_camera);
    EXPECT_LT(r.rms_reprojection_px, 0.3);
    EXPECT_LT(r.max_distance_error, 1e-3);
    // The offset recomposes the pose (eq. 11), and is as good as the pose.
    const Eigen::Isometry3d recomposed =
        reference_in_base() * geometry::pose_from_xyz_rpy(r.offset.translation, r.offset.rpy);
    EXPECT_LT((recomposed.matrix() - r.in_base.matrix()).norm(), 1e-9);
    const SixDofOffset truth = six_dof_offset(reference_in_base(), truth_in_base);
    offset_sum_mm += (r.offset.translation - truth.translation).norm() * 1e3;
  }
  std::printf("wheel hub, 5 features, 0.1 px, %d poses at %.0f mm:\n", trials,
              reference_cell().poses.fine_distance * 1e3);
  paper.print("paper 3-feature frame");
  least_squares.print("least squares (Umeyama)");
  refined.print("stereo refined");
  std::printf("  6-DOF offset translation mean error %.3f mm; stereo-refined estimate %.2f ms\n",
              offset_sum_mm / trials, seconds / trials * 1e3);
  EXPECT_LE(refined.mean_mm(), 0.1);
  EXPECT_LE(refined.mean_deg(), 0.12);
  EXPECT_LE(refined.max_mm, 0.35);
  EXPECT_LE(refined.max_deg, 0.2);
  EXPECT_LT(refined.mean_mm(), paper.mean_mm());
  EXPECT_LT(refined.mean_deg(), paper.mean_deg());
  EXPECT_LE(refined.mean_deg(), least_squares.mean_deg());
  EXPECT_LT(offset_sum_mm / trials, 0.15);
}

// The paper's evaluation (§7.1): the robot moves the camera, the part stays; the motion the
// camera sees (eq. 13) against the robot's (eq. 12).
TEST(ObjectFrame, RobotMotionSeenByTheCameraMatchesTheRobotsEquations12And13) {
  std::mt19937_64 engine(17);
  PixelNoise noise(0.1, 19);
  std::uniform_real_distribution<double> unit(-1, 1);
  const std::vector<PartFeature> hub = testing::wheel_hub_features();
  const Eigen::Isometry3d part_in_base =
      flange_in_base() * rig().left_in_flange *
      geometry::pose_from_xyz_rpy({0.05, 0, reference_cell().poses.fine_distance}, {M_PI, 0, 0.3});
  const auto seen_from = [&](const Eigen::Isometry3d& flange) {
    const Eigen::Isometry3d in_camera = (flange * rig().left_in_flange).inverse() * part_in_base;
    std::vector<FeatureObservation> obs;
    std::vector<PartFeature> used;
    for (const auto& f : hub) {
      const Eigen::Vector3d p = in_camera * f.position;
      if (visible(rig().left, geometry::project(rig().left, p)) &&
          visible(rig().right, geometry::project(rig().right, rig().right_in_left.inverse() * p))) {
        obs.push_back(observe(f.id, p, noise));
        used.push_back(f);
      }
    }
    const ObjectPose r = estimate_object_pose(used, obs, rig(), flange, reference_in_base());
    EXPECT_EQ(r.status, PoseStatus::ok) << r.reason;
    return Eigen::Isometry3d(rig().left_in_flange * r.in_camera);  // E H O
  };
  const Eigen::Isometry3d reference_flange = flange_in_base();
  const Eigen::Isometry3d object_in_reference = seen_from(reference_flange);
  Errors errors;
  for (int i = 0; i < 100; ++i) {
    const Eigen::Isometry3d move =
        geometry::pose_from_xyz_rpy({0.01 * unit(engine), 0.01 * unit(engine), 0.01 * unit(engine)},
                                    {0.05 * unit(engine), 0.05 * unit(engine), 0.2 * unit(engine)});
    const Eigen::Isometry3d flange = reference_flange * move;
    const Eigen::Isometry3d ground = reference_flange.inverse() * flange;  // eq. 12
    errors.add(estimated_flange_motion(object_in_reference, seen_from(flange)), ground);
  }
  errors.print("eq. 13 vs eq. 12");
  // The motion's translation carries the pose's rotation error times the ~0.5 m lever arm
  // from the flange to the part (0.05° x 0.5 m ~ 0.45 mm): the paper's Table 1 shows the same
  // (0.4-0.5 mm mean with 0.04-0.3° rotation errors).
  EXPECT_LT(errors.mean_mm(), 0.7);
  EXPECT_LT(errors.max_mm, 2.0);
  EXPECT_LT(errors.mean_deg(), 0.1);
}

// Paper Fig. 22: a neighbour part lying on this one shows its own hole where this part's
// hole_1 would be found; the distances reject it and the other four make the pose.
TEST(ObjectFrame, FeatureSwappedInFromANeighbourIsRejected) {
  std::mt19937_64 engine(23);
  PixelNoise noise(0.1, 29);
  Errors errors;
  for (int i = 0; i < 50; ++i) {
    Scene s = random_scene(engine, noise, 5);
    const std::size_t swapped = 2;
    const Eigen::Isometry3d neighbour =
        s.part_in_camera * geometry::pose_from_xyz_rpy({0.02, 0.015, 0.012}, {0.1, 0, 0.5});
    s.observations[swapped] =
        observe(s.features[swapped].id, neighbour * s.features[swapped].position, noise);
    const ObjectPose r = estimate(s, FrameMethod::stereo_refined);
    ASSERT_EQ(r.status, PoseStatus::ok) << r.reason;
    ASSERT_EQ(r.features_used.size(), 4u);
    ASSERT_EQ(r.dropped.size(), 1u);
    EXPECT_EQ(r.dropped[0].id, s.features[swapped].id);
    EXPECT_NE(r.dropped[0].reason.find("from the part model"), std::string::npos)
        << r.dropped[0].reason;
    errors.add(r.in_camera, s.part_in_camera);
    if (i == 0)
      std::printf("  dropped %s: %s\n", r.dropped[0].id.c_str(), r.dropped[0].reason.c_str());
  }
  errors.print("4 of 5 after rejection");
  EXPECT_LT(errors.mean_mm(), 0.15);
  EXPECT_LT(errors.mean_deg(), 0.2);
}

// A rim fitted 3 px off in both images (partly hidden by its hole's wall) moves its point
// by about a millimetre: the distances still agree, but at the pose it misses its images by
// more than the others. Where the pose can absorb the shift (spreading it over every
// feature), nothing stands out and all are kept.
TEST(ObjectFrame, FeatureMeasuredPixelsOffIsLeftOut) {
  std::mt19937_64 engine(41);
  PixelNoise noise(0.1, 43);
  Errors kept, left_out;
  int dropped = 0;
  for (int i = 0; i < 50; ++i) {
    Scene s = random_scene(engine, noise, 5);
    const Eigen::Vector2d off(3 * std::cos(0.7 * i), 3 * std::sin(0.7 * i));
    s.observations[1].left_px += off;
    s.observations[1].right_px += off;
    const ObjectPose r = estimate(s, FrameMethod::stereo_refined);
    ASSERT_EQ(r.status, PoseStatus::ok) << r.reason;
    for (const double px : r.reprojection_residual_px) EXPECT_LT(px, 1.0);
    if (r.features_used.size() == 4) {
      ASSERT_EQ(r.dropped.size(), 1u);
      EXPECT_EQ(r.dropped[0].id, s.features[1].id);
      EXPECT_NE(r.dropped[0].reason.find("misses its images at the pose by"), std::string::npos)
          << r.dropped[0].reason;
      if (dropped++ == 0) {
        std::printf("  dropped %s: %s\n", r.dropped[0].id.c_str(), r.dropped[0].reason.c_str());
      }
    }
    left_out.add(r.in_camera, s.part_in_camera);
    const ObjectPose all = estimate_object_pose(
        s.features, s.observations, rig(), flange_in_base(), reference_in_base(),
        {.method = FrameMethod::stereo_refined, .max_feature_reprojection_px = 1e9});
    ASSERT_EQ(all.features_used.size(), 5u);
    kept.add(all.in_camera, s.part_in_camera);
  }
  std::printf("  left out in %d of 50 scenes\n", dropped);
  kept.print("5 of 5, one 3 px off, all kept");
  left_out.print("the one 3 px off left out where it stands out");
  EXPECT_GE(dropped, 40);
  EXPECT_LT(left_out.mean_mm(), 0.7 * kept.mean_mm());
  EXPECT_LT(left_out.mean_deg(), 0.7 * kept.mean_deg());
}

TEST(ObjectFrame, ThreeFeaturesOneFromANeighbourCannotBeValidated) {
  std::mt19937_64 engine(31);
  PixelNoise noise(0.1, 37);
  Scene s = random_scene(engine, noise, 3);
  const Eigen::Isometry3d neighbour =
      s.part_in_camera * geometry::pose_from_xyz_rpy({0.02, 0.015, 0.012}, {0.1, 0, 0.5});
  s.observations[1] = observe(s.features[1].id, neighbour * s.features[1].position, noise);
  const ObjectPose r = estimate(s, FrameMethod::stereo_refined);
  EXPECT_EQ(r.status, PoseStatus::distances_disagree);
  EXPECT_NE(r.reason.find("agree with the part model"), std::string::npos) << r.reason;
}

TEST(ObjectFrame, CollinearFeaturesAreAClearError) {
  // A rod's two eyes and the shank's midpoint, plus a boss off the line that is not seen.
  const std::vector<PartFeature> rod{{"big_eye", {0, 0, 0.02}},
                                     {"middle", {0.075, 0, 0.02}},
                                     {"small_eye", {0.15, 0, 0.02}},
                                     {"boss", {0.01, 0.04, 0.02}}};
  PixelNoise noise(0.1, 41);
  const Eigen::Isometry3d pose = geometry::pose_from_xyz_rpy({-0.02, 0, 0.5}, {M_PI, 0, 0.2});
  std::vector<FeatureObservation> obs;
  for (std::size_t i = 0; i < 3; ++i)
    obs.push_back(observe(rod[i].id, pose * rod[i].position, noise));
  const ObjectPose r = estimate_object_pose(rod, obs, rig(), flange_in_base(), reference_in_base());
  EXPECT_EQ(r.status, PoseStatus::collinear_features);
  EXPECT_NE(r.reason.find("of one line"), std::string::npos) << r.reason;
}

TEST(ObjectFrame, FewerThanThreeUsableFeaturesAreAClearError) {
  std::mt19937_64 engine(43);
  PixelNoise noise(0.1, 47);
  Scene s = random_scene(engine, noise, 3);
  s.observations[2].id = "gear";  // not on a wheel hub
  const ObjectPose r = estimate(s, FrameMethod::stereo_refined);
  EXPECT_EQ(r.status, PoseStatus::too_few_features);
  EXPECT_NE(r.reason.find("3 features are needed and 2 are usable"), std::string::npos) << r.reason;
  ASSERT_EQ(r.dropped.size(), 1u);
  EXPECT_EQ(r.dropped[0].id, "gear");
  EXPECT_NE(r.dropped[0].reason.find("not a feature of the part model"), std::string::npos);
}

TEST(ObjectFrame, StereoMismatchIsDroppedWithItsResidual) {
  std::mt19937_64 engine(53);
  PixelNoise noise(0.1, 59);
  Scene s = random_scene(engine, noise, 5);
  s.observations[0].right_px.y() += 5;  // another hole matched in the right image
  const ObjectPose r = estimate(s, FrameMethod::stereo_refined);
  ASSERT_EQ(r.status, PoseStatus::ok) << r.reason;
  EXPECT_EQ(r.features_used.size(), 4u);
  ASSERT_EQ(r.dropped.size(), 1u);
  EXPECT_EQ(r.dropped[0].id, s.features[0].id);
  EXPECT_NE(r.dropped[0].reason.find("triangulation residual"), std::string::npos)
      << r.dropped[0].reason;
}

TEST(ObjectFrame, BadPartModelsAreArgumentErrors) {
  const std::vector<PartFeature> two{{"a", {0, 0, 0}}, {"b", {0.1, 0, 0}}};
  const std::vector<PartFeature> repeated{{"a", {0, 0, 0}}, {"b", {0.1, 0, 0}}, {"a", {0, 0.1, 0}}};
  try {
    estimate_object_pose(two, {}, rig(), flange_in_base(), reference_in_base());
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("part_features has 2 features"), std::string::npos)
        << e.what();
  }
  try {
    estimate_object_pose(repeated, {}, rig(), flange_in_base(), reference_in_base());
    FAIL() << "no VisionError";
  } catch (const VisionError& e) {
    EXPECT_NE(std::string(e.what()).find("id 'a' appears twice"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace binpick::vision
