#include "limits.hpp"

#include <cmath>
#include <sstream>
#include <variant>

namespace binpick::gateway {
namespace {

std::string vec(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

std::optional<std::string> waypoint_refusal(const msg::Waypoint& w, std::size_t index,
                                            const Limits& limits, bool moves) {
  const auto at = "waypoint " + std::to_string(index) + ": ";
  if (moves) {
    const auto& p = w.flange_pose.position;
    const Eigen::Vector3d position(p.x, p.y, p.z);
    if (!position.allFinite()) return at + "position is not finite";
    if ((position.array() < limits.workspace_min.array()).any() ||
        (position.array() > limits.workspace_max.array()).any()) {
      return at + "flange position " + vec(position) + " outside the workspace " +
             vec(limits.workspace_min) + " .. " + vec(limits.workspace_max);
    }
    const auto& q = w.flange_pose.orientation;
    const double norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    if (!std::isfinite(norm) || std::abs(norm - 1) > 1e-6) {
      return at + "orientation is not a unit quaternion (norm " + std::to_string(norm) + ")";
    }
    if (!std::isfinite(w.speed) || w.speed < 0) return at + "speed must be >= 0 (0: default)";
    if (w.speed > limits.max_speed) {
      return at + "speed " + std::to_string(w.speed) + " m/s above the limit " +
             std::to_string(limits.max_speed) + " m/s";
    }
  }
  if (w.gripper == msg::GripperAction::open &&
      (!std::isfinite(w.gripper_opening) || w.gripper_opening <= 0 ||
       w.gripper_opening > limits.max_gripper_opening)) {
    return at + "gripper opening " + std::to_string(w.gripper_opening) + " m outside (0, " +
           std::to_string(limits.max_gripper_opening) + "]";
  }
  return std::nullopt;
}

void add_gripper(const msg::Waypoint& w, std::uint32_t& id, std::vector<protocol::Message>& out) {
  if (w.gripper == msg::GripperAction::open)
    out.emplace_back(protocol::GripperOpen{id++, w.gripper_opening});
  if (w.gripper == msg::GripperAction::close) out.emplace_back(protocol::GripperClose{id++});
}

}  // namespace

std::optional<std::string> refusal(const msg::RobotCommand& command, const Limits& limits) {
  switch (command.kind) {
    case msg::RobotCommandKind::stop:
    case msg::RobotCommandKind::query_state:
      return std::nullopt;
    case msg::RobotCommandKind::gripper:
      if (command.waypoints.empty() || command.waypoints[0].gripper == msg::GripperAction::none) {
        return "a gripper command needs waypoints[0].gripper OPEN or CLOSE";
      }
      return waypoint_refusal(command.waypoints[0], 0, limits, false);
    case msg::RobotCommandKind::move:
      if (command.waypoints.empty()) return "a move needs at least one waypoint";
      for (std::size_t i = 0; i < command.waypoints.size(); ++i) {
        if (auto r = waypoint_refusal(command.waypoints[i], i, limits, true)) return r;
      }
      return std::nullopt;
  }
  return "unknown command kind " + std::to_string(static_cast<int>(command.kind));
}

std::vector<protocol::Message> protocol_commands(const msg::RobotCommand& command,
                                                 const Limits& limits, std::uint32_t first_id) {
  std::vector<protocol::Message> out;
  std::uint32_t id = first_id;
  if (command.kind == msg::RobotCommandKind::gripper) {
    add_gripper(command.waypoints.at(0), id, out);
    return out;
  }
  for (const auto& w : command.waypoints) {
    const auto& p = w.flange_pose.position;
    const auto& q = w.flange_pose.orientation;
    // The protocol's receivers want |q| within 1e-5: normalise what passed the 1e-6 check.
    const double n = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    out.emplace_back(protocol::MoveLinear{id++,
                                          {p.x, p.y, p.z, q.x / n, q.y / n, q.z / n, q.w / n},
                                          w.speed > 0 ? w.speed : limits.default_speed,
                                          limits.accel});
    add_gripper(w, id, out);
  }
  return out;
}

std::uint32_t command_id(const protocol::Message& command) {
  return std::visit(
      [](const auto& m) -> std::uint32_t {
        if constexpr (requires { m.id; }) {
          return m.id;
        } else {
          return 0;
        }
      },
      command);
}

}  // namespace binpick::gateway
