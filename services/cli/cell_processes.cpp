#include "cell_processes.hpp"

#include <signal.h>

#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "binpick/log/log.hpp"

namespace binpick::cli {

std::filesystem::path cell_executable(const std::string& name) {
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("cannot find this executable's folder: " + ec.message());
  const auto path = self.parent_path() / name;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw std::runtime_error(name + " is not next to binpick (" + path.string() +
                             "): build it for this flavour");
  }
  return path;
}

Command in_network_namespace(const std::string& netns, const Command& command) {
  std::filesystem::path ip;
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "/usr/sbin:/usr/bin:/sbin:/bin");
  for (std::string dir; ip.empty() && std::getline(dirs, dir, ':');) {
    std::error_code ec;
    if (const auto candidate = std::filesystem::path(dir) / "ip";
        std::filesystem::is_regular_file(candidate, ec)) {
      ip = candidate;
    }
  }
  if (ip.empty()) throw std::runtime_error("ip (iproute2) is not on PATH: it runs --netns");
  Command wrapped{ip.string(), {"netns", "exec", netns, command.path}};
  wrapped.args.insert(wrapped.args.end(), command.args.begin(), command.args.end());
  return wrapped;
}

CellProcess::CellProcess(std::string name, const std::vector<std::string>& args)
    : name_(std::move(name)) {
  child_.emplace(cell_executable(name_).string(), args);
  LOG_DEBUG << "started " << name_ << " (pid " << child_->pid() << ")";
}

CellProcess::~CellProcess() { stop(); }

pid_t CellProcess::pid() const { return child_ ? child_->pid() : -1; }

std::string CellProcess::wait_for_prefix(const std::string& prefix,
                                         std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    const auto line = left.count() > 0 ? child_->read_line(left) : std::nullopt;
    if (!line) {
      // read_line gives up at the deadline or when the pipe closes: the process ended.
      const bool ended = std::chrono::steady_clock::now() < deadline;
      throw std::runtime_error(name_ + (ended ? " ended" : " timed out") + " before it printed '" +
                               prefix + "' (see its errors above)");
    }
    if (line->starts_with(prefix)) return *line;
  }
}

std::optional<int> CellProcess::stop(std::chrono::milliseconds grace) {
  if (!child_ || child_->pid() <= 0) return std::nullopt;
  ::kill(child_->pid(), SIGTERM);
  // wait_exit kills it hard (and cleans Fast DDS's shared memory) when the grace is over.
  const auto code = child_->wait_exit(grace);
  if (!code) {
    LOG_WARN << name_ << " did not stop within the grace period: killed";
  }
  child_.reset();
  return code;
}

std::vector<std::string> settings_beside(const std::string& cell_file, const std::string& service) {
  const auto settings = std::filesystem::path(cell_file).parent_path() / (service + ".yaml");
  if (!std::filesystem::is_regular_file(settings)) return {};
  return {"--config", settings.string()};
}

SimCell::SimCell(const SimCellOptions& o) {
  const std::vector<std::string> common = {
      "--cell", o.cell_file, "--domain", std::to_string(o.domain), "--log-level", o.log_level};
  std::vector<std::string> sim_args = common;
  sim_args.insert(sim_args.end(), {"--port", "0"});
  sim_args.insert(sim_args.end(), o.sim_args.begin(), o.sim_args.end());
  const auto with_settings = [&](std::vector<std::string> args, const std::string& service) {
    const auto settings = settings_beside(o.cell_file, service);
    args.insert(args.end(), settings.begin(), settings.end());
    return args;
  };
  sim_args = with_settings(sim_args, "sim");
  auto& sim = *processes_.emplace_back(std::make_unique<CellProcess>("binpick-sim", sim_args));
  const std::string listening = "listening on 127.0.0.1:";
  const auto line = sim.wait_for_prefix(listening, o.start_timeout);
  const std::string port = line.substr(listening.size());

  std::vector<std::string> gateway_args = common;
  gateway_args.insert(gateway_args.end(),
                      {"--controller", "127.0.0.1:" + port, "--journal",
                       (o.work_dir / ("gateway-" + port + ".journal")).string()});
  processes_.emplace_back(std::make_unique<CellProcess>(
      "binpick-robot-gateway", with_settings(gateway_args, "robot-gateway")));

  std::vector<std::string> camera_args = common;
  camera_args.insert(camera_args.end(), {"--backend", "sim"});
  processes_.emplace_back(
      std::make_unique<CellProcess>("binpick-camera", with_settings(camera_args, "camera")));
}

SimCell::~SimCell() { stop(); }

void SimCell::stop() {
  while (!processes_.empty()) {
    processes_.back()->stop();
    processes_.pop_back();
  }
}

}  // namespace binpick::cli
