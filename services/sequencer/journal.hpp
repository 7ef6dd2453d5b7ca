// The pick journal (DESIGN §6): every state change of a pick, appended as one JSON line and
// fsync'd before the sequencer acts on it. A restarted sequencer reads it back: the highest
// pick and request ids it ever used (never used again), the last state of a pick that was not
// closed (to continue it), and the last closed pick's record (published again, in case the
// crash came between the journal and the bus; PickRecord is keyed by pick_id).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "binpick/msg/types.hpp"

namespace binpick::sequencer {

// One RobotCommand of a grasp plan: the plan's waypoints cut at each phase of a pick, so that
// each phase is its own request with its own result (and journal entry, and CycleEvent).
struct Segment {
  std::string phase;  // "approach", "grasp", "lift", "place"
  std::vector<msg::Waypoint> waypoints;
  bool operator==(const Segment&) const = default;
};

struct PickEntry {
  std::uint64_t pick_id = 0;
  // started, fine_search, approach, grasp, lift, place (a segment is sent), grasped (the
  // robot holds the part), retreat (a missed grasp backs out), closed (record final).
  std::string state;
  std::uint64_t request_id = 0;   // the request this state sends; 0: none
  std::uint32_t attempt = 0;      // fine-search view, from 1
  msg::PickRecord record;         // so far; final when closed
  std::vector<Segment> segments;  // the plan, once there is one
  std::size_t segment = 0;        // the segment this state sends
  bool operator==(const PickEntry&) const = default;
};

// The run the picks belong to, journaled at each change of its mode and count: a restarted
// sequencer goes on with a run that had not ended (running, paused or stopping, its picks
// counted on, so that max_picks and the end report hold across a crash), whatever its
// autostart says; "ended" (finished, or stopped by a fault) waits for autostart or start.
struct RunEntry {
  std::uint64_t run_id = 0;
  std::string mode;  // running, paused, stopping, ended
  int picked = 0;    // ok picks of the run so far
  bool operator==(const RunEntry&) const = default;
};

struct JournalContents {
  std::uint64_t last_pick_id = 0;
  std::uint64_t last_request_id = 0;
  std::optional<PickEntry> open;               // last state of a pick never closed
  std::optional<msg::PickRecord> last_closed;  // the newest closed pick's record
  std::optional<RunEntry> run;                 // the last run's last state
};

class PickJournal {
 public:
  // Reads `path` if it exists (a line cut short by a crash is ignored), then rewrites it
  // compacted (ids, the last closed pick, the open pick), which proves it writable. An empty
  // path keeps the journal in memory. std::runtime_error if it cannot be written.
  explicit PickJournal(std::string path);

  // What was in the file when it was opened.
  const JournalContents& recovered() const { return recovered_; }
  // One write, durable before it returns (a crash keeps all of them or a torn last line);
  // std::runtime_error otherwise.
  void append(const std::vector<PickEntry>& entries, const std::optional<RunEntry>& run = {});
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  JournalContents recovered_;
};

// One line of the journal, without the newline, and back (nullopt: not an entry).
std::string to_line(const PickEntry& entry);
std::optional<PickEntry> from_line(const std::string& line);
std::string to_line(const RunEntry& entry);
std::optional<RunEntry> run_from_line(const std::string& line);

}  // namespace binpick::sequencer
