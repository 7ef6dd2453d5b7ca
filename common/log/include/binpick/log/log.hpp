// One log format for every executable:
//   2026-12-13T19:30:00.123Z INFO  detector-1 cell=cell-a req=42 | message
// Service instance and cell id are set once at start-up; the request id goes with each
// line where one applies. Lines are written whole (one write per line) to stderr.
#pragma once

#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>

namespace binpick::log {

enum class Level { debug, info, warn, error };

// "debug", "info", "warn" or "error"; nullopt for anything else.
std::optional<Level> parse_level(std::string_view text);
std::string_view level_name(Level level);

void init(std::string service_instance, std::string cell_id, Level level);
void set_level(Level level);
Level level();
bool enabled(Level level);

// Formats one whole line (exposed for tests).
std::string format_line(Level level, std::uint64_t request_id, std::string_view message);
void write(Level level, std::uint64_t request_id, std::string_view message);

// Streams a line; written when the statement ends.
class Line {
 public:
  Line(Level level, std::uint64_t request_id) : level_(level), request_id_(request_id) {}
  Line(const Line&) = delete;
  Line& operator=(const Line&) = delete;
  ~Line() { write(level_, request_id_, stream_.str()); }
  template <class T>
  Line& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  Level level_;
  std::uint64_t request_id_;
  std::ostringstream stream_;
};

}  // namespace binpick::log

// Arguments are only evaluated when the level is enabled. `req` is the request id (0: none).
#define BINPICK_LOG(lvl, req)                                 \
  if (!::binpick::log::enabled(::binpick::log::Level::lvl)) { \
  } else                                                      \
    ::binpick::log::Line(::binpick::log::Level::lvl, (req))
#define LOG_DEBUG BINPICK_LOG(debug, 0)
#define LOG_INFO BINPICK_LOG(info, 0)
#define LOG_WARN BINPICK_LOG(warn, 0)
#define LOG_ERROR BINPICK_LOG(error, 0)
