// binpick-detector on the bus: StereoFrame (purpose OVERVIEW, this cell's) in, Candidates out,
// echoing the frame's request id (DESIGN §2, §6). A frame that failed or whose image cannot be
// searched is answered FAILED with the reason; no match is OK with no items (the sequencer's
// "bin empty"). A repeated request id gets the same reply again from a small cache. With an
// overview surface and a right image in the frame, the reply also carries the bin's surface the
// pair shows (base frame), block-matched on the other core while the patterns are searched.
#pragma once

#include <Eigen/Geometry>
#include <deque>
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/service/service.hpp"
#include "binpick/vision/stereo_surface.hpp"
#include "detector.hpp"

namespace binpick::detector {

struct NodeSettings {
  std::size_t remembered_replies = 8;  // replies kept for repeated request ids
};

// What measures the overview pair's surface: the calibrated rig's measurer, and the left
// camera's pose on the flange.
struct OverviewSurface {
  vision::SurfaceMeasurer measurer;
  Eigen::Isometry3d left_in_flange = Eigen::Isometry3d::Identity();
};

// The overview image as a CV_8UC1 matrix: mono8 (a view of the sample's data) or bgr8
// (converted). Throws DetectError naming the image (`name`) for an empty image, a step or data
// size that does not hold the rows, or another encoding.
cv::Mat grey_image(const msg::Image& image, const std::string& name = "left");

class DetectorNode : public service::Node {
 public:
  DetectorNode(service::Runtime& runtime, CandidateDetector detector,
               const NodeSettings& settings = {},
               std::optional<OverviewSurface> surface = std::nullopt);

 private:
  void on_frame(const msg::StereoFrame& frame);
  msg::Candidates answer(const msg::StereoFrame& frame);

  service::Runtime& runtime_;
  CandidateDetector detector_;
  NodeSettings settings_;
  std::optional<OverviewSurface> surface_;
  bus::Publisher<msg::Candidates> candidates_out_;
  std::deque<msg::Candidates> replies_;          // the frame thread's own
  bus::Subscriber<msg::StereoFrame> frames_in_;  // last: its thread uses everything above
};

}  // namespace binpick::detector
