// binpick-robot-gateway on the bus: RobotCommand and the sequencer's Heartbeat in;
// RobotCommandResult, RobotState (at the controller's stream rate) and ServiceStatus out. One
// thread owns the controller link and the Gateway state machine; the bus callbacks only queue
// commands and note heartbeats for it.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/protocol/codec.hpp"
#include "binpick/service/service.hpp"
#include "command_journal.hpp"
#include "gateway.hpp"
#include "link.hpp"

namespace binpick::gateway {

struct Settings {
  Endpoint endpoint;
  Limits limits;
  Timing timing;
  std::string journal_path;      // empty: <instance>.journal in the working folder
  double reconnect_min_s = 0.1;  // first retry after a failed connect or a lost link
  double reconnect_max_s = 2.0;  // backoff doubles up to this
  int connect_timeout_ms = 500;
};

class GatewayNode : public service::Node {
 public:
  // Throws std::runtime_error if the journal cannot be written.
  GatewayNode(service::Runtime& runtime, const Settings& settings);
  ~GatewayNode() override;

 private:
  void loop(const std::stop_token& stop);
  void try_connect(double now);
  void close_link(const std::string& why);
  void read_link(double now);
  void apply(Output out);
  void publish_state();
  void update_status();
  double now() const;

  service::Runtime& runtime_;
  Settings settings_;
  CommandJournal journal_;
  Gateway gateway_;
  bus::Publisher<msg::RobotState> state_out_;
  bus::Publisher<msg::RobotCommandResult> results_out_;

  std::mutex mutex_;
  std::deque<msg::RobotCommand> inbox_;
  int wake_fd_ = -1;  // eventfd: a command is waiting

  // The I/O thread's own.
  std::unique_ptr<Link> link_;
  protocol::FrameDecoder decoder_;
  protocol::SequenceChecker sequence_;
  std::uint32_t tx_seq_ = 0;
  double next_attempt_ = 0;
  double backoff_ = 0;
  std::string last_connect_error_;
  std::int64_t epoch_ns_ = 0;

  // steady ns of the sequencer's last heartbeat; 0: never seen (no watchdog then).
  std::atomic<std::int64_t> sequencer_heard_ns_{0};

  bus::Subscriber<msg::RobotCommand> commands_in_;  // after everything its callbacks use
  bus::Subscriber<msg::Heartbeat> heartbeats_in_;
  std::jthread io_;
};

}  // namespace binpick::gateway
