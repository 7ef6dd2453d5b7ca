// The robot gateway's side of the protocol for binpick-sim's tests: connects over TCP or opens
// a serial line (the simulator's pseudo-terminal), sends frames with its own sequence numbers,
// decodes what comes back. Every wait is bounded.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "binpick/protocol/codec.hpp"

namespace binpick::sim::testing_gateway {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using protocol::Message;

constexpr auto kWait = 3s;  // for anything that should take milliseconds

// The gateway's side: frames out with its own sequence numbers, frames in through a decoder.
class Gateway {
 public:
  explicit Gateway(std::uint16_t port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = htons(port);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
    const int on = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  }
  // On a serial line: the simulator's pseudo-terminal, raw as a gateway would set its port.
  explicit Gateway(const std::string& terminal) : socket_(false) {
    fd_ = open(terminal.c_str(), O_RDWR | O_NOCTTY);
    termios t{};
    connected_ = fd_ >= 0 && tcgetattr(fd_, &t) == 0;
    cfmakeraw(&t);
    connected_ = connected_ && tcsetattr(fd_, TCSANOW, &t) == 0;
  }
  ~Gateway() { close(fd_); }
  Gateway(const Gateway&) = delete;
  Gateway& operator=(const Gateway&) = delete;

  bool connected() const { return connected_; }

  void send(const Message& message) {
    if (std::holds_alternative<protocol::Hello>(message)) seq_ = 0;
    send_raw(protocol::encode({seq_, message}));
    seq_ = protocol::next_seq(seq_);
    last_sent_ = Clock::now();
  }

  void send_raw(const std::string& bytes) {
    const ssize_t n = socket_ ? ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL)
                              : write(fd_, bytes.data(), bytes.size());
    ASSERT_EQ(n, static_cast<ssize_t>(bytes.size()));
  }

  // The next message that `want` accepts, or nullopt after `timeout` or when the peer closed.
  // Heartbeats go out meanwhile, as a gateway sends them while it waits.
  std::optional<Message> wait_for(const std::function<bool(const Message&)>& want,
                                  Clock::duration timeout = kWait) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      while (!received_.empty()) {
        const auto m = received_.front();
        received_.erase(received_.begin());
        if (want(m)) return m;
      }
      if (Clock::now() - last_sent_ > 200ms) send(protocol::Heartbeat{});
      if (!receive(50ms)) return std::nullopt;
    }
    return std::nullopt;
  }

  template <class T>
  std::optional<T> wait_for_type(Clock::duration timeout = kWait) {
    const auto m = wait_for([](const Message& x) { return std::holds_alternative<T>(x); }, timeout);
    return m ? std::optional<T>(std::get<T>(*m)) : std::nullopt;
  }

  // True once the peer closed the connection, within `timeout`.
  bool closed_by_peer(Clock::duration timeout = kWait) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      if (!receive(50ms)) return true;
    }
    return false;
  }

  // Counts frames of each kind seen, also those wait_for skipped.
  int states_seen = 0;
  int errors_seen = 0;

 private:
  // false when the peer closed the connection.
  bool receive(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return true;
    char buffer[4096];
    const ssize_t n = read(fd_, buffer, sizeof buffer);
    if (n <= 0) return false;
    for (auto& r : decoder_.feed({buffer, static_cast<std::size_t>(n)})) {
      const auto* frame = std::get_if<protocol::Frame>(&r);
      EXPECT_NE(frame, nullptr) << "the simulator sent a bad frame: "
                                << std::get<protocol::DecodeError>(r).text;
      if (!frame) continue;
      EXPECT_FALSE(sequence_.check(*frame).has_value()) << "out-of-order frame";
      states_seen += std::holds_alternative<protocol::State>(frame->message);
      errors_seen += std::holds_alternative<protocol::Error>(frame->message);
      received_.push_back(frame->message);
    }
    return true;
  }

  int fd_ = -1;
  bool socket_ = true;
  bool connected_ = false;
  std::uint32_t seq_ = 0;
  Clock::time_point last_sent_ = Clock::now();
  protocol::FrameDecoder decoder_;
  protocol::SequenceChecker sequence_;
  std::vector<Message> received_;
};

}  // namespace binpick::sim::testing_gateway
