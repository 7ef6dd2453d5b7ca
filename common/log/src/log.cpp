#include "binpick/log/log.hpp"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <mutex>

namespace binpick::log {
namespace {

struct State {
  std::mutex mutex;
  std::string service = "binpick";
  std::string cell_id;
};

State& state() {
  static State s;
  return s;
}

std::atomic<Level>& current_level() {
  static std::atomic<Level> l{Level::info};
  return l;
}

}  // namespace

std::optional<Level> parse_level(std::string_view text) {
  if (text == "debug") return Level::debug;
  if (text == "info") return Level::info;
  if (text == "warn") return Level::warn;
  if (text == "error") return Level::error;
  return std::nullopt;
}

std::string_view level_name(Level level) {
  switch (level) {
    case Level::debug:
      return "DEBUG";
    case Level::info:
      return "INFO ";
    case Level::warn:
      return "WARN ";
    case Level::error:
      return "ERROR";
  }
  return "?    ";
}

void init(std::string service_instance, std::string cell_id, Level level) {
  auto& s = state();
  {
    const std::lock_guard lock(s.mutex);
    s.service = std::move(service_instance);
    s.cell_id = std::move(cell_id);
  }
  set_level(level);
}

void set_level(Level level) { current_level().store(level); }
Level level() { return current_level().load(); }
bool enabled(Level l) { return l >= current_level().load(); }

std::string format_line(Level level, std::uint64_t request_id, std::string_view message) {
  const auto now = std::chrono::system_clock::now();
  const auto secs = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm utc{};
  gmtime_r(&secs, &utc);
  char stamp[32];
  const auto n = std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &utc);
  std::snprintf(stamp + n, sizeof stamp - n, ".%03dZ", static_cast<int>(ms));

  std::string line;
  line.reserve(96 + message.size());
  line += stamp;
  line += ' ';
  line += level_name(level);
  line += ' ';
  {
    auto& s = state();
    const std::lock_guard lock(s.mutex);
    line += s.service;
    if (!s.cell_id.empty()) {
      line += " cell=";
      line += s.cell_id;
    }
  }
  if (request_id != 0) {
    line += " req=";
    line += std::to_string(request_id);
  }
  line += " | ";
  line += message;
  line += '\n';
  return line;
}

void write(Level level, std::uint64_t request_id, std::string_view message) {
  if (!enabled(level)) return;
  const auto line = format_line(level, request_id, message);
  // One write(2) per line so that lines from threads and processes do not interleave.
  [[maybe_unused]] const auto written = ::write(STDERR_FILENO, line.data(), line.size());
}

}  // namespace binpick::log
