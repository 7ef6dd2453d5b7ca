#include "fault_injection.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <csignal>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "binpick/log/log.hpp"

namespace binpick::cli {
namespace {

using Clock = std::chrono::steady_clock;

const char* action_name(FaultSpec::Action a) {
  switch (a) {
    case FaultSpec::Action::kill:
      return "kill";
    case FaultSpec::Action::freeze:
      return "freeze";
    case FaultSpec::Action::cut_link:
      return "cut the link";
  }
  return "?";
}

// Events that report no step completed: the sequencer (re)starting or repeating a request.
bool completes_a_step(const std::string& event) {
  static const std::vector<std::string> not_steps = {
      "run_started", "recover", "resend", "retry",    "control",
      "paused",      "resumed", "resume", "stopping", "acknowledged"};
  return std::find(not_steps.begin(), not_steps.end(), event) == not_steps.end();
}

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

std::vector<FaultSpec> parse_faults(FaultSpec::Action action, const std::string& list,
                                    const std::vector<std::string>& services) {
  std::vector<FaultSpec> faults;
  std::istringstream items(list);
  std::string item;
  while (std::getline(items, item, ',')) {
    FaultSpec f{.action = action};
    if (action == FaultSpec::Action::cut_link) {
      f.event = item;
    } else {
      const auto at = item.find('@');
      if (at == std::string::npos) {
        throw std::invalid_argument("'" + item + "': expected SERVICE@EVENT");
      }
      f.service = item.substr(0, at);
      f.event = item.substr(at + 1);
      if (std::find(services.begin(), services.end(), f.service) == services.end()) {
        throw std::invalid_argument("'" + item + "': unknown service '" + f.service + "'");
      }
    }
    if (f.event.empty()) throw std::invalid_argument("'" + item + "': no event");
    faults.push_back(std::move(f));
  }
  if (faults.empty()) throw std::invalid_argument("empty list");
  return faults;
}

bool read_fault_option(config::ArgReader& args, const std::vector<std::string>& services,
                       std::vector<FaultSpec>& faults) {
  FaultSpec::Action action{};
  if (args.is("--kill")) {
    action = FaultSpec::Action::kill;
  } else if (args.is("--freeze")) {
    action = FaultSpec::Action::freeze;
  } else if (args.is("--cut-link")) {
    action = FaultSpec::Action::cut_link;
  } else {
    return false;
  }
  try {
    const auto more = parse_faults(action, args.value(), services);
    faults.insert(faults.end(), more.begin(), more.end());
  } catch (const std::invalid_argument& e) {
    args.fail(args.option() + ": " + e.what());
  }
  return true;
}

FaultInjector::FaultInjector(std::vector<FaultSpec> faults, ChaosSpec chaos, FaultTiming timing,
                             LinkRelay* relay)
    : pending_(std::move(faults)),
      chaos_(std::move(chaos)),
      timing_(timing),
      relay_(relay),
      random_(chaos_.seed) {
  configured_ = !pending_.empty() || chaos_.kills > 0;
  const bool cuts = std::any_of(pending_.begin(), pending_.end(), [](const FaultSpec& f) {
    return f.action == FaultSpec::Action::cut_link;
  });
  if (cuts && !relay_) throw std::invalid_argument("cut-link faults need the link relay");
  if (chaos_.kills > 0 && chaos_.services.empty()) {
    throw std::invalid_argument("chaos kills need services to kill");
  }
}

FaultInjector::~FaultInjector() { finish(); }

bool FaultInjector::signal_service(const std::string& service, int signal) {
  const auto it = pids_.find(service);
  if (it == pids_.end() || it->second <= 0) return false;
  return ::kill(it->second, signal) == 0;
}

bool FaultInjector::fire(const FaultSpec& fault, const std::string& why, Clock::time_point at) {
  std::string what = std::string(action_name(fault.action)) +
                     (fault.service.empty() ? "" : " " + fault.service) + " " + why;
  const bool signalled =
      fault.action == FaultSpec::Action::cut_link ||
      signal_service(fault.service, fault.action == FaultSpec::Action::kill ? SIGKILL : SIGSTOP);
  if (!signalled) {
    // Still down from the last fault (the supervisor's back-off): nothing to hit now.
    LOG_INFO << "fault injection: " << fault.service << " is not running, not now: " << what;
    return false;
  }
  LOG_INFO << "fault injection: " << what;
  report_.injected.push_back(std::move(what));
  switch (fault.action) {
    case FaultSpec::Action::kill:
      ++report_.kills;
      // Restarted by the supervisor: on_started marks the recovery's start.
      recovering_.push_back({fault.service, std::nullopt});
      break;
    case FaultSpec::Action::freeze:
      ++report_.freezes;
      frozen_.push_back({fault.service, at + timing_.freeze});
      break;
    case FaultSpec::Action::cut_link:
      relay_->cut();
      ++report_.link_cuts;
      link_restore_ = at + timing_.link_cut;
      break;
  }
  return true;
}

void FaultInjector::on_event(const std::string& event, Clock::time_point at) {
  const std::lock_guard lock(mutex_);
  if (completes_a_step(event)) {
    for (auto it = recovering_.begin(); it != recovering_.end();) {
      if (it->restored && *it->restored <= at) {
        report_.recovery_s.push_back(seconds(at - *it->restored));
        it = recovering_.erase(it);
        if (chaos_.kills > report_.kills && recovering_.empty()) {
          std::uniform_real_distribution<double> gap(chaos_.min_gap_s, chaos_.max_gap_s);
          next_chaos_kill_ = at + std::chrono::duration_cast<Clock::duration>(
                                      std::chrono::duration<double>(gap(random_)));
        }
      } else {
        ++it;
      }
    }
  }
  // The run's first step starts the random kills.
  if (chaos_.kills > 0 && report_.kills == 0 && !next_chaos_kill_ && event == "run_started") {
    next_chaos_kill_ = at;
  }
  // One that finds its service down waits for the event's next time (the next pick's).
  for (auto it = pending_.begin(); it != pending_.end();) {
    if (it->event == event && fire(*it, "at " + event, at)) {
      it = pending_.erase(it);
    } else {
      ++it;
    }
  }
}

void FaultInjector::on_started(const std::string& program, Clock::time_point at) {
  const std::lock_guard lock(mutex_);
  for (auto& r : recovering_) {
    if (r.service == program && !r.restored) r.restored = at;
  }
}

void FaultInjector::poll(const std::map<std::string, pid_t>& pids, Clock::time_point now) {
  const std::lock_guard lock(mutex_);
  pids_ = pids;
  for (auto it = frozen_.begin(); it != frozen_.end();) {
    if (it->until > now) {
      ++it;
      continue;
    }
    signal_service(it->service, SIGCONT);
    recovering_.push_back({it->service, now});
    it = frozen_.erase(it);
  }
  if (link_restore_ && *link_restore_ <= now) {
    relay_->restore();
    recovering_.push_back({"", now});
    link_restore_.reset();
  }
  if (next_chaos_kill_ && *next_chaos_kill_ <= now && report_.kills < chaos_.kills) {
    next_chaos_kill_.reset();
    std::uniform_int_distribution<std::size_t> pick(0, chaos_.services.size() - 1);
    const FaultSpec kill{.action = FaultSpec::Action::kill,
                         .service = chaos_.services[pick(random_)]};
    const bool fired = fire(kill,
                            "(random " + std::to_string(report_.kills + 1) + " of " +
                                std::to_string(chaos_.kills) + ")",
                            now);
    // That service was restarting: another one in a moment.
    if (!fired) next_chaos_kill_ = now + std::chrono::milliseconds(200);
  }
}

void FaultInjector::finish() {
  const std::lock_guard lock(mutex_);
  for (const auto& f : frozen_) signal_service(f.service, SIGCONT);
  frozen_.clear();
  if (link_restore_) relay_->restore();
  link_restore_.reset();
  next_chaos_kill_.reset();
}

FaultReport FaultInjector::report() const {
  const std::lock_guard lock(mutex_);
  FaultReport r = report_;
  r.not_fired = static_cast<int>(pending_.size());
  r.unrecovered = static_cast<int>(recovering_.size() + frozen_.size());
  return r;
}

// The relay's sockets and thread. A connection is a pair of sockets; a cut closes them all.
struct LinkRelay::State {
  int listen_fd = -1;
  int port = 0;
  int target_port = 0;
  std::atomic<bool> cut{false};
  std::atomic<bool> cut_pending{false};
  std::atomic<bool> running{true};
  std::thread thread;

  struct Pair {
    int a = -1;  // the gateway's side
    int b = -1;  // the controller's side
  };

  static void close_pair(Pair& p) {
    if (p.a >= 0) ::close(p.a);
    if (p.b >= 0) ::close(p.b);
    p.a = p.b = -1;
  }

  int connect_target() const {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(static_cast<std::uint16_t>(target_port));
    if (fd >= 0 && ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) return fd;
    if (fd >= 0) ::close(fd);
    return -1;
  }

  // Copies what `from` has to `to`; false when either side is gone.
  static bool forward(int from, int to) {
    char buffer[16384];
    const auto n = ::recv(from, buffer, sizeof buffer, 0);
    if (n <= 0) return false;
    for (ssize_t sent = 0; sent < n;) {
      const auto m = ::send(to, buffer + sent, static_cast<std::size_t>(n - sent), MSG_NOSIGNAL);
      if (m <= 0) return false;
      sent += m;
    }
    return true;
  }

  void run() {
    std::vector<Pair> pairs;
    while (running) {
      if (cut_pending.exchange(false)) {
        for (auto& p : pairs) close_pair(p);
        pairs.clear();
      }
      std::vector<pollfd> fds = {{listen_fd, POLLIN, 0}};
      for (const auto& p : pairs) {
        fds.push_back({p.a, POLLIN, 0});
        fds.push_back({p.b, POLLIN, 0});
      }
      if (::poll(fds.data(), fds.size(), 20) <= 0) continue;
      if (fds[0].revents & POLLIN) {
        const int a = ::accept(listen_fd, nullptr, nullptr);
        // Refused while cut: the gateway sees its connection closed at once.
        const int b = a >= 0 && !cut ? connect_target() : -1;
        Pair p{a, b};
        if (b < 0) {
          close_pair(p);
        } else {
          pairs.push_back(p);
        }
      }
      for (std::size_t i = 0; i < pairs.size(); ++i) {
        const auto& fa = fds[1 + 2 * i];
        const auto& fb = fds[2 + 2 * i];
        bool ok = true;
        if (fa.revents & (POLLIN | POLLHUP | POLLERR)) ok = forward(pairs[i].a, pairs[i].b);
        if (ok && (fb.revents & (POLLIN | POLLHUP | POLLERR))) ok = forward(pairs[i].b, pairs[i].a);
        if (!ok) close_pair(pairs[i]);
      }
      pairs.erase(std::remove_if(pairs.begin(), pairs.end(), [](const Pair& p) { return p.a < 0; }),
                  pairs.end());
    }
    for (auto& p : pairs) close_pair(p);
  }
};

LinkRelay::LinkRelay(int target_port) : state_(std::make_unique<State>()) {
  auto& s = *state_;
  s.target_port = target_port;
  s.listen_fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  const bool ok = s.listen_fd >= 0 &&
                  ::bind(s.listen_fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::listen(s.listen_fd, 4) == 0 &&
                  getsockname(s.listen_fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  if (!ok) {
    if (s.listen_fd >= 0) ::close(s.listen_fd);
    throw std::runtime_error("the link relay cannot listen on 127.0.0.1");
  }
  s.port = ntohs(a.sin_port);
  s.thread = std::thread([&s] { s.run(); });
}

LinkRelay::~LinkRelay() {
  state_->running = false;
  state_->thread.join();
  ::close(state_->listen_fd);
}

int LinkRelay::port() const { return state_->port; }

void LinkRelay::cut() {
  state_->cut = true;
  state_->cut_pending = true;
}

void LinkRelay::restore() { state_->cut = false; }

}  // namespace binpick::cli
