// The TCP edge of binpick-sim: one gateway at a time on 127.0.0.1 (PROTOCOL.md, section 1),
// frames in and out, the STATE stream, and the Controller stepped in the same loop. One thread,
// poll(2) on non-blocking sockets; it sleeps until a socket is ready or the next step is due.
// The STATE stream never leaves 200 ms without a frame, so the controller needs no heartbeats
// of its own (PROTOCOL.md, section 8); the gateway's are the Controller's watchdog input.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "binpick/protocol/codec.hpp"
#include "controller.hpp"

namespace binpick::sim {

struct ServerConfig {
  std::uint16_t port = 30700;  // 0: any free port (see Server::port())
  double step_period = 0.004;  // s between controller steps (250 Hz)
  // s between STATE frames: 100 Hz, twice the protocol's minimum, so that a late wake-up of a
  // loaded machine still keeps them under 20 ms apart.
  double state_period = 0.01;
};

class Server {
 public:
  // Binds and listens at once, so that port() is known before run(); throws std::system_error.
  Server(Controller& controller, const ServerConfig& config);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  std::uint16_t port() const { return port_; }
  // Called after every controller step with its time, in the loop's thread (the world follows
  // the flange and publishes from here). Set before run().
  void set_on_step(std::function<void(double now)> on_step) { on_step_ = std::move(on_step); }
  // Serves until stop(); throws std::system_error if poll(2) fails.
  void run();
  // From any thread or a signal handler (it only writes one byte to a pipe).
  void stop();

 private:
  double now() const;
  void accept_gateway(double now);
  void close_gateway(double now, const char* why);
  void read_gateway(double now);
  void write_pending(double now);
  void send(const protocol::Message& message);

  Controller& controller_;
  ServerConfig config_;
  std::function<void(double now)> on_step_;
  std::uint16_t port_ = 0;
  int listen_fd_ = -1;
  int wake_read_fd_ = -1;
  int wake_write_fd_ = -1;
  std::int64_t epoch_ns_ = 0;  // steady clock at construction: controller time 0

  // The gateway's link; fd -1 when there is none.
  int gateway_fd_ = -1;
  protocol::FrameDecoder decoder_;
  protocol::SequenceChecker sequence_;
  std::uint32_t tx_seq_ = 0;
  std::string pending_;  // encoded frames the socket has not taken yet
};

}  // namespace binpick::sim
