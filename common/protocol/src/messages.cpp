#include "binpick/protocol/messages.hpp"

#include <array>
#include <utility>

namespace binpick::protocol {
namespace {

constexpr std::array<std::pair<Code, std::string_view>, 26> kCodes{{
    {Code::none, "NONE"},
    {Code::bad_frame, "BAD_FRAME"},
    {Code::bad_checksum, "BAD_CHECKSUM"},
    {Code::frame_too_long, "FRAME_TOO_LONG"},
    {Code::unknown_type, "UNKNOWN_TYPE"},
    {Code::bad_fields, "BAD_FIELDS"},
    {Code::bad_number, "BAD_NUMBER"},
    {Code::bad_quaternion, "BAD_QUATERNION"},
    {Code::bad_sequence, "BAD_SEQUENCE"},
    {Code::bad_version, "BAD_VERSION"},
    {Code::busy, "BUSY"},
    {Code::faulted, "FAULTED"},
    {Code::workspace, "WORKSPACE"},
    {Code::speed_limit, "SPEED_LIMIT"},
    {Code::unreachable, "UNREACHABLE"},
    {Code::gripper_range, "GRIPPER_RANGE"},
    {Code::id_reused, "ID_REUSED"},
    {Code::stopped, "STOPPED"},
    {Code::not_ready, "NOT_READY"},
    {Code::collision, "COLLISION"},
    {Code::workspace_violation, "WORKSPACE_VIOLATION"},
    {Code::speed_violation, "SPEED_VIOLATION"},
    {Code::heartbeat_lost, "HEARTBEAT_LOST"},
    {Code::emergency_stop, "EMERGENCY_STOP"},
    {Code::gripper_fault, "GRIPPER_FAULT"},
    {Code::internal, "INTERNAL"},
}};

// Indexed like Message's alternatives.
constexpr std::array<std::string_view, std::variant_size_v<Message>> kTypeNames{
    "HELLO", "MOVE_LINEAR", "MOVE_JOINT", "GRIPPER_OPEN", "GRIPPER_CLOSE", "GET_STATE", "STOP",
    "RESET", "HEARTBEAT",   "ACK",        "DONE",         "ERROR",         "STATE",     "FAULT"};

}  // namespace

std::string_view code_name(Code code) {
  for (const auto& [value, name] : kCodes) {
    if (value == code) return name;
  }
  return "UNKNOWN";
}

std::optional<Code> code_from_number(std::uint32_t number) {
  for (const auto& entry : kCodes) {
    if (static_cast<std::uint32_t>(entry.first) == number) return entry.first;
  }
  return std::nullopt;
}

std::string_view type_name(const Message& message) { return kTypeNames[message.index()]; }

}  // namespace binpick::protocol
