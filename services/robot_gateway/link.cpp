#include "link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>

namespace binpick::gateway {
namespace {

[[noreturn]] void fail(int error, const std::string& what) {
  throw std::system_error(error, std::generic_category(), what);
}

speed_t baud_constant(int baud) {
  switch (baud) {
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 921600:
      return B921600;
    default:
      return B0;
  }
}

// A gateway that cannot write for this long has a dead peer; the watchdog closes the link.
constexpr std::size_t kMaxPendingBytes = 64 * 1024;

}  // namespace

std::string Endpoint::describe() const {
  if (!serial_device.empty()) return serial_device + " at " + std::to_string(baud) + " baud";
  return host + ":" + std::to_string(port);
}

bool valid_baud(int baud) { return baud_constant(baud) != B0; }

Link::Link(const Endpoint& endpoint, int timeout_ms) {
  const auto where = endpoint.describe();
  if (!endpoint.serial_device.empty()) {
    serial_ = true;
    fd_ = open(endpoint.serial_device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) fail(errno, "open " + endpoint.serial_device);
    termios t{};
    if (tcgetattr(fd_, &t) < 0) {
      const int e = errno;
      close(fd_);
      fail(e, endpoint.serial_device + " is not a serial line");
    }
    cfmakeraw(&t);  // 8 data bits, no parity, no echo, no line editing
    t.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF);
    cfsetispeed(&t, baud_constant(endpoint.baud));
    cfsetospeed(&t, baud_constant(endpoint.baud));
    if (tcsetattr(fd_, TCSANOW, &t) < 0) {
      const int e = errno;
      close(fd_);
      fail(e, "configure " + where);
    }
    tcflush(fd_, TCIOFLUSH);  // bytes of an earlier session are not ours
    return;
  }
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (const int rc =
          getaddrinfo(endpoint.host.c_str(), std::to_string(endpoint.port).c_str(), &hints, &found);
      rc != 0) {
    throw std::system_error(EHOSTUNREACH, std::generic_category(),
                            "resolve " + endpoint.host + ": " + gai_strerror(rc));
  }
  fd_ = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) {
    freeaddrinfo(found);
    fail(errno, "socket");
  }
  int rc = connect(fd_, found->ai_addr, found->ai_addrlen);
  freeaddrinfo(found);
  if (rc < 0 && errno == EINPROGRESS) {
    pollfd p{fd_, POLLOUT, 0};
    rc = poll(&p, 1, timeout_ms);
    int error = ETIMEDOUT;
    if (rc > 0) {
      socklen_t length = sizeof error;
      getsockopt(fd_, SOL_SOCKET, SO_ERROR, &error, &length);
    }
    rc = error == 0 ? 0 : -1;
    errno = error;
  }
  if (rc < 0) {
    const int e = errno;
    close(fd_);
    fd_ = -1;
    fail(e, "connect " + where);
  }
  const int on = 1;
  setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
}

Link::~Link() {
  if (fd_ >= 0) close(fd_);
}

bool Link::read(std::string& into, std::string& error) {
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(fd_, buffer, sizeof buffer);
    if (n > 0) {
      into.append(buffer, static_cast<std::size_t>(n));
      if (static_cast<std::size_t>(n) < sizeof buffer) return true;
      continue;
    }
    if (n == 0) {
      // A serial line has no end; read() returns 0 only for a hung-up device.
      error = serial_ ? "serial line hung up" : "the controller closed the connection";
      return false;
    }
    if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
    if (errno == EINTR) continue;
    error = std::strerror(errno);
    return false;
  }
}

bool Link::write(std::string_view bytes, std::string& error) {
  pending_.append(bytes);
  return flush(error);
}

bool Link::flush(std::string& error) {
  while (!pending_.empty()) {
    const ssize_t n = serial_ ? ::write(fd_, pending_.data(), pending_.size())
                              : ::send(fd_, pending_.data(), pending_.size(), MSG_NOSIGNAL);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      error = std::strerror(errno);
      return false;
    }
    pending_.erase(0, static_cast<std::size_t>(n));
  }
  if (pending_.size() > kMaxPendingBytes) {
    error = "the controller does not read";
    return false;
  }
  return true;
}

}  // namespace binpick::gateway
