// The cell's processes as the `binpick cell` verbs start them: binpick-sim, the robot gateway
// and the camera (and later every service), each its own child process on one DDS domain,
// found next to this binpick executable (build/<vendor>/bin/). `cell prepare` starts a
// simulated cell per scene; `cell run` supervises the same processes.
#pragma once

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "binpick/process/child.hpp"

namespace binpick::cli {

// build/<vendor>/bin/<name>: the directory of the running binpick.
std::filesystem::path cell_executable(const std::string& name);

// A site's settings for one of the cell's executables ("sim", "robot-gateway", "camera", ...)
// sit beside its cell file as <service>.yaml: their --config arguments, or none.
std::vector<std::string> settings_beside(const std::string& cell_file, const std::string& service);

// A command line: the executable's path and its arguments.
struct Command {
  std::string path;
  std::vector<std::string> args;
};

// `command` run inside the network namespace `netns` by `ip netns exec`, which execs it: the
// pid stays the command's, so a supervisor's signals reach it. A cell spread over several
// hosts is tested on one machine this way, a namespace per host (root only). Throws
// std::runtime_error when `ip` is not on PATH.
Command in_network_namespace(const std::string& netns, const Command& command);

// One child process, named for messages. Its stdout is read only by wait_for_prefix (the
// cell's executables print nothing else there); stderr is this process's.
class CellProcess {
 public:
  // Throws std::runtime_error naming the executable when it cannot be started.
  CellProcess(std::string name, const std::vector<std::string>& args);
  CellProcess(const CellProcess&) = delete;
  CellProcess& operator=(const CellProcess&) = delete;
  ~CellProcess();  // stop()

  const std::string& name() const { return name_; }
  pid_t pid() const;
  // The first stdout line starting with `prefix` (binpick-sim's "listening on 127.0.0.1:");
  // throws std::runtime_error when the process ends first or `timeout` passes.
  std::string wait_for_prefix(const std::string& prefix, std::chrono::milliseconds timeout);
  // SIGTERM, then SIGKILL after `grace`; the exit code when it ended by itself in time.
  std::optional<int> stop(std::chrono::milliseconds grace = std::chrono::seconds(5));

 private:
  std::string name_;
  std::optional<process::Child> child_;
};

// binpick-sim with the robot gateway connected to it and the sim-backend camera: the whole
// simulated robot and camera of one cell.
struct SimCellOptions {
  std::string cell_file;              // --cell of every process
  int domain = 0;                     // --domain of every process
  std::vector<std::string> sim_args;  // e.g. --scene calibration --time-scale 20
  std::filesystem::path work_dir;     // where the gateway keeps its command-id journal
  std::string log_level = "warn";     // of every process
  std::chrono::milliseconds start_timeout = std::chrono::seconds(60);
};

class SimCell {
 public:
  // Starts binpick-sim on a free port and waits until it listens, then the gateway and the
  // camera; throws std::runtime_error naming the process that failed. Whether the gateway
  // reached the controller shows on the bus (RobotState.connected).
  explicit SimCell(const SimCellOptions& options);
  SimCell(const SimCell&) = delete;
  SimCell& operator=(const SimCell&) = delete;
  ~SimCell();  // stop()
  // Stops the camera, the gateway, then the sim (the order nothing complains in).
  void stop();

 private:
  std::vector<std::unique_ptr<CellProcess>> processes_;  // in start order
};

}  // namespace binpick::cli
