// Topics of the bus peer: for each topic type T, samples written to "test/echo/<T>/ping"
// come back unchanged on "test/echo/<T>/pong"; a standby peer writes PoseEstimate samples on
// "test/standby" with exclusive ownership.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

#include "binpick/bus/bus.hpp"

namespace binpick::testkit {

// Reliable keep-all: the frame tests need every sample delivered, none overwritten.
inline bus::QosProfile echo_qos() {
  bus::QosProfile p;
  p.name = "echo";
  p.reliability = bus::Reliability::reliable;
  p.history = bus::History::keep_all;
  p.durability = bus::Durability::volatile_;
  return p;
}

// The `result` profile made exclusive with a 1 s liveliness lease, as a hot-standby pair would
// run it (DESIGN §5): a reader takes only the strongest live writer's samples.
inline bus::QosProfile standby_qos(const bus::QosConfig& config, std::int32_t strength = 0) {
  auto p = config.profile("result");
  p.ownership = bus::Ownership::exclusive;
  p.ownership_strength = strength;
  p.liveliness_lease = std::chrono::seconds(1);
  return p;
}
inline const bus::Topic<msg::PoseEstimate> standby_topic{"test/standby", "result"};

// The standby peer's stamp_ns, comparable across processes.
inline std::int64_t wall_clock_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

template <class T>
bus::Topic<T> echo_topic(const std::string& type_name, bool ping) {
  // Topic names must outlive the Topic; these are interned per (type, direction).
  static const std::string ping_name = "test/echo/" + type_name + "/ping";
  static const std::string pong_name = "test/echo/" + type_name + "/pong";
  return {ping ? ping_name.c_str() : pong_name.c_str(), "command"};
}

// X(domain type, name) for every topic type.
#define BINPICK_ECHO_TYPES(X)                                                                      \
  X(msg::CaptureRequest, CaptureRequest)                                                           \
  X(msg::StereoFrame, StereoFrame)                                                                 \
  X(msg::Candidates, Candidates)                                                                   \
  X(msg::PoseEstimate, PoseEstimate)                                                               \
  X(msg::GraspPlan, GraspPlan)                                                                     \
  X(msg::RobotCommand, RobotCommand)                                                               \
  X(msg::RobotCommandResult, RobotCommandResult)                                                   \
  X(msg::RobotState, RobotState)                                                                   \
  X(msg::Heartbeat, Heartbeat) X(msg::ServiceStatus, ServiceStatus) X(msg::CycleEvent, CycleEvent) \
      X(msg::CellControl, CellControl) X(msg::PickRecord, PickRecord) X(msg::sim::World, World)

}  // namespace binpick::testkit
