// Where the camera's images come from: the simulation twin's renderer (sim_backend.hpp), a
// folder of recorded pairs (files_backend.hpp) or real USB cameras (v4l2_backend.hpp).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core.hpp>
#include <stdexcept>

namespace binpick::camera {

struct Images {
  cv::Mat left;   // CV_8UC1
  cv::Mat right;  // CV_8UC1; empty when only the left image was asked for
};

// No images this time (no world yet, a device error); the service answers with a failure.
class CaptureError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Backend {
 public:
  virtual ~Backend() = default;
  // `flange`: the flange pose in the base frame at the capture instant, from RobotState (the
  // simulator renders there; real cameras ignore it). `exposure` is a multiple of the
  // camera's base exposure.
  virtual Images capture(const Eigen::Isometry3d& flange, bool stereo, double exposure) = 0;
  // Each capture is a new look at the scene; false: a replay, whose next pair a monitoring
  // stream would take from the requests.
  virtual bool live() const { return true; }
};

}  // namespace binpick::camera
