#include "binpick/service/service.hpp"

#include <pthread.h>
#include <signal.h>

#include <algorithm>
#include <condition_variable>
#include <cstdlib>
#include <iostream>
#include <stdexcept>

#include "binpick/config/config.hpp"

namespace binpick::service {
namespace {

// Heartbeats go out four times a lease, so that one lost best-effort sample never makes a
// live service look dead.
std::chrono::nanoseconds beat_period(const bus::QosConfig& qos) {
  const auto lease = qos.profile(bus::topics::heartbeat.profile).liveliness_lease;
  if (lease.count() <= 0) return std::chrono::milliseconds(250);
  return std::max<std::chrono::nanoseconds>(lease / 4, std::chrono::milliseconds(10));
}

std::string instance_name(const Description& description, const CommonOptions& options) {
  return options.instance.empty() ? description.service + "-1" : options.instance;
}

sigset_t stop_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  return set;
}

}  // namespace

std::string common_usage() {
  return R"(common options:
  --config FILE       the service's settings file (YAML, every key optional)
  --cell FILE         cell configuration (default config/cell.yaml)
  --domain D          DDS domain, 0 <= D <= 232 (default 0)
  --cell-id ID        overrides the cell file's cell_id
  --data DIR          the cell data folder (calibration, registered parts, journal;
                      default: the cell file's data_folder)
  --instance NAME     this instance's name in Heartbeat, ServiceStatus and logs
  --log-level L       debug, info, warn or error (default info)
  --help              this text
  --version           the version and the DDS vendor

Stops cleanly on SIGTERM or SIGINT. Configuration errors exit with status 2 and one line on
stderr naming the file, the key and the problem.
)";
}

CommonOptions parse_args(const Description& description, const std::vector<std::string>& args,
                         const OptionReader& option) {
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") {
      std::cout << description.usage << "\n" << common_usage();
      std::exit(0);
    }
    if (a == "--version") {
      std::cout << description.program << " " << description.version << " ("
                << bus::Participant::vendor() << ")\n";
      std::exit(0);
    }
  }
  CommonOptions o;
  config::ArgReader reader(description.program, args);
  while (reader.next()) {
    if (reader.is("--config")) {
      o.config_path = reader.value();
    } else if (reader.is("--cell")) {
      o.cell_path = reader.value();
    } else if (reader.is("--domain")) {
      o.domain = static_cast<int>(reader.integer(0, 232));
    } else if (reader.is("--data")) {
      o.data_folder = reader.value();
      if (o.data_folder.empty()) reader.fail("--data: expected a folder");
    } else if (reader.is("--cell-id")) {
      o.cell_id = reader.value();
      if (o.cell_id.empty()) reader.fail("--cell-id: expected a non-empty id");
    } else if (reader.is("--instance")) {
      o.instance = reader.value();
      if (o.instance.empty()) reader.fail("--instance: expected a non-empty name");
    } else if (reader.is("--log-level")) {
      const auto l = log::parse_level(reader.value());
      if (!l) reader.fail("--log-level: expected debug, info, warn or error");
      o.log_level = *l;
    } else if (!option || !option(reader)) {
      reader.unknown();
    }
  }
  return o;
}

void exit_config_error(const config::ConfigError& error) {
  std::cerr << error.what() << "\n";
  std::exit(config::exit_config_error);
}

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

cell::CellData Runtime::data() const {
  return cell::CellData(options_.data_folder.empty() ? cell_.data_folder : options_.data_folder);
}

Runtime::Runtime(const Description& description, const CommonOptions& options,
                 cell::CellConfig cell, bus::QosConfig qos)
    : description_(description),
      options_(options),
      cell_(std::move(cell)),
      instance_(instance_name(description, options)),
      started_ns_(now_ns()),
      participant_({.domain_id = options.domain, .name = instance_, .qos = std::move(qos)}),
      heartbeat_(participant_, bus::topics::heartbeat),
      status_(participant_, bus::topics::service_status) {
  if (!options.cell_id.empty()) cell_.cell_id = options.cell_id;
  last_status_.cell_id = cell_.cell_id;
  last_status_.instance = instance_;
  last_status_.state = msg::ServiceState::starting;
  {
    const std::lock_guard lock(mutex_);
    last_status_.header = header();
    status_.write(last_status_);
  }
  beat();
  beater_ = std::jthread([this, period = beat_period(participant_.qos())](std::stop_token stop) {
    std::mutex m;
    std::condition_variable_any cv;
    std::unique_lock lock(m);
    while (!cv.wait_for(lock, stop, period, [] { return false; }) && !stop.stop_requested()) {
      beat();
    }
  });
}

Runtime::~Runtime() {
  beater_.request_stop();
  if (beater_.joinable()) beater_.join();
}

msg::Header Runtime::header(std::uint64_t request_id) const {
  return {.cell_id = cell_.cell_id,
          .source = instance_,
          .request_id = request_id,
          .stamp_ns = now_ns()};
}

void Runtime::beat() {
  msg::Heartbeat h;
  h.cell_id = cell_.cell_id;
  h.instance = instance_;
  h.header = header();
  h.service = description_.service;
  h.version = description_.version;
  h.started_ns = started_ns_;
  {
    const std::lock_guard lock(mutex_);
    h.count = ++count_;
  }
  heartbeat_.write(h);
}

void Runtime::set_status(msg::ServiceState state, const std::string& detail) {
  const std::lock_guard lock(mutex_);
  if (state == last_status_.state && detail == last_status_.detail) return;
  if (state != last_status_.state) {
    LOG_INFO << "status " << static_cast<int>(last_status_.state) << " -> "
             << static_cast<int>(state) << (detail.empty() ? "" : ": ") << detail;
  }
  last_status_.state = state;
  last_status_.detail = detail;
  last_status_.header = header();
  status_.write(last_status_);
}

msg::ServiceState Runtime::status() const {
  const std::lock_guard lock(mutex_);
  return last_status_.state;
}

std::uint64_t Runtime::heartbeats() const {
  const std::lock_guard lock(mutex_);
  return count_;
}

int run(const Description& description, const CommonOptions& options, const NodeFactory& make) {
  // Blocked here, before the middleware starts its threads: they inherit the mask, so the
  // signal waits for sigwait below instead of interrupting whichever thread it lands on.
  const sigset_t signals = stop_signals();
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  // Before the files load, so that their warnings (e.g. a bad BINPICK_SHM) are in our format.
  log::init(instance_name(description, options), options.cell_id, options.log_level);

  std::unique_ptr<Runtime> runtime;
  std::unique_ptr<Node> node;
  try {
    auto qos = bus::load_qos_config(bus::default_qos_path());
    auto cell = cell::load_cell_config(
        options.cell_path.empty() ? config::default_config_path("cell.yaml") : options.cell_path);
    log::init(instance_name(description, options),
              options.cell_id.empty() ? cell.cell_id : options.cell_id, options.log_level);
    runtime = std::make_unique<Runtime>(description, options, std::move(cell), std::move(qos));
    node = make(*runtime);
  } catch (const config::ConfigError& e) {
    std::cerr << e.what() << "\n";
    return config::exit_config_error;
  } catch (const std::exception& e) {
    // Anything else at start-up (a socket, a device): one line too, but not a config error.
    std::cerr << description.program << ": " << e.what() << "\n";
    return 1;
  }
  if (runtime->status() == msg::ServiceState::starting) {
    runtime->set_status(msg::ServiceState::ready, "");
  }
  LOG_INFO << description.program << " " << description.version << " ("
           << bus::Participant::vendor() << ") running on domain " << options.domain;

  int signal = 0;
  sigwait(&signals, &signal);
  LOG_INFO << "stopping on " << (signal == SIGTERM ? "SIGTERM" : "SIGINT");
  runtime->set_status(msg::ServiceState::stopping, "");
  node.reset();
  runtime.reset();
  return 0;
}

}  // namespace binpick::service
