// Circle features (holes) to sub-pixel image points: edge points by a radial search for
// gradient maxima around the matcher's approximate hole, a robust ellipse fit (RANSAC over
// OpenCV's direct least-squares conic fit, then a geometric refinement on the inliers) that
// copes with outliers and partial occlusion, and the centre corrected for perspective.
//
// Why the correction: the centre of the ellipse a circle projects to is not the image of the
// circle's centre; the bias grows with the radius squared and the tilt, ~f (r/Z)^2 sin t cos t:
// 2.9 px for a 30 mm hole at 50° tilt at 500 mm (measured in vision_geometry_test). The image
// of the true centre is the pole of the plane's vanishing line l = K^-T n with respect to the
// conic C: c = C^-1 l, which needs the plane normal n (from the current pose estimate) and the
// intrinsics. Distortion is removed first: the fit is made on ideal pixels (K times undistorted
// normalised coordinates), where a circle's image is a conic.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <vector>

#include "binpick/geometry/camera.hpp"
#include "binpick/vision/shape_model.hpp"  // VisionError

namespace binpick::vision {

// An ellipse: centre, semi-axes and the angle of the first axis from +x towards +y.
struct Ellipse {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double semi_axis_a = 0;  // along `angle` [px]
  double semi_axis_b = 0;  // perpendicular to it [px]
  double angle = 0;        // [rad]
};

// The conic x^T C x = 0 (x homogeneous pixels) of an ellipse: C = T^T diag(a^-2, b^-2, -1) T
// with T the pixel-to-ellipse-axes transform, so x^T C x < 0 inside and > 0 outside.
Eigen::Matrix3d conic_from_ellipse(const Ellipse& ellipse);

// The image of a circle's centre (ideal pixels): the pole of the plane's vanishing line
// K^-T n with respect to the circle's image `conic` (ideal pixels). `plane_normal` is in the
// camera frame, either sign. Throws VisionError when the plane is seen edge-on.
Eigen::Vector2d projected_circle_centre(const Eigen::Matrix3d& conic,
                                        const geometry::CameraModel& camera,
                                        const Eigen::Vector3d& plane_normal);

// Where to look: the matcher's approximate hole in raw pixels. The radial search starts at
// the expected ellipse's centre when one is given (move it to where the matcher found the
// hole), else at centre_px.
struct CircleSearch {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double radius_px = 0;  // of the edge, when no expected ellipse is given
  // The hole's ellipse predicted from the current pose (raw pixels): the radial search then
  // looks at the predicted edge, which a tilted hole's circle estimate misses.
  std::optional<Ellipse> expected;
  // The hole's plane normal in the left camera frame from the current pose estimate: given,
  // the centre is corrected for perspective.
  std::optional<Eigen::Vector3d> plane_normal;
};

// The search the current pose estimate predicts for a circle feature of `radius` centred at
// `centre` in a plane of normal `normal` (camera frame, metres): its ellipse in raw pixels (a
// direct fit to the outline projected through `camera`, distortion included), its plane
// normal, and the circle estimate. Throws VisionError for a non-positive radius, a zero
// normal, or a circle not wholly in front of the camera.
CircleSearch predicted_circle_search(const geometry::CameraModel& camera,
                                     const Eigen::Vector3d& centre, const Eigen::Vector3d& normal,
                                     double radius);

struct CircleFeatureOptions {
  int rays = 0;                 // radial search lines; 0: one per pixel of circumference
  double search_margin_px = 6;  // searched either side of the expected edge
  double min_gradient = 8;      // weaker edges are ignored [grey/px]
  double inlier_distance_px = 0.75;
  int ransac_iterations = 300;
  // Of the edge's perimeter with inliers: a shorter arc leaves the ellipse's centre
  // undetermined (drawn hub in vision_geometry_test: centres 0.2-1.8 px off from 30-55 % of
  // the edge, within 0.1 px from 60 %).
  double min_edge_coverage = 0.6;
  std::uint64_t seed = 1;  // of the RANSAC sampling (repeatable results)
};

struct CircleFeature {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();          // raw pixels, corrected if possible
  Eigen::Vector2d ellipse_centre_px = Eigen::Vector2d::Zero();  // raw pixels, uncorrected
  bool perspective_corrected = false;
  Ellipse ellipse;                           // fitted, ideal pixels
  std::vector<Eigen::Vector2d> edge_points;  // found, ideal pixels
  std::vector<bool> inliers;                 // per edge point
  int inlier_count = 0;
  double edge_coverage = 0;  // fraction of the perimeter with inliers
  double residual_px = 0;    // RMS geometric distance of the inliers from the ellipse
};

// Finds the hole's ellipse in `grey` (CV_8UC1) taken with `camera`. Throws VisionError for
// an empty or non-CV_8UC1 image, a non-positive radius or margin, or a hole too little of
// whose edge is found (fewer than 6 edge points, or less than min_edge_coverage).
CircleFeature find_circle_feature(const cv::Mat& grey, const geometry::CameraModel& camera,
                                  const CircleSearch& search,
                                  const CircleFeatureOptions& options = {});

}  // namespace binpick::vision
