#include "binpick/process/durable_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace binpick::process {
namespace {

void write_synced(const std::string& path, const std::string& text, int flags) {
  const int fd = open(path.c_str(), flags | O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  const bool ok =
      write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && fsync(fd) == 0;
  const int error = errno;
  close(fd);
  if (!ok) throw std::runtime_error("cannot write " + path + ": " + std::strerror(error));
}

}  // namespace

void append_durably(const std::string& path, const std::string& text) {
  write_synced(path, text, O_APPEND);
}

void replace_durably(const std::string& path, const std::string& text) {
  const auto temporary = path + ".new";
  write_synced(temporary, text, O_TRUNC);
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    throw std::runtime_error("cannot replace " + path + ": " + std::strerror(errno));
  }
}

}  // namespace binpick::process
