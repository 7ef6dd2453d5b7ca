// The link edge of binpick-sim: one gateway at a time on 127.0.0.1 TCP, or on a pseudo-terminal
// for the serial variant (PROTOCOL.md, section 1), frames in and out, the STATE stream, and the
// Controller stepped in the same loop. One thread, poll(2) on non-blocking sockets; it sleeps until
// a socket is ready or the next step is due. The STATE stream never leaves 200 ms without a frame,
// so the controller needs no heartbeats of its own (PROTOCOL.md, section 8); the gateway's are the
// Controller's watchdog input.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "binpick/protocol/codec.hpp"
#include "controller.hpp"

namespace binpick::sim {

struct ServerConfig {
  std::uint16_t port = 30700;  // 0: any free port (see Server::port())
  // Serve on a pseudo-terminal (the serial variant: see Server::pty_path()) instead of TCP.
  bool pty = false;
  double step_period = 0.004;  // s between controller steps (250 Hz)
  // s between STATE frames: 100 Hz, twice the protocol's minimum, so that a late wake-up of a
  // loaded machine still keeps them under 20 ms apart.
  double state_period = 0.01;
};

class Server {
 public:
  // Binds and listens (or opens the pseudo-terminal) at once, so that port() or pty_path() is
  // known before run(); throws std::system_error.
  Server(Controller& controller, const ServerConfig& config);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  std::uint16_t port() const { return port_; }
  // The terminal a gateway opens with ServerConfig::pty (e.g. /dev/pts/3); else empty.
  const std::string& pty_path() const { return pty_path_; }
  // Called after every controller step with its time, in the loop's thread (the world follows
  // the flange and publishes from here). Set before run().
  void set_on_step(std::function<void(double now)> on_step) { on_step_ = std::move(on_step); }
  // Serves until stop(); throws std::system_error if poll(2) fails.
  void run();
  // From any thread or a signal handler (it only writes one byte to a pipe).
  void stop();

 private:
  double now() const;
  void open_pty();
  void accept_gateway(double now);
  void open_link(double now);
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

  // The gateway's link. On TCP its socket, -1 when there is none. On a pseudo-terminal the
  // master side, open for the server's lifetime: there the link opens with the gateway's HELLO
  // and closes on the link timeout, and the server keeps the slave side open too, so that a
  // gateway closing and reopening the terminal is no hang-up.
  int gateway_fd_ = -1;
  bool link_open_ = false;
  int pty_slave_fd_ = -1;
  std::string pty_path_;
  protocol::FrameDecoder decoder_;
  protocol::SequenceChecker sequence_;
  std::uint32_t tx_seq_ = 0;
  std::string pending_;  // encoded frames the socket has not taken yet
};

}  // namespace binpick::sim
