// The messages of the robot controller protocol (common/protocol/PROTOCOL.md), as plain structs.
// Every unit is SI: metres, seconds, m/s, m/s², unit quaternions (x y z w).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

namespace binpick::protocol {

inline constexpr std::uint32_t kVersion = 1;
// A whole frame, from '$' to '\n' inclusive. Small enough for any controller's string type.
inline constexpr std::size_t kMaxFrameBytes = 512;
// Free text (ERROR, FAULT, STATE): keeps the longest frame (STATE) under kMaxFrameBytes.
inline constexpr std::size_t kMaxTextBytes = 200;
// Sequence numbers, command ids and boot ids fit a signed 32-bit INT (KRL, URScript, Karel).
inline constexpr std::uint32_t kSeqModulus = 1u << 31;
inline constexpr std::uint32_t kMaxId = kSeqModulus - 1;
// | |q| - 1 | allowed: senders printing float32 or ~7 significant digits still pass.
inline constexpr double kQuaternionTolerance = 1e-5;

// Flange pose in the robot base frame.
struct Pose {
  double x = 0, y = 0, z = 0;
  double qx = 0, qy = 0, qz = 0, qw = 1;
  bool operator==(const Pose&) const = default;
};

enum class GripperState { open, closed, moving };

// One table for ERROR replies, FAULT and STATE's fault field (PROTOCOL.md, "Codes").
enum class Code : std::uint16_t {
  none = 0,
  bad_frame = 100,
  bad_checksum = 101,
  frame_too_long = 102,
  unknown_type = 103,
  bad_fields = 104,
  bad_number = 105,
  bad_quaternion = 106,
  bad_sequence = 107,
  bad_version = 108,
  busy = 200,
  faulted = 201,
  workspace = 202,
  speed_limit = 203,
  unreachable = 204,
  gripper_range = 205,
  id_reused = 206,
  stopped = 207,
  not_ready = 208,
  collision = 300,
  workspace_violation = 301,
  speed_violation = 302,
  heartbeat_lost = 303,
  emergency_stop = 304,
  gripper_fault = 305,
  internal = 399,
};

// "BAD_CHECKSUM" etc.; "UNKNOWN" for a value outside the table.
std::string_view code_name(Code code);
// nullopt for a number outside the table.
std::optional<Code> code_from_number(std::uint32_t number);

// Gateway -> controller and controller -> gateway (each side sends one after connecting).
struct Hello {
  std::uint32_t version = kVersion;
  std::uint32_t boot = 0;  // changes at every start of the sender
  bool operator==(const Hello&) const = default;
};

// Gateway -> controller. `id` is the command id: executed at most once.
struct MoveLinear {
  std::uint32_t id = 0;
  Pose target;
  double speed = 0;  // m/s of the flange
  double accel = 0;  // m/s²
  bool operator==(const MoveLinear&) const = default;
};

struct MoveJoint {
  std::uint32_t id = 0;
  Pose target;
  double speed = 0;  // peak m/s of the flange along the joint path
  double accel = 0;
  bool operator==(const MoveJoint&) const = default;
};

struct GripperOpen {
  std::uint32_t id = 0;
  double opening = 0;  // m between the jaws
  bool operator==(const GripperOpen&) const = default;
};

struct GripperClose {
  std::uint32_t id = 0;
  bool operator==(const GripperClose&) const = default;
};

struct GetState {
  bool operator==(const GetState&) const = default;
};

struct Stop {
  bool operator==(const Stop&) const = default;
};

struct Reset {
  bool operator==(const Reset&) const = default;
};

// Both directions.
struct Heartbeat {
  bool operator==(const Heartbeat&) const = default;
};

// Controller -> gateway.
struct Ack {
  std::uint32_t id = 0;
  bool operator==(const Ack&) const = default;
};

struct Done {
  std::uint32_t id = 0;
  bool operator==(const Done&) const = default;
};

struct Error {
  std::uint32_t id = 0;  // 0: about a frame, not a command
  Code code = Code::internal;
  std::string text;
  bool operator==(const Error&) const = default;
};

struct State {
  Pose flange;
  bool moving = false;
  GripperState gripper = GripperState::open;
  double opening = 0;
  bool holding = false;
  Code fault = Code::none;
  std::uint32_t last_id = 0;  // last command finished (DONE or ERROR); 0: none since start
  std::string fault_text;
  bool operator==(const State&) const = default;
};

struct Fault {
  Code code = Code::internal;
  std::string text;
  bool operator==(const Fault&) const = default;
};

using Message = std::variant<Hello, MoveLinear, MoveJoint, GripperOpen, GripperClose, GetState,
                             Stop, Reset, Heartbeat, Ack, Done, Error, State, Fault>;

// What travels: a message with its sender's sequence number.
struct Frame {
  std::uint32_t seq = 0;
  Message message;
  bool operator==(const Frame&) const = default;
};

// The wire keyword: "MOVE_LINEAR" etc.
std::string_view type_name(const Message& message);

}  // namespace binpick::protocol
