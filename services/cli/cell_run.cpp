#include "cell_run.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/bus/qos.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/process/supervisor.hpp"
#include "binpick/scenes/pose_error.hpp"
#include "binpick/scenes/scenes.hpp"
#include "binpick/sim/part.hpp"
#include "cell_processes.hpp"
#include "summary_stats.hpp"

namespace binpick::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr double rad_to_deg = 180 / 3.14159265358979323846;

// The cell's services in start order: the controller side first, the sequencer last, so that
// its first requests find their peers.
const std::vector<std::string> services = {
    "sim", "robot-gateway", "camera", "detector", "pose-estimator", "grasp-planner", "sequencer"};

// The CycleEvents that end a run (the sequencer's end_run kinds, and a robot fault).
bool ends_run(const std::string& event) {
  return event == "bin_empty" || event == "none_pickable" || event == "max_picks" ||
         event == "stopped" || event == "error" || event == "fault";
}

std::atomic<bool> interrupted{false};

class SetupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

fs::path own_bin_dir() { return fs::read_symlink("/proc/self/exe").parent_path(); }

// build/<flavour>/bin/binpick-<service>: this binary's folder for its own flavour, the
// sibling flavour's folder for the other.
fs::path executable(const std::string& service, const std::string& flavour) {
  const auto own = own_bin_dir();
  const auto dir = flavour == bus::Participant::vendor()
                       ? own
                       : own.parent_path().parent_path() / flavour / "bin";
  const auto path = dir / ("binpick-" + service);
  if (!fs::exists(path)) {
    throw SetupError(path.string() + ": not built (the " + flavour + " flavour of binpick-" +
                     service + ")");
  }
  return path;
}

int free_tcp_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  const bool ok = fd >= 0 && bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  if (fd >= 0) close(fd);
  if (!ok) throw SetupError("no free TCP port on 127.0.0.1 for binpick-sim");
  return ntohs(a.sin_port);
}

struct Attach {
  std::int64_t stamp_ns = 0;
  std::string part;
  Eigen::Isometry3d truth = Eigen::Isometry3d::Identity();
};

// A record published again (a restarted sequencer's last one) has a new header, nothing else.
bool same_record(msg::PickRecord a, const msg::PickRecord& b) {
  a.header = b.header;
  return a == b;
}

struct PickLine {
  msg::PickRecord record;
  std::optional<scenes::PoseError> error;
};

// What the run saw on the bus; written by the subscribers' threads.
struct Observed {
  std::mutex mutex;
  std::map<std::uint64_t, PickLine> picks;  // by pick_id: a resent record replaces
  int conflicting_records = 0;              // a pick_id's record published again, changed
  std::vector<std::uint64_t> printed;
  std::vector<Attach> attaches;
  std::optional<msg::sim::World> last_world;
  int parts_at_start = -1;      // sim: the bin's parts in its first World
  std::set<int> grasped_parts;  // every part the gripper ever took
  std::set<int> placed_parts;   // the parts that left the bin
  int double_grasps = 0;        // a part taken again after it had been taken
  bool faulted = false;
  int collisions = 0;
  std::optional<msg::CycleEvent> end;
};

// "parts left, none pickable: flipped 2, on_edge 1; pose_failed 1" -> {flipped: 2, ...}.
std::map<std::string, int> reason_counts(const std::string& detail) {
  std::map<std::string, int> counts;
  const auto colon = detail.find(": ");
  if (colon == std::string::npos) return counts;
  std::string list = detail.substr(colon + 2);
  std::replace(list.begin(), list.end(), ';', ',');
  std::istringstream items(list);
  std::string item;
  while (std::getline(items, item, ',')) {
    std::istringstream words(item);
    std::string name;
    int count = 0;
    if (words >> name >> count) counts[name] += count;
  }
  return counts;
}

std::string reason_name(const std::string& reason) {
  const auto end = reason.find_first_of(": ");
  return reason.substr(0, end);
}

// Each part of the world: id, the tilt of its z axis from the base's (0: lying as taught,
// 180: upside down), the height of its origin and its pose.
nlohmann::json left_parts(const msg::sim::World& world) {
  nlohmann::json left = nlohmann::json::array();
  for (const auto& p : world.parts) {
    const Eigen::Isometry3d pose = geometry::from_msg(p.pose);
    const double tilt = std::acos(std::clamp(pose.linear()(2, 2), -1.0, 1.0));
    const Eigen::Quaterniond q(pose.linear());
    left.push_back(
        {{"id", p.id},
         {"tilt_deg", tilt * rad_to_deg},
         {"z_mm", pose.translation().z() * 1e3},
         {"position_m", {pose.translation().x(), pose.translation().y(), pose.translation().z()}},
         {"orientation_xyzw", {q.x(), q.y(), q.z(), q.w()}}});
  }
  return left;
}

struct Summary {
  int parts = 0;    // in the bin when the run starts
  int dropped = 0;  // sim: dropped into it (parts that fell out of the bin are gone)
  int picked = 0;
  int left_in_bin = -1;  // sim: parts still in the bin at the end
  // sim: each part left, from the sim's truth (for diagnosis, never seen by the cell)
  nlohmann::json left = nlohmann::json::array();
  std::map<std::string, int> not_pickable;
  int attempts = 0;
  std::map<std::string, int> failures;
  int collisions = 0;
  std::vector<double> error_mm, error_deg, detect_ms, pose_ms, grasp_ms, cycle_s;
  std::string outcome;
  std::string detail;
  nlohmann::json picks = nlohmann::json::array();  // a record per pick, in pick order
  // What the sim saw against what the bus was told: every part that left the bin has
  // exactly one ok PickRecord, and no part was grasped twice.
  int picks_lost = 0;
  int picks_duplicated = 0;
  int double_grasps = 0;
  std::optional<FaultReport> faults;  // when faults were injected
};

// One pick of the summary's "picks": times in seconds from the run's first pick start.
nlohmann::json pick_json(const PickLine& line, std::int64_t run_start_ns) {
  const auto& r = line.record;
  nlohmann::json j = {{"pick_id", r.pick_id},
                      {"part", r.part},
                      {"ok", r.status == msg::Status::ok},
                      {"reason", r.reason},
                      {"attempts", r.attempts},
                      {"started_s", static_cast<double>(r.started_ns - run_start_ns) * 1e-9},
                      {"finished_s", static_cast<double>(r.finished_ns - run_start_ns) * 1e-9}};
  if (r.status != msg::Status::ok) return j;
  j.update({{"candidate_id", r.candidate_id},
            {"candidate_score", r.candidate_score},
            {"grasp", r.grasp},
            {"stage_ms", {{"detect", r.detect_ms}, {"pose", r.pose_ms}, {"grasp", r.grasp_ms}}}});
  if (line.error) {
    j["pose_error_mm"] = line.error->position * 1e3;
    j["pose_error_deg"] = line.error->angle * rad_to_deg;
  }
  return j;
}

// The summary: {"parts", "picked", "not_pickable": {reason: count}, "attempts",
// "failures": {reason: count}, "collisions", "pose_error_mm": {"median", "max"},
// "pose_error_deg": {...}, "stage_ms": {"detect", "pose", "grasp"}, "cycle_s": {"median"}}.
void write_json(const std::string& path, const Summary& s) {
  nlohmann::json j = {
      {"parts", s.parts},
      {"dropped", s.dropped},
      {"picked", s.picked},
      {"not_pickable", s.not_pickable},
      {"attempts", s.attempts},
      {"failures", s.failures},
      {"collisions", s.collisions},
      {"pose_error_mm", {{"median", median(s.error_mm)}, {"max", max_of(s.error_mm)}}},
      {"pose_error_deg", {{"median", median(s.error_deg)}, {"max", max_of(s.error_deg)}}},
      {"stage_ms",
       {{"detect", median(s.detect_ms)},
        {"pose", median(s.pose_ms)},
        {"grasp", median(s.grasp_ms)}}},
      {"cycle_s", {{"median", median(s.cycle_s)}}},
      {"left_in_bin", s.left_in_bin},
      {"left", s.left},
      {"outcome", s.outcome},
      {"detail", s.detail},
      {"picks_lost", s.picks_lost},
      {"picks_duplicated", s.picks_duplicated},
      {"double_grasps", s.double_grasps},
      {"picks", s.picks}};
  if (s.faults) {
    const auto& f = *s.faults;
    j["faults"] = {
        {"kills", f.kills},
        {"freezes", f.freezes},
        {"link_cuts", f.link_cuts},
        {"not_fired", f.not_fired},
        {"injected", f.injected},
        {"recovery_s", {{"median", median(f.recovery_s)}, {"max", max_of(f.recovery_s)}}},
        {"unrecovered", f.unrecovered}};
  }
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw std::runtime_error(path + ": cannot write the JSON summary");
}

std::vector<std::string> service_args(const std::string& service, const CellRunOptions& o,
                                      const cell::CellConfig& cell, const std::string& cell_path,
                                      const fs::path& data, int sim_port, int gateway_port) {
  std::vector<std::string> a = {"--cell",      cell_path,  "--domain", std::to_string(o.domain),
                                "--log-level", o.log_level};
  if (service == "sim") {
    a.insert(a.end(), {"--part", o.part, "--parts", std::to_string(o.parts), "--seed",
                       std::to_string(o.seed), "--time-scale", fixed(o.time_scale, 6), "--port",
                       std::to_string(sim_port)});
  } else {
    a.insert(a.end(), {"--data", data.string()});
  }
  if (service == "robot-gateway") {
    a.insert(a.end(), {"--journal", (data / "journal" / "robot-gateway.journal").string()});
    if (cell.controller.sim) {
      a.insert(a.end(), {"--controller", "127.0.0.1:" + std::to_string(gateway_port)});
    } else if (!cell.controller.serial.empty()) {
      a.insert(a.end(), {"--serial", cell.controller.serial, "--baud",
                         std::to_string(cell.controller.baud)});
    } else {
      a.insert(a.end(),
               {"--controller", cell.controller.host + ":" + std::to_string(cell.controller.port)});
    }
  }
  if (service == "camera" && cell.controller.sim) a.insert(a.end(), {"--backend", "sim"});
  const auto settings = settings_beside(cell_path, service);
  a.insert(a.end(), settings.begin(), settings.end());
  return a;
}

void print_pick(const PickLine& p) {
  const auto& r = p.record;
  std::cout << "pick " << r.pick_id << ": " << r.part;
  if (r.status != msg::Status::ok) {
    std::cout << " not picked (" << r.reason << "), " << r.attempts << " views\n";
    return;
  }
  std::cout << " candidate " << r.candidate_id << " score " << fixed(r.candidate_score, 3)
            << ", grasp " << r.grasp;
  if (p.error) {
    std::cout << ", pose error " << fixed(p.error->position * 1e3, 3) << " mm "
              << fixed(p.error->angle * rad_to_deg, 3) << " deg";
  }
  std::cout << ", detect " << fixed(r.detect_ms, 0) << " ms, pose " << fixed(r.pose_ms, 0)
            << " ms, grasp " << fixed(r.grasp_ms, 1) << " ms, " << r.attempts << " view"
            << (r.attempts == 1 ? "" : "s") << ", "
            << fixed(static_cast<double>(r.finished_ns - r.started_ns) * 1e-9, 1) << " s\n";
}

// The sim's truth of the part the gripper took during `record`, scored against its pose.
std::optional<scenes::PoseError> score(const msg::PickRecord& record,
                                       const std::vector<Attach>& attaches, const sim::Part& part) {
  const int symmetry = scenes::taught_face(part).symmetry;
  for (auto it = attaches.rbegin(); it != attaches.rend(); ++it) {
    if (it->stamp_ns < record.started_ns || it->stamp_ns > record.finished_ns) continue;
    return scenes::pose_error(geometry::from_msg(record.pick_pose), it->truth, symmetry,
                              sim::turned_over_symmetry(part));
  }
  return std::nullopt;
}

// A simulated cell starts with a new world each run: a pick the last run's journals left open
// names parts that are not there. They are kept in <journal>/previous-run/, for a look.
void keep_aside_journals(const fs::path& folder) {
  const auto previous = folder / "previous-run";
  fs::create_directories(previous);
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (entry.is_regular_file()) fs::rename(entry.path(), previous / entry.path().filename());
  }
}

std::string cell_file(const CellRunOptions& o) {
  return o.cell_path.empty() ? config::default_config_path("cell.yaml") : o.cell_path;
}

int run(const CellRunOptions& o) {
  const auto cell_path = cell_file(o);
  const auto cell = cell::load_cell_config(cell_path);
  const fs::path data = cell_data_folder(o);
  const cell::CellData cell_data(data);
  // The preparatory stage must have run: say so before anything starts.
  for (const auto& file : {cell_data.stereo_file(), cell_data.hand_eye_file()}) {
    if (!fs::is_regular_file(file)) {
      throw SetupError(file.string() + ": missing (run binpick cell prepare first)");
    }
  }
  cell::read_registration(cell_data, o.part);
  const auto part = sim::load_part(config::default_config_path("parts/" + o.part + ".yaml"));

  std::vector<process::Program> programs;
  const int sim_port = cell.controller.sim ? free_tcp_port() : 0;
  const bool cuts_link = std::any_of(o.faults.begin(), o.faults.end(), [](const FaultSpec& f) {
    return f.action == FaultSpec::Action::cut_link;
  });
  if (cuts_link && !cell.controller.sim) {
    throw SetupError("--cut-link: only the sim's controller link can be cut");
  }
  // The gateway reaches the sim through the relay that cuts the link.
  std::optional<LinkRelay> relay;
  if (cuts_link) relay.emplace(sim_port);
  const int gateway_port = relay ? relay->port() : sim_port;
  const auto logs = data / "logs";
  fs::create_directories(logs);
  fs::create_directories(data / "journal");
  if (cell.controller.sim) keep_aside_journals(data / "journal");
  for (const auto& service : services) {
    if (service == "sim" && !cell.controller.sim) continue;
    const auto it = o.flavours.find(service);
    const auto flavour =
        it == o.flavours.end() ? std::string(bus::Participant::vendor()) : it->second;
    Command command{executable(service, flavour).string(),
                    service_args(service, o, cell, cell_path, data, sim_port, gateway_port)};
    if (const auto ns = o.netns.find(service); ns != o.netns.end()) {
      command = in_network_namespace(ns->second, command);
    }
    programs.push_back({.name = service,
                        .path = command.path,
                        .args = command.args,
                        .log_file = (logs / (service + ".log")).string()});
    if (o.standby.count(service) != 0) {
      // Hot standby (DESIGN §6): a second instance answers every request too; the first
      // reply of a request id is used, so the one that dies costs nothing.
      auto second = programs.back();
      second.name = service + "-2";
      second.args.insert(second.args.end(), {"--instance", second.name});
      second.log_file = (logs / (second.name + ".log")).string();
      programs.push_back(std::move(second));
    }
  }

  Observed seen;
  FaultInjector injector(o.faults, o.chaos, o.fault_timing, relay ? &*relay : nullptr);
  // A sequencer republishes the last record of an earlier run at start-up: not this run's.
  const std::int64_t run_started_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                          std::chrono::system_clock::now().time_since_epoch())
                                          .count();
  bus::Participant participant({.domain_id = o.domain,
                                .name = "binpick-cell-run",
                                .qos = bus::load_qos_config(bus::default_qos_path())});
  bus::Subscriber<msg::PickRecord> picks_in(
      participant, bus::topics::pick_record, {.on_data = [&](const msg::PickRecord& r) {
        if (r.cell_id != cell.cell_id || r.finished_ns < run_started_ns) return;
        const std::lock_guard lock(seen.mutex);
        if (const auto it = seen.picks.find(r.pick_id);
            it != seen.picks.end() && !same_record(it->second.record, r)) {
          ++seen.conflicting_records;
        }
        seen.picks[r.pick_id] = {
            r, r.status == msg::Status::ok ? score(r, seen.attaches, part) : std::nullopt};
      }});
  bus::Subscriber<msg::CycleEvent> events_in(participant, bus::topics::cycle_event,
                                             {.on_data = [&](const msg::CycleEvent& e) {
                                               if (e.header.cell_id != cell.cell_id) return;
                                               injector.on_event(e.event);
                                               const std::lock_guard lock(seen.mutex);
                                               if (ends_run(e.event) && !seen.end) seen.end = e;
                                             }});
  bus::Subscriber<msg::RobotState> robot_in(
      participant, bus::topics::robot_state, {.on_data = [&](const msg::RobotState& s) {
        if (s.cell_id != cell.cell_id) return;
        const std::lock_guard lock(seen.mutex);
        // The controller's reason says "COLLISION: ..." (sim), a real one may say "collision".
        std::string reason = s.fault_reason;
        std::transform(reason.begin(), reason.end(), reason.begin(),
                       [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
        if (s.fault && !seen.faulted && reason.find("collision") != std::string::npos) {
          ++seen.collisions;
        }
        seen.faulted = s.fault;
      }});
  bus::Subscriber<msg::sim::World> world_in(
      participant, bus::topics::sim_world, {.on_data = [&](const msg::sim::World& w) {
        if (w.header.cell_id != cell.cell_id) return;
        const std::lock_guard lock(seen.mutex);
        // A part is attached: its pose just before is the truth its pick is scored against.
        if (w.held_part >= 0 && seen.last_world && seen.last_world->held_part != w.held_part) {
          for (const auto& p : seen.last_world->parts) {
            if (static_cast<int>(p.id) != w.held_part) continue;
            seen.attaches.push_back({w.header.stamp_ns, p.part, geometry::from_msg(p.pose)});
          }
          if (!seen.grasped_parts.insert(w.held_part).second) ++seen.double_grasps;
        }
        if (seen.last_world) {
          for (const auto& p : seen.last_world->parts) {
            const auto id = static_cast<int>(p.id);
            if (std::none_of(w.parts.begin(), w.parts.end(),
                             [id](const auto& q) { return static_cast<int>(q.id) == id; })) {
              seen.placed_parts.insert(id);
            }
          }
        }
        if (seen.parts_at_start < 0) seen.parts_at_start = static_cast<int>(w.parts.size());
        seen.last_world = w;
      }});

  std::cout << "cell " << cell.cell_id << ": " << (cell.controller.sim ? "simulated, " : "")
            << o.parts << " x " << o.part << ", data " << data.string() << ", logs "
            << logs.string() << "\n"
            << std::flush;
  // Restarts capped at 1 s: a killed service is back within about a second (issue 8's
  // recovery bound), and a service that keeps failing is retried at most once a second.
  process::Supervisor supervisor(
      {.max_backoff = std::chrono::milliseconds(1000)}, [&](const process::SupervisorEvent& e) {
        if (e.kind == process::SupervisorEvent::Kind::started) {
          injector.on_started(e.program);
        } else {
          std::cout << "supervisor: " << process::describe(e) << "\n" << std::flush;
        }
      });
  std::vector<std::string> names;
  for (auto& p : programs) {
    names.push_back(p.name);
    supervisor.add(std::move(p));
  }
  const auto pids = [&] {
    std::map<std::string, pid_t> m;
    for (const auto& n : names) m[n] = supervisor.pid(n).value_or(-1);
    return m;
  };

  const auto deadline = Clock::now() + std::chrono::duration<double>(o.timeout_s);
  std::string stop_cause;
  for (;;) {
    supervisor.poll();
    injector.poll(pids());
    {
      const std::lock_guard lock(seen.mutex);
      for (const auto& [id, line] : seen.picks) {
        if (std::find(seen.printed.begin(), seen.printed.end(), id) != seen.printed.end()) continue;
        print_pick(line);
        seen.printed.push_back(id);
      }
      if (seen.end) break;
    }
    if (interrupted) {
      stop_cause = "interrupted";
      break;
    }
    if (Clock::now() > deadline) {
      stop_cause = "timeout after " + fixed(o.timeout_s, 0) + " s";
      break;
    }
    std::cout << std::flush;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // The last records of a run may trail its end event by a moment.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  injector.finish();
  supervisor.stop();

  Summary s;
  s.parts = s.dropped = o.parts;
  const std::lock_guard lock(seen.mutex);
  std::int64_t run_start_ns = std::numeric_limits<std::int64_t>::max();
  for (const auto& [id, line] : seen.picks) {
    run_start_ns = std::min(run_start_ns, line.record.started_ns);
  }
  for (const auto& [id, line] : seen.picks) {
    if (std::find(seen.printed.begin(), seen.printed.end(), id) == seen.printed.end()) {
      print_pick(line);
    }
    s.picks.push_back(pick_json(line, run_start_ns));
    const auto& r = line.record;
    s.attempts += static_cast<int>(r.attempts);
    if (r.status != msg::Status::ok) {
      ++s.failures[reason_name(r.reason)];
      continue;
    }
    ++s.picked;
    if (line.error) {
      s.error_mm.push_back(line.error->position * 1e3);
      s.error_deg.push_back(line.error->angle * rad_to_deg);
    }
    s.detect_ms.push_back(r.detect_ms);
    s.pose_ms.push_back(r.pose_ms);
    s.grasp_ms.push_back(r.grasp_ms);
    s.cycle_s.push_back(static_cast<double>(r.finished_ns - r.started_ns) * 1e-9);
  }
  s.collisions = seen.collisions;
  s.double_grasps = seen.double_grasps;
  const auto placed = static_cast<int>(seen.placed_parts.size());
  s.picks_lost = std::max(0, placed - s.picked);
  s.picks_duplicated = std::max(0, s.picked - placed) + seen.conflicting_records;
  if (injector.active()) s.faults = injector.report();
  // binpick-sim removes a part that bounced out of the bin while the pile settled.
  if (seen.parts_at_start >= 0) s.parts = std::min(s.parts, seen.parts_at_start);
  if (seen.last_world) {
    s.left_in_bin = static_cast<int>(seen.last_world->parts.size());
    s.left = left_parts(*seen.last_world);
  }
  s.outcome = seen.end ? seen.end->event : stop_cause;
  s.detail = seen.end ? seen.end->detail : stop_cause;
  if (s.outcome == "none_pickable") s.not_pickable = reason_counts(s.detail);
  // The sequencer reports the parts it saw (none for "bin empty": no candidate); the sim
  // knows how many more are left.
  int reported = 0;
  for (const auto& [reason, count] : s.not_pickable) reported += count;
  if (s.left_in_bin > reported) s.not_pickable["not_detected"] = s.left_in_bin - reported;

  std::cout << "\n" << s.outcome << ": " << s.detail;
  if (const auto it = s.not_pickable.find("not_detected"); it != s.not_pickable.end()) {
    std::cout << "; " << it->second << " more the detector did not find";
  }
  std::cout << "\n";
  if (!s.left.empty()) {
    std::cout << "left in the bin (sim's truth), part: tilt of its z from the base's, height:";
    for (const auto& p : s.left) {
      std::cout << " " << p.at("id").get<int>() << ": " << fixed(p.at("tilt_deg"), 0) << " deg "
                << fixed(p.at("z_mm"), 0) << " mm;";
    }
    std::cout << "\n";
  }
  if (s.parts < s.dropped) {
    std::cout << s.dropped - s.parts << " of the " << s.dropped
              << " parts dropped fell out of the bin while the pile settled\n";
  }
  std::cout << "picked " << s.picked << " of " << s.parts;
  if (s.left_in_bin >= 0) std::cout << " (" << s.left_in_bin << " left in the bin)";
  std::cout << ", " << s.attempts << " views, " << s.collisions << " collisions\n";
  if (!s.error_mm.empty()) {
    std::cout << "pose error vs the sim's truth: median " << fixed(median(s.error_mm), 3)
              << " mm / " << fixed(median(s.error_deg), 3) << " deg, max "
              << fixed(max_of(s.error_mm), 3) << " mm / " << fixed(max_of(s.error_deg), 3)
              << " deg\n";
  }
  if (s.picked > 0) {
    std::cout << "compute per pick (median): detect " << fixed(median(s.detect_ms), 1)
              << " ms, pose " << fixed(median(s.pose_ms), 1) << " ms, grasp "
              << fixed(median(s.grasp_ms), 1) << " ms; cycle " << fixed(median(s.cycle_s), 1)
              << " s\n";
  }
  if (!o.json_path.empty()) write_json(o.json_path, s);
  const bool finished =
      s.outcome == "bin_empty" || s.outcome == "none_pickable" || s.outcome == "max_picks";
  return finished && s.collisions == 0 ? 0 : 1;
}

// The value of --flavour or --netns, "S=V,S=V,...": service -> value (empty without '=').
std::map<std::string, std::string> service_values(config::ArgReader& args) {
  const auto option = args.option();
  std::map<std::string, std::string> values;
  std::istringstream items(args.value());
  std::string item;
  while (std::getline(items, item, ',')) {
    const auto eq = item.find('=');
    const auto service = item.substr(0, eq);
    if (std::find(services.begin(), services.end(), service) == services.end()) {
      args.fail(std::string(option)
                    .append(": unknown service '")
                    .append(service)
                    .append("' (sim, robot-gateway, camera, detector, pose-estimator, "
                            "grasp-planner, sequencer)"));
    }
    values[service] = eq == std::string::npos ? "" : item.substr(eq + 1);
  }
  return values;
}

}  // namespace

fs::path cell_data_folder(const CellRunOptions& o) {
  return o.data_folder.empty() ? fs::path(cell::load_cell_config(cell_file(o)).data_folder)
                               : fs::path(o.data_folder);
}

int run_cell_run(const CellRunOptions& options) {
  std::signal(SIGINT, [](int) { interrupted = true; });
  std::signal(SIGTERM, [](int) { interrupted = true; });
  try {
    return run(options);
  } catch (const config::ConfigError& e) {
    std::cerr << e.what() << "\n";
  } catch (const SetupError& e) {
    std::cerr << "binpick cell run: " << e.what() << "\n";
  } catch (const std::invalid_argument& e) {
    std::cerr << "binpick cell run: " << e.what() << "\n";
  }
  return 2;
}

bool read_cell_run_option(config::ArgReader& args, CellRunOptions& o) {
  if (args.is("--config") || args.is("--cell")) {
    o.cell_path = args.value();
  } else if (args.is("--data")) {
    o.data_folder = args.value();
  } else if (args.is("--part")) {
    o.part = args.value();
  } else if (args.is("--parts")) {
    o.parts = static_cast<int>(args.integer(1, 200));
  } else if (args.is("--seed")) {
    o.seed = static_cast<std::uint64_t>(args.integer(0, INT64_MAX));
  } else if (args.is("--time-scale")) {
    o.time_scale = args.number(0.001, 1000);
  } else if (args.is("--domain")) {
    o.domain = static_cast<int>(args.integer(0, 232));
  } else if (args.is("--json")) {
    o.json_path = args.value();
  } else if (args.is("--timeout")) {
    o.timeout_s = args.number(1, 7 * 24 * 3600);
  } else if (args.is("--log-level")) {
    o.log_level = args.value();
    if (o.log_level != "debug" && o.log_level != "info" && o.log_level != "warn" &&
        o.log_level != "error") {
      args.fail("--log-level: expected debug, info, warn or error");
    }
  } else if (args.is("--flavour")) {
    o.flavours = service_values(args);
    for (const auto& [service, flavour] : o.flavours) {
      if (flavour != "fastdds" && flavour != "cyclonedds") {
        args.fail("--flavour: expected " + service + "=fastdds or " + service + "=cyclonedds");
      }
    }
  } else if (args.is("--standby")) {
    for (const auto& [service, value] : service_values(args)) {
      if (service != "detector" && service != "pose-estimator") {
        args.fail("--standby: only detector and pose-estimator run as a hot-standby pair");
      }
      o.standby.insert(service);
    }
  } else if (args.is("--netns")) {
    o.netns = service_values(args);
    for (const auto& [service, ns] : o.netns) {
      if (ns.empty()) args.fail("--netns: expected " + service + "=NAMESPACE");
    }
  } else {
    return read_fault_option(args, services, o.faults);
  }
  return true;
}

int cell_run(config::ArgReader args) {
  CellRunOptions o;
  while (args.next()) {
    if (!read_cell_run_option(args, o)) args.unknown();
  }
  return run_cell_run(o);
}

}  // namespace binpick::cli
