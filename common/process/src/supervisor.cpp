#include "binpick/process/supervisor.hpp"

#include <algorithm>
#include <stdexcept>

namespace binpick::process {

struct Supervisor::Entry {
  Program program;
  std::optional<Child> child;
  Clock::time_point started;
  Clock::time_point restart_at;
  std::chrono::milliseconds backoff{0};
  int restarts = 0;
};

std::string describe(const SupervisorEvent& e) {
  const auto ms = std::to_string(e.restart_in.count());
  switch (e.kind) {
    case SupervisorEvent::Kind::started:
      return e.program + " started";
    case SupervisorEvent::Kind::exited:
      return e.program + " exited with status " + std::to_string(e.exit_code) + "; restart in " +
             ms + " ms";
    case SupervisorEvent::Kind::start_failed:
      return e.program + " did not start (" + e.detail + "); retry in " + ms + " ms";
    case SupervisorEvent::Kind::stopped:
      return e.program + (e.exit_code < 0 ? " killed after the grace period"
                                          : " stopped with status " + std::to_string(e.exit_code));
  }
  return e.program;
}

Supervisor::Supervisor(SupervisorOptions options,
                       std::function<void(const SupervisorEvent&)> on_event)
    : options_(options), on_event_(std::move(on_event)) {
  if (options_.first_backoff.count() <= 0 || options_.max_backoff < options_.first_backoff) {
    throw std::invalid_argument("SupervisorOptions: expected 0 < first_backoff <= max_backoff");
  }
}

Supervisor::~Supervisor() { stop(); }

void Supervisor::emit(const SupervisorEvent& event) const {
  if (on_event_) on_event_(event);
}

Supervisor::Entry& Supervisor::find(const std::string& name) const {
  for (const auto& e : entries_) {
    if (e->program.name == name) return *e;
  }
  throw std::invalid_argument("Supervisor: no program named '" + name + "'");
}

void Supervisor::add(Program program) {
  if (stopped_) throw std::logic_error("Supervisor: add after stop");
  for (const auto& e : entries_) {
    if (e->program.name == program.name) {
      throw std::invalid_argument("Supervisor: two programs named '" + program.name + "'");
    }
  }
  auto entry = std::make_unique<Entry>();
  entry->program = std::move(program);
  entry->backoff = options_.first_backoff;
  // The first start throws: a missing executable is a setup error.
  entry->child.emplace(entry->program.path, entry->program.args, entry->program.log_file);
  entry->started = Clock::now();
  emit({.kind = SupervisorEvent::Kind::started, .program = entry->program.name});
  entries_.push_back(std::move(entry));
}

void Supervisor::start(Entry& entry, Clock::time_point now) {
  try {
    entry.child.emplace(entry.program.path, entry.program.args, entry.program.log_file);
    entry.started = now;
    ++entry.restarts;
    emit({.kind = SupervisorEvent::Kind::started, .program = entry.program.name});
  } catch (const std::runtime_error& e) {
    entry.child.reset();
    entry.restart_at = now + entry.backoff;
    emit({.kind = SupervisorEvent::Kind::start_failed,
          .program = entry.program.name,
          .restart_in = entry.backoff,
          .detail = e.what()});
    entry.backoff = std::min(entry.backoff * 2, options_.max_backoff);
  }
}

void Supervisor::poll(Clock::time_point now) {
  if (stopped_) return;
  for (auto& entry : entries_) {
    if (entry->child) {
      const auto code = entry->child->poll_exit();
      if (!code) continue;
      entry->child.reset();
      if (now - entry->started >= options_.healthy_run) entry->backoff = options_.first_backoff;
      entry->restart_at = now + entry->backoff;
      emit({.kind = SupervisorEvent::Kind::exited,
            .program = entry->program.name,
            .exit_code = *code,
            .restart_in = entry->backoff});
      entry->backoff = std::min(entry->backoff * 2, options_.max_backoff);
    } else if (now >= entry->restart_at) {
      start(*entry, now);
    }
  }
}

void Supervisor::stop() {
  if (stopped_) return;
  stopped_ = true;
  for (auto it = entries_.rbegin(); it != entries_.rend(); ++it) {
    auto& entry = **it;
    if (!entry.child || !entry.child->running()) continue;
    const auto code = entry.child->terminate(options_.stop_grace);
    emit({.kind = SupervisorEvent::Kind::stopped,
          .program = entry.program.name,
          .exit_code = code.value_or(-1)});
    entry.child.reset();
  }
}

bool Supervisor::running(const std::string& name) const {
  const auto& e = find(name);
  return e.child && e.child->running();
}

std::optional<pid_t> Supervisor::pid(const std::string& name) const {
  const auto& e = find(name);
  if (!e.child || !e.child->running()) return std::nullopt;
  return e.child->pid();
}

int Supervisor::restarts(const std::string& name) const { return find(name).restarts; }

}  // namespace binpick::process
