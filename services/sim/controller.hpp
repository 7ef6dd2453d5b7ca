// The robot controller of binpick-sim: what a real controller's program does with the protocol's
// messages (common/protocol/PROTOCOL.md, sections 4-8), without any I/O. Time is passed in, in
// seconds on any monotonic clock, so that tests run a whole motion in microseconds and exactly.
//
// Motion model: every move is a straight line of the flange origin with the orientation slerped
// along it, on a trapezoidal velocity profile. MOVE_JOINT follows the same path for now: there is
// no arm model yet to interpolate joints of, and the gateway may only rely on reaching the pose.
#pragma once

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "binpick/protocol/messages.hpp"

namespace binpick::sim {

struct ControllerConfig {
  // The flange origin must stay inside this box (robot base frame); the box is convex, so a
  // straight line between two poses inside it stays inside.
  Eigen::Vector3d workspace_min{-1.0, -1.0, 0.0};
  Eigen::Vector3d workspace_max{1.0, 1.0, 1.5};
  double max_speed = 1.0;  // m/s of the flange origin
  double max_accel = 5.0;  // m/s²
  // Orientation changes are limited by the controller alone: the commands carry no angular limit.
  double max_angular_speed = 3.0;   // rad/s
  double max_angular_accel = 15.0;  // rad/s²
  // Flange pose at start-up: above the bin, tool pointing down (180 degrees about x).
  protocol::Pose home{0.5, 0.0, 0.9, 1.0, 0.0, 0.0, 0.0};
  double gripper_max_opening = 0.085;  // m
  double gripper_stroke_time = 0.3;    // s for any open or close, like a pneumatic gripper
  // Motions and the gripper run this many times faster than real time (tests); durations are
  // divided by it, so nothing ever happens instantly. At most 1000.
  double time_scale = 1.0;
  // Repeatability: every motion ends off its target by up to these amounts (seeded).
  bool error_model = true;
  double repeatability = 0.05e-3;                                // m
  double repeatability_angle = 0.01 * std::numbers::pi / 180.0;  // rad
  std::uint64_t seed = 1;
  // No valid frame from the gateway for this long: the link is lost (not scaled by time_scale).
  double link_timeout = 1.0;  // s
  // Outcomes of this many command ids are remembered (the protocol asks for at least 64).
  std::size_t id_memory = 256;
  // Sent in HELLO; must change at every start so that the gateway knows the id memory is gone.
  std::uint32_t boot_id = 0;
};

// One problem with a ControllerConfig, as a one-line text; nullopt if it is usable.
std::optional<std::string> check(const ControllerConfig& config);

// The trapezoidal velocity profile of a path parameter s from 0 to 1: accelerate at `accel` to
// at most `speed`, cruise, decelerate to rest at 1. Infinite limits (a move of length zero) give
// a profile of duration zero.
struct Trapezoid {
  Trapezoid() = default;
  Trapezoid(double max_speed, double accel);
  double duration() const { return 2 * accel_time + cruise_time; }
  double position(double t) const;
  double velocity(double t) const;

  double speed = 0;  // peak ds/dt reached
  double accel = 0;
  double accel_time = 0;
  double cruise_time = 0;
};

class Controller {
 public:
  // Throws std::invalid_argument with check()'s text for a bad config.
  explicit Controller(const ControllerConfig& config);

  // A link (a TCP connection) opened or closed. Closing it while the robot moves stops the robot
  // and latches HEARTBEAT_LOST, as does step() when the link times out.
  void link_opened(double now);
  void link_closed(double now);
  bool link_up() const { return link_up_; }
  // True once the gateway's HELLO arrived on this link: STATE is streamed from then on.
  bool greeted() const { return greeted_; }

  // One valid frame from the gateway; returns the replies in order. Motion and gripper commands
  // are executed at most once per id (PROTOCOL.md, section 6): a repeated id is answered from
  // the id memory. Commands before HELLO get NOT_READY, which is not remembered: the command was
  // never looked at, and a gateway sends it again after its HELLO.
  std::vector<protocol::Message> handle(const protocol::Message& message, double now);
  // Advances motions, the gripper and the link watchdog; returns what happened (DONE, ERROR,
  // FAULT) in order.
  std::vector<protocol::Message> step(double now);

  protocol::State state() const;
  std::uint32_t boot_id() const { return config_.boot_id; }

  // What the gripper holds is the physics world's business (world.hpp): at the end of every
  // gripper stroke the controller calls this with its measured state (gripper at rest) and
  // reports the answer as STATE's `holding`. Without one the gripper never holds anything.
  using GripCheck = std::function<bool(const protocol::State& state)>;
  void set_grip_check(GripCheck check) { grip_check_ = std::move(check); }
  // The on-line collision monitor (collision.hpp): called with the measured state after every
  // step of a motion; a contact (its text) that was not there at the step before raises the
  // COLLISION fault and brakes. Only new contacts count, so that after RESET the robot can move
  // out of the contact it stopped in.
  using ContactCheck = std::function<std::optional<std::string>(const protocol::State& state)>;
  void set_contact_check(ContactCheck check) { contact_check_ = std::move(check); }

 private:
  using Out = std::vector<protocol::Message>;
  // What an ERROR carries, for a rejection or for the end of an ACKed command.
  struct Failure {
    protocol::Code code;
    std::string text;
  };
  // A remembered command id: the command as first received, and its result once it has one.
  struct Outcome {
    std::uint32_t id;
    protocol::Message command;
    std::optional<protocol::Message> result;
  };
  // A move in progress. Times are motion time: wall seconds since the start times time_scale.
  struct Motion {
    Eigen::Vector3d from_position, to_position;
    Eigen::Quaterniond from_rotation, to_rotation;
    // The error model's offsets at the start and at rest, blended along the path so that the
    // measured pose never jumps.
    Eigen::Vector3d from_position_error, to_position_error;
    Eigen::Quaterniond from_rotation_error, to_rotation_error;
    double start = 0;  // wall s
    Trapezoid profile;
    // Once STOP or a fault brakes the robot: path parameter and its rate at brake_time, and the
    // result the command ends with at rest.
    std::optional<double> brake_time;
    double brake_s = 0;
    double brake_rate = 0;
    std::optional<Failure> abort;
  };
  struct GripperStroke {
    double start = 0;  // wall s
    double from_opening = 0, to_opening = 0;
    protocol::GripperState at_rest = protocol::GripperState::open;
  };

  void advance(double now, Out& out);
  void advance_motion(double now, Out& out);
  void advance_stroke(double now, Out& out);
  void handle_command(const protocol::Message& command, std::uint32_t id, double now, Out& out);
  std::optional<Failure> check_command(const protocol::Message& command) const;
  void start(const protocol::Message& command, double now);
  void finish(protocol::Message result, Out& out);
  void brake(double now, Failure result);
  void lose_link(double now, Out& out);
  Outcome* remembered(std::uint32_t id);
  void draw_rest_error(Eigen::Vector3d& position_error, Eigen::Quaterniond& rotation_error);
  double uniform();  // [0, 1) from the seeded generator

  ControllerConfig config_;
  std::uint64_t rng_state_;

  bool link_up_ = false;
  bool greeted_ = false;
  double last_heard_ = 0;  // wall s of the last valid frame

  // Where the robot is on its nominal path, and how far its actual pose is off (error model).
  Eigen::Vector3d position_;
  Eigen::Quaterniond rotation_;
  Eigen::Vector3d position_error_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation_error_ = Eigen::Quaterniond::Identity();
  bool moving_ = false;
  double opening_ = 0;
  protocol::GripperState gripper_ = protocol::GripperState::closed;
  // Whether the closed gripper holds a part, as grip_check_ last answered.
  bool holding_ = false;
  GripCheck grip_check_;
  ContactCheck contact_check_;
  bool in_contact_ = false;
  protocol::Code fault_ = protocol::Code::none;
  std::string fault_text_;
  std::uint32_t last_id_ = 0;

  // The command running, if any: a motion or a gripper stroke, never both.
  std::optional<std::uint32_t> running_id_;
  std::optional<Motion> motion_;
  std::optional<GripperStroke> stroke_;

  std::deque<Outcome> memory_;  // oldest first
};

}  // namespace binpick::sim
