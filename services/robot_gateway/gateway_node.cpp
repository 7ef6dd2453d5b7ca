#include "gateway_node.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>
#include <system_error>
#include <variant>

#include "binpick/log/log.hpp"

namespace binpick::gateway {
namespace {

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string journal_path(const service::Runtime& runtime, const Settings& settings) {
  return settings.journal_path.empty() ? runtime.instance() + ".journal" : settings.journal_path;
}

}  // namespace

GatewayNode::GatewayNode(service::Runtime& runtime, const Settings& settings)
    : runtime_(runtime),
      settings_(settings),
      journal_(journal_path(runtime, settings)),
      // A new boot id at every start tells the controller that our sequence numbers restart.
      gateway_(settings.limits, journal_, std::random_device{}() & protocol::kMaxId,
               settings.timing),
      state_out_(runtime.participant(), bus::topics::robot_state),
      results_out_(runtime.participant(), bus::topics::robot_command_result),
      wake_fd_(eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)),
      backoff_(settings.reconnect_min_s),
      epoch_ns_(steady_ns()),
      commands_in_(runtime.participant(), bus::topics::robot_command,
                   {.on_data =
                        [this](const msg::RobotCommand& command) {
                          if (command.header.cell_id != runtime_.cell_id())
                            return;  // another cell's
                          {
                            const std::lock_guard lock(mutex_);
                            inbox_.push_back(command);
                          }
                          const std::uint64_t one = 1;
                          [[maybe_unused]] const auto n = write(wake_fd_, &one, sizeof one);
                        }}),
      heartbeats_in_(runtime.participant(), bus::topics::heartbeat,
                     {.on_data = [this](const msg::Heartbeat& h) {
                       if (h.cell_id == runtime_.cell_id() && h.service == "sequencer") {
                         sequencer_heard_ns_.store(steady_ns());
                       }
                     }}) {
  if (wake_fd_ < 0) throw std::system_error(errno, std::generic_category(), "eventfd");
  runtime_.set_status(msg::ServiceState::degraded, gateway_.fault_reason());
  publish_state();
  io_ = std::jthread([this](std::stop_token stop) { loop(stop); });
}

GatewayNode::~GatewayNode() {
  io_.request_stop();
  const std::uint64_t one = 1;
  [[maybe_unused]] const auto n = write(wake_fd_, &one, sizeof one);
  if (io_.joinable()) io_.join();
  close(wake_fd_);
}

double GatewayNode::now() const { return static_cast<double>(steady_ns() - epoch_ns_) * 1e-9; }

void GatewayNode::loop(const std::stop_token& stop) {
  while (!stop.stop_requested()) {
    if (!link_ && now() >= next_attempt_) try_connect(now());
    pollfd fds[2] = {{wake_fd_, POLLIN, 0}, {-1, 0, 0}};
    if (link_) {
      fds[1].fd = link_->fd();
      fds[1].events = static_cast<short>(POLLIN | (link_->pending() ? POLLOUT : 0));
    }
    // Short enough for heartbeats (200 ms) and the watchdog; a command wakes us at once.
    const int timeout_ms =
        link_ ? 20 : std::clamp(static_cast<int>(std::ceil((next_attempt_ - now()) * 1e3)), 1, 100);
    if (poll(fds, link_ ? 2 : 1, timeout_ms) < 0 && errno != EINTR) {
      LOG_ERROR << "poll: " << std::strerror(errno);
    }
    if (fds[0].revents & POLLIN) {
      std::uint64_t count = 0;
      [[maybe_unused]] const auto n = read(wake_fd_, &count, sizeof count);
    }
    std::deque<msg::RobotCommand> commands;
    {
      const std::lock_guard lock(mutex_);
      commands.swap(inbox_);
    }
    for (const auto& c : commands) apply(gateway_.submit(c, now()));
    if (link_ && (fds[1].revents & (POLLIN | POLLHUP | POLLERR))) read_link(now());
    if (link_ && (fds[1].revents & POLLOUT)) {
      std::string error;
      if (!link_->flush(error)) close_link(error);
    }
    if (link_) {
      const auto heard = sequencer_heard_ns_.load();
      const auto silence =
          heard == 0 ? std::nullopt : std::optional<double>((steady_ns() - heard) * 1e-9);
      auto out = gateway_.tick(now(), silence);
      const bool lost = out.close_link;
      apply(std::move(out));
      if (lost && link_) close_link("no valid frame from the controller for the link timeout");
    }
  }
  if (link_) close_link("the gateway stops");
}

void GatewayNode::try_connect(double t) {
  try {
    link_ = std::make_unique<Link>(settings_.endpoint, settings_.connect_timeout_ms);
  } catch (const std::system_error& e) {
    // Said once per new problem; retries of the same go to the debug log.
    if (e.what() != last_connect_error_) {
      LOG_WARN << "controller unreachable: " << e.what() << "; retrying with backoff up to "
               << settings_.reconnect_max_s << " s";
      last_connect_error_ = e.what();
    } else {
      LOG_DEBUG << "controller unreachable: " << e.what();
    }
    runtime_.set_status(msg::ServiceState::degraded,
                        std::string("controller unreachable: ") + e.what());
    next_attempt_ = t + backoff_;
    backoff_ = std::min(backoff_ * 2, settings_.reconnect_max_s);
    return;
  }
  LOG_INFO << "connected to the controller at " << settings_.endpoint.describe();
  last_connect_error_.clear();
  backoff_ = settings_.reconnect_min_s;
  decoder_ = protocol::FrameDecoder();
  sequence_.reset();
  tx_seq_ = 0;
  apply(gateway_.link_opened(t));
}

void GatewayNode::close_link(const std::string& why) {
  LOG_WARN << "controller link closed: " << why;
  link_.reset();
  next_attempt_ = now() + backoff_;
  apply(gateway_.link_closed(why));
}

void GatewayNode::read_link(double t) {
  std::string bytes, error;
  const bool open = link_->read(bytes, error);
  for (auto& result : decoder_.feed(bytes)) {
    if (const auto* bad = std::get_if<protocol::DecodeError>(&result)) {
      apply(gateway_.on_decode_error(bad->text));
      continue;
    }
    const auto& frame = std::get<protocol::Frame>(result);
    if (const auto bad = sequence_.check(frame)) {
      apply(gateway_.on_decode_error(bad->text));
      continue;
    }
    apply(gateway_.on_message(frame.message, t));
    if (!link_) return;
  }
  if (!open) close_link(error);
}

void GatewayNode::apply(Output out) {
  for (const auto& message : out.send) {
    if (!link_) break;
    // Our HELLO starts our count afresh (PROTOCOL.md, section 4).
    if (std::holds_alternative<protocol::Hello>(message)) tx_seq_ = 0;
    const auto frame = protocol::encode({tx_seq_, message});
    tx_seq_ = protocol::next_seq(tx_seq_);
    std::string error;
    if (!link_->write(frame, error)) {
      close_link(error);
      break;
    }
  }
  for (auto& result : out.results) {
    result.header = runtime_.header(result.header.request_id);
    BINPICK_LOG(info, result.header.request_id)
        << "result " << static_cast<int>(result.status)
        << (result.reason.empty() ? "" : ": " + result.reason);
    results_out_.write(result);
  }
  if (out.state_changed) {
    publish_state();
    update_status();
  }
}

void GatewayNode::publish_state() {
  msg::RobotState s;
  s.cell_id = runtime_.cell_id();
  s.instance = runtime_.instance();
  s.header = runtime_.header();
  s.connected = gateway_.connected();
  s.fault_reason = gateway_.fault_reason();
  s.fault = !s.fault_reason.empty();
  s.last_command_id = gateway_.last_request_id();
  if (const auto& state = gateway_.state()) {
    const auto& f = state->flange;
    s.flange_pose.position = {f.x, f.y, f.z};
    s.flange_pose.orientation = {f.qx, f.qy, f.qz, f.qw};
    s.moving = state->moving;
    s.holding_part = state->holding;
    s.gripper_opening = state->opening;
  }
  state_out_.write(s);
}

void GatewayNode::update_status() {
  const auto fault = gateway_.fault_reason();
  if (fault.empty()) {
    runtime_.set_status(msg::ServiceState::ready, "");
  } else {
    runtime_.set_status(msg::ServiceState::degraded, fault);
  }
}

}  // namespace binpick::gateway
