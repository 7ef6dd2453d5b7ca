// binpick-camera on the bus: CaptureRequest in, StereoFrame out (left only for an overview),
// stamped with the flange pose of the latest RobotState at the capture instant (the robot
// gateway's; never sim/World's). A repeated request id gets the same frame again (DESIGN §6).
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>

#include "backend.hpp"
#include "binpick/bus/bus.hpp"
#include "binpick/service/service.hpp"

namespace binpick::camera {

struct NodeSettings {
  // A RobotState older than this is not the robot's pose now: the capture fails.
  std::chrono::milliseconds max_state_age{500};
  // A capture asked for right after a motion may see a RobotState of the motion still (the
  // gateway's stream lags it by a sample or two): it waits this long for one that allows it.
  std::chrono::milliseconds state_wait{500};
  // A camera just (re)started waits this long for its first RobotState: discovery of the
  // gateway can take a second or two, and a failed frame would cost the sequencer a look.
  std::chrono::milliseconds first_state_wait{3000};
  std::size_t remembered_frames = 4;  // replies kept for repeated request ids
  // The multiple of the camera's base exposure a request with exposure 0 gets: the cell data's
  // calibration/camera.yaml, which binpick cell prepare writes.
  double exposure = 1;
  // > 0: frames at this rate on camera_stream (purpose MONITOR), with the latest RobotState's
  // pose, moving or not, between the requests' captures; a live backend only.
  double stream_hz = 0;
  bool stream_stereo = false;  // both images; else the left one
};

// Why no frame can be taken with this robot state, or nullopt. `asked_ns`: the request's
// stamp; a state taken before it may show the robot before the move the requester waited
// for (it arrives late under load), so only a later one counts (0: any).
std::optional<std::string> state_problem(const std::optional<msg::RobotState>& state,
                                         std::int64_t now_ns, std::chrono::nanoseconds max_age,
                                         std::int64_t asked_ns = 0);

class CameraNode : public service::Node {
 public:
  CameraNode(service::Runtime& runtime, std::unique_ptr<Backend> backend,
             const NodeSettings& settings = {});

 private:
  void on_request(const msg::CaptureRequest& request);
  msg::StereoFrame capture(const msg::CaptureRequest& request);
  // The backend's images into `frame`, or its failure; one capture at a time.
  void take_images(msg::StereoFrame& frame, bool stereo, double exposure);
  msg::StereoFrame monitor_frame();
  void stream(const std::stop_token& stop);

  service::Runtime& runtime_;
  std::unique_ptr<Backend> backend_;
  NodeSettings settings_;
  bus::Publisher<msg::StereoFrame> frames_out_;
  std::deque<msg::StereoFrame> replies_;  // the request thread's own

  std::mutex mutex_;
  std::condition_variable robot_changed_;
  std::optional<msg::RobotState> robot_;
  std::int64_t robot_received_ns_ = 0;
  bus::Subscriber<msg::RobotState> robot_in_;
  std::mutex backend_mutex_;  // captures of the requests and of the stream, one at a time
  std::optional<bus::Publisher<msg::StereoFrame>> stream_out_;
  std::condition_variable_any stream_wake_;
  bus::Subscriber<msg::CaptureRequest> requests_in_;  // its thread uses everything above
  std::jthread streamer_;                             // last: stopped and joined first
};

}  // namespace binpick::camera
