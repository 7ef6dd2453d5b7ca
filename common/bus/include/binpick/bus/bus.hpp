// The bus: one API over Fast DDS and Cyclone DDS (DESIGN §4). Services see plain
// binpick::msg structs; the backend linked into the executable (binpick_bus_fastdds or
// binpick_bus_cyclonedds) converts them to its generated types.
//
//   bus::Participant participant({.domain_id = 0, .name = "detector-1", .qos = qos});
//   bus::Publisher<msg::Candidates> out(participant, topics::candidates);
//   bus::Subscriber<msg::StereoFrame> in(participant, topics::stereo_frame,
//                                         {.on_data = [&](const msg::StereoFrame& f) {...}});
//
// on_data runs on a thread the Subscriber owns (never the middleware's, so a callback may
// block or write: writing from a middleware thread can deadlock a reliable writer that
// waits for acknowledgements the same thread would receive). Status callbacks
// (on_matched, on_liveliness, on_deadline_missed) run on a middleware thread: keep them short.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "binpick/bus/qos.hpp"
#include "binpick/bus/topics.hpp"

namespace binpick::bus {

struct ParticipantOptions {
  int domain_id = 0;
  std::string name;  // shown by DDS tools; the service instance
  QosConfig qos;
};

struct MatchedStatus {
  int current_count = 0;
  int total_count = 0;
};

struct LivelinessStatus {
  int alive_count = 0;
  int not_alive_count = 0;
  int alive_count_change = 0;
  int not_alive_count_change = 0;
};

namespace detail {

struct TypeSupport;  // defined by each backend
template <class T>
const TypeSupport& type_support();  // specialised by each backend for every topic type

class ParticipantImpl;

class WriterImpl {
 public:
  virtual ~WriterImpl() = default;
  virtual bool write(const void* sample) = 0;
  virtual int matched() const = 0;
};

class ReaderEvents {
 public:
  virtual void data_available() = 0;
  virtual void matched(const MatchedStatus& status) = 0;
  virtual void liveliness(const LivelinessStatus& status) = 0;
  virtual void deadline_missed(int total_count) = 0;
  virtual ~ReaderEvents() = default;
};

class ReaderImpl {
 public:
  virtual ~ReaderImpl() = default;
  // Takes the next valid sample into *out (a domain struct); false when none is left.
  virtual bool take_next(void* out) = 0;
  virtual int matched() const = 0;
  virtual LivelinessStatus liveliness() const = 0;
};

std::unique_ptr<WriterImpl> make_writer(ParticipantImpl& participant, const std::string& topic,
                                        const TypeSupport& type, const QosProfile& qos);
std::unique_ptr<ReaderImpl> make_reader(ParticipantImpl& participant, const std::string& topic,
                                        const TypeSupport& type, const QosProfile& qos,
                                        ReaderEvents& events);

// Waits on a condition that the middleware thread signals.
class Signal {
 public:
  Signal();
  ~Signal();
  void notify();
  // Waits until `ready()` holds or the timeout passes; returns ready().
  bool wait_until(const std::function<bool()>& ready, std::chrono::nanoseconds timeout);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace detail

// The first Participant of a process tunes glibc's allocator for large samples
// (process::keep_large_allocations_warm).
class Participant {
 public:
  explicit Participant(const ParticipantOptions& options);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  // "fastdds" or "cyclonedds": the backend this executable was linked with.
  static const char* vendor();
  const QosConfig& qos() const { return qos_; }
  int domain_id() const { return domain_id_; }
  detail::ParticipantImpl& impl() { return *impl_; }

 private:
  QosConfig qos_;
  int domain_id_;
  std::unique_ptr<detail::ParticipantImpl> impl_;
};

template <class T>
class Publisher {
 public:
  // Uses the topic's profile from the participant's QoS config, or `qos` when given.
  Publisher(Participant& participant, const Topic<T>& topic,
            std::optional<QosProfile> qos = std::nullopt)
      : topic_(topic.name),
        impl_(detail::make_writer(participant.impl(), topic.name, detail::type_support<T>(),
                                  qos ? *qos : participant.qos().profile(topic.profile))) {}

  // False when the middleware refused the sample (logged by the backend).
  bool write(const T& sample) { return impl_->write(&sample); }
  int matched() const { return impl_->matched(); }
  const std::string& topic() const { return topic_; }

 private:
  std::string topic_;
  std::unique_ptr<detail::WriterImpl> impl_;
};

template <class T>
class Subscriber {
 public:
  struct Callbacks {
    // When set, every sample is taken and passed here (the Subscriber's thread);
    // otherwise use take().
    std::function<void(const T&)> on_data;
    std::function<void(const MatchedStatus&)> on_matched;
    std::function<void(const LivelinessStatus&)> on_liveliness;
    std::function<void(int total_count)> on_deadline_missed;
  };

  Subscriber(Participant& participant, const Topic<T>& topic, Callbacks callbacks = {},
             std::optional<QosProfile> qos = std::nullopt)
      : topic_(topic.name), events_(std::move(callbacks)) {
    impl_ = detail::make_reader(participant.impl(), topic.name, detail::type_support<T>(),
                                qos ? *qos : participant.qos().profile(topic.profile), events_);
    if (events_.callbacks.on_data) {
      dispatcher_ = std::jthread([this](std::stop_token stop) { dispatch(stop); });
    }
  }
  ~Subscriber() {
    if (dispatcher_.joinable()) {
      dispatcher_.request_stop();
      events_.signal.notify();
      dispatcher_.join();
    }
    impl_.reset();  // the reader (and its listener) goes before events_
  }
  Subscriber(const Subscriber&) = delete;
  Subscriber& operator=(const Subscriber&) = delete;

  // Takes every available sample.
  std::vector<T> take() {
    std::vector<T> out;
    T sample;
    while (impl_->take_next(&sample)) out.push_back(std::move(sample));
    return out;
  }
  // Takes the next sample into `sample`, reusing its buffers; false when none is left.
  bool take_into(T& sample) { return impl_->take_next(&sample); }
  std::optional<T> take_one() {
    T sample;
    if (impl_->take_next(&sample)) return sample;
    return std::nullopt;
  }

  // Waits until a sample is available to take() (not with on_data).
  bool wait_for_data(std::chrono::nanoseconds timeout) {
    return events_.signal.wait_until([this] { return events_.pending.exchange(0) > 0; }, timeout);
  }
  // Waits until `n` writers are matched.
  bool wait_for_matched(int n, std::chrono::nanoseconds timeout) {
    return events_.signal.wait_until([&] { return impl_->matched() >= n; }, timeout);
  }
  // Waits until the liveliness status satisfies `pred`.
  bool wait_for_liveliness(const std::function<bool(const LivelinessStatus&)>& pred,
                           std::chrono::nanoseconds timeout) {
    return events_.signal.wait_until([&] { return pred(impl_->liveliness()); }, timeout);
  }
  int matched() const { return impl_->matched(); }
  const std::string& topic() const { return topic_; }

 private:
  struct Events final : detail::ReaderEvents {
    explicit Events(Callbacks cb) : callbacks(std::move(cb)) {}
    void data_available() override {
      ++pending;
      signal.notify();
    }
    void matched(const MatchedStatus& status) override {
      if (callbacks.on_matched) callbacks.on_matched(status);
      signal.notify();
    }
    void liveliness(const LivelinessStatus& status) override {
      if (callbacks.on_liveliness) callbacks.on_liveliness(status);
      signal.notify();
    }
    void deadline_missed(int total_count) override {
      if (callbacks.on_deadline_missed) callbacks.on_deadline_missed(total_count);
    }
    Callbacks callbacks;
    std::atomic<int> pending{0};
    detail::Signal signal;
  };

  void dispatch(const std::stop_token& stop) {
    T sample;
    while (!stop.stop_requested()) {
      events_.signal.wait_until(
          [&] { return stop.stop_requested() || events_.pending.exchange(0) > 0; },
          std::chrono::seconds(1));
      while (!stop.stop_requested() && impl_->take_next(&sample)) events_.callbacks.on_data(sample);
    }
  }

  std::string topic_;
  Events events_;
  std::unique_ptr<detail::ReaderImpl> impl_;
  std::jthread dispatcher_;
};

}  // namespace binpick::bus
