#include "server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <system_error>
#include <variant>

#include "binpick/log/log.hpp"

namespace binpick::sim {
namespace {

// A gateway that stops reading while we stream STATE at 100 Hz would make us buffer without
// bound; past this much unsent output its link counts as lost.
constexpr std::size_t kMaxPendingBytes = std::size_t{64} * 1024;

[[noreturn]] void fail(const char* what) {
  throw std::system_error(errno, std::generic_category(), what);
}

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

Server::Server(Controller& controller, const ServerConfig& config)
    : controller_(controller), config_(config), epoch_ns_(steady_ns()) {
  int wake[2];
  if (pipe2(wake, O_NONBLOCK | O_CLOEXEC) < 0) fail("pipe2");
  wake_read_fd_ = wake[0];
  wake_write_fd_ = wake[1];
  if (config_.pty) {
    open_pty();
    return;
  }
  listen_fd_ = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) fail("socket");
  const int on = 1;
  // A restarted simulator gets its port back while old connections sit in TIME_WAIT.
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = htons(config_.port);
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) < 0) {
    close(listen_fd_);
    throw std::system_error(errno, std::generic_category(),
                            "bind 127.0.0.1:" + std::to_string(config_.port));
  }
  if (listen(listen_fd_, 4) < 0) fail("listen");
  socklen_t length = sizeof address;
  if (getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length) < 0) {
    fail("getsockname");
  }
  port_ = ntohs(address.sin_port);
}

Server::~Server() {
  for (int fd : {gateway_fd_, pty_slave_fd_, listen_fd_, wake_read_fd_, wake_write_fd_}) {
    if (fd >= 0) close(fd);
  }
}

void Server::open_pty() {
  gateway_fd_ = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (gateway_fd_ < 0) fail("posix_openpt");
  if (grantpt(gateway_fd_) < 0) fail("grantpt");
  if (unlockpt(gateway_fd_) < 0) fail("unlockpt");
  char name[128];
  if (const int e = ptsname_r(gateway_fd_, name, sizeof name); e != 0) {
    throw std::system_error(e, std::generic_category(), "ptsname_r");
  }
  pty_path_ = name;
  pty_slave_fd_ = open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (pty_slave_fd_ < 0) {
    throw std::system_error(errno, std::generic_category(), "open " + pty_path_);
  }
  // A serial line as PROTOCOL.md asks for (8N1, no flow control) and raw: no echo, no line
  // editing, no CR/LF translation. The baud rate is what a real line would use; a pty ignores it.
  termios t{};
  if (tcgetattr(pty_slave_fd_, &t) < 0) fail("tcgetattr");
  cfmakeraw(&t);
  t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | PARENB | CRTSCTS);
  t.c_cflag |= CS8 | CLOCAL | CREAD;
  t.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF);
  cfsetspeed(&t, B460800);
  if (tcsetattr(pty_slave_fd_, TCSANOW, &t) < 0) fail("tcsetattr");
}

void Server::stop() {
  const char byte = 0;
  // A full pipe already holds a wake-up; nothing else can go wrong that a caller could handle.
  [[maybe_unused]] const auto n = write(wake_write_fd_, &byte, 1);
}

double Server::now() const { return static_cast<double>(steady_ns() - epoch_ns_) * 1e-9; }

void Server::run() {
  double next_step = now();
  double next_state = next_step;
  for (;;) {
    const double t = now();
    double due = next_step;
    if (link_open_ && controller_.greeted()) due = std::min(due, next_state);
    const int timeout_ms = static_cast<int>(std::ceil(std::max(0.0, due - t) * 1e3));

    // poll(2) skips the listening socket's entry on a pseudo-terminal (fd -1).
    pollfd fds[3] = {{wake_read_fd_, POLLIN, 0}, {listen_fd_, POLLIN, 0}, {gateway_fd_, 0, 0}};
    fds[2].events = static_cast<short>(POLLIN | (pending_.empty() ? 0 : POLLOUT));
    const nfds_t count = gateway_fd_ >= 0 ? 3 : 2;
    if (poll(fds, count, timeout_ms) < 0) {
      if (errno == EINTR) continue;
      fail("poll");
    }
    if (fds[0].revents) {
      close_gateway(now(), "the simulator stops");
      return;
    }
    if (fds[1].revents & POLLIN) accept_gateway(now());
    // Only if accept() did not just replace the gateway polled.
    if (count == 3 && fds[2].fd == gateway_fd_ && (fds[2].revents & (POLLIN | POLLHUP | POLLERR))) {
      read_gateway(now());
    }

    const double after = now();
    if (after >= next_step) {
      for (const auto& message : controller_.step(after)) send(message);
      if (on_step_) on_step_(after);
      // A late wake-up is not made up for with a burst of steps: the controller is exact for
      // any step times.
      next_step = std::max(next_step + config_.step_period, after);
      if (link_open_ && !controller_.link_up()) {
        write_pending(after);
        close_gateway(after, "no valid frame for the link timeout");
      }
    }
    if (link_open_ && controller_.greeted() && after >= next_state) {
      send(controller_.state());
      next_state = std::max(next_state + config_.state_period, after);
    }
    if (gateway_fd_ >= 0 && !pending_.empty()) write_pending(after);
  }
}

void Server::accept_gateway(double now) {
  const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
  if (fd < 0) {
    // The peer may have gone between poll and accept; the next poll tries again.
    if (errno == EAGAIN || errno == EWOULDBLOCK || errno == ECONNABORTED || errno == EINTR) return;
    fail("accept");
  }
  // One gateway at a time, and the newest wins: a restarted gateway must get in even while
  // its predecessor's socket is still half-open.
  if (gateway_fd_ >= 0) close_gateway(now, "a new gateway connected");
  const int on = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  gateway_fd_ = fd;
  decoder_ = protocol::FrameDecoder();
  open_link(now);
  LOG_INFO << "gateway connected";
}

void Server::open_link(double now) {
  sequence_.reset();
  tx_seq_ = 0;
  pending_.clear();
  controller_.link_opened(now);
  link_open_ = true;
}

void Server::close_gateway(double now, const char* why) {
  if (!link_open_) return;
  link_open_ = false;
  pending_.clear();
  // A pseudo-terminal stays open for the next HELLO, without the frames we wrote that nobody
  // read (the next gateway would take them for its own link's); a socket is done.
  if (config_.pty) {
    tcflush(pty_slave_fd_, TCIFLUSH);
  } else {
    close(gateway_fd_);
    gateway_fd_ = -1;
  }
  if (controller_.link_up()) controller_.link_closed(now);
  LOG_INFO << "gateway link closed: " << why;
}

void Server::read_gateway(double now) {
  char buffer[4096];
  // Bounded, so that a gateway that floods us cannot starve the controller's steps.
  for (int reads = 0; reads < 16; ++reads) {
    const ssize_t n = read(gateway_fd_, buffer, sizeof buffer);
    if (n == 0) {
      close_gateway(now, "the gateway closed the connection");
      return;
    }
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;
      if (errno == EINTR) continue;
      close_gateway(now, std::strerror(errno));
      return;
    }
    for (auto& result : decoder_.feed({buffer, static_cast<std::size_t>(n)})) {
      if (!link_open_) {
        // A serial line's link starts with the gateway's HELLO (PROTOCOL.md, section 1): what
        // comes before has no link to be answered on.
        const auto* frame = std::get_if<protocol::Frame>(&result);
        if (frame == nullptr || !std::holds_alternative<protocol::Hello>(frame->message)) {
          LOG_DEBUG << "no link yet: ignored bytes before the gateway's HELLO";
          continue;
        }
        open_link(now);
        LOG_INFO << "gateway link opened on " << pty_path_;
      }
      if (const auto* error = std::get_if<protocol::DecodeError>(&result)) {
        // The decoder cannot tell us a command id, so these go out with id 0.
        LOG_DEBUG << "discarded a frame: " << error->text;
        send(protocol::Error{0, error->code, error->text});
        continue;
      }
      const auto& frame = std::get<protocol::Frame>(result);
      if (const auto error = sequence_.check(frame)) {
        send(protocol::Error{0, error->code, error->text});
        continue;
      }
      for (const auto& reply : controller_.handle(frame.message, now)) send(reply);
    }
  }
}

void Server::send(const protocol::Message& message) {
  if (!link_open_) return;
  // Our HELLO starts our count afresh (PROTOCOL.md, section 4).
  if (std::holds_alternative<protocol::Hello>(message)) tx_seq_ = 0;
  pending_ += protocol::encode({tx_seq_, message});
  tx_seq_ = protocol::next_seq(tx_seq_);
}

void Server::write_pending(double now) {
  while (!pending_.empty()) {
    // MSG_NOSIGNAL: a socket whose peer has gone must not kill us with SIGPIPE; a terminal's
    // master side never raises it.
    const ssize_t n = config_.pty
                          ? write(gateway_fd_, pending_.data(), pending_.size())
                          : ::send(gateway_fd_, pending_.data(), pending_.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      close_gateway(now, std::strerror(errno));
      return;
    }
    pending_.erase(0, static_cast<std::size_t>(n));
  }
  if (pending_.size() > kMaxPendingBytes) close_gateway(now, "the gateway does not read");
}

}  // namespace binpick::sim
