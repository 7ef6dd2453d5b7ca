#include "cell_control_verbs.hpp"

#include <chrono>
#include <iostream>
#include <mutex>
#include <optional>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/config/config.hpp"

namespace binpick::cli {
namespace {

constexpr std::pair<const char*, msg::CellCommand> kVerbs[] = {{"start", msg::CellCommand::start},
                                                               {"pause", msg::CellCommand::pause},
                                                               {"resume", msg::CellCommand::resume},
                                                               {"stop", msg::CellCommand::stop},
                                                               {"ack", msg::CellCommand::ack}};

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

const char* const cell_control_usage = R"(options of cell start|pause|resume|stop|ack:
  start             begin a run (the sequencer waits for this when its autostart is off,
                    and after a finished run)
  pause             the current motion finishes, then the cell holds
  resume            a paused cell continues
  stop              end the run cleanly: the current motion finishes, a part already in
                    the gripper is placed first
  ack               after a fault stop (a collision) nothing moves until this; the robot's
                    own fault must be cleared at the controller first
  --cell FILE       cell configuration, for its cell_id (default config/cell.yaml)
  --cell-id ID      overrides the cell file's
  --domain D        DDS domain of the cell (default 0)
  --timeout S       seconds to wait for the sequencer's answer (default 10)
  prints the sequencer's answer and state; exit 1 if it refused or none answered
)";

bool is_cell_control_verb(const std::string& verb) {
  for (const auto& [name, command] : kVerbs) {
    if (verb == name) return true;
  }
  return false;
}

int cell_control(const std::string& verb, config::ArgReader args) {
  msg::CellCommand command = msg::CellCommand::start;
  for (const auto& [name, c] : kVerbs) {
    if (verb == name) command = c;
  }
  std::string cell_path, cell_id;
  int domain = 0;
  double timeout_s = 10;
  while (args.next()) {
    if (args.is("--cell")) {
      cell_path = args.value();
    } else if (args.is("--cell-id")) {
      cell_id = args.value();
      if (cell_id.empty()) args.fail("--cell-id: expected a non-empty id");
    } else if (args.is("--domain")) {
      domain = static_cast<int>(args.integer(0, 232));
    } else if (args.is("--timeout")) {
      timeout_s = args.number(0.1, 3600);
    } else {
      args.unknown();
    }
  }
  if (cell_id.empty()) {
    cell_id = cell::load_cell_config(cell_path.empty() ? config::default_config_path("cell.yaml")
                                                       : cell_path)
                  .cell_id;
  }
  bus::Participant participant({.domain_id = domain,
                                .name = "binpick-cell-" + verb,
                                .qos = bus::load_qos_config(bus::default_qos_path())});
  std::mutex mutex;
  std::optional<std::string> answer;
  std::string state;
  const auto id = static_cast<std::uint64_t>(now_ns());
  bus::Subscriber<msg::CycleEvent> events(
      participant, bus::topics::cycle_event, {.on_data = [&](const msg::CycleEvent& e) {
        if (e.header.cell_id != cell_id || e.event != "control" || e.header.request_id != id)
          return;
        const std::lock_guard lock(mutex);
        answer = e.detail;
      }});
  bus::Subscriber<msg::ServiceStatus> status(
      participant, bus::topics::service_status, {.on_data = [&](const msg::ServiceStatus& s) {
        if (s.cell_id != cell_id || s.instance.rfind("sequencer", 0) != 0) return;
        const std::lock_guard lock(mutex);
        state = s.instance + ": " + s.detail;
      }});
  bus::Publisher<msg::CellControl> out(participant, bus::topics::cell_control);
  msg::CellControl c;
  c.header = {.cell_id = cell_id, .source = "binpick", .request_id = id, .stamp_ns = now_ns()};
  c.command = command;
  // Commands are volatile: one written before the sequencer's reader matched is lost, so it
  // is resent with its id (which the sequencer acts on once) until answered.
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (out.matched() > 0) out.write(c);
    if (events.wait_for_matched(1, std::chrono::milliseconds(300))) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(300);
      while (std::chrono::steady_clock::now() < until) {
        {
          const std::lock_guard lock(mutex);
          if (answer) break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
    const std::lock_guard lock(mutex);
    if (answer) break;
  }
  // The state that follows the answer.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::lock_guard lock(mutex);
  if (!answer) {
    std::cerr << "binpick cell " << verb << ": no sequencer of cell " << cell_id << " on domain "
              << domain << " answered within " << timeout_s << " s\n";
    return 1;
  }
  std::cout << verb << ": " << *answer << "\n";
  if (!state.empty()) std::cout << state << "\n";
  return answer->rfind("refused", 0) == 0 ? 1 : 0;
}

}  // namespace binpick::cli
