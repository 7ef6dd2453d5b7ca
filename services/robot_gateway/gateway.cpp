#include "gateway.hpp"

#include <stdexcept>
#include <variant>

#include "binpick/log/log.hpp"

namespace binpick::gateway {
namespace {

using protocol::Code;

// Recent replies kept for repeated request ids (DESIGN §6: a small cache).
constexpr std::size_t kRememberedReplies = 64;

msg::Status status_of(Code code) {
  switch (code) {
    case Code::busy:
      return msg::Status::busy;
    case Code::stopped:
    case Code::collision:
    case Code::workspace_violation:
    case Code::speed_violation:
    case Code::heartbeat_lost:
    case Code::emergency_stop:
    case Code::gripper_fault:
    case Code::internal:
      return msg::Status::failed;  // it ran, and ended badly
    default:
      return msg::Status::rejected;  // the controller refused it up front
  }
}

std::string describe(Code code, const std::string& text) {
  std::string s(protocol::code_name(code));
  if (!text.empty()) s += ": " + text;
  return s;
}

}  // namespace

Gateway::Gateway(const Limits& limits, CommandJournal& journal, std::uint32_t boot, Timing timing)
    : limits_(limits), journal_(journal), own_boot_(boot), timing_(timing) {}

void Gateway::send(Output& out, protocol::Message message, double now) {
  out.send.push_back(std::move(message));
  last_sent_ = now;
}

Output Gateway::link_opened(double now) {
  Output out;
  open_ = true;
  ready_ = false;
  state_on_link_ = false;
  reset_sent_ = false;
  last_heard_ = now;
  link_problem_ = "waiting for the controller's HELLO";
  send(out, protocol::Hello{protocol::kVersion, own_boot_}, now);
  return out;
}

Output Gateway::link_closed(const std::string& why) {
  Output out;
  open_ = false;
  ready_ = false;
  state_on_link_ = false;
  stopping_for_silence_ = false;
  link_problem_ = "controller link down: " + why;
  out.state_changed = true;
  // In flight or waiting: failed, never silently retried (DESIGN §6). A resend of the same
  // request gets its journaled ids, so the controller can say what became of it.
  while (!queue_.empty()) {
    const auto& front = queue_.front();
    const bool in_flight = front.sent || front.done_waiting_state || front.next > 0;
    finish_front(
        out, msg::Status::failed,
        (in_flight ? "controller link lost while the command ran (" : "controller link lost (") +
            why + "); not retried",
        false);
  }
  return out;
}

Output Gateway::on_decode_error(const std::string& text) {
  LOG_WARN << "discarded a frame from the controller: " << text;
  return {};
}

Output Gateway::on_message(const protocol::Message& message, double now) {
  Output out;
  last_heard_ = now;
  if (const auto* hello = std::get_if<protocol::Hello>(&message)) {
    if (boot_ && *boot_ != hello->boot) {
      LOG_WARN << "controller restarted (boot " << *boot_ << " -> " << hello->boot
               << "): its command-id memory is gone";
    }
    boot_ = hello->boot;
    ready_ = true;
    link_problem_.clear();
    LOG_INFO << "controller link up (boot " << hello->boot << ")";
    start_next(out, now);
    return out;
  }
  if (!ready_) {
    LOG_DEBUG << "ignored " << protocol::type_name(message) << " before the controller's HELLO";
    return out;
  }
  std::visit(
      [&](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        // ACK needs nothing: DONE or ERROR follows. Those name the command they answer.
        Request* front = queue_.empty() ? nullptr : &queue_.front();
        const bool current =
            front && front->sent && command_id(front->steps[front->next]) == command_id(message);
        if constexpr (std::is_same_v<M, protocol::State>) {
          state_ = m;
          state_on_link_ = true;
          out.state_changed = true;
          // Our own link loss latched this; its cause is gone now that we are back
          // (PROTOCOL.md, section 9). Every other fault waits for the operator.
          if (m.fault == Code::heartbeat_lost && !reset_sent_) {
            LOG_INFO << "clearing HEARTBEAT_LOST latched while the gateway was away";
            send(out, protocol::Reset{}, now);
            reset_sent_ = true;
          }
          if (front && front->done_waiting_state) finish_front(out, msg::Status::ok, "");
        } else if constexpr (std::is_same_v<M, protocol::Done>) {
          if (!current) {
            LOG_WARN << "DONE for command " << m.id << ", which is not running";
            return;
          }
          front->sent = false;
          if (++front->next == front->steps.size()) front->done_waiting_state = true;
        } else if constexpr (std::is_same_v<M, protocol::Error>) {
          if (m.id == 0 || !current) {
            LOG_WARN << "controller: " << describe(m.code, m.text)
                     << (m.id ? " (command " + std::to_string(m.id) + ", not running)" : "");
            return;
          }
          std::string interrupted;
          if (m.code == Code::stopped && stopping_for_silence_) {
            interrupted = std::string(msg::kInterruptedMotion) + " (the sequencer fell silent); ";
          } else if (m.code == Code::heartbeat_lost) {
            interrupted = std::string(msg::kInterruptedMotion) + " (the controller link dropped); ";
          }
          stopping_for_silence_ = false;
          finish_front(out, status_of(m.code),
                       interrupted + std::string(protocol::type_name(front->steps[front->next])) +
                           " " + std::to_string(m.id) + ": " + describe(m.code, m.text));
        } else if constexpr (std::is_same_v<M, protocol::Fault>) {
          LOG_WARN << "controller fault " << describe(m.code, m.text);
          out.state_changed = true;
        }
      },
      message);
  start_next(out, now);
  return out;
}

Output Gateway::tick(double now, std::optional<double> sequencer_silence) {
  Output out;
  if (!open_) return out;
  if (now - last_heard_ > timing_.link_timeout) {
    out.close_link = true;
    return out;
  }
  const bool silent = sequencer_silence && *sequencer_silence > timing_.sequencer_timeout;
  if (!silent) stopped_for_silence_ = false;
  if (silent && ready_ && state_ && state_->moving && !stopped_for_silence_) {
    LOG_WARN << "the sequencer's heartbeat is lost (" << *sequencer_silence
             << " s) while the robot moves: STOP";
    send(out, protocol::Stop{}, now);
    stopped_for_silence_ = true;
    stopping_for_silence_ = true;
  }
  if (ready_ && now - last_sent_ >= timing_.heartbeat_period) send(out, protocol::Heartbeat{}, now);
  return out;
}

Output Gateway::submit(const msg::RobotCommand& command, double now) {
  Output out;
  const auto id = command.header.request_id;
  for (const auto& r : replies_) {
    if (r.header.request_id == id) {
      out.results.push_back(r);
      return out;
    }
  }
  for (const auto& q : queue_) {
    if (q.command.header.request_id == id) return out;  // its answer is on the way
  }
  if (command.kind == msg::RobotCommandKind::stop) {
    if (!ready_) {
      reply(out, id, msg::Status::failed, link_problem_, false);
      return out;
    }
    // Every STOP stops. The running motion ends with STOPPED; what waits never starts.
    send(out, protocol::Stop{}, now);
    while (queue_.size() > 1) {
      const auto victim = queue_.back().command.header.request_id;
      queue_.pop_back();
      reply(out, victim, msg::Status::failed, "cancelled by STOP " + std::to_string(id), false);
    }
    if (!queue_.empty() && !queue_.front().sent && queue_.front().next == 0) {
      finish_front(out, msg::Status::failed, "cancelled by STOP " + std::to_string(id));
    }
    reply(out, id, msg::Status::ok, "", true);
    return out;
  }
  if (command.kind == msg::RobotCommandKind::query_state) {
    if (ready_ && state_) {
      reply(out, id, msg::Status::ok, "", false);
    } else {
      reply(out, id, msg::Status::failed, link_problem_, false);
    }
    return out;
  }
  if (const auto why = refusal(command, limits_)) {
    LOG_WARN << "refused request " << id << ": " << *why;
    reply(out, id, msg::Status::rejected, *why, true);
    return out;
  }
  if (!ready_) {
    // Not remembered: the same request is welcome again once the link is back.
    reply(out, id, msg::Status::failed, link_problem_, false);
    return out;
  }
  queue_.push_back({.command = command, .journaled = journal_.find(id)});
  start_next(out, now);
  return out;
}

void Gateway::start_next(Output& out, double now) {
  while (ready_ && !queue_.empty()) {
    auto& r = queue_.front();
    if (r.sent || r.done_waiting_state) return;
    if (r.steps.empty()) {
      const auto count = protocol_commands(r.command, limits_, 1).size();
      if (r.journaled) {
        if (r.journaled->boot != *boot_) {
          // That controller's memory is gone: sending the ids again could move the robot twice.
          finish_front(out, msg::Status::failed,
                       "sent before the gateway restarted to controller boot " +
                           std::to_string(r.journaled->boot) +
                           ", which has restarted since (boot " + std::to_string(*boot_) +
                           "): outcome unknown, not resent");
          continue;
        }
        LOG_INFO << "request " << r.command.header.request_id << " was sent before a restart: "
                 << "resending its ids " << r.journaled->first_id << ".."
                 << r.journaled->first_id + r.journaled->count - 1;
        r.steps = protocol_commands(r.command, limits_, r.journaled->first_id);
      } else {
        try {
          const auto entry =
              journal_.record(r.command.header.request_id, static_cast<std::uint32_t>(count),
                              *boot_, state_ ? state_->last_id : 0);
          r.steps = protocol_commands(r.command, limits_, entry.first_id);
        } catch (const std::runtime_error& e) {
          // Without a durable id the command could run twice after a restart: refuse it.
          finish_front(out, msg::Status::failed, std::string("command journal: ") + e.what(),
                       false);
          continue;
        }
      }
    }
    r.sent = true;
    send(out, r.steps[r.next], now);
    return;
  }
}

void Gateway::finish_front(Output& out, msg::Status status, const std::string& reason,
                           bool remember) {
  const auto id = queue_.front().command.header.request_id;
  queue_.pop_front();
  reply(out, id, status, reason, remember);
}

void Gateway::reply(Output& out, std::uint64_t request_id, msg::Status status,
                    const std::string& reason, bool remember) {
  msg::RobotCommandResult r;
  r.header.request_id = request_id;
  r.status = status;
  r.reason = reason;
  r.flange_pose = flange();
  if (remember) {
    replies_.push_back(r);
    if (replies_.size() > kRememberedReplies) replies_.pop_front();
  }
  last_request_id_ = request_id;
  out.results.push_back(std::move(r));
}

msg::Pose Gateway::flange() const {
  msg::Pose p;
  if (!state_) return p;
  const auto& f = state_->flange;
  p.position = {f.x, f.y, f.z};
  p.orientation = {f.qx, f.qy, f.qz, f.qw};
  return p;
}

std::string Gateway::fault_reason() const {
  if (!ready_) return link_problem_;
  // A HEARTBEAT_LOST latched by our own link loss is being cleared (RESET sent): no fault of
  // the robot, and a sequencer must not stop the cell for it.
  const bool clearing = state_ && state_->fault == Code::heartbeat_lost && reset_sent_;
  if (state_ && state_->fault != Code::none && !clearing) {
    return describe(state_->fault, state_->fault_text);
  }
  return "";
}

}  // namespace binpick::gateway
