// The bin-picking strategy of the paper's Fig. 15 as a state machine without I/O: replies,
// robot states, operator controls and the clock go in; requests to send, journal entries,
// PickRecords, failed attempts to save and CycleEvents come out. The node (sequencer_node)
// does the bus and the files; tests drive this class call by call.
//
//   overview -> candidates by score -> fine search of the best -> pose -> grasp -> pick, place
//     pose fails: the camera tilted about its X or Y (settings.tilts), then the next candidate;
//     plan refused: the next candidate (the reason counted);
//     list spent, or a pick made (rescan after_pick): a new overview;
//   the run ends when the bin is empty (an overview without candidates), when the parts left
//   are none pickable, on the operator's stop, at max_picks, on a dead peer, or on a robot fault
//   (a collision), after which nothing moves until the operator's ack.
//
// One request is outstanding at a time. Each has a deadline; it is resent with the same
// request id (every peer answers a repeated id with its first reply) and after settings.tries
// sends the strategy's failure branch is taken. A pick's state is journaled before the
// request that acts on it goes out: Output::journal is written before anything else of the
// same Output is sent.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "binpick/msg/types.hpp"
#include "binpick/sim/pile.hpp"
#include "journal.hpp"
#include "settings.hpp"

namespace binpick::sequencer {

// The monotonic clock for deadlines [s]; the wall clock for the records' stamps [ns].
struct Now {
  double t = 0;
  std::int64_t wall_ns = 0;
};

// waiting: for `start`. finished: a run ended (end_reason() says why). fault: a robot fault
// stopped the run; nothing moves until `ack`.
enum class Mode { waiting, running, paused, stopping, finished, fault };
const char* to_string(Mode mode);

struct Event {
  std::string event;  // CycleEvent.event
  std::string detail;
  std::uint64_t pick_id = 0;
  std::uint64_t request_id = 0;
};

// What a failed attempt saves for diagnosis (failures/<pick_id>-<attempt>/).
struct FailedAttempt {
  std::uint64_t pick_id = 0;
  std::uint32_t attempt = 0;
  std::uint64_t overview_request_id = 0;  // its frame: the overview image
  std::uint64_t capture_request_id = 0;   // its frame: the fine stereo pair (0: none)
  std::string reason;                     // as in the PickRecord
  msg::Candidate candidate;
  std::vector<msg::Candidate> candidates;  // of the overview
  std::optional<msg::PoseEstimate> pose;
  std::optional<msg::GraspPlan> plan;
  std::vector<msg::Vector3> overview_surface;  // the overview's, which the planner also had
};

struct Output {
  std::vector<PickEntry> journal;  // written (fsync'd) before the rest goes out
  std::optional<RunEntry> run;     // the run's new state, written with them
  std::vector<msg::PickRecord> records;
  std::vector<FailedAttempt> failures;
  std::vector<Event> events;
  std::vector<msg::CaptureRequest> captures;
  std::vector<msg::RobotCommand> commands;
};

// Where the views are, from the cell file and the calibrated hand-eye.
struct Geometry {
  Eigen::Isometry3d overview_camera = Eigen::Isometry3d::Identity();   // left camera in base
  Eigen::Isometry3d camera_in_flange = Eigen::Isometry3d::Identity();  // hand-eye (eHc)
  // Half the calibrated baseline: the midpoint of the two camera centres in the left camera.
  Eigen::Vector3d rig_centre_in_camera = Eigen::Vector3d::Zero();
  double fine_distance = 0.5;  // the rig above the candidate [m]: the cell file's
  // Parts whose registration records its own (pose::fine_view_distance: their features whole
  // in both images).
  std::map<std::string, double> part_fine_distance;
  // From the overview camera along its axis to the bin floor's centre [m]: the point a tilted
  // overview looks at.
  double overview_distance = 1.0;
  sim::Bin bin;  // the cell file's
  // The robot's workspace: the box the flange origin stays in (Settings::workspace_min/max).
  Eigen::Vector3d workspace_min{-1.0, -1.0, 0.0};
  Eigen::Vector3d workspace_max{1.0, 1.0, 1.5};
};

// What an overview's surface (Candidates.surface) shows standing on the bin floor: its points
// more than `min_height` above the floor and `wall_margin` inside the walls (a wall's top
// edge block-matches a little inwards).
struct Standing {
  int points = 0;
  double max_height = 0;  // [m] above the floor
};
Standing standing_on_floor(const std::vector<msg::Vector3>& surface, const sim::Bin& bin,
                           double min_height = 0.02, double wall_margin = 0.02);

// The flange pose that puts the camera at `camera` (flange = camera x hand_eye^-1).
Eigen::Isometry3d flange_for_camera(const Geometry& geometry, const Eigen::Isometry3d& camera);
// The rig's distance from a candidate of `part` in its fine views.
double fine_distance_of(const Geometry& geometry, const std::string& part);
// The fine-search left camera: the rig looking down (the overview camera's orientation) at
// `target` with its centre `distance` above it, so that the part lies in both images (at
// 0.5 m the views share only ~100 mm across, less than a hub), then turned by `tilt` about
// its own axis through the target (null: none).
Eigen::Isometry3d fine_camera(const Geometry& geometry, const Eigen::Vector3d& target,
                              double distance, const Tilt* tilt);
// Whether the line of sight from `target` to `eye` passes over the bin's walls with `clearance`
// [m] to spare, or stays inside them; true for a target outside the bin's inside.
bool sees_over_the_walls(const sim::Bin& bin, const Eigen::Vector3d& target,
                         const Eigen::Vector3d& eye, double clearance);
// The fine-search left camera seeing `target` along its face's outward normal `face_normal`
// (base frame, unit): fine_camera's straight view turned towards it about the target, by at
// most `max_tilt` [rad] (the rest is left to the fine search's affine fit), and less where a
// wall would stand between (sees_over_the_walls, 50 mm to spare) or the flange would leave
// the robot's workspace.
Eigen::Isometry3d face_camera(const Geometry& geometry, const Eigen::Vector3d& target,
                              double distance, const Eigen::Vector3d& face_normal, double max_tilt);
// fine_camera turned by `tilt`, less where a wall would stand between or the flange would leave
// the workspace (as face_camera); none when only the straight view would be left.
std::optional<Eigen::Isometry3d> tilted_camera(const Geometry& geometry,
                                               const Eigen::Vector3d& target, double distance,
                                               const Tilt& tilt);
// The overview camera turned by `tilt` about its own axis through the point overview_distance
// ahead (null: the overview camera).
Eigen::Isometry3d overview_view(const Geometry& geometry, const Tilt* tilt);
// "pre_grasp", "grasp", "lift", "place" or "via".
const char* waypoint_kind_name(msg::WaypointKind kind);
// The plan's waypoints cut into the phases of a pick (journal.hpp's Segment): via waypoints
// belong to the phase they lead to; vias after the last phase belong to it.
std::vector<Segment> segments_of(const std::vector<msg::Waypoint>& waypoints);
// The refusal name a GraspPlan reason starts with ("on_edge: wall 2" -> "on_edge").
std::string reason_name(const std::string& reason);

class Strategy {
 public:
  // `journal`: what the pick journal held at start-up (ids never used again, a pick to
  // continue). Request ids start above both the journal's and `request_floor` (the node
  // passes the wall clock in microseconds, so that ids stay unique without a journal too).
  Strategy(Settings settings, Geometry geometry, const JournalContents& journal,
           std::uint64_t request_floor);

  // What comes first: a run the journal left unended goes on (picks counted on, paused or
  // stopping as it was); else a new run when settings.autostart, or nothing (wait for start).
  Output startup(Now now);
  // `request_id` of the CellControl, echoed by the "control" event that answers it.
  Output control(msg::CellCommand command, std::uint64_t request_id, Now now);
  Output robot_state(const msg::RobotState& state, Now now);
  Output command_result(const msg::RobotCommandResult& result, Now now);
  // A StereoFrame of ours came out of the camera: the detector or pose-estimator works now.
  // `stamp_ns`: the frame's header stamp, where the vision compute starts.
  Output frame_seen(std::uint64_t request_id, msg::Status status, std::int64_t stamp_ns, Now now);
  Output candidates(const msg::Candidates& candidates, Now now);
  Output pose(const msg::PoseEstimate& estimate, Now now);
  Output plan(const msg::GraspPlan& plan, Now now);
  // A peer service (`instance`) became ready, e.g. restarted after a crash: the pending
  // request is sent again shortly (same id, not counted as a try), since the one it may have
  // been handling is gone — rather than waiting out the request's whole deadline.
  Output peer_ready(const std::string& instance, Now now);
  // Deadlines: resends and failure branches.
  Output tick(Now now);

  Mode mode() const { return mode_; }
  // ServiceStatus.detail: "<mode>: <what it does or why it ended>".
  std::string status() const;
  const std::string& end_reason() const { return end_reason_; }
  int picked() const { return picked_; }

 private:
  enum class Phase {
    none,
    await_robot,  // a run starts: the robot's state decides (a part held? a pick to go on?)
    to_overview,
    overview,
    to_fine,
    fine_pose,
    fine_plan,
    segment,
    check_hold,  // the gripper closed: does the robot hold the part?
  };
  struct Pending {
    Phase phase = Phase::none;
    std::uint64_t id = 0;
    int sends = 0;
    double deadline = 0;
    double first_sent = 0;
    std::optional<msg::RobotCommand> command;
    std::optional<msg::CaptureRequest> capture;
    bool sent = false;  // false: held by a pause
    // A peer came back: sent again then, as a courtesy (not a try), `courtesy_left` times
    // with a doubling gap, since its readers match ours some time after it says ready.
    std::optional<double> resend_at;
    int courtesy_left = 0;
    double courtesy_gap = 0;
  };
  struct Pick {
    PickEntry entry;
    msg::Candidate candidate;
    std::optional<msg::PoseEstimate> pose;
    std::optional<msg::GraspPlan> plan;
    std::optional<msg::GraspPlan> early_plan;  // a plan that overtook its pose estimate
    std::uint64_t capture_id = 0;
    double pose_ms = 0;
    double grasp_ms = 0;
    double pose_arrived = 0;
    std::int64_t pose_ns = 0;  // stamps of the estimate and the plan
    std::int64_t plan_ns = 0;
    bool held = false;    // the robot holds the part
    bool missed = false;  // the gripper closed on nothing: backing out
    bool in_bin = false;  // the grasp went out: the pick finishes before a stop
  };

  std::uint64_t next_request_id() { return ++last_request_id_; }
  double deadline_of(Phase phase) const;
  void issue(Output& out, Pending pending, Now now);
  // `a_try`: counts against settings.tries (a courtesy resend to a restarted peer does not).
  void send(Output& out, Pending& pending, Now now, bool a_try = true);
  void event(Output& out, std::string name, std::string detail, std::uint64_t request = 0);
  void journal(Output& out, const std::string& state, std::uint64_t request_id);
  void set_status(std::string text) { activity_ = std::move(text); }

  // `unended`: the journal's run, gone on with; none: a new run.
  void start_run(Output& out, Now now, const std::optional<RunEntry>& unended = std::nullopt);
  void set_mode(Output& out, Mode mode);
  void robot_known(Output& out, Now now);
  void recover(Output& out, const PickEntry& open, Now now);
  // The next tilted overview before the run ends (settings.tilted_overviews of
  // settings.overview_tilts); false when none is left.
  bool look_again(Output& out, Now now);
  // The run's end when the overviews see no candidate: none pickable, parts left that the
  // detector does not see (`left`: the last overview's surface on the floor), or bin empty.
  void end_unseen(Output& out, Now now, const Standing& left);
  // `tilt`: a tilted overview, another look before the run ends (null: the overview pose).
  void begin_overview(Output& out, Now now, const Tilt* tilt = nullptr);
  void overview_failed(Output& out, const std::string& why, Now now);
  void next_candidate(Output& out, Now now);
  // The fine views of a candidate before the tilts: straight down, and along its face's
  // normal when that leans more than settings.face_view_min_lean.
  std::size_t views_before_tilts(const msg::Candidate& c) const;
  // Sends the pick's view `attempt`; false (nothing sent) for a tilt out of reach.
  bool fine_view(Output& out, Now now);
  void view_failed(Output& out, const std::string& why, Now now);
  void planned(Output& out, const msg::GraspPlan& plan, Now now);
  void send_segment(Output& out, std::size_t index, const std::string& state, Now now);
  void segment_done(Output& out, Now now);
  // The pending motion was stopped on its path by the gateway (the sequencer was silent).
  void resume_motion(Output& out, Now now);
  void hold_checked(Output& out, bool holding, Now now);
  void close_pick(Output& out, msg::Status status, const std::string& reason, Now now);
  void save_failure(Output& out, const std::string& reason);
  void end_run(Output& out, Now now, const std::string& kind, const std::string& reason);
  void enter_fault(Output& out, const std::string& reason, Now now);
  void timed_out(Output& out, Now now);
  // failed_untouched_ counted by reason: "collision_surface 1, on_edge 2; pose_failed 3".
  std::string failed_summary() const;
  // Compute between two samples' stamps [ms]; `fallback_ms` when a stamp is missing.
  static double compute_ms(std::int64_t input_ns, std::int64_t result_ns, double fallback_ms);
  // The same from the stamp of the frame of request `frame_id`.
  double frame_compute_ms(std::uint64_t frame_id, std::int64_t result_ns, double fallback_ms) const;
  bool finishing_a_pick() const;

  Settings settings_;
  Geometry geometry_;
  std::uint64_t last_pick_id_;
  std::uint64_t last_request_id_;
  std::optional<PickEntry> open_;  // a pick to continue when the next run starts
  // A recovered pick the robot had not touched: the next candidate goes on under its id.
  std::optional<PickEntry> resumed_;

  Mode mode_ = Mode::waiting;
  std::string activity_ = "waiting for start";
  std::string held_activity_;  // what a paused cell does on resume
  std::string end_reason_;
  std::optional<msg::RobotState> robot_;
  std::optional<Pending> pending_;
  std::optional<Pick> pick_;

  // The current overview.
  std::uint64_t overview_id_ = 0;
  double detect_ms_ = 0;  // overview capture request to Candidates
  std::int64_t candidates_ns_ = 0;
  // The overview frame's stamp, kept for the whole overview: the failed views of its picks
  // may push it out of frame_stamps_' window before a pick closes.
  std::int64_t overview_frame_ns_ = 0;
  std::map<std::uint64_t, std::int64_t> frame_stamps_;  // of our latest frames, by request
  std::vector<msg::Candidate> candidates_;
  std::size_t next_candidate_ = 0;
  bool touched_ = false;  // a grasp touched the pile since the overview
  // The candidates whose grasps touched the measured surface since a grasp last touched the
  // pile: where they lay (a tilted look's candidate there is the same part) and how many points
  // of the overview's surface lay around them.
  struct Refused {
    msg::Vector3 position;
    std::size_t surface_points = 0;
  };
  std::vector<Refused> refused_untouched_;
  std::vector<msg::Vector3> overview_surface_;  // of the latest overview
  bool picked_since_overview_ = false;
  int failed_overviews_ = 0;
  int fruitless_overviews_ = 0;
  int looks_ = 0;         // tilted overviews since the last placed part
  bool looking_ = false;  // the overview under way is one of them
  Standing unseen_;       // the surface standing on the floor at the last empty overview
  // The picks that failed since a grasp last touched the pile, one per place (the looks at
  // one pile name a part again about where it lay), with the latest reason name (the
  // planner's refusal, "pose_failed", ...): what "none pickable" reports, a part per place.
  struct Failed {
    msg::Vector3 position;
    std::string reason;
  };
  std::vector<Failed> failed_untouched_;
  int picked_ = 0;  // this run
  std::uint64_t run_id_ = 0;
  std::optional<RunEntry> unended_run_;  // from the journal, until startup()
};

}  // namespace binpick::sequencer
