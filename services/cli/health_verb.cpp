#include "health_verb.hpp"

#include <algorithm>
#include <chrono>
#include <iostream>
#include <map>
#include <set>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/config/args.hpp"
#include "binpick/config/config.hpp"

namespace binpick::cli {
namespace {

using Clock = std::chrono::steady_clock;

// Short waits between takes: a ready service is reported within one poll of its status.
constexpr auto poll = std::chrono::milliseconds(50);

std::string state_name(const msg::ServiceStatus& s) {
  switch (s.state) {
    case msg::ServiceState::starting:
      return "starting";
    case msg::ServiceState::ready:
      return "ready";
    case msg::ServiceState::degraded:
      return "degraded" + (s.detail.empty() ? "" : ": " + s.detail);
    case msg::ServiceState::stopping:
      return "stopping";
  }
  return "unknown state";
}

Health check_sim(bus::Participant& participant, const HealthOptions& o, Clock::time_point end) {
  bus::Subscriber<msg::sim::World> worlds(participant, bus::topics::sim_world);
  while (Clock::now() < end) {
    worlds.wait_for_data(std::min<Clock::duration>(poll, end - Clock::now()));
    for (const auto& w : worlds.take()) {
      if (w.header.cell_id == o.cell_id) return {true, true, w.header.source, "ready"};
    }
  }
  return {};
}

Health check_service(bus::Participant& participant, const HealthOptions& o, Clock::time_point end) {
  bus::Subscriber<msg::Heartbeat> beats(participant, bus::topics::heartbeat);
  bus::Subscriber<msg::ServiceStatus> statuses(participant, bus::topics::service_status);
  std::set<std::string> alive;  // instances of the service that beat while we listened
  std::map<std::string, msg::ServiceStatus> latest;  // by instance, this cell's
  for (;;) {
    for (const auto& h : beats.take()) {
      if (h.cell_id == o.cell_id && h.service == o.service &&
          (o.instance.empty() || h.instance == o.instance)) {
        alive.insert(h.instance);
      }
    }
    for (const auto& s : statuses.take()) {
      if (s.cell_id == o.cell_id) latest[s.instance] = s;
    }
    for (const auto& instance : alive) {
      const auto it = latest.find(instance);
      if (it != latest.end() && it->second.state == msg::ServiceState::ready) {
        return {true, true, instance, "ready"};
      }
    }
    if (Clock::now() >= end) break;
    beats.wait_for_data(std::min<Clock::duration>(poll, end - Clock::now()));
  }
  if (alive.empty()) return {};
  const auto& instance = *alive.begin();
  const auto it = latest.find(instance);
  return {true, false, instance, it == latest.end() ? "no status" : state_name(it->second)};
}

}  // namespace

const char* const health_usage = R"(options of health <service>:
  <service>         camera, detector, pose-estimator, grasp-planner, sequencer,
                    robot-gateway or sim
  --cell FILE       cell configuration, for its cell_id (default config/cell.yaml)
  --cell-id ID      overrides the cell file's
  --instance NAME   only this instance counts (default: any instance of the service)
  --domain D        DDS domain of the cell (default 0)
  --timeout S       seconds to listen (default 5)
  exit 0 when an instance beat while it listened and its ServiceStatus is READY (sim: its
  sim/World arrived); 1 otherwise, with what was missing on stderr; 2 bad arguments
)";

const std::vector<std::string>& health_services() {
  static const std::vector<std::string> names = {
      "camera", "detector", "pose-estimator", "grasp-planner", "sequencer", "robot-gateway", "sim"};
  return names;
}

Health check_health(const HealthOptions& o) {
  bus::Participant participant({.domain_id = o.domain,
                                .name = "binpick-health",
                                .qos = bus::load_qos_config(bus::default_qos_path())});
  const auto end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                      std::chrono::duration<double>(o.timeout_s));
  return o.service == "sim" ? check_sim(participant, o, end) : check_service(participant, o, end);
}

int health(const std::vector<std::string>& args) {
  const auto& known = health_services();
  std::string names;
  for (const auto& n : known) names += (names.empty() ? "" : ", ") + n;
  if (args.empty() || args.front().starts_with("--")) {
    config::usage_error("binpick", "health: expected a service (" + names + ")");
  }
  HealthOptions o;
  o.service = args.front();
  if (std::find(known.begin(), known.end(), o.service) == known.end()) {
    config::usage_error("binpick", "health: unknown service '" + o.service + "' (" + names + ")");
  }
  std::string cell_path;
  config::ArgReader reader("binpick", {args.begin() + 1, args.end()});
  while (reader.next()) {
    if (reader.is("--cell")) {
      cell_path = reader.value();
    } else if (reader.is("--cell-id")) {
      o.cell_id = reader.value();
      if (o.cell_id.empty()) reader.fail("--cell-id: expected a non-empty id");
    } else if (reader.is("--instance")) {
      o.instance = reader.value();
      if (o.instance.empty()) reader.fail("--instance: expected a non-empty name");
    } else if (reader.is("--domain")) {
      o.domain = static_cast<int>(reader.integer(0, 232));
    } else if (reader.is("--timeout")) {
      o.timeout_s = reader.number(0.1, 3600);
    } else {
      reader.unknown();
    }
  }
  if (o.cell_id.empty()) {
    o.cell_id = cell::load_cell_config(cell_path.empty() ? config::default_config_path("cell.yaml")
                                                         : cell_path)
                    .cell_id;
  }
  const auto h = check_health(o);
  const std::string who = o.instance.empty() ? o.service : o.instance;
  if (h.ready) {
    std::cout << h.instance << ": alive, ready\n";
    return 0;
  }
  if (!h.alive) {
    std::cerr << "binpick health: no " << (o.service == "sim" ? "sim/World" : "heartbeat") << " of "
              << who << " (cell " << o.cell_id << ") on domain " << o.domain << " within "
              << o.timeout_s << " s\n";
  } else {
    std::cerr << "binpick health: " << h.instance << " alive, not ready (" << h.state << ")\n";
  }
  return 1;
}

}  // namespace binpick::cli
