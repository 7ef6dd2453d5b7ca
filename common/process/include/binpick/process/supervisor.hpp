// Keeps a set of programs running (`binpick cell run`, DESIGN §6): each is restarted when it
// exits, after a back-off that doubles with every quick exit and resets once the program has
// run for a while; stop() ends them in reverse start order, SIGTERM first, SIGKILL after a
// grace period. Single-threaded: the owner calls poll() from its loop.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "binpick/process/child.hpp"

namespace binpick::process {

struct Program {
  std::string name;  // unique, for events and lookups ("detector")
  std::string path;
  std::vector<std::string> args;
  std::string log_file;  // stdout and stderr appended here; empty: inherited
};

struct SupervisorOptions {
  std::chrono::milliseconds first_backoff{250};
  std::chrono::milliseconds max_backoff{8000};
  // A run this long counts as healthy: the next restart waits first_backoff again.
  std::chrono::milliseconds healthy_run{10000};
  std::chrono::milliseconds stop_grace{5000};
};

struct SupervisorEvent {
  enum class Kind { started, exited, start_failed, stopped };
  Kind kind = Kind::started;
  std::string program;
  int exit_code = 0;                        // exited, stopped (-1: killed after the grace)
  std::chrono::milliseconds restart_in{0};  // exited, start_failed
  std::string detail;                       // start_failed: why
};
std::string describe(const SupervisorEvent& event);

class Supervisor {
 public:
  using Clock = std::chrono::steady_clock;
  explicit Supervisor(SupervisorOptions options = {},
                      std::function<void(const SupervisorEvent&)> on_event = {});
  ~Supervisor();  // stop()
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  // Starts `program` now. std::invalid_argument for a duplicate name; std::runtime_error if
  // the very first start fails (a missing executable is a setup error, not a crash to retry).
  void add(Program program);
  // Reaps programs that ended and restarts those whose back-off has passed.
  void poll(Clock::time_point now = Clock::now());
  // Stops every program, last started first; no restarts afterwards.
  void stop();

  bool running(const std::string& name) const;
  std::optional<pid_t> pid(const std::string& name) const;
  int restarts(const std::string& name) const;

 private:
  struct Entry;
  Entry& find(const std::string& name) const;
  void start(Entry& entry, Clock::time_point now);
  void emit(const SupervisorEvent& event) const;

  SupervisorOptions options_;
  std::function<void(const SupervisorEvent&)> on_event_;
  std::vector<std::unique_ptr<Entry>> entries_;  // in start order
  bool stopped_ = false;
};

}  // namespace binpick::process
