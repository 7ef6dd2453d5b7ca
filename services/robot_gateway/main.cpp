// binpick-robot-gateway: parses its flags, loads its settings file, and runs the gateway node
// (the protocol client of common/protocol/PROTOCOL.md to a robot controller) until SIGTERM.
#include <optional>
#include <string>
#include <vector>

#include "binpick/config/config.hpp"
#include "binpick/service/service.hpp"
#include "gateway_node.hpp"

namespace {

using namespace binpick;

const service::Description description{.program = "binpick-robot-gateway",
                                       .service = "robot-gateway",
                                       .version = BINPICK_VERSION,
                                       .usage = R"(usage: binpick-robot-gateway [options]

The robot gateway: the one process that talks to the robot controller (a real one, or
binpick-sim) over TCP or a serial line, with the protocol of common/protocol/PROTOCOL.md.
RobotCommand in, RobotCommandResult out; RobotState at the controller's stream rate. Every
motion is checked against the workspace and speed limits below before anything is sent, and
refused with a reason otherwise. Command ids are journaled (fsync'd) before they are sent, so
a request repeated after a restart of the gateway gets its first result, never a second
motion. A lost controller link fails the command in flight and is reconnected with backoff.

options (each overrides the settings file):
  --controller HOST:PORT   TCP controller (default 127.0.0.1:30700)
  --serial DEVICE          serial controller instead of TCP (8N1, no flow control)
  --baud N                 serial speed: 115200, 230400, 460800 or 921600 (default 460800)
  --journal FILE           command-id journal (default <instance>.journal here)

settings file (SI units; every key optional):
  controller: {host: 127.0.0.1, port: 30700, serial: "", baud: 460800}
  workspace: {min: [-1, -1, 0], max: [1, 1, 1.5]}   # flange origin, robot base frame
  limits: {speed: 1, default_speed: 0.25, accel: 2, gripper_max_opening: 0.085}
  journal: robot-gateway-1.journal
  reconnect: {min_s: 0.1, max_s: 2}
  link_timeout_s: 1                                  # no valid frame this long: link lost
)"};

struct Flags {
  std::optional<std::string> host;
  std::optional<std::uint16_t> port;
  std::optional<std::string> serial;
  std::optional<int> baud;
  std::optional<std::string> journal;
};

Eigen::Vector3d vector3(const config::Value& v) {
  const auto n = v.as_numbers(3, -100, 100);
  return {n[0], n[1], n[2]};
}

gateway::Settings load_settings(const std::string& path) {
  gateway::Settings s;
  if (path.empty()) return s;
  const auto top = config::load_file(path).as_map(
      {"controller", "workspace", "limits", "journal", "reconnect", "link_timeout_s"});
  if (const auto v = top.optional("controller")) {
    const auto m = v->as_map({"host", "port", "serial", "baud"});
    s.endpoint.host = m.get("host", s.endpoint.host);
    s.endpoint.port = static_cast<std::uint16_t>(m.get("port", std::int64_t{30700}, 1, 65535));
    s.endpoint.serial_device = m.get("serial", s.endpoint.serial_device);
    if (const auto b = m.optional("baud")) {
      s.endpoint.baud = static_cast<int>(b->as_int(1, 10000000));
      if (!gateway::valid_baud(s.endpoint.baud))
        b->fail("expected 115200, 230400, 460800 or 921600");
    }
  }
  if (const auto v = top.optional("workspace")) {
    const auto m = v->as_map({"min", "max"});
    s.limits.workspace_min = vector3(m.required("min"));
    const auto max = m.required("max");
    s.limits.workspace_max = vector3(max);
    if ((s.limits.workspace_max.array() <= s.limits.workspace_min.array()).any()) {
      max.fail("every coordinate must be above min's");
    }
  }
  if (const auto v = top.optional("limits")) {
    auto& l = s.limits;
    const auto m = v->as_map({"speed", "default_speed", "accel", "gripper_max_opening"});
    l.max_speed = m.get("speed", l.max_speed, 1e-4, 10);
    l.default_speed = m.get("default_speed", std::min(l.default_speed, l.max_speed), 1e-4, 10);
    if (l.default_speed > l.max_speed) {
      m.required("default_speed").fail("must not be above limits.speed");
    }
    l.accel = m.get("accel", l.accel, 1e-4, 100);
    l.max_gripper_opening = m.get("gripper_max_opening", l.max_gripper_opening, 1e-4, 1);
  }
  s.journal_path = top.get("journal", s.journal_path);
  if (const auto v = top.optional("reconnect")) {
    const auto m = v->as_map({"min_s", "max_s"});
    s.reconnect_min_s = m.get("min_s", s.reconnect_min_s, 1e-3, 60);
    s.reconnect_max_s = m.get("max_s", std::max(s.reconnect_max_s, s.reconnect_min_s), 1e-3, 600);
    if (s.reconnect_max_s < s.reconnect_min_s) m.required("max_s").fail("must not be below min_s");
  }
  s.timing.link_timeout = top.get("link_timeout_s", s.timing.link_timeout, 0.05, 60);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  const auto options =
      service::parse_args(description, {argv + 1, argv + argc}, [&](config::ArgReader& r) {
        if (r.is("--controller")) {
          const auto& v = r.value();
          const auto colon = v.rfind(':');
          if (colon == std::string::npos || colon == 0) r.fail("--controller: expected HOST:PORT");
          flags.host = v.substr(0, colon);
          flags.port = static_cast<std::uint16_t>(r.integer(v.substr(colon + 1), 1, 65535));
        } else if (r.is("--serial")) {
          flags.serial = r.value();
        } else if (r.is("--baud")) {
          flags.baud = static_cast<int>(r.integer(1, 10000000));
          if (!gateway::valid_baud(*flags.baud)) {
            r.fail("--baud: expected 115200, 230400, 460800 or 921600");
          }
        } else if (r.is("--journal")) {
          flags.journal = r.value();
        } else {
          return false;
        }
        return true;
      });
  auto settings = service::load_or_exit([&] { return load_settings(options.config_path); });
  if (flags.host) settings.endpoint.host = *flags.host;
  if (flags.port) settings.endpoint.port = *flags.port;
  if (flags.serial) settings.endpoint.serial_device = *flags.serial;
  if (flags.baud) settings.endpoint.baud = *flags.baud;
  if (flags.journal) settings.journal_path = *flags.journal;
  return service::run(description, options, [&](service::Runtime& runtime) {
    return std::make_unique<gateway::GatewayNode>(runtime, settings);
  });
}
