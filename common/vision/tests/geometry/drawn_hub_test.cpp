// From images to the 6-DOF pose: the wheel hub drawn in both cameras of the reference rig
// (flange with five bolt holes, hub with its bore; sides as silhouettes; distortion, blur
// and noise of the twin), its circle features found from a rough prior pose, triangulated,
// turned into the object frame — first with the ellipse centres, then again with the
// centres corrected for perspective using the normal of that first pose.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "binpick/geometry/pose.hpp"
#include "binpick/vision/circle_feature.hpp"
#include "binpick/vision/object_frame.hpp"
#include "drawing.hpp"
#include "reference_cell.hpp"

namespace binpick::vision {
namespace {

using testing::Canvas;
using testing::Circle3d;
using testing::reference_cell;

const geometry::StereoRig& rig() { return reference_cell().nominal_rig; }

// The hub as drawn here, upright: the features its top face shows (the part file also lists
// those of its underside, normal -z).
const sim::Part& hub() {
  static const sim::Part part = [] {
    auto p = sim::load_part(testing::source_path("config/parts/wheel_hub.yaml"));
    std::erase_if(p.features, [](const sim::Feature& f) { return f.normal.z() < 0; });
    return p;
  }();
  return part;
}

Circle3d in_camera(const Eigen::Isometry3d& part, const Eigen::Vector3d& centre, double radius) {
  return {part * centre, part.linear() * Eigen::Vector3d::UnitZ(), radius};
}

// The silhouette of a cylinder between two coaxial circles: the hull of their outlines.
std::vector<Eigen::Vector2d> silhouette(const geometry::CameraModel& camera, const Circle3d& a,
                                        const Circle3d& b) {
  std::vector<cv::Point2f> points, hull;
  for (const Circle3d* c : {&a, &b}) {
    for (const auto& p : c->outline_px(camera, 720)) {
      points.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    }
  }
  cv::convexHull(points, hull);
  std::vector<Eigen::Vector2d> out;
  for (const auto& p : hull) out.emplace_back(p.x, p.y);
  return out;
}

cv::Mat draw_hub(const geometry::CameraModel& camera, const Eigen::Isometry3d& part,
                 std::uint64_t seed) {
  const auto& disc = std::get<sim::SteppedDisc>(hub().shape);
  const double flange_r = disc.steps[0].diameter / 2, flange_top = disc.steps[0].height;
  const double hub_r = disc.steps[1].diameter / 2, hub_top = flange_top + disc.steps[1].height;
  Canvas canvas(camera, 90);  // bin floor
  canvas.fill(silhouette(camera, in_camera(part, {0, 0, 0}, flange_r),
                         in_camera(part, {0, 0, flange_top}, flange_r)),
              120);
  canvas.fill(in_camera(part, {0, 0, flange_top}, flange_r), 170);
  for (const auto& f : hub().features) {
    if (f.id != "bore") canvas.fill(in_camera(part, f.position, f.radius), 40);
  }
  canvas.fill(silhouette(camera, in_camera(part, {0, 0, flange_top}, hub_r),
                         in_camera(part, {0, 0, hub_top}, hub_r)),
              150);
  canvas.fill(in_camera(part, {0, 0, hub_top}, hub_r), 200);
  canvas.fill(in_camera(part, {0, 0, hub_top}, disc.bore_diameter / 2), 40);
  return canvas.image(reference_cell().sim.blur_sigma_px, reference_cell().sim.image_noise_grey,
                      seed);
}

struct Views {
  Eigen::Isometry3d part_in_left;
  cv::Mat left, right;
};

// Circle features of the hub found in both images. The first pass starts where the matcher
// found each hole (here: the truth 1 px off) with the ellipse's shape from the rough `prior`
// pose (part in the left camera), and uses the ellipse centres; the second starts from the
// first pass's pose and corrects the centres with its normals.
std::vector<FeatureObservation> observe(const Views& v, const Eigen::Isometry3d& prior,
                                        bool second_pass) {
  std::vector<FeatureObservation> out;
  const Eigen::Isometry3d prior_in_right = rig().right_in_left.inverse() * prior;
  const Eigen::Isometry3d truth_in_right = rig().right_in_left.inverse() * v.part_in_left;
  for (const auto& f : hub().features) {
    const auto search = [&](const geometry::CameraModel& camera, const Eigen::Isometry3d& pose,
                            const Eigen::Isometry3d& truth) {
      CircleSearch s =
          predicted_circle_search(camera, pose * f.position, pose.linear() * f.normal, f.radius);
      if (!second_pass) {
        s.expected->centre =
            geometry::project(camera, truth * f.position) + Eigen::Vector2d(0.8, -0.6);
        s.plane_normal.reset();
      }
      return s;
    };
    try {
      const CircleFeature l =
          find_circle_feature(v.left, rig().left, search(rig().left, prior, v.part_in_left));
      const CircleFeature r = find_circle_feature(
          v.right, rig().right, search(rig().right, prior_in_right, truth_in_right));
      out.push_back({f.id, l.centre_px, r.centre_px});
    } catch (const VisionError&) {
      // Not seen well enough in one of the images (cut by the border, occluded): left out.
    }
  }
  return out;
}

TEST(DrawnHub, PerspectiveCorrectedCirclesGiveTheStereoPose) {
  std::mt19937_64 engine(61);
  std::uniform_real_distribution<double> unit(-1, 1), angle(-M_PI, M_PI);
  std::vector<PartFeature> model;
  for (const auto& f : hub().features) model.push_back({f.id, f.position});
  const Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();
  testing::Errors uncorrected, corrected;
  int features_used = 0;
  const int trials = 8;
  for (int i = 0; i < trials; ++i) {
    // Tilted up to 10°: steeper, the hub hides bolt holes behind it.
    Views v;
    v.part_in_left = Eigen::Isometry3d::Identity();
    v.part_in_left.linear() =
        Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix() *
        Eigen::AngleAxisd(10 * M_PI / 180 * std::abs(unit(engine)),
                          Eigen::Vector3d(unit(engine), unit(engine), 0).normalized())
            .toRotationMatrix() *
        Eigen::AngleAxisd(angle(engine), Eigen::Vector3d::UnitZ()).toRotationMatrix();
    v.part_in_left.translation() =
        Eigen::Vector3d(0.05, 0.01 * unit(engine), reference_cell().poses.fine_distance);
    v.left = draw_hub(rig().left, v.part_in_left, 2 * i + 1);
    v.right = draw_hub(rig().right, rig().right_in_left.inverse() * v.part_in_left, 2 * i + 2);
    // The candidate's rough pose: 2° and 2 mm off.
    const Eigen::Isometry3d prior =
        v.part_in_left * geometry::pose_from_xyz_rpy({0.002, -0.001, 0.001}, {0.02, -0.025, 0.03});

    const ObjectPose first = estimate_object_pose(model, observe(v, prior, false), rig(), flange,
                                                  Eigen::Isometry3d::Identity());
    ASSERT_EQ(first.status, PoseStatus::ok) << first.reason;
    const ObjectPose second = estimate_object_pose(model, observe(v, first.in_camera, true), rig(),
                                                   flange, Eigen::Isometry3d::Identity());
    ASSERT_EQ(second.status, PoseStatus::ok) << second.reason;
    uncorrected.add(first.in_camera, v.part_in_left);
    corrected.add(second.in_camera, v.part_in_left);
    features_used += static_cast<int>(second.features_used.size());
    EXPECT_LT(second.rms_reprojection_px, 0.1);
  }
  std::printf("drawn hub, %d poses, %.1f features used on average:\n", trials,
              static_cast<double>(features_used) / trials);
  uncorrected.print("ellipse centres");
  corrected.print("perspective-corrected");
  // Measured here: ellipse centres 0.059 mm / 0.255°, corrected 0.013 mm / 0.013° (means).
  EXPECT_LT(corrected.mean_mm(), 0.05);
  EXPECT_LT(corrected.mean_deg(), 0.05);
  EXPECT_LT(corrected.max_deg, 0.1);
  EXPECT_LT(3 * corrected.mean_deg(), uncorrected.mean_deg());
  EXPECT_GE(features_used, 4 * trials);
}

}  // namespace
}  // namespace binpick::vision
