#include "v4l2_backend.hpp"

#include <sys/stat.h>

#include <opencv2/imgproc.hpp>

namespace binpick::camera {
namespace {

void open(cv::VideoCapture& capture, const std::string& device, int width, int height) {
  // OpenCV only warns on stderr for a missing device; say it in one line of our own.
  struct stat info {};
  if (stat(device.c_str(), &info) != 0 || !S_ISCHR(info.st_mode)) {
    throw std::runtime_error("v4l2: no video device " + device);
  }
  if (!capture.open(device, cv::CAP_V4L2) || !capture.isOpened()) {
    throw std::runtime_error("v4l2: cannot open " + device);
  }
  capture.set(cv::CAP_PROP_FRAME_WIDTH, width);
  capture.set(cv::CAP_PROP_FRAME_HEIGHT, height);
}

cv::Mat grey(const cv::Mat& frame) {
  if (frame.channels() == 1) return frame;
  cv::Mat out;
  cv::cvtColor(frame, out, cv::COLOR_BGR2GRAY);
  return out;
}

}  // namespace

V4l2Backend::V4l2Backend(const V4l2Settings& settings) : settings_(settings) {
  const bool side_by_side = settings_.right.empty();
  open(left_, settings_.left, side_by_side ? 2 * settings_.width : settings_.width,
       settings_.height);
  if (!side_by_side) open(right_, settings_.right, settings_.width, settings_.height);
  base_exposure_ = left_.get(cv::CAP_PROP_EXPOSURE);
}

void V4l2Backend::set_exposure(double exposure) {
  if (exposure == exposure_) return;
  // The device's own units: its exposure when opened is the base the multiple applies to.
  if (!(base_exposure_ > 0)) {
    throw CaptureError("v4l2: " + settings_.left +
                       " reports no exposure control; cannot take a frame at " +
                       std::to_string(exposure) + " x its exposure");
  }
  left_.set(cv::CAP_PROP_EXPOSURE, base_exposure_ * exposure);
  if (right_.isOpened()) right_.set(cv::CAP_PROP_EXPOSURE, base_exposure_ * exposure);
  exposure_ = exposure;
}

Images V4l2Backend::capture(const Eigen::Isometry3d&, bool stereo, double exposure) {
  set_exposure(exposure);
  // Both grabs first, then both retrieves: the two exposures as close in time as V4L2 allows.
  const bool two = !settings_.right.empty() && stereo;
  if (!left_.grab() || (two && !right_.grab())) throw CaptureError("v4l2: grab failed");
  cv::Mat l, r;
  if (!left_.retrieve(l) || (two && !right_.retrieve(r))) {
    throw CaptureError("v4l2: retrieve failed");
  }
  Images out;
  if (settings_.right.empty()) {
    const int half = l.cols / 2;
    out.left = grey(l(cv::Rect(0, 0, half, l.rows))).clone();
    if (stereo) out.right = grey(l(cv::Rect(half, 0, half, l.rows))).clone();
  } else {
    out.left = grey(l);
    if (stereo) out.right = grey(r);
  }
  return out;
}

}  // namespace binpick::camera
