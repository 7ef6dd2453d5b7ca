#include "controller.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <variant>

namespace binpick::sim {
namespace {

using protocol::Code;
using protocol::Message;

constexpr double kInfinity = std::numeric_limits<double>::infinity();

Eigen::Vector3d position_of(const protocol::Pose& p) { return {p.x, p.y, p.z}; }

// Receivers normalise quaternions before use (PROTOCOL.md, section 3).
Eigen::Quaterniond rotation_of(const protocol::Pose& p) {
  return Eigen::Quaterniond(p.qw, p.qx, p.qy, p.qz).normalized();
}

// Texts go into comma-separated frames: no commas in them.
template <class... Parts>
std::string text(const Parts&... parts) {
  std::ostringstream s;
  (s << ... << parts);
  return s.str();
}

bool inside(const Eigen::Vector3d& p, const ControllerConfig& c) {
  return (p.array() >= c.workspace_min.array()).all() &&
         (p.array() <= c.workspace_max.array()).all();
}

// Motion and gripper commands: the ones that carry an id.
std::optional<std::uint32_t> command_id(const Message& m) {
  return std::visit(
      [](const auto& v) -> std::optional<std::uint32_t> {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, protocol::MoveLinear> ||
                      std::is_same_v<T, protocol::MoveJoint> ||
                      std::is_same_v<T, protocol::GripperOpen> ||
                      std::is_same_v<T, protocol::GripperClose>) {
          return v.id;
        } else {
          return std::nullopt;
        }
      },
      m);
}

// The target, speed and acceleration of a move; nullopt for a gripper command.
struct MoveTarget {
  protocol::Pose target;
  double speed;
  double accel;
};

std::optional<MoveTarget> move_target(const Message& m) {
  if (const auto* l = std::get_if<protocol::MoveLinear>(&m)) {
    return MoveTarget{l->target, l->speed, l->accel};
  }
  if (const auto* j = std::get_if<protocol::MoveJoint>(&m)) {
    return MoveTarget{j->target, j->speed, j->accel};
  }
  return std::nullopt;
}

}  // namespace

std::optional<std::string> check(const ControllerConfig& c) {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!c.workspace_min.allFinite() || !c.workspace_max.allFinite() ||
      !(c.workspace_min.array() < c.workspace_max.array()).all()) {
    return "workspace: every minimum must be below its maximum";
  }
  if (!positive(c.max_speed) || !positive(c.max_accel)) {
    return "max speed and acceleration must be > 0";
  }
  if (!positive(c.max_angular_speed) || !positive(c.max_angular_accel)) {
    return "max angular speed and acceleration must be > 0";
  }
  if (!inside(position_of(c.home), c)) return "home pose outside the workspace";
  if (std::abs(Eigen::Quaterniond(c.home.qw, c.home.qx, c.home.qy, c.home.qz).norm() - 1) >
      protocol::kQuaternionTolerance) {
    return "home orientation is not a unit quaternion";
  }
  if (!positive(c.gripper_max_opening) || !positive(c.gripper_stroke_time)) {
    return "gripper opening and stroke time must be > 0";
  }
  // Above 1000 a motion would last less than one step of the server's loop.
  if (!positive(c.time_scale) || c.time_scale > 1000) return "time scale must be in (0, 1000]";
  if (!std::isfinite(c.repeatability) || c.repeatability < 0 ||
      !std::isfinite(c.repeatability_angle) || c.repeatability_angle < 0) {
    return "repeatability must be >= 0";
  }
  if (!positive(c.link_timeout)) return "link timeout must be > 0";
  if (c.id_memory < 64) return "the id memory must hold at least 64 ids (PROTOCOL.md)";
  return std::nullopt;
}

Trapezoid::Trapezoid(double max_speed, double max_accel) : speed(max_speed), accel(max_accel) {
  if (!std::isfinite(speed) || !std::isfinite(accel)) {
    speed = accel = 0;
    return;
  }
  if (speed * speed / accel >= 1) {
    // Never reaches the speed limit: accelerate over the first half, brake over the second.
    accel_time = std::sqrt(1 / accel);
    speed = accel * accel_time;
  } else {
    accel_time = speed / accel;
    cruise_time = (1 - speed * accel_time) / speed;
  }
}

double Trapezoid::position(double t) const {
  const double total = duration();
  if (t >= total) return 1;
  if (t <= 0) return 0;
  if (t < accel_time) return 0.5 * accel * t * t;
  if (t < accel_time + cruise_time) {
    return 0.5 * accel * accel_time * accel_time + speed * (t - accel_time);
  }
  const double left = total - t;
  return 1 - 0.5 * accel * left * left;
}

double Trapezoid::velocity(double t) const {
  const double total = duration();
  if (t <= 0 || t >= total) return 0;
  if (t < accel_time) return accel * t;
  if (t < accel_time + cruise_time) return speed;
  return accel * (total - t);
}

Controller::Controller(const ControllerConfig& config)
    : config_(config),
      rng_state_(config.seed),
      position_(position_of(config.home)),
      rotation_(rotation_of(config.home)) {
  if (const auto problem = check(config_)) throw std::invalid_argument(*problem);
}

void Controller::link_opened(double now) {
  link_up_ = true;
  greeted_ = false;
  last_heard_ = now;
}

void Controller::link_closed(double now) {
  // Nothing can be sent any more: what happens here is kept in the id memory and STATE.
  Out lost;
  advance(now, lost);
  lose_link(now, lost);
}

std::vector<Message> Controller::handle(const Message& message, double now) {
  Out out;
  last_heard_ = now;
  advance(now, out);
  if (const auto id = command_id(message)) {
    handle_command(message, *id, now, out);
    return out;
  }
  std::visit(
      [&](const auto& m) {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, protocol::Hello>) {
          greeted_ = m.version == protocol::kVersion;
          if (!greeted_) {
            out.push_back(protocol::Error{
                0, Code::bad_version,
                text("protocol version ", m.version, " not supported (this controller speaks ",
                     protocol::kVersion, ")")});
            return;
          }
          out.push_back(protocol::Hello{protocol::kVersion, config_.boot_id});
          out.push_back(state());
        } else if constexpr (std::is_same_v<T, protocol::GetState>) {
          out.push_back(state());
        } else if constexpr (std::is_same_v<T, protocol::Stop>) {
          // Every STOP stops; a gripper stroke is left to finish so that no part is dropped.
          if (motion_ && !motion_->abort) brake(now, {Code::stopped, "stopped by STOP"});
        } else if constexpr (std::is_same_v<T, protocol::Reset>) {
          // Both faults this controller raises are gone once RESET arrives: HEARTBEAT_LOST
          // because a link carries it, COLLISION because the robot stands still.
          fault_ = Code::none;
          fault_text_.clear();
          out.push_back(state());
        } else if constexpr (std::is_same_v<T, protocol::Heartbeat>) {
          // Only refreshes the watchdog (above).
        } else {
          out.push_back(
              protocol::Error{0, Code::unknown_type,
                              text(protocol::type_name(message),
                                   " is a controller message; the gateway never sends it")});
        }
      },
      message);
  return out;
}

void Controller::handle_command(const Message& command, std::uint32_t id, double now, Out& out) {
  if (!greeted_) {
    out.push_back(protocol::Error{id, Code::not_ready, "no HELLO yet on this link"});
    return;
  }
  if (Outcome* seen = remembered(id)) {
    if (seen->command != command) {
      out.push_back(protocol::Error{id, Code::id_reused,
                                    text("id ", id, " was used for a different command")});
    } else if (seen->result) {
      out.push_back(*seen->result);
    } else {
      out.push_back(protocol::Ack{id});
    }
    return;
  }
  if (!memory_.empty() && id < memory_.front().id) {
    out.push_back(protocol::Error{
        id, Code::id_reused,
        text("id ", id, " is older than every id remembered (oldest ", memory_.front().id, ")")});
    return;
  }
  if (memory_.size() == config_.id_memory) memory_.pop_front();
  const auto failure = check_command(command);
  if (failure) {
    // A rejection is a result too: the same id gets the same ERROR again.
    protocol::Error error{id, failure->code, failure->text};
    memory_.push_back({id, command, error});
    out.push_back(std::move(error));
    return;
  }
  memory_.push_back({id, command, std::nullopt});
  start(command, now);
  running_id_ = id;
  out.push_back(protocol::Ack{id});
}

std::optional<Controller::Failure> Controller::check_command(const Message& command) const {
  if (fault_ != Code::none) {
    return Failure{Code::faulted, text("fault ", static_cast<int>(fault_), " ",
                                       protocol::code_name(fault_), " latched; RESET first")};
  }
  if (running_id_) return Failure{Code::busy, text("command ", *running_id_, " is running")};
  if (const auto move = move_target(command)) {
    if (!(move->speed > 0) || move->speed > config_.max_speed) {
      return Failure{Code::speed_limit,
                     text("speed ", move->speed, " m/s not in (0; ", config_.max_speed, "] m/s")};
    }
    if (!(move->accel > 0) || move->accel > config_.max_accel) {
      return Failure{Code::speed_limit, text("acceleration ", move->accel, " m/s2 not in (0; ",
                                             config_.max_accel, "] m/s2")};
    }
    const Eigen::Vector3d p = position_of(move->target);
    if (!inside(p, config_)) {
      const auto& lo = config_.workspace_min;
      const auto& hi = config_.workspace_max;
      return Failure{Code::workspace,
                     text("target x=", p.x(), " y=", p.y(), " z=", p.z(),
                          " m outside the workspace x=", lo.x(), "..", hi.x(), " y=", lo.y(), "..",
                          hi.y(), " z=", lo.z(), "..", hi.z(), " m")};
    }
  }
  if (const auto* open = std::get_if<protocol::GripperOpen>(&command)) {
    if (!(open->opening > 0) || open->opening > config_.gripper_max_opening) {
      return Failure{Code::gripper_range, text("opening ", open->opening, " m not in (0; ",
                                               config_.gripper_max_opening, "] m")};
    }
  }
  return std::nullopt;
}

void Controller::start(const Message& command, double now) {
  if (const auto move = move_target(command)) {
    Motion m;
    m.from_position = position_;
    m.to_position = position_of(move->target);
    m.from_rotation = rotation_;
    m.to_rotation = rotation_of(move->target);
    m.from_position_error = position_error_;
    m.from_rotation_error = rotation_error_;
    draw_rest_error(m.to_position_error, m.to_rotation_error);
    m.start = now;
    // One profile of the path parameter that keeps both the flange's linear and its angular
    // speed and acceleration within their limits.
    const double length = (m.to_position - m.from_position).norm();
    const double angle = m.from_rotation.angularDistance(m.to_rotation);
    double rate = kInfinity;
    double rate_accel = kInfinity;
    if (length > 0) {
      rate = move->speed / length;
      rate_accel = move->accel / length;
    }
    if (angle > 0) {
      rate = std::min(rate, config_.max_angular_speed / angle);
      rate_accel = std::min(rate_accel, config_.max_angular_accel / angle);
    }
    m.profile = Trapezoid(rate, rate_accel);
    motion_ = m;
    moving_ = true;
    return;
  }
  GripperStroke s;
  s.start = now;
  s.from_opening = opening_;
  if (const auto* open = std::get_if<protocol::GripperOpen>(&command)) {
    s.to_opening = open->opening;
    s.at_rest = protocol::GripperState::open;
  } else {
    s.to_opening = 0;
    s.at_rest = protocol::GripperState::closed;
  }
  stroke_ = s;
  gripper_ = protocol::GripperState::moving;
}

std::vector<Message> Controller::step(double now) {
  Out out;
  advance(now, out);
  if (link_up_ && now - last_heard_ > config_.link_timeout) lose_link(now, out);
  return out;
}

void Controller::advance(double now, Out& out) {
  if (motion_) advance_motion(now, out);
  if (stroke_) advance_stroke(now, out);
}

void Controller::advance_motion(double now, Out& out) {
  const Motion& m = *motion_;
  const double t = (now - m.start) * config_.time_scale;
  double s = 0;
  bool at_rest = false;
  if (m.brake_time) {
    // Decelerate at the profile's rate until the path parameter comes to rest.
    const double tb = std::min(t - *m.brake_time, m.brake_rate / m.profile.accel);
    s = m.brake_s + m.brake_rate * tb - 0.5 * m.profile.accel * tb * tb;
    at_rest = t - *m.brake_time >= m.brake_rate / m.profile.accel;
  } else {
    s = m.profile.position(t);
    at_rest = t >= m.profile.duration();
  }
  if (s >= 1) {
    // Exactly at the target: interpolation at 1 may be an ulp off it.
    position_ = m.to_position;
    rotation_ = m.to_rotation;
    position_error_ = m.to_position_error;
    rotation_error_ = m.to_rotation_error;
  } else {
    position_ = m.from_position + s * (m.to_position - m.from_position);
    rotation_ = m.from_rotation.slerp(s, m.to_rotation);
    position_error_ = m.from_position_error + s * (m.to_position_error - m.from_position_error);
    rotation_error_ = m.from_rotation_error.slerp(s, m.to_rotation_error);
  }
  if (contact_check_) {
    const auto contact = contact_check_(state());
    if (contact && !in_contact_ && fault_ == Code::none) {
      fault_ = Code::collision;
      fault_text_ = *contact;
      out.push_back(protocol::Fault{fault_, *contact});
      brake(now, {fault_, *contact});
    }
    in_contact_ = contact.has_value();
  }
  if (!at_rest) return;
  const auto id = *running_id_;
  protocol::Message result = protocol::Done{id};
  if (m.abort) result = protocol::Error{id, m.abort->code, m.abort->text};
  motion_.reset();
  moving_ = false;
  finish(std::move(result), out);
}

void Controller::advance_stroke(double now, Out& out) {
  const GripperStroke& g = *stroke_;
  const double fraction =
      std::min(1.0, (now - g.start) * config_.time_scale / config_.gripper_stroke_time);
  opening_ = g.from_opening + fraction * (g.to_opening - g.from_opening);
  if (fraction < 1) return;
  gripper_ = g.at_rest;
  stroke_.reset();
  holding_ = grip_check_ && grip_check_(state());
  finish(protocol::Done{*running_id_}, out);
}

void Controller::finish(Message result, Out& out) {
  const auto id = *running_id_;
  running_id_.reset();
  last_id_ = id;
  if (Outcome* o = remembered(id)) o->result = result;
  out.push_back(std::move(result));
}

void Controller::brake(double now, Failure result) {
  Motion& m = *motion_;
  if (!m.brake_time) {
    const double t = (now - m.start) * config_.time_scale;
    m.brake_time = t;
    m.brake_s = m.profile.position(t);
    m.brake_rate = m.profile.velocity(t);
  }
  m.abort = std::move(result);
}

void Controller::lose_link(double now, Out& out) {
  link_up_ = false;
  greeted_ = false;
  if (!motion_) return;  // at rest (or only the gripper moving): nothing is latched
  const std::string why = "gateway link lost while moving";
  fault_ = Code::heartbeat_lost;
  fault_text_ = why;
  out.push_back(protocol::Fault{fault_, why});
  brake(now, {fault_, why});
}

Controller::Outcome* Controller::remembered(std::uint32_t id) {
  const auto it =
      std::find_if(memory_.begin(), memory_.end(), [id](const Outcome& o) { return o.id == id; });
  return it == memory_.end() ? nullptr : &*it;
}

protocol::State Controller::state() const {
  const Eigen::Vector3d p = position_ + position_error_;
  const Eigen::Quaterniond q = (rotation_ * rotation_error_).normalized();
  protocol::State s;
  s.flange = {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()};
  s.moving = moving_;
  s.gripper = gripper_;
  s.opening = opening_;
  s.holding = holding_;
  s.fault = fault_;
  s.last_id = last_id_;
  s.fault_text = fault_text_;
  return s;
}

double Controller::uniform() {
  // splitmix64: the same numbers on every standard library, unlike std distributions.
  std::uint64_t z = (rng_state_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * 0x1.0p-53;
}

void Controller::draw_rest_error(Eigen::Vector3d& position_error,
                                 Eigen::Quaterniond& rotation_error) {
  if (!config_.error_model) {
    position_error.setZero();
    rotation_error.setIdentity();
    return;
  }
  // A point uniform in the unit ball, by rejection from the cube around it.
  auto in_ball = [this] {
    for (;;) {
      Eigen::Vector3d v(2 * uniform() - 1, 2 * uniform() - 1, 2 * uniform() - 1);
      if (v.squaredNorm() <= 1 && v.squaredNorm() > 1e-12) return v;
    }
  };
  position_error = config_.repeatability * in_ball();
  rotation_error =
      Eigen::AngleAxisd(config_.repeatability_angle * uniform(), in_ball().normalized());
}

}  // namespace binpick::sim
