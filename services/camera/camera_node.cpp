#include "camera_node.hpp"

#include <algorithm>
#include <chrono>

#include "binpick/geometry/pose.hpp"
#include "binpick/log/log.hpp"

namespace binpick::camera {
namespace {

constexpr double kMaxExposure = 100;

msg::Image to_image(const cv::Mat& grey) {
  msg::Image image;
  if (grey.empty()) return image;  // 0 x 0: not taken
  image.width = static_cast<std::uint32_t>(grey.cols);
  image.height = static_cast<std::uint32_t>(grey.rows);
  image.step = image.width;
  image.encoding = msg::ImageEncoding::mono8;
  image.data.resize(static_cast<std::size_t>(grey.cols) * grey.rows);
  for (int r = 0; r < grey.rows; ++r) {
    std::copy_n(grey.ptr<std::uint8_t>(r), grey.cols, image.data.data() + r * image.step);
  }
  return image;
}

}  // namespace

std::optional<std::string> state_problem(const std::optional<msg::RobotState>& state,
                                         std::int64_t now_ns, std::chrono::nanoseconds max_age,
                                         std::int64_t asked_ns) {
  if (!state) return "no RobotState from the robot gateway yet";
  if (!state->connected) return "the robot gateway has no controller link: " + state->fault_reason;
  if (state->moving) return "the robot is moving";
  if (state->header.stamp_ns < asked_ns) {
    return "no RobotState taken after the request (the latest is " +
           std::to_string((asked_ns - state->header.stamp_ns) / 1'000'000) + " ms older)";
  }
  const auto age = std::chrono::nanoseconds(now_ns - state->header.stamp_ns);
  if (age > max_age) {
    return "the latest RobotState is " +
           std::to_string(std::chrono::duration_cast<std::chrono::milliseconds>(age).count()) +
           " ms old";
  }
  return std::nullopt;
}

CameraNode::CameraNode(service::Runtime& runtime, std::unique_ptr<Backend> backend,
                       const NodeSettings& settings)
    : runtime_(runtime),
      backend_(std::move(backend)),
      settings_(settings),
      frames_out_(runtime.participant(), bus::topics::stereo_frame),
      robot_in_(runtime.participant(), bus::topics::robot_state,
                {.on_data =
                     [this](const msg::RobotState& s) {
                       if (s.cell_id != runtime_.cell_id()) return;
                       {
                         const std::lock_guard lock(mutex_);
                         robot_ = s;
                       }
                       robot_changed_.notify_all();
                     }}),
      requests_in_(runtime.participant(), bus::topics::capture_request,
                   {.on_data = [this](const msg::CaptureRequest& r) { on_request(r); }}) {
  if (settings_.stream_hz <= 0) return;
  if (!backend_->live()) {
    throw std::invalid_argument(
        "stream: the backend replays recorded pairs; a stream would take them from the requests");
  }
  stream_out_.emplace(runtime.participant(), bus::topics::camera_stream);
  streamer_ = std::jthread([this](const std::stop_token& stop) { stream(stop); });
}

void CameraNode::on_request(const msg::CaptureRequest& request) {
  if (request.header.cell_id != runtime_.cell_id()) return;  // another cell's camera answers
  const auto id = request.header.request_id;
  for (const auto& f : replies_) {
    if (f.header.request_id == id) {
      frames_out_.write(f);
      return;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto frame = capture(request);
  const auto ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0);
  if (frame.status == msg::Status::ok) {
    BINPICK_LOG(debug, id) << "captured " << frame.left.width << "x" << frame.left.height
                           << (frame.right.width ? " stereo" : " left") << " in " << ms.count()
                           << " ms";
  } else {
    BINPICK_LOG(warn, id) << "capture failed: " << frame.reason;
  }
  // The frame's stamp: when it is written, so that its consumers' times exclude the capture.
  frame.header.stamp_ns = service::now_ns();
  if (!frames_out_.write(frame)) {
    BINPICK_LOG(error, id) << "StereoFrame not written";
  }
  // Failures are not remembered: the same request may succeed once the robot is ready.
  if (frame.status == msg::Status::ok) {
    replies_.push_back(std::move(frame));
    if (replies_.size() > settings_.remembered_frames) replies_.pop_front();
  }
}

msg::StereoFrame CameraNode::capture(const msg::CaptureRequest& request) {
  msg::StereoFrame frame;
  frame.header = runtime_.header(request.header.request_id);
  frame.purpose = request.purpose;
  frame.hint = request.hint;
  // 0 asks for the prepared exposure; a multiple beyond 100 is no camera's.
  if (!(request.exposure >= 0 && request.exposure <= kMaxExposure)) {
    frame.status = msg::Status::rejected;
    frame.reason = "exposure " + std::to_string(request.exposure) +
                   ": expected a multiple of the camera's base exposure in (0, 100], or 0";
    return frame;
  }
  std::optional<msg::RobotState> robot;
  {
    std::unique_lock lock(mutex_);
    const auto wait =
        robot_ ? settings_.state_wait : std::max(settings_.state_wait, settings_.first_state_wait);
    robot_changed_.wait_for(lock, wait, [&] {
      return !state_problem(robot_, service::now_ns(), settings_.max_state_age,
                            request.header.stamp_ns);
    });
    robot = robot_;
  }
  frame.capture_stamp_ns = service::now_ns();
  if (const auto problem = state_problem(robot, frame.capture_stamp_ns, settings_.max_state_age,
                                         request.header.stamp_ns)) {
    frame.status = msg::Status::failed;
    frame.reason = *problem;
    return frame;
  }
  frame.flange_pose = robot->flange_pose;
  const bool stereo = request.purpose != msg::CapturePurpose::overview || request.with_right;
  take_images(frame, stereo, request.exposure > 0 ? request.exposure : settings_.exposure);
  return frame;
}

void CameraNode::take_images(msg::StereoFrame& frame, bool stereo, double exposure) {
  try {
    const std::lock_guard lock(backend_mutex_);
    const auto images = backend_->capture(geometry::from_msg(frame.flange_pose), stereo, exposure);
    frame.left = to_image(images.left);
    frame.right = to_image(images.right);
  } catch (const CaptureError& e) {
    frame.status = msg::Status::failed;
    frame.reason = e.what();
  }
}

msg::StereoFrame CameraNode::monitor_frame() {
  msg::StereoFrame frame;
  frame.purpose = msg::CapturePurpose::monitor;
  std::optional<msg::RobotState> robot;
  {
    const std::lock_guard lock(mutex_);
    robot = robot_;
  }
  frame.capture_stamp_ns = service::now_ns();
  // Moving is no reason to skip a frame here: watching the motion is what a monitor is for.
  if (!robot) {
    frame.status = msg::Status::failed;
    frame.reason = "no RobotState from the robot gateway yet";
  } else {
    frame.flange_pose = robot->flange_pose;
    take_images(frame, settings_.stream_stereo, settings_.exposure);
  }
  frame.header = runtime_.header();
  return frame;
}

void CameraNode::stream(const std::stop_token& stop) {
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1 / settings_.stream_hz));
  std::mutex sleeping;
  auto next = std::chrono::steady_clock::now();
  while (!stop.stop_requested()) {
    const auto frame = monitor_frame();
    if (!stream_out_->write(frame)) {
      LOG_WARN << "camera_stream frame not written";
    }
    // A capture slower than the period (or held up by a request's) delays the next frame
    // instead of bunching frames up.
    next = std::max(next + period, std::chrono::steady_clock::now());
    std::unique_lock lock(sleeping);
    stream_wake_.wait_until(lock, stop, next, [] { return false; });
  }
}

}  // namespace binpick::camera
