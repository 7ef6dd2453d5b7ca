// binpick-sequencer on the bus: the Strategy's requests out (RobotCommand, CaptureRequest),
// its peers' replies in (RobotCommandResult, RobotState, Candidates, PoseEstimate, GraspPlan),
// the operator's CellControl in, CycleEvent and PickRecord out; the pick journal and the
// saved failed attempts on disk. One thread owns the Strategy; the bus callbacks queue what
// came for it. It subscribes to the stereo frames only to keep those of its own requests for
// a failed attempt's folder: images never pass through it.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/service/service.hpp"
#include "journal.hpp"
#include "settings.hpp"
#include "strategy.hpp"

namespace binpick::sequencer {

class SequencerNode : public service::Node {
 public:
  // Reads the calibrated hand-eye of `data` (config::ConfigError if it is missing or bad) and
  // the journal (std::runtime_error if it cannot be written).
  SequencerNode(service::Runtime& runtime, const Settings& settings, const cell::CellData& data);
  ~SequencerNode() override;

 private:
  using Step = std::function<Output(Strategy&, Now)>;
  void post(Step step);
  void loop(const std::stop_token& stop);
  void apply(Output out);
  void flush();
  void save(const FailedAttempt& failure);
  Now now() const;

  service::Runtime& runtime_;
  Settings settings_;
  cell::CellData data_;
  PickJournal journal_;
  Strategy strategy_;
  std::int64_t epoch_ns_;

  bus::Publisher<msg::RobotCommand> commands_out_;
  bus::Publisher<msg::CaptureRequest> captures_out_;
  bus::Publisher<msg::CycleEvent> events_out_;
  bus::Publisher<msg::PickRecord> records_out_;

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Step> inbox_;
  std::deque<std::uint64_t> controls_seen_;  // recent CellControl ids: a resend acts once
  // The frames of our latest capture requests, by request id (for failed attempts).
  std::deque<std::uint64_t> captures_sent_;
  std::map<std::uint64_t, msg::StereoFrame> frames_;
  // The worker's own: the latest request waiting for its peer's reader.
  std::optional<msg::CaptureRequest> unsent_capture_;
  std::optional<msg::RobotCommand> unsent_command_;
  // The stamp of each peer instance's latest "ready" ServiceStatus. Statuses are written on
  // change only, so a ready sample with a new stamp is a (re)start or a recovery.
  std::map<std::string, std::int64_t> peer_ready_stamps_;

  // After everything their callbacks use.
  bus::Subscriber<msg::RobotState> states_in_;
  bus::Subscriber<msg::RobotCommandResult> results_in_;
  bus::Subscriber<msg::Candidates> candidates_in_;
  bus::Subscriber<msg::PoseEstimate> poses_in_;
  bus::Subscriber<msg::GraspPlan> plans_in_;
  bus::Subscriber<msg::StereoFrame> frames_in_;
  bus::Subscriber<msg::CellControl> controls_in_;
  bus::Subscriber<msg::ServiceStatus> statuses_in_;
  std::jthread worker_;
};

}  // namespace binpick::sequencer
