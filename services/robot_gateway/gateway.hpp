// The protocol client (PROTOCOL.md) as a state machine without I/O: RobotCommands in, protocol
// messages out, frames from the controller in, RobotCommandResults and the robot's state out.
// Time is passed in (seconds on a monotonic clock), so tests drive it frame by frame.
//
// One command runs at a time; more wait in order. A RobotCommand becomes one or more protocol
// commands (limits.hpp), each with its own id from the journal. Results are cached by request
// id (the same request twice gets the same reply, DESIGN §6); after a restart the journal gives
// a repeated request its old ids, and the controller's first results answer it.
#pragma once

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "binpick/msg/types.hpp"
#include "binpick/protocol/messages.hpp"
#include "command_journal.hpp"
#include "limits.hpp"

namespace binpick::gateway {

struct Timing {
  double heartbeat_period = 0.2;  // s of silence before the gateway sends HEARTBEAT
  double link_timeout = 1.0;      // s without a valid frame: the link is lost
  // s without the sequencer's heartbeat while the robot moves: STOP (DESIGN §6). One lease.
  double sequencer_timeout = 1.0;
};

// What a call produced: frames to send, finished commands, whether the state changed.
struct Output {
  std::vector<protocol::Message> send;
  std::vector<msg::RobotCommandResult> results;  // header.request_id set; the node stamps it
  bool state_changed = false;
  bool close_link = false;  // the link timed out
};

class Gateway {
 public:
  // `boot` goes into our HELLO: it changes at every start of the gateway.
  Gateway(const Limits& limits, CommandJournal& journal, std::uint32_t boot, Timing timing = {});

  // A link to the controller is open: HELLO goes out.
  Output link_opened(double now);
  // The link closed (or link_opened's caller gave up on it): commands in flight fail.
  Output link_closed(const std::string& why);
  Output on_message(const protocol::Message& message, double now);
  Output on_decode_error(const std::string& text);
  // Heartbeats while idle, the link watchdog, and the sequencer watchdog: with
  // `sequencer_silence` (s since the sequencer's last heartbeat; nullopt while none was ever
  // seen) above the timeout, a moving robot is stopped, once per silence.
  Output tick(double now, std::optional<double> sequencer_silence = std::nullopt);
  Output submit(const msg::RobotCommand& command, double now);

  // The link is up and the controller's first STATE on it came: the state is live.
  bool connected() const { return ready_ && state_on_link_; }
  const std::optional<protocol::State>& state() const { return state_; }
  std::uint64_t last_request_id() const { return last_request_id_; }
  // A fault text for RobotState: the controller's latched fault, or the link's problem.
  std::string fault_reason() const;

 private:
  struct Request {
    msg::RobotCommand command;
    std::vector<protocol::Message> steps;   // empty until ids are assigned
    std::optional<JournalEntry> journaled;  // from an earlier run of the gateway
    std::size_t next = 0;                   // index of the step to send
    bool sent = false;                      // steps[next] is out, its DONE or ERROR awaited
    bool done_waiting_state = false;        // the last DONE came; finish on the next STATE
  };

  void send(Output& out, protocol::Message message, double now);
  void start_next(Output& out, double now);
  // Ends the running (front) request. Failures of the link are not remembered: a resend of the
  // request then asks the controller, through the journal, what became of it.
  void finish_front(Output& out, msg::Status status, const std::string& reason,
                    bool remember = true);
  // Answers a request; `remember`: the same request id gets this reply again.
  void reply(Output& out, std::uint64_t request_id, msg::Status status, const std::string& reason,
             bool remember);
  msg::Pose flange() const;

  Limits limits_;
  CommandJournal& journal_;
  std::uint32_t own_boot_;
  Timing timing_;

  bool open_ = false;   // a link exists
  bool ready_ = false;  // the controller's HELLO came on it
  std::optional<std::uint32_t> boot_;
  double last_sent_ = 0;
  double last_heard_ = 0;
  std::optional<protocol::State> state_;
  bool state_on_link_ = false;
  bool reset_sent_ = false;
  bool stopped_for_silence_ = false;
  bool stopping_for_silence_ = false;  // the next STOPPED answers that STOP
  std::string link_problem_ = "no controller link yet";

  std::deque<Request> queue_;                    // front runs
  std::deque<msg::RobotCommandResult> replies_;  // recent results by request id
  std::uint64_t last_request_id_ = 0;
};

}  // namespace binpick::gateway
