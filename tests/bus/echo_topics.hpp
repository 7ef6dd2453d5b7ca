// Topics that the bus peer echoes: for each topic type T, samples written to
// "test/echo/<T>/ping" come back unchanged on "test/echo/<T>/pong".
#pragma once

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
  X(msg::RobotState, RobotState) X(msg::Heartbeat, Heartbeat) X(msg::ServiceStatus, ServiceStatus) \
      X(msg::CycleEvent, CycleEvent) X(msg::CellControl, CellControl)                              \
          X(msg::PickRecord, PickRecord) X(msg::sim::World, World)

}  // namespace binpick::testkit
