// Real USB cameras through OpenCV's V4L2 capture: two devices (left, right), or one device that
// delivers both images side by side in one frame (left half, right half).
#pragma once

#include <memory>
#include <opencv2/videoio.hpp>
#include <string>

#include "backend.hpp"

namespace binpick::camera {

struct V4l2Settings {
  std::string left = "/dev/video0";
  std::string right;  // empty: `left` delivers side-by-side pairs
  int width = 640;    // of one image
  int height = 480;
};

class V4l2Backend : public Backend {
 public:
  // Opens the devices; throws std::runtime_error naming the one that cannot be opened.
  explicit V4l2Backend(const V4l2Settings& settings);
  Images capture(const Eigen::Isometry3d& flange, bool stereo, double exposure) override;

 private:
  void set_exposure(double exposure);

  V4l2Settings settings_;
  cv::VideoCapture left_;
  cv::VideoCapture right_;
  double base_exposure_ = 0;  // the device's, when opened
  double exposure_ = 1;       // the multiple of it set now
};

}  // namespace binpick::camera
