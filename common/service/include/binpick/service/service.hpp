// The scaffold every binpick service shares (DESIGN §6, §10): the common flags, the
// one-line config error with exit code 2, the DDS participant, Heartbeat and ServiceStatus,
// and a clean stop on SIGTERM or SIGINT.
//
//   int main(int argc, char** argv) {
//     MyFlags flags;
//     const auto options = service::parse_args(description, argc, argv,
//                                              [&](config::ArgReader& r) { ... });
//     const auto settings = service::load_or_exit([&] { return load(options.config_path); });
//     return service::run(description, options, [&](service::Runtime& rt) {
//       return std::make_unique<MyNode>(rt, settings);  // lives until the signal
//     });
//   }
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/config/args.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"
#include "binpick/msg/types.hpp"

namespace binpick::service {

struct Description {
  std::string program;  // "binpick-camera": usage lines, log lines
  std::string service;  // "camera": Heartbeat.service, the default instance "camera-1"
  std::string version;
  // The service's part of --help: what it does, its own options and its settings file. The
  // common options are appended.
  std::string usage;
};

// The flags every service takes.
struct CommonOptions {
  std::string config_path;  // --config: the service's settings file; empty: built-in defaults
  std::string cell_path;    // --cell: config/cell.yaml by default
  std::string data_folder;  // --data: overrides the cell file's data_folder
  int domain = 0;           // --domain
  std::string cell_id;      // --cell-id: overrides the cell file's
  std::string instance;     // --instance: "<service>-1" by default
  log::Level log_level = log::Level::info;
};

// The text of --help for the common options (appended to Description::usage).
std::string common_usage();

// Reads the command line: --help and --version print and exit 0; the common flags go to the
// result; every other option goes to `option`, which reads it from the reader and returns
// true, or returns false for an unknown one (a usage error, exit 2).
using OptionReader = std::function<bool(config::ArgReader& reader)>;
CommonOptions parse_args(const Description& description, const std::vector<std::string>& args,
                         const OptionReader& option = {});

// Prints the error's one line on stderr and exits with code 2.
[[noreturn]] void exit_config_error(const config::ConfigError& error);

// Runs `load` (the service's settings file) before any thread starts, so that a bad file is
// reported at once, without DDS start-up: a ConfigError exits as exit_config_error does.
template <class Load>
auto load_or_exit(Load&& load) -> decltype(load()) {
  try {
    return load();
  } catch (const config::ConfigError& e) {
    exit_config_error(e);
  }
}

// Nanoseconds since the Unix epoch (the IDL's time stamps).
std::int64_t now_ns();

// What a node gets from the scaffold.
class Runtime {
 public:
  Runtime(const Description& description, const CommonOptions& options, cell::CellConfig cell,
          bus::QosConfig qos);
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  bus::Participant& participant() { return participant_; }
  const cell::CellConfig& cell() const { return cell_; }
  const std::string& cell_id() const { return cell_.cell_id; }
  // The cell data folder: --data, else the cell file's data_folder.
  cell::CellData data() const;
  const std::string& instance() const { return instance_; }
  const CommonOptions& options() const { return options_; }
  // The header of a sample this service writes now.
  msg::Header header(std::uint64_t request_id = 0) const;

  // Publishes ServiceStatus when state or detail change (keyed, transient-local: a late
  // joiner sees the latest).
  void set_status(msg::ServiceState state, const std::string& detail);
  msg::ServiceState status() const;
  // Heartbeats sent so far (the first goes out at construction).
  std::uint64_t heartbeats() const;

 private:
  void beat();

  Description description_;
  CommonOptions options_;
  cell::CellConfig cell_;
  std::string instance_;
  std::int64_t started_ns_;
  bus::Participant participant_;
  bus::Publisher<msg::Heartbeat> heartbeat_;
  bus::Publisher<msg::ServiceStatus> status_;
  mutable std::mutex mutex_;
  msg::ServiceStatus last_status_;
  std::uint64_t count_ = 0;
  std::jthread beater_;
};

// What run() keeps alive until the stop signal: the service's node.
class Node {
 public:
  virtual ~Node() = default;
};
using NodeFactory = std::function<std::unique_ptr<Node>(Runtime& runtime)>;

// Blocks SIGTERM and SIGINT (before any thread starts, so that no thread takes them), loads
// the QoS and cell files, starts the runtime (STARTING), builds the node with `make` (READY
// unless the node set another state), waits for SIGTERM or SIGINT, then publishes STOPPING and
// destroys the node before the participant. A ConfigError (from the files or from `make`)
// prints its one line on stderr and returns 2. Returns 0 after a clean stop.
int run(const Description& description, const CommonOptions& options, const NodeFactory& make);

}  // namespace binpick::service
