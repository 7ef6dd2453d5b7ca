#include "detector_node.hpp"

#include <chrono>
#include <future>
#include <opencv2/imgproc.hpp>

#include "binpick/geometry/pose.hpp"
#include "binpick/log/log.hpp"

namespace binpick::detector {

cv::Mat grey_image(const msg::Image& image, const std::string& name) {
  if (image.width == 0 || image.height == 0)
    throw DetectError("the frame has no " + name + " image");
  const std::size_t channels = image.encoding == msg::ImageEncoding::mono8  ? 1
                               : image.encoding == msg::ImageEncoding::bgr8 ? 3
                                                                            : 0;
  if (channels == 0) {
    throw DetectError(name + " image encoding " +
                      (image.encoding == msg::ImageEncoding::mono16
                           ? "mono16"
                           : std::to_string(static_cast<std::uint32_t>(image.encoding))) +
                      ": the detector takes mono8 or bgr8");
  }
  const std::size_t row = static_cast<std::size_t>(image.width) * channels;
  const std::size_t needed = static_cast<std::size_t>(image.step) * (image.height - 1) + row;
  if (image.step < row || image.data.size() < needed) {
    throw DetectError(name + " image " + std::to_string(image.width) + "x" +
                      std::to_string(image.height) + " step " + std::to_string(image.step) +
                      " does not fit its " + std::to_string(image.data.size()) + " bytes");
  }
  // A view: the sample outlives the detection.
  const cv::Mat view(static_cast<int>(image.height), static_cast<int>(image.width),
                     channels == 1 ? CV_8UC1 : CV_8UC3,
                     const_cast<std::uint8_t*>(image.data.data()), image.step);
  if (channels == 1) return view;
  cv::Mat grey;
  cv::cvtColor(view, grey, cv::COLOR_BGR2GRAY);
  return grey;
}

DetectorNode::DetectorNode(service::Runtime& runtime, CandidateDetector detector,
                           const NodeSettings& settings, std::optional<OverviewSurface> surface)
    : runtime_(runtime),
      detector_(std::move(detector)),
      settings_(settings),
      surface_(std::move(surface)),
      candidates_out_(runtime.participant(), bus::topics::candidates),
      frames_in_(runtime.participant(), bus::topics::stereo_frame,
                 {.on_data = [this](const msg::StereoFrame& f) { on_frame(f); }}) {}

void DetectorNode::on_frame(const msg::StereoFrame& frame) {
  // Another cell's frames, and fine or calibration frames, are other services' business.
  if (frame.header.cell_id != runtime_.cell_id()) return;
  if (frame.purpose != msg::CapturePurpose::overview) return;
  const auto id = frame.header.request_id;
  for (const auto& r : replies_) {
    if (r.header.request_id == id) {
      BINPICK_LOG(debug, id) << "repeated request: the same " << r.items.size() << " candidates";
      candidates_out_.write(r);
      return;
    }
  }
  auto reply = answer(frame);
  if (!candidates_out_.write(reply)) {
    BINPICK_LOG(error, id) << "Candidates not written";
  }
  // Failures are not remembered: the camera answers a resent request with a new frame.
  if (reply.status == msg::Status::ok) {
    replies_.push_back(std::move(reply));
    if (replies_.size() > settings_.remembered_replies) replies_.pop_front();
  }
}

msg::Candidates DetectorNode::answer(const msg::StereoFrame& frame) {
  const auto id = frame.header.request_id;
  msg::Candidates reply;
  if (frame.status != msg::Status::ok) {
    reply.status = msg::Status::failed;
    reply.reason = "the overview frame failed: " + frame.reason;
    BINPICK_LOG(warn, id) << reply.reason;
    reply.header = runtime_.header(id);
    return reply;
  }
  // The hot-standby test kills an instance mid-search on this line.
  BINPICK_LOG(debug, id) << "overview frame " << frame.left.width << "x" << frame.left.height
                         << ": searching";
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::Isometry3d flange = geometry::from_msg(frame.flange_pose);
  std::future<std::vector<Eigen::Vector3f>> surface;
  if (surface_ && frame.right.width > 0) {
    surface = std::async(std::launch::async, [&] {
      return surface_->measurer.measure(grey_image(frame.left), grey_image(frame.right, "right"));
    });
  }
  try {
    auto detection = detector_.detect(grey_image(frame.left), flange);
    const auto ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    BINPICK_LOG(info, id) << detection.candidates.size() << " candidates in " << ms
                          << " ms (bin region " << detection.roi.width << "x"
                          << detection.roi.height << " at " << detection.roi.x << ","
                          << detection.roi.y << ")";
    reply.items = std::move(detection.candidates);
  } catch (const std::exception& e) {
    // DetectError, or the matcher's VisionError: this frame fails, the node stays up.
    reply.status = msg::Status::failed;
    reply.reason = e.what();
    BINPICK_LOG(warn, id) << "overview not searched: " << reply.reason;
  }
  if (surface.valid()) {
    // A right image that cannot be matched costs the surface, not the candidates.
    try {
      const Eigen::Isometry3d left_in_base = flange * surface_->left_in_flange;
      std::vector<Eigen::Vector3d> points;
      for (const Eigen::Vector3f& p : surface.get()) {
        const Eigen::Vector3d b = left_in_base * p.cast<double>();
        points.push_back(b);
        reply.surface.push_back({b.x(), b.y(), b.z()});
      }
      resolve_face_normals(reply.items, points, left_in_base);
      BINPICK_LOG(debug, id) << reply.surface.size() << " surface points";
    } catch (const std::exception& e) {
      BINPICK_LOG(warn, id) << "no surface of the overview: " << e.what();
    }
  }
  reply.header = runtime_.header(id);
  return reply;
}

}  // namespace binpick::detector
