// The byte link to a controller (PROTOCOL.md, section 1): a TCP connection, or a serial line
// (8N1, no flow control). Both are a non-blocking file descriptor carrying the same stream.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace binpick::gateway {

struct Endpoint {
  std::string host = "127.0.0.1";
  std::uint16_t port = 30700;
  std::string serial_device;  // used instead of TCP when set
  int baud = 460800;
  std::string describe() const;
};

// Baud rates a serial line may use (termios constants exist for these).
bool valid_baud(int baud);

class Link {
 public:
  // Connects (TCP: bounded by `timeout_ms`) or opens the serial device; throws
  // std::system_error saying what failed.
  Link(const Endpoint& endpoint, int timeout_ms);
  ~Link();
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  int fd() const { return fd_; }
  // Appends what the peer sent; false once the peer closed or the link failed (`error` says why).
  bool read(std::string& into, std::string& error);
  // Queues bytes and writes what the kernel takes; false on failure.
  bool write(std::string_view bytes, std::string& error);
  // Writes queued bytes; false on failure.
  bool flush(std::string& error);
  bool pending() const { return !pending_.empty(); }

 private:
  int fd_ = -1;
  bool serial_ = false;
  std::string pending_;
};

}  // namespace binpick::gateway
