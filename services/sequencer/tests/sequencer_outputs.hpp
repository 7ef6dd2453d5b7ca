// What the sequencer publishes, as a test's fake peer collects it: every CycleEvent and
// PickRecord, on the peer's participant, readable from the test thread.
#pragma once

#include <algorithm>
#include <mutex>
#include <string>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/bus/topics.hpp"

namespace binpick::sequencer::testing {

class SequencerOutputs {
 public:
  explicit SequencerOutputs(bus::Participant& participant)
      : events_in_(participant, bus::topics::cycle_event,
                   {.on_data =
                        [this](const msg::CycleEvent& e) {
                          const std::lock_guard lock(mutex_);
                          events_.push_back(e);
                        }}),
        records_in_(participant, bus::topics::pick_record,
                    {.on_data = [this](const msg::PickRecord& r) {
                      const std::lock_guard lock(mutex_);
                      records_.push_back(r);
                    }}) {}

  std::vector<msg::CycleEvent> events() const {
    const std::lock_guard lock(mutex_);
    return events_;
  }
  std::vector<msg::PickRecord> records() const {
    const std::lock_guard lock(mutex_);
    return records_;
  }
  int count(const std::string& event) const {
    const std::lock_guard lock(mutex_);
    return static_cast<int>(std::count_if(events_.begin(), events_.end(),
                                          [&](const auto& e) { return e.event == event; }));
  }

 private:
  mutable std::mutex mutex_;
  std::vector<msg::CycleEvent> events_;
  std::vector<msg::PickRecord> records_;
  bus::Subscriber<msg::CycleEvent> events_in_;  // last: their callbacks use the members above
  bus::Subscriber<msg::PickRecord> records_in_;
};

}  // namespace binpick::sequencer::testing
