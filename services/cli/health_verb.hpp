// binpick health <service>: is one service of a cell alive and ready? It listens to the
// service's Heartbeat (alive: a beat arrived while it listened) and its ServiceStatus (ready:
// SERVICE_READY, transient-local so the latest is there at once); binpick-sim, which is the
// robot controller's twin and no cell service, counts as alive and ready when its sim/World
// arrives. Made for docker compose healthchecks and for scripts that wait for a cell.
#pragma once

#include <string>
#include <vector>

namespace binpick::cli {

struct HealthOptions {
  std::string service;   // camera, detector, pose-estimator, grasp-planner, sequencer,
                         // robot-gateway or sim
  std::string cell_id;   // only this cell's services count
  std::string instance;  // only this instance counts; empty: any instance of the service
  int domain = 0;
  double timeout_s = 5;  // how long to listen for a ready instance
};

struct Health {
  bool alive = false;    // a heartbeat (sim: a world) arrived
  bool ready = false;    // and its ServiceStatus is SERVICE_READY
  std::string instance;  // the instance judged; empty when none is alive
  std::string state;     // "ready", "starting", "degraded: <detail>", "stopping", "no status"
};

// The services `binpick health` knows, as their Heartbeat.service names them.
const std::vector<std::string>& health_services();

// Listens until an instance of the service is alive and ready, or the timeout passes.
// Throws config::ConfigError when the QoS file is bad.
Health check_health(const HealthOptions& options);

// `binpick health <service> [options]`: 0 alive and ready, 1 not (one line on stderr
// saying what was missing), 2 a usage or config error.
int health(const std::vector<std::string>& args);

// Its part of `binpick --help`.
extern const char* const health_usage;

}  // namespace binpick::cli
