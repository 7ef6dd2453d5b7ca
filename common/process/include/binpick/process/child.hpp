// Child processes (multi-process tests, benchmarks, the supervisor): spawn, read their
// stdout line by line with a deadline, SIGKILL them and clean the Fast DDS shared-memory
// files a killed process leaves behind.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace binpick::process {

class Child {
 public:
  // Starts `path` with `args`; its stdout is readable with read_line(), stderr is inherited.
  // Throws std::runtime_error naming `path` when it cannot be started.
  Child(const std::string& path, const std::vector<std::string>& args);
  // The same with stdout and stderr appended to `output_file` (a service's log; read_line
  // then has nothing to read).
  Child(const std::string& path, const std::vector<std::string>& args,
        const std::string& output_file);
  ~Child();  // kills the child if it still runs
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  // The next line of the child's stdout, without the newline; nullopt on timeout or EOF.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  // Reads lines until one equals `line`; false on timeout or EOF.
  bool wait_for_line(const std::string& line, std::chrono::milliseconds timeout);
  // SIGKILL, reap, and clean the shared-memory files it may have left.
  void kill_hard();
  // Waits for the child to exit; its exit code, or nullopt on timeout (then it is killed).
  std::optional<int> wait_exit(std::chrono::milliseconds timeout);
  // Without waiting: the exit code (128 + signal when killed) if the child has ended.
  std::optional<int> poll_exit();
  // SIGTERM, then SIGKILL once `grace` has passed; the exit code if it ended within it.
  std::optional<int> terminate(std::chrono::milliseconds grace);
  bool running() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int stdout_fd_ = -1;
  std::string buffer_;
};

// Removes Fast DDS shared-memory segments of dead processes (`fastdds shm clean`).
void clean_shared_memory();

}  // namespace binpick::process
