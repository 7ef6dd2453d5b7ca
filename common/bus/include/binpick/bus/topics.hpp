// Every topic of DESIGN §2: its name on the wire and its QoS profile. Names are the
// contract between services (and across vendors): a mismatch is silent in DDS.
#pragma once

#include "binpick/msg/types.hpp"

namespace binpick::bus {

template <class T>
struct Topic {
  const char* name;
  const char* profile;
};

namespace topics {

inline constexpr Topic<msg::CaptureRequest> capture_request{"binpick/capture_request", "command"};
inline constexpr Topic<msg::StereoFrame> stereo_frame{"binpick/stereo_frame", "image"};
// The camera's optional free-running frames, for monitoring: apart from stereo_frame, so that
// the vision services never receive them.
inline constexpr Topic<msg::StereoFrame> camera_stream{"binpick/camera_stream", "image"};
inline constexpr Topic<msg::Candidates> candidates{"binpick/candidates", "result"};
inline constexpr Topic<msg::PoseEstimate> pose_estimate{"binpick/pose_estimate", "result"};
inline constexpr Topic<msg::GraspPlan> grasp_plan{"binpick/grasp_plan", "result"};
inline constexpr Topic<msg::RobotCommand> robot_command{"binpick/robot_command", "command"};
inline constexpr Topic<msg::RobotCommandResult> robot_command_result{"binpick/robot_command_result",
                                                                     "result"};
inline constexpr Topic<msg::RobotState> robot_state{"binpick/robot_state", "state"};
inline constexpr Topic<msg::Heartbeat> heartbeat{"binpick/heartbeat", "heartbeat"};
inline constexpr Topic<msg::ServiceStatus> service_status{"binpick/service_status", "state"};
inline constexpr Topic<msg::CycleEvent> cycle_event{"binpick/cycle_event", "event"};
inline constexpr Topic<msg::CellControl> cell_control{"binpick/cell_control", "command"};
inline constexpr Topic<msg::PickRecord> pick_record{"binpick/pick_record", "event"};
inline constexpr Topic<msg::sim::World> sim_world{"binpick/sim/world", "world"};

}  // namespace topics
}  // namespace binpick::bus
