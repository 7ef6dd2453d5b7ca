// What the fine search and the reference registration share: circle features measured in
// both images from a prediction, and the validated object frame of what was found.
#pragma once

#include <Eigen/Geometry>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "binpick/pose/part_pose.hpp"

namespace binpick::pose::detail {

// A feature's measurement plus the left ellipse's size, which a trained model records.
struct Measured {
  FeatureResult result;
  double left_radius_px = 0;
};

// Why `image` cannot be searched with `camera` ("left image: empty"), or nullopt.
std::optional<std::string> image_problem(const cv::Mat& image, const geometry::CameraModel& camera,
                                         const char* name);

std::vector<vision::PartFeature> part_features(const sim::Part& part);

// Runs measure(i) for every i in [0, n), spread over up to `threads` threads; each i is
// measured whole by one thread, so the results do not depend on the number of threads.
void for_each_feature(std::size_t n, int threads, const std::function<void(std::size_t)>& measure);

// Every circle feature of `part` facing the left camera, its ellipse predicted from
// `part_in_left` (so centres are corrected for perspective), fitted in both images; the
// features on up to `threads` threads.
std::vector<Measured> measure_predicted(const StereoView& view, const geometry::StereoRig& rig,
                                        const sim::Part& part,
                                        const Eigen::Isometry3d& part_in_left,
                                        const vision::CircleFeatureOptions& options,
                                        int threads = 1);

// The object frame of the features found in both images; marks `features` used or dropped
// and fills their triangulated positions and residuals.
vision::ObjectPose solve(std::vector<Measured>& features,
                         const std::vector<vision::PartFeature>& part_features,
                         const geometry::StereoRig& rig, const Eigen::Isometry3d& flange_in_base,
                         const Eigen::Isometry3d& reference_in_base,
                         const vision::ObjectFrameOptions& options);

// Orders solutions: valid first, then more features used, then smaller reprojection error.
bool better(const vision::ObjectPose& a, const vision::ObjectPose& b);

std::vector<FeatureResult> results(const std::vector<Measured>& measured);

}  // namespace binpick::pose::detail
