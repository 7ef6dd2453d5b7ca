// What the gateway lets through to the robot (DESIGN §6): every RobotCommand is checked against
// the configured workspace and speed limits before anything is sent, and turned into the
// protocol's commands (PROTOCOL.md, section 5). No I/O.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "binpick/msg/types.hpp"
#include "binpick/protocol/messages.hpp"

namespace binpick::gateway {

struct Limits {
  // The flange origin must stay inside this box (robot base frame). Convex, so a straight line
  // between two poses inside it stays inside.
  Eigen::Vector3d workspace_min{-1.0, -1.0, 0.0};
  Eigen::Vector3d workspace_max{1.0, 1.0, 1.5};
  double max_speed = 1.0;              // m/s of the flange
  double default_speed = 0.25;         // m/s, for a waypoint whose speed is 0
  double accel = 2.0;                  // m/s², every move
  double max_gripper_opening = 0.085;  // m
};

// Why the command must not reach the robot, or nullopt. STOP and QUERY_STATE always pass.
std::optional<std::string> refusal(const msg::RobotCommand& command, const Limits& limits);

// The protocol commands of a checked MOVE or GRIPPER command, in order, numbered from
// `first_id`: a MOVE_LINEAR per waypoint, each followed by its gripper action on arrival.
// The count depends on the command alone, so a resent command gets the same ids again.
std::vector<protocol::Message> protocol_commands(const msg::RobotCommand& command,
                                                 const Limits& limits, std::uint32_t first_id);

// The command id a protocol command carries.
std::uint32_t command_id(const protocol::Message& command);

}  // namespace binpick::gateway
