// Faults injected into a running cell (`cell run --kill/--freeze/--cut-link`, `eval chaos`;
// issue 8): a service SIGKILLed or stopped for a while when the sequencer reports a phase of
// a pick (its CycleEvent), the controller link cut, or random kills at random moments. The
// supervisor restarts what was killed; the injector times how long the cell takes from that
// restart to its next completed step.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "binpick/config/args.hpp"

namespace binpick::cli {

struct FaultSpec {
  enum class Action { kill, freeze, cut_link };
  Action action = Action::kill;
  std::string service;  // kill, freeze: a supervised program ("detector"); cut_link: none
  std::string event;    // the CycleEvent that triggers it, its first one after the start
  bool operator==(const FaultSpec&) const = default;
};

// "detector@capture,sequencer@approach" (kill, freeze) or "approach,lift" (cut_link). Throws
// std::invalid_argument naming the bad item: an unknown service or an empty event.
std::vector<FaultSpec> parse_faults(FaultSpec::Action action, const std::string& list,
                                    const std::vector<std::string>& services);

struct ChaosSpec {
  int kills = 0;  // random SIGKILLs, each of a random service
  std::uint64_t seed = 1;
  std::vector<std::string> services;  // drawn from
  // The next kill comes this long after the cell recovered from the last one [s].
  double min_gap_s = 0.2;
  double max_gap_s = 2.0;
};

struct FaultTiming {
  std::chrono::milliseconds freeze{5000};    // SIGSTOP .. SIGCONT
  std::chrono::milliseconds link_cut{3000};  // connections refused for this long
};

class LinkRelay;

// What the injector did and saw, for the run's summary.
struct FaultReport {
  int kills = 0;
  int freezes = 0;
  int link_cuts = 0;
  // Faults whose event never came while their service ran (it was restarting each time).
  int not_fired = 0;
  std::vector<std::string> injected;  // "kill detector at capture", in order
  // Seconds from a killed service's restart (a frozen one's SIGCONT, a cut link's restore)
  // to the next step the sequencer completed; one per fault the cell recovered from.
  std::vector<double> recovery_s;
  int unrecovered = 0;  // faults with no completed step after them before the run ended
};

class FaultInjector {
 public:
  using Clock = std::chrono::steady_clock;
  // `relay` carries the controller link when cut_link faults are asked for (else null).
  FaultInjector(std::vector<FaultSpec> faults, ChaosSpec chaos, FaultTiming timing,
                LinkRelay* relay);
  ~FaultInjector();
  FaultInjector(const FaultInjector&) = delete;
  FaultInjector& operator=(const FaultInjector&) = delete;

  // Whether any fault was asked for (fired or not).
  bool active() const { return configured_; }
  // A CycleEvent arrived (from the bus's thread): fires the faults it triggers at once.
  void on_event(const std::string& event, Clock::time_point at = Clock::now());
  // A supervised program (re)started.
  void on_started(const std::string& program, Clock::time_point at = Clock::now());
  // From the supervisor's loop: the programs' current pids; ends freezes and link cuts whose
  // time is up; fires the next random kill when it is due.
  void poll(const std::map<std::string, pid_t>& pids, Clock::time_point now = Clock::now());
  // Resumes a frozen service and restores a cut link (the run is over).
  void finish();
  FaultReport report() const;

 private:
  struct Recovery {
    std::string service;  // empty: the link
    std::optional<Clock::time_point> restored;
  };
  // False (nothing done) when the service to hit is not running.
  bool fire(const FaultSpec& fault, const std::string& why, Clock::time_point at);
  // False when `service` is not running.
  bool signal_service(const std::string& service, int signal);

  mutable std::mutex mutex_;
  bool configured_ = false;
  std::vector<FaultSpec> pending_;  // not fired yet
  ChaosSpec chaos_;
  FaultTiming timing_;
  LinkRelay* relay_;
  std::mt19937_64 random_;
  std::map<std::string, pid_t> pids_;
  std::vector<Recovery> recovering_;
  std::optional<Clock::time_point> next_chaos_kill_;
  struct Frozen {
    std::string service;
    Clock::time_point until;
  };
  std::vector<Frozen> frozen_;
  std::optional<Clock::time_point> link_restore_;
  FaultReport report_;
};

// A TCP relay on 127.0.0.1 between the robot gateway and its controller, so that the link can
// be cut and restored (a real connection drop, as a pulled cable on a real cell). Forwards
// bytes both ways from its own thread.
class LinkRelay {
 public:
  // Listens on a free port; connects each accepted connection to 127.0.0.1:`target_port`.
  // std::runtime_error when it cannot listen.
  explicit LinkRelay(int target_port);
  ~LinkRelay();
  LinkRelay(const LinkRelay&) = delete;
  LinkRelay& operator=(const LinkRelay&) = delete;
  int port() const;
  // Closes every connection and refuses new ones until restore().
  void cut();
  void restore();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// Reads --kill, --freeze, --cut-link of `cell run` into `faults`; false when `args`' current
// option is none of them. A bad value is a usage error (exit 2).
bool read_fault_option(config::ArgReader& args, const std::vector<std::string>& services,
                       std::vector<FaultSpec>& faults);

}  // namespace binpick::cli
