// binpick-pose-estimator on the bus: StereoFrame (purpose FINE, this cell) in, PoseEstimate
// out, echoing the request id (DESIGN §2, §6), with the surface the frame shows for the
// planner's collision checks. The fine search is common/pose's; this is the
// bus edge: frames to images, results to the message, a cache of replies so a repeated
// request id gets the same reply, and every bad frame answered rather than dropped.
#pragma once

#include <deque>
#include <map>
#include <optional>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/service/service.hpp"
#include "binpick/vision/stereo_surface.hpp"

namespace binpick::pose_estimator {

// The fine views' surface, unless the settings say otherwise, is searched this far [m] nearer
// and farther than the registered fine models' distances: what stands up to 0.2 m higher
// than the part, the floor below it.
inline constexpr double kSurfaceDepthMargin = 0.2;

struct NodeSettings {
  pose::FineSearchOptions search;
  // Unset: none. Its depth range 0 (unless the settings give depth_mm): kSurfaceDepthMargin
  // either side of the registered fine models' distances.
  std::optional<vision::SurfaceOptions> surface =
      vision::SurfaceOptions{.min_depth = 0, .max_depth = 0};
  std::size_t remembered_replies = 16;
};

// What the node measures with: the calibrated rig, one fine search per registered part, and
// the rig's rectification for the surface a fine frame shows (unset: no surface measured).
struct CellModels {
  geometry::StereoRig rig;
  std::map<std::string, pose::PartPoseEstimator> parts;
  std::optional<vision::SurfaceMeasurer> surface;
};

// Reads the cell folder: calibration/stereo.yaml, calibration/hand_eye.yaml and every
// parts/<part>/registration.yaml with its models, the part files from the config folder.
// Throws config::ConfigError naming the file and the problem (also for no registered part).
CellModels load_cell_models(const cell::CellData& data, const NodeSettings& settings);

// The reply to one frame (no bus): REJECTED for frames that cannot be measured (no images,
// wrong encoding or size, an unregistered part), FAILED when the fine search fails.
msg::PoseEstimate estimate(CellModels& models, const msg::StereoFrame& frame,
                           const msg::Header& header);

class PoseEstimatorNode : public service::Node {
 public:
  PoseEstimatorNode(service::Runtime& runtime, CellModels models, const NodeSettings& settings);

 private:
  void on_frame(const msg::StereoFrame& frame);

  service::Runtime& runtime_;
  CellModels models_;
  NodeSettings settings_;
  bus::Publisher<msg::PoseEstimate> estimates_out_;
  std::deque<msg::PoseEstimate> replies_;        // the frame thread's own
  bus::Subscriber<msg::StereoFrame> frames_in_;  // last: its thread uses everything above
};

}  // namespace binpick::pose_estimator
