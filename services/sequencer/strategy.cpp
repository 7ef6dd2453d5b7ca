#include "strategy.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <sstream>

#include "binpick/geometry/pose.hpp"

namespace binpick::sequencer {
namespace {

// Waiting this long before a resend after the gateway said it could not run the command now
// (busy, or its controller link was down): the next try has a chance.
constexpr double kRetryDelay = 0.5;
// From a restarted peer's "ready" to the courtesy resend [s]: time for its readers to match.
constexpr double kPeerSettleTime = 0.3;
constexpr int kCourtesyResends = 3;  // at 0.3, 0.9 and 2.1 s
// Candidates of two looks this near (m, across the base's x-y) are one part.
constexpr double kSamePart = 0.03;
// Failed picks this near (m, across the base's x-y) are one part left in the report: a leaning
// part's candidate moves more than kSamePart between looks, two parts' centres lie further
// apart (a hub's radius is 0.1 m).
constexpr double kSamePlace = 0.05;
// A look that measured less than this share of the surface points around a refused part (within
// kAround) sees too little of its neighbours to try it again.
constexpr double kSurfaceKept = 0.8;
constexpr double kAround = 0.15;  // [m] across the base's x-y: a hub's radius and a gripper's

std::size_t points_around(const std::vector<msg::Vector3>& surface, const msg::Vector3& at) {
  return static_cast<std::size_t>(std::count_if(surface.begin(), surface.end(), [&](const auto& p) {
    return std::hypot(p.x - at.x, p.y - at.y) < kAround;
  }));
}
// How high `p` stands above the bin floor, if more than `min_height` and `wall_margin` inside
// the walls.
std::optional<double> standing_height(const msg::Vector3& p, const sim::Bin& bin, double min_height,
                                      double wall_margin) {
  const Eigen::Vector3d q = bin.pose.inverse() * Eigen::Vector3d(p.x, p.y, p.z);
  if (!q.allFinite() || std::abs(q.x()) > bin.inner_size_x / 2 - wall_margin ||
      std::abs(q.y()) > bin.inner_size_y / 2 - wall_margin || q.z() <= min_height) {
    return std::nullopt;
  }
  return q.z();
}

std::string fixed(double value, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << value;
  return s.str();
}

msg::CandidateHint hint_of(const msg::Candidate& c) {
  return {.candidate_id = c.id,
          .part = c.part,
          .model_id = c.model_id,
          .image_px = c.image_px,
          .angle = c.angle,
          .position = c.position};
}

bool link_problem(const std::string& reason) { return reason.rfind("controller link", 0) == 0; }

}  // namespace

const char* to_string(Mode mode) {
  switch (mode) {
    case Mode::waiting:
      return "waiting";
    case Mode::running:
      return "running";
    case Mode::paused:
      return "paused";
    case Mode::stopping:
      return "stopping";
    case Mode::finished:
      return "finished";
    case Mode::fault:
      return "fault";
  }
  return "?";
}

Eigen::Isometry3d flange_for_camera(const Geometry& geometry, const Eigen::Isometry3d& camera) {
  return camera * geometry.camera_in_flange.inverse();
}

namespace {

// `view` turned by `tilt` about its own X or Y axis through the point `distance` ahead.
Eigen::Isometry3d turned(const Eigen::Isometry3d& view, double distance, const Tilt* tilt) {
  if (!tilt) return view;
  const Eigen::Vector3d axis =
      tilt->axis == 'x' ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Translation3d ahead(0, 0, distance);
  return view * ahead * Eigen::AngleAxisd(tilt->angle, axis) * ahead.inverse();
}

}  // namespace

double fine_distance_of(const Geometry& geometry, const std::string& part) {
  const auto it = geometry.part_fine_distance.find(part);
  return it == geometry.part_fine_distance.end() ? geometry.fine_distance : it->second;
}

namespace {

// The rig's centre with the camera axes `axes` looks along their z: it sits `distance` back
// from the target along that axis.
Eigen::Isometry3d rig_centre_view(const Eigen::Matrix3d& axes, const Eigen::Vector3d& target,
                                  double distance) {
  Eigen::Isometry3d centre = Eigen::Isometry3d::Identity();
  centre.linear() = axes;
  centre.translation() = target - axes.col(2) * distance;
  return centre;
}

}  // namespace

Eigen::Isometry3d fine_camera(const Geometry& geometry, const Eigen::Vector3d& target,
                              double distance, const Tilt* tilt) {
  const auto centre = rig_centre_view(geometry.overview_camera.linear(), target, distance);
  return turned(centre, distance, tilt) * Eigen::Translation3d(-geometry.rig_centre_in_camera);
}

bool sees_over_the_walls(const sim::Bin& bin, const Eigen::Vector3d& target,
                         const Eigen::Vector3d& eye, double clearance) {
  const Eigen::Isometry3d to_bin = bin.pose.inverse();
  const Eigen::Vector3d a = to_bin * target, d = to_bin * eye - a;
  // Where the line of sight leaves the bin's inside (x, y), as a fraction of the way.
  double leaves = 1;
  const double half[2] = {bin.inner_size_x / 2, bin.inner_size_y / 2};
  // A target off the inside (a part on a wall's top, a rough position a little off) has no
  // wall in front of it to look over.
  if (std::abs(a.x()) > half[0] || std::abs(a.y()) > half[1]) return true;
  for (int i = 0; i < 2; ++i) {
    if (std::abs(d[i]) > 1e-12) {
      leaves = std::min(leaves, ((d[i] > 0 ? half[i] : -half[i]) - a[i]) / d[i]);
    }
  }
  return leaves >= 1 || a.z() + std::max(0.0, leaves) * d.z() >= bin.wall_height + clearance;
}

namespace {

// A turned view whose line of sight meets a wall, or whose flange the robot cannot reach, is
// turned back towards straight down in these steps.
constexpr double kTurnBackStep = 5 * std::numbers::pi / 180;
constexpr double kWallClearance = 0.05;  // [m]: the part's far side is seen over the wall too

bool within_reach(const Geometry& geometry, const Eigen::Vector3d& target,
                  const Eigen::Isometry3d& camera) {
  const Eigen::Vector3d eye = camera * geometry.rig_centre_in_camera;
  const Eigen::Vector3d flange = flange_for_camera(geometry, camera).translation();
  return sees_over_the_walls(geometry.bin, target, eye, kWallClearance) &&
         (flange.array() >= geometry.workspace_min.array()).all() &&
         (flange.array() <= geometry.workspace_max.array()).all();
}

// camera_at(angle) for the largest of `angle`, angle - kTurnBackStep, ... above 0 that is
// within reach; none when only the straight view would be.
template <class CameraAt>
std::optional<Eigen::Isometry3d> turned_into_reach(const Geometry& geometry,
                                                   const Eigen::Vector3d& target, double angle,
                                                   const CameraAt& camera_at) {
  for (; angle > 1e-9; angle -= kTurnBackStep) {
    const Eigen::Isometry3d camera = camera_at(angle);
    if (within_reach(geometry, target, camera)) return camera;
  }
  return std::nullopt;
}

}  // namespace

Eigen::Isometry3d face_camera(const Geometry& geometry, const Eigen::Vector3d& target,
                              double distance, const Eigen::Vector3d& face_normal,
                              double max_tilt) {
  const Eigen::Matrix3d down = geometry.overview_camera.linear();
  const Eigen::Vector3d axis = down.col(2);
  const Eigen::Vector3d towards = -face_normal.normalized();
  const Eigen::Vector3d turn = axis.cross(towards);
  // Straight along the axis (or a normal pointing away from the camera): the straight view.
  if (turn.norm() < 1e-9 || axis.dot(towards) <= 0) {
    return fine_camera(geometry, target, distance, nullptr);
  }
  // A face leaning towards a near wall, or away from the robot, is seen less obliquely.
  const auto along = [&](double angle) {
    const Eigen::Matrix3d axes = Eigen::AngleAxisd(angle, turn.normalized()) * down;
    return rig_centre_view(axes, target, distance) *
           Eigen::Translation3d(-geometry.rig_centre_in_camera);
  };
  return turned_into_reach(geometry, target,
                           std::min(std::atan2(turn.norm(), axis.dot(towards)), max_tilt), along)
      .value_or(fine_camera(geometry, target, distance, nullptr));
}

std::optional<Eigen::Isometry3d> tilted_camera(const Geometry& geometry,
                                               const Eigen::Vector3d& target, double distance,
                                               const Tilt& tilt) {
  const double sign = tilt.angle < 0 ? -1 : 1;
  return turned_into_reach(geometry, target, std::abs(tilt.angle), [&](double angle) {
    const Tilt less{tilt.axis, sign * angle};
    return fine_camera(geometry, target, distance, &less);
  });
}

Eigen::Isometry3d overview_view(const Geometry& geometry, const Tilt* tilt) {
  return turned(geometry.overview_camera, geometry.overview_distance, tilt);
}

const char* waypoint_kind_name(msg::WaypointKind kind) {
  switch (kind) {
    case msg::WaypointKind::pre_grasp:
      return "pre_grasp";
    case msg::WaypointKind::grasp:
      return "grasp";
    case msg::WaypointKind::lift:
      return "lift";
    case msg::WaypointKind::place:
      return "place";
    case msg::WaypointKind::via:
      return "via";
  }
  return "?";
}

std::vector<Segment> segments_of(const std::vector<msg::Waypoint>& waypoints) {
  std::vector<Segment> out;
  std::vector<msg::Waypoint> vias;
  // The motion towards the pre-grasp is the approach; vias belong to the segment after them.
  auto phase_of = [](msg::WaypointKind k) -> const char* {
    if (k == msg::WaypointKind::via) return nullptr;
    return k == msg::WaypointKind::pre_grasp ? "approach" : waypoint_kind_name(k);
  };
  for (const auto& w : waypoints) {
    const char* phase = phase_of(w.kind);
    if (!phase) {
      vias.push_back(w);
      continue;
    }
    if (out.empty() || out.back().phase != phase) out.push_back({phase, {}});
    auto& s = out.back().waypoints;
    s.insert(s.end(), vias.begin(), vias.end());
    vias.clear();
    s.push_back(w);
  }
  if (!out.empty()) {
    auto& s = out.back().waypoints;
    s.insert(s.end(), vias.begin(), vias.end());
  }
  return out;
}

std::string reason_name(const std::string& reason) {
  const auto end = reason.find_first_of(": ");
  return reason.substr(0, end);
}

Strategy::Strategy(Settings settings, Geometry geometry, const JournalContents& journal,
                   std::uint64_t request_floor)
    : settings_(std::move(settings)),
      geometry_(std::move(geometry)),
      last_pick_id_(journal.last_pick_id),
      last_request_id_(std::max(journal.last_request_id, request_floor)),
      open_(journal.open),
      run_id_(journal.run ? journal.run->run_id : 0) {
  if (journal.run && journal.run->mode != "ended") unended_run_ = journal.run;
}

Output Strategy::startup(Now now) {
  Output out;
  if (!unended_run_) {
    if (settings_.autostart) start_run(out, now);
    return out;
  }
  const RunEntry run = *unended_run_;
  unended_run_.reset();
  start_run(out, now, run);
  return out;
}

std::string Strategy::status() const { return std::string(to_string(mode_)) + ": " + activity_; }

double Strategy::deadline_of(Phase phase) const {
  switch (phase) {
    case Phase::overview:
      return settings_.overview_deadline;
    case Phase::fine_pose:
      return settings_.pose_deadline;
    case Phase::fine_plan:
      return settings_.grasp_deadline;
    case Phase::await_robot:
    case Phase::check_hold:
      return settings_.state_deadline;
    default:
      return settings_.move_deadline;
  }
}

void Strategy::event(Output& out, std::string name, std::string detail, std::uint64_t request) {
  out.events.push_back(
      {std::move(name), std::move(detail), pick_ ? pick_->entry.pick_id : 0, request});
}

void Strategy::journal(Output& out, const std::string& state, std::uint64_t request_id) {
  auto& e = pick_->entry;
  e.state = state;
  e.request_id = request_id;
  out.journal.push_back(e);
}

bool Strategy::finishing_a_pick() const {
  // From the grasp on the robot is in the bin: a stop lets it lift, place or back out first.
  return pick_ && pick_->in_bin;
}

void Strategy::issue(Output& out, Pending pending, Now now) {
  if (mode_ == Mode::stopping && !finishing_a_pick()) {
    if (pick_) close_pick(out, msg::Status::failed, "stopped: by the operator", now);
    end_run(out, now, "stopped", "stopped by the operator");
    return;
  }
  pending_ = std::move(pending);
  if (mode_ == Mode::paused) {
    held_activity_ = activity_;
    set_status("holding before the next step (" + activity_ + ")");
    return;
  }
  send(out, *pending_, now);
}

void Strategy::send(Output& out, Pending& p, Now now, bool a_try) {
  if (!p.sent) p.first_sent = now.t;
  p.sent = true;
  p.resend_at.reset();
  if (a_try) ++p.sends;
  // A wait for the robot's state sends nothing to resend: it gets all tries' time at once.
  const bool request = p.command || p.capture;
  p.deadline = now.t + deadline_of(p.phase) * (request ? 1 : settings_.tries);
  if (pick_ && p.phase == Phase::segment && pick_->entry.state == "grasp") pick_->in_bin = true;
  if (p.command) out.commands.push_back(*p.command);
  if (p.capture) out.captures.push_back(*p.capture);
}

Output Strategy::control(msg::CellCommand command, std::uint64_t request_id, Now now) {
  Output out;
  std::string answer;
  switch (command) {
    case msg::CellCommand::start:
      if (mode_ == Mode::waiting || mode_ == Mode::finished) {
        start_run(out, now);
        answer = "started";
      } else if (mode_ == Mode::fault) {
        answer = "refused: a fault stopped the cell (" + end_reason_ + "); ack it first";
      } else {
        answer = std::string("ignored: already ") + to_string(mode_);
      }
      break;
    case msg::CellCommand::pause:
      if (mode_ == Mode::running) {
        set_mode(out, Mode::paused);
        answer = "paused";
        event(out, "paused", "the current motion finishes, then the cell holds");
      } else {
        answer = std::string("ignored: ") + to_string(mode_);
      }
      break;
    case msg::CellCommand::resume:
      if (mode_ == Mode::paused) {
        set_mode(out, Mode::running);
        answer = "resumed";
        event(out, "resumed", "");
        if (pending_ && !pending_->sent) {
          set_status(held_activity_);
          send(out, *pending_, now);
        }
      } else {
        answer = std::string("ignored: ") + to_string(mode_);
      }
      break;
    case msg::CellCommand::stop:
      if (mode_ == Mode::running || mode_ == Mode::paused) {
        set_mode(out, Mode::stopping);
        answer = "stopping";
        event(out, "stopping", "the current motion finishes; a part held is placed first");
        if (finishing_a_pick()) {
          // The robot is in the bin: the pick goes on to its place (or backs out).
          if (pending_ && !pending_->sent) {
            set_status(held_activity_);
            send(out, *pending_, now);
          }
        } else if (!(pending_ && pending_->sent && pending_->command)) {
          // Nothing moves (a vision request, or a step held by the pause): end at once. A
          // motion in flight ends first; the next step then ends the run (issue()).
          pending_.reset();
          if (pick_) close_pick(out, msg::Status::failed, "stopped: by the operator", now);
          end_run(out, now, "stopped", "stopped by the operator");
        }
      } else {
        answer = std::string("ignored: ") + to_string(mode_);
      }
      break;
    case msg::CellCommand::ack:
      if (mode_ != Mode::fault) {
        answer = "ignored: no fault to acknowledge";
      } else if (robot_ && robot_->connected && robot_->fault) {
        answer = "refused: the robot still reports " + robot_->fault_reason;
      } else {
        set_mode(out, Mode::waiting);
        answer = "acknowledged";
        set_status("fault acknowledged (" + end_reason_ + "); waiting for start");
        event(out, "acknowledged", end_reason_);
      }
      break;
  }
  out.events.push_back({"control", answer, 0, request_id});
  return out;
}

void Strategy::set_mode(Output& out, Mode mode) {
  mode_ = mode;
  const bool going_on = mode == Mode::running || mode == Mode::paused || mode == Mode::stopping;
  out.run = RunEntry{run_id_, going_on ? to_string(mode) : "ended", picked_};
}

void Strategy::start_run(Output& out, Now now, const std::optional<RunEntry>& unended) {
  end_reason_.clear();
  failed_overviews_ = 0;
  fruitless_overviews_ = 0;
  if (unended) {
    picked_ = unended->picked;
    set_mode(out, unended->mode == "paused"     ? Mode::paused
                  : unended->mode == "stopping" ? Mode::stopping
                                                : Mode::running);
    event(out, "run_resumed",
          "run " + std::to_string(run_id_) + " after a restart, " + std::to_string(picked_) +
              " picked so far, " + unended->mode);
  } else {
    ++run_id_;
    picked_ = 0;
    set_mode(out, Mode::running);
    event(out, "run_started", "");
  }
  // The robot's state first: a part in the gripper, or a pick the journal left open, decide
  // what comes before the next overview.
  set_status("waiting for the robot's state");
  issue(out, {.phase = Phase::await_robot}, now);
  if (pending_ && pending_->phase == Phase::await_robot && robot_ && robot_->connected &&
      mode_ == Mode::running) {
    robot_known(out, now);
  }
}

void Strategy::robot_known(Output& out, Now now) {
  pending_.reset();
  if (robot_->fault) {
    enter_fault(out, "the robot reports " + robot_->fault_reason, now);
    return;
  }
  if (open_) {
    const auto open = *open_;
    open_.reset();
    recover(out, open, now);
    return;
  }
  if (robot_->holding_part) {
    enter_fault(out, "the robot holds a part that no open pick explains: remove it, then ack", now);
    return;
  }
  begin_overview(out, now);
}

void Strategy::recover(Output& out, const PickEntry& open, Now now) {
  pick_ = Pick{.entry = open};
  pick_->candidate.part = open.record.part;
  // The pile may have changed while the sequencer was away: candidates come from a new look.
  touched_ = true;
  refused_untouched_.clear();
  failed_untouched_.clear();
  const auto& s = open.state;
  event(out, "recover", "pick " + std::to_string(open.pick_id) + " was at " + s);
  const bool in_motion =
      (s == "approach" || s == "grasp" || s == "lift" || s == "place" || s == "retreat") &&
      open.segment < open.segments.size();
  const bool held = s == "lift" || s == "place";
  // A lift keeps the part in the gripper (a place may have let it go, at its end).
  if (in_motion && s == "lift" && !robot_->holding_part) {
    // Lost while the sequencer was away (dropped, or taken out by someone): not placed.
    close_pick(out, msg::Status::failed,
               "dropped: after the restart at lift the robot no longer holds the part", now);
    begin_overview(out, now);
    return;
  }
  if (in_motion) {
    // Resent with its own request id: the gateway answers a command it already ran with its
    // first result (DESIGN §6), so the robot never moves twice, never grasps twice.
    pick_->held = held;
    pick_->missed = s == "retreat";
    pick_->in_bin = s != "approach";
    msg::RobotCommand c;
    c.header.request_id = open.request_id;
    c.kind = msg::RobotCommandKind::move;
    c.waypoints = open.segments[open.segment].waypoints;
    set_status("pick " + std::to_string(open.pick_id) + ": resending its " + s);
    issue(out, {.phase = Phase::segment, .id = open.request_id, .command = c}, now);
    return;
  }
  if (s == "grasped") {
    // The gripper closed in the bin: go on with the part, or back out along the lift.
    pick_->in_bin = true;
    hold_checked(out, robot_->holding_part, now);
    return;
  }
  if (robot_->holding_part) {
    enter_fault(out,
                "the robot holds a part, but pick " + std::to_string(open.pick_id) + " was at " +
                    s + ": remove it, then ack",
                now);
    return;
  }
  // Nothing moved the part yet: the same pick goes on with the first candidate of a new look.
  resumed_ = open;
  pick_.reset();
  begin_overview(out, now);
}

void Strategy::resume_motion(Output& out, Now now) {
  const auto phase = pending_->phase;
  pending_.reset();
  event(out, "resume", "the rest of a motion stopped on its path");
  if (phase == Phase::segment && pick_) {
    send_segment(out, pick_->entry.segment, pick_->entry.state, now);
  } else if (phase == Phase::to_fine && pick_) {
    fine_view(out, now);
  } else {
    begin_overview(out, now);
  }
}

void Strategy::begin_overview(Output& out, Now now, const Tilt* tilt) {
  looking_ = tilt != nullptr;
  pick_.reset();
  candidates_.clear();
  next_candidate_ = 0;
  touched_ = false;
  picked_since_overview_ = false;
  msg::RobotCommand c;
  c.header.request_id = next_request_id();
  c.kind = msg::RobotCommandKind::move;
  msg::Waypoint w;
  w.flange_pose = geometry::to_msg(flange_for_camera(geometry_, overview_view(geometry_, tilt)));
  w.speed = settings_.travel_speed;
  c.waypoints.push_back(w);
  set_status(tilt ? "overview: moving to a tilted overview pose"
                  : "overview: moving to the overview pose");
  event(out, "overview", tilt ? "tilted: another look before the run ends" : "",
        c.header.request_id);
  issue(out, {.phase = Phase::to_overview, .id = c.header.request_id, .command = c}, now);
}

void Strategy::overview_failed(Output& out, const std::string& why, Now now) {
  ++failed_overviews_;
  event(out, "overview_failed", why, overview_id_);
  if (failed_overviews_ >= settings_.max_failed_overviews) {
    end_run(out, now, "error",
            "overview failed " + std::to_string(failed_overviews_) + " times in a row: " + why);
    return;
  }
  begin_overview(out, now);
}

Output Strategy::robot_state(const msg::RobotState& state, Now now) {
  Output out;
  robot_ = state;
  const bool active = mode_ == Mode::running || mode_ == Mode::paused || mode_ == Mode::stopping;
  if (active && state.connected && state.fault) {
    enter_fault(out, state.fault_reason, now);
    return out;
  }
  if (!pending_ || !pending_->sent) return out;
  if (pending_->phase == Phase::await_robot && state.connected) {
    robot_known(out, now);
  } else if (pending_->phase == Phase::check_hold && state.connected && !state.moving &&
             state.last_command_id == pending_->id) {
    // last_command_id: this state was taken after the grasp's result, so it knows the gripper.
    pending_.reset();
    hold_checked(out, state.holding_part, now);
  }
  return out;
}

void Strategy::enter_fault(Output& out, const std::string& reason, Now now) {
  pending_.reset();
  set_mode(out, Mode::fault);
  end_reason_ = reason;
  // The operator clears the cell; the pick is over. Nothing moves until ack and start. A
  // collision is the failure most worth its frames.
  if (pick_) {
    save_failure(out, "fault: " + reason);
    close_pick(out, msg::Status::failed, "fault: " + reason, now);
  }
  set_status(reason + " (nothing moves until ack)");
  event(out, "fault", reason);
}

Output Strategy::command_result(const msg::RobotCommandResult& result, Now now) {
  Output out;
  if (!pending_ || !pending_->sent || !pending_->command ||
      result.header.request_id != pending_->id) {
    return out;  // a late reply to a request already answered or given up
  }
  auto& p = *pending_;
  if (result.status == msg::Status::busy ||
      (result.status == msg::Status::failed && link_problem(result.reason))) {
    // It did not run (or the gateway cannot say): the same id again, which the gateway's
    // journal turns into "what became of it" rather than a second motion.
    if (p.sends >= settings_.tries) {
      event(out, "robot_failed", result.reason, p.id);
      if (pick_) open_ = pick_->entry;  // continued by the next run, after the robot's state
      pick_.reset();
      pending_.reset();
      end_run(out, now, "error", "robot gateway: " + result.reason);
      return out;
    }
    // A busy gateway soon has room; a lost link takes its reconnect: the gateway says ready
    // when it is back (peer_ready sends again then), else the deadline does.
    p.deadline = now.t + (result.status == msg::Status::busy ? kRetryDelay : deadline_of(p.phase));
    event(out, "retry", result.reason, p.id);
    return out;
  }
  if (result.status == msg::Status::failed &&
      result.reason.rfind(msg::kInterruptedMotion, 0) == 0) {
    // Stopped on its path (we were silent, or the link dropped): the rest of the same path,
    // as a new request.
    resume_motion(out, now);
    return out;
  }
  if (result.status == msg::Status::failed) {
    enter_fault(out, result.reason, now);
    return out;
  }
  const auto phase = p.phase;
  if (result.status == msg::Status::rejected) {
    pending_.reset();
    const auto why = "robot_refused: " + result.reason;
    if (phase == Phase::to_overview && looking_) {
      // A tilted look out of the robot's workspace: the next one, or the end.
      event(out, "overview", "tilted look skipped: " + why, result.header.request_id);
      if (!look_again(out, now)) end_unseen(out, now, unseen_);
    } else if (phase == Phase::to_overview) {
      end_run(out, now, "error", "the robot refused the overview pose: " + result.reason);
    } else if (phase == Phase::to_fine) {
      view_failed(out, why, now);
    } else if (phase == Phase::segment && pick_ && pick_->entry.state == "approach") {
      save_failure(out, why);
      close_pick(out, msg::Status::rejected, why, now);
      next_candidate(out, now);
    } else {
      enter_fault(out, "the robot refused a move of the pick in the bin: " + result.reason, now);
    }
    return out;
  }
  pending_.reset();
  switch (phase) {
    case Phase::to_overview: {
      msg::CaptureRequest r;
      r.header.request_id = overview_id_ = next_request_id();
      overview_frame_ns_ = 0;
      r.purpose = msg::CapturePurpose::overview;
      r.with_right = settings_.overview_surface;
      set_status("overview: capturing");
      event(out, "capture", "overview", r.header.request_id);
      issue(out, {.phase = Phase::overview, .id = r.header.request_id, .capture = r}, now);
      break;
    }
    case Phase::to_fine: {
      msg::CaptureRequest r;
      r.header.request_id = pick_->capture_id = next_request_id();
      r.purpose = msg::CapturePurpose::fine;
      r.hint = hint_of(pick_->candidate);
      pick_->pose.reset();
      pick_->early_plan.reset();
      set_status("pick " + std::to_string(pick_->entry.pick_id) + ": capturing view " +
                 std::to_string(pick_->entry.attempt));
      event(out, "capture", "fine, view " + std::to_string(pick_->entry.attempt),
            r.header.request_id);
      issue(out, {.phase = Phase::fine_pose, .id = r.header.request_id, .capture = r}, now);
      break;
    }
    case Phase::segment:
      segment_done(out, now);
      break;
    default:
      break;
  }
  return out;
}

Output Strategy::frame_seen(std::uint64_t request_id, msg::Status status, std::int64_t stamp_ns,
                            Now) {
  Output out;
  // Kept whenever it comes: the frame may arrive after the result it led to.
  frame_stamps_[request_id] = stamp_ns;
  while (frame_stamps_.size() > 16) frame_stamps_.erase(frame_stamps_.begin());
  if (request_id == overview_id_) overview_frame_ns_ = stamp_ns;
  if (!pending_ || pending_->id != request_id || status != msg::Status::ok) return out;
  if (pending_->phase == Phase::overview) event(out, "detect", "", request_id);
  if (pending_->phase == Phase::fine_pose) event(out, "pose", "", request_id);
  return out;
}

double Strategy::frame_compute_ms(std::uint64_t frame_id, std::int64_t result_ns,
                                  double fallback_ms) const {
  const auto it = frame_stamps_.find(frame_id);
  return compute_ms(it == frame_stamps_.end() ? 0 : it->second, result_ns, fallback_ms);
}

double Strategy::compute_ms(std::int64_t input_ns, std::int64_t result_ns, double fallback_ms) {
  // The stamps of two services' samples: their clocks are the host's (or synchronised).
  if (input_ns <= 0 || result_ns < input_ns) return fallback_ms;
  return static_cast<double>(result_ns - input_ns) * 1e-6;
}

Output Strategy::candidates(const msg::Candidates& c, Now now) {
  Output out;
  if (!pending_ || !pending_->sent || pending_->phase != Phase::overview ||
      c.header.request_id != pending_->id) {
    return out;
  }
  detect_ms_ = (now.t - pending_->first_sent) * 1e3;
  candidates_ns_ = c.header.stamp_ns;
  pending_.reset();
  if (c.status != msg::Status::ok) {
    overview_failed(out, "detector: " + c.reason, now);
    return out;
  }
  failed_overviews_ = 0;
  overview_surface_ = c.surface;
  // A part whose grasps touched the surface measured around it is tried again in the same pile
  // only where this look measured as much around it: a tilted look may see less of its
  // neighbours than the straight overview did. (A part refused for a rough neighbour is: the
  // look places the neighbours anew.)
  candidates_.clear();
  for (const auto& k : c.items) {
    const bool refused =
        std::any_of(refused_untouched_.begin(), refused_untouched_.end(), [&](const Refused& r) {
          return std::hypot(k.position.x - r.position.x, k.position.y - r.position.y) < kSamePart &&
                 static_cast<double>(points_around(c.surface, r.position)) <
                     kSurfaceKept * static_cast<double>(r.surface_points);
        });
    if (!refused) candidates_.push_back(k);
  }
  if (candidates_.empty()) {
    event(out, "candidates",
          c.items.empty()
              ? "none"
              : std::to_string(c.items.size()) + " found, each refused before in this pile",
          overview_id_);
    unseen_ = standing_on_floor(c.surface, geometry_.bin);
    if (look_again(out, now)) return out;
    end_unseen(out, now, unseen_);
    return out;
  }
  std::stable_sort(candidates_.begin(), candidates_.end(),
                   [](const auto& a, const auto& b) { return a.score > b.score; });
  if (settings_.priority == Priority::height) {
    // Height: towards the overview camera, which looks down into the bin.
    const Eigen::Vector3d up = -geometry_.overview_camera.linear().col(2);
    const auto height = [&](const msg::Candidate& k) {
      return up.dot(Eigen::Vector3d(k.position.x, k.position.y, k.position.z));
    };
    std::stable_sort(candidates_.begin(), candidates_.end(),
                     [&](const auto& a, const auto& b) { return height(a) > height(b); });
  }
  if (candidates_.size() > static_cast<std::size_t>(settings_.max_candidates)) {
    candidates_.resize(static_cast<std::size_t>(settings_.max_candidates));
  }
  event(out, "candidates",
        std::to_string(c.items.size()) + " found, best score " +
            fixed(candidates_.front().score, 3) + ", detect " + fixed(detect_ms_, 0) + " ms",
        overview_id_);
  next_candidate(out, now);
  return out;
}

Standing standing_on_floor(const std::vector<msg::Vector3>& surface, const sim::Bin& bin,
                           double min_height, double wall_margin) {
  Standing s;
  for (const auto& p : surface) {
    if (const auto h = standing_height(p, bin, min_height, wall_margin)) {
      ++s.points;
      s.max_height = std::max(s.max_height, *h);
    }
  }
  return s;
}

bool Strategy::look_again(Output& out, Now now) {
  const auto& tilts = settings_.overview_tilts;
  if (looks_ >= std::min(settings_.tilted_overviews, static_cast<int>(tilts.size()))) {
    return false;
  }
  begin_overview(out, now, &tilts[static_cast<std::size_t>(looks_++)]);
  return true;
}

void Strategy::end_unseen(Output& out, Now now, const Standing& left) {
  if (!failed_untouched_.empty()) {
    end_run(out, now, "none_pickable", "parts left, none pickable: " + failed_summary());
  } else if (settings_.parts_left_points > 0 && left.points >= settings_.parts_left_points) {
    // The detector names no part, yet something stands on the floor: a part on edge, one
    // steeper than the patterns follow, or no part this cell knows. Not an empty bin.
    end_run(out, now, "none_pickable",
            "parts left, none detected: " + std::to_string(left.points) +
                " points of the overview's surface up to " + fixed(left.max_height * 1e3, 0) +
                " mm above the floor");
  } else {
    end_run(out, now, "bin_empty", "bin empty (" + std::to_string(picked_) + " picked)");
  }
}

void Strategy::next_candidate(Output& out, Now now) {
  pick_.reset();
  if (next_candidate_ >= candidates_.size()) {
    if (!picked_since_overview_) ++fruitless_overviews_;
    // Nothing was touched since the overview: the same look would see the same parts, a
    // tilted one may see others.
    if (!touched_ && settings_.tilted_when_none_pickable) {
      if (look_again(out, now)) return;
    }
    if (!touched_ || fruitless_overviews_ >= settings_.max_fruitless_overviews) {
      end_run(out, now, "none_pickable", "parts left, none pickable: " + failed_summary());
      return;
    }
    begin_overview(out, now);
    return;
  }
  const auto& c = candidates_[next_candidate_++];
  Pick p;
  p.candidate = c;
  p.entry.pick_id = resumed_ ? resumed_->pick_id : ++last_pick_id_;
  p.entry.attempt = 1;
  p.entry.record.pick_id = p.entry.pick_id;
  p.entry.record.part = c.part;
  p.entry.record.started_ns = resumed_ ? resumed_->record.started_ns : now.wall_ns;
  resumed_.reset();
  p.entry.record.candidate_id = c.id;
  p.entry.record.candidate_score = c.score;
  pick_ = std::move(p);
  journal(out, "started", 0);
  event(out, "pick_started",
        "candidate " + std::to_string(c.id) + " (" + c.part + ") score " + fixed(c.score, 3));
  fine_view(out, now);
}

std::size_t Strategy::views_before_tilts(const msg::Candidate& c) const {
  const Eigen::Vector3d n(c.face_normal.x, c.face_normal.y, c.face_normal.z);
  const Eigen::Vector3d up = -geometry_.overview_camera.linear().col(2);
  const bool leans =
      n.norm() > 0.5 && n.normalized().dot(up) < std::cos(settings_.face_view_min_lean);
  return leans ? 2 : 1;
}

namespace {

// "tilted -15.0 deg about x", and the angle asked when tilted_camera turned the view back.
std::string tilt_text(const Tilt& asked, double view_tilt_deg) {
  const double asked_deg = asked.angle * 180 / std::numbers::pi;
  const double taken_deg = asked_deg < 0 ? -view_tilt_deg : view_tilt_deg;
  std::string text = "tilted " + fixed(taken_deg, 1) + " deg about " + asked.axis;
  if (std::abs(taken_deg - asked_deg) > 0.05) {
    text += " (turned back from " + fixed(asked_deg, 1) + ": a wall or the workspace)";
  }
  return text;
}

}  // namespace

bool Strategy::fine_view(Output& out, Now now) {
  auto& p = *pick_;
  const auto attempt = p.entry.attempt;
  // Straight down; then, for a face the overview saw leaning, along its normal (its features
  // then look as taught); then the tilts.
  const std::size_t first_tilt = views_before_tilts(p.candidate) + 1;
  const bool along_face = attempt == 2 && first_tilt == 3;
  const Tilt* tilt = attempt >= first_tilt ? &settings_.tilts[attempt - first_tilt] : nullptr;
  const auto& pos = p.candidate.position;
  const Eigen::Vector3d target(pos.x, pos.y, pos.z);
  const double distance = fine_distance_of(geometry_, p.candidate.part);
  const auto& n = p.candidate.face_normal;
  const Eigen::Vector3d up = -geometry_.overview_camera.linear().col(2);
  const auto camera = along_face
                          ? face_camera(geometry_, target, distance, Eigen::Vector3d(n.x, n.y, n.z),
                                        settings_.face_view_max_tilt)
                      : tilt ? tilted_camera(geometry_, target, distance, *tilt)
                             : fine_camera(geometry_, target, distance, nullptr);
  if (!camera) {
    event(out, "tilt",
          "candidate " + std::to_string(p.candidate.id) + ", view " + std::to_string(attempt) +
              " skipped: every tilt about " + tilt->axis +
              " meets a wall or leaves the robot's workspace");
    return false;
  }
  msg::RobotCommand c;
  c.header.request_id = next_request_id();
  c.kind = msg::RobotCommandKind::move;
  msg::Waypoint w;
  w.flange_pose = geometry::to_msg(flange_for_camera(geometry_, *camera));
  w.speed = settings_.travel_speed;
  c.waypoints.push_back(w);
  p.entry.record.attempts = attempt;
  journal(out, "fine_search", c.header.request_id);
  const double view_tilt_deg = std::acos(std::clamp(-camera->linear().col(2).dot(up), -1.0, 1.0)) *
                               180 / 3.14159265358979323846;
  const std::string view =
      along_face ? "along the face's normal, tilted " + fixed(view_tilt_deg, 1) + " deg"
      : tilt     ? tilt_text(*tilt, view_tilt_deg)
                 : "straight down";
  set_status("pick " + std::to_string(p.entry.pick_id) + ": fine search, view " +
             std::to_string(attempt) + " (" + view + ")");
  event(out, attempt == 1 ? "fine_search" : "tilt",
        "candidate " + std::to_string(p.candidate.id) + ", view " + std::to_string(attempt) + " " +
            view,
        c.header.request_id);
  issue(out, {.phase = Phase::to_fine, .id = c.header.request_id, .command = c}, now);
  return true;
}

void Strategy::view_failed(Output& out, const std::string& why, Now now) {
  auto& p = *pick_;
  save_failure(out, why);
  while (p.entry.attempt < settings_.tilts.size() + views_before_tilts(p.candidate)) {
    ++p.entry.attempt;
    if (fine_view(out, now)) return;
  }
  close_pick(out, msg::Status::failed, why, now);
  next_candidate(out, now);
}

Output Strategy::pose(const msg::PoseEstimate& estimate, Now now) {
  Output out;
  if (!pending_ || !pending_->sent || pending_->phase != Phase::fine_pose ||
      estimate.header.request_id != pending_->id || !pick_) {
    return out;
  }
  auto& p = *pick_;
  p.pose = estimate;
  p.pose_ms = (now.t - pending_->first_sent) * 1e3;
  p.pose_arrived = now.t;
  p.pose_ns = estimate.header.stamp_ns;
  if (estimate.status != msg::Status::ok) {
    pending_.reset();
    view_failed(out, "pose_failed: " + estimate.reason, now);
    return out;
  }
  p.entry.record.pick_pose = estimate.pose;
  p.entry.record.offset = estimate.offset;
  if (!estimate.part.empty()) p.entry.record.part = estimate.part;
  // The capture is not resent for the plan: the same request id stays, with the planner's
  // deadline, and a resend of the capture gets the cached frame, pose and plan again.
  pending_->phase = Phase::fine_plan;
  pending_->sends = 1;
  pending_->first_sent = now.t;
  pending_->deadline = now.t + settings_.grasp_deadline;
  set_status("pick " + std::to_string(p.entry.pick_id) + ": planning the grasp");
  event(out, "plan", "pose " + fixed(p.pose_ms, 0) + " ms", estimate.header.request_id);
  if (p.early_plan) {
    const auto plan = *p.early_plan;
    p.early_plan.reset();
    pending_.reset();
    planned(out, plan, now);
  }
  return out;
}

Output Strategy::plan(const msg::GraspPlan& plan, Now now) {
  Output out;
  if (!pending_ || !pending_->sent || plan.header.request_id != pending_->id || !pick_) return out;
  if (pending_->phase == Phase::fine_pose) {
    pick_->early_plan = plan;
    return out;
  }
  if (pending_->phase != Phase::fine_plan) return out;
  pending_.reset();
  planned(out, plan, now);
  return out;
}

void Strategy::planned(Output& out, const msg::GraspPlan& plan, Now now) {
  auto& p = *pick_;
  p.plan = plan;
  p.grasp_ms = (now.t - p.pose_arrived) * 1e3;
  p.plan_ns = plan.header.stamp_ns;
  if (plan.status == msg::Status::busy) {
    // The planner lacks what it plans with (it restarted): a new look gives it the
    // candidates, and the same pick goes on with them.
    event(out, "replan", plan.reason, plan.header.request_id);
    resumed_ = p.entry;
    pick_.reset();
    begin_overview(out, now);
    return;
  }
  if (plan.status != msg::Status::ok) {
    save_failure(out, plan.reason);
    close_pick(out, msg::Status::rejected, plan.reason, now);
    next_candidate(out, now);
    return;
  }
  auto segments = segments_of(plan.waypoints);
  if (segments.empty() || std::none_of(segments.begin(), segments.end(),
                                       [](const auto& s) { return s.phase == "grasp"; })) {
    const std::string why = "bad_plan: no grasp waypoint in the plan";
    save_failure(out, why);
    close_pick(out, msg::Status::failed, why, now);
    next_candidate(out, now);
    return;
  }
  if (settings_.pick_speed > 0) {
    for (auto& s : segments) {
      for (auto& w : s.waypoints) {
        w.speed = w.speed > 0 ? std::min(w.speed, settings_.pick_speed) : settings_.pick_speed;
      }
    }
  }
  p.entry.segments = std::move(segments);
  p.entry.record.grasp_id = plan.grasp_id;
  // An accepted plan's reason names the taught grasp first ("hub_outside rotation 2/5").
  p.entry.record.grasp = reason_name(plan.reason);
  event(out, "planned",
        "grasp " + std::to_string(plan.grasp_id) + (plan.vertical_approach ? " (vertical)" : "") +
            ", " + std::to_string(p.entry.segments.size()) + " segments; grasp " +
            fixed(p.grasp_ms, 0) + " ms",
        plan.header.request_id);
  send_segment(out, 0, p.entry.segments[0].phase, now);
}

void Strategy::send_segment(Output& out, std::size_t index, const std::string& state, Now now) {
  auto& p = *pick_;
  msg::RobotCommand c;
  c.header.request_id = next_request_id();
  c.kind = msg::RobotCommandKind::move;
  c.waypoints = p.entry.segments[index].waypoints;
  p.entry.segment = index;
  if (state == "grasp") {
    touched_ = true;
    refused_untouched_.clear();
    failed_untouched_.clear();
  }
  journal(out, state, c.header.request_id);
  set_status("pick " + std::to_string(p.entry.pick_id) + ": " + state);
  event(out, state, "", c.header.request_id);
  issue(out, {.phase = Phase::segment, .id = c.header.request_id, .command = c}, now);
}

void Strategy::segment_done(Output& out, Now now) {
  auto& p = *pick_;
  const auto& s = p.entry.state;
  if (s == "retreat") {
    close_pick(out, msg::Status::failed, "missed: the gripper closed on nothing", now);
    next_candidate(out, now);
    return;
  }
  if (s == "grasp") {
    set_status("pick " + std::to_string(p.entry.pick_id) + ": checking the grip");
    issue(out, {.phase = Phase::check_hold, .id = p.entry.request_id}, now);
    // The state that answers may already be here.
    if (pending_ && pending_->phase == Phase::check_hold && robot_ && robot_->connected &&
        !robot_->moving && robot_->last_command_id == pending_->id) {
      pending_.reset();
      hold_checked(out, robot_->holding_part, now);
    }
    return;
  }
  if (p.entry.segment + 1 < p.entry.segments.size()) {
    const auto next = p.entry.segment + 1;
    send_segment(out, next, p.entry.segments[next].phase, now);
    return;
  }
  // The last segment (the place) is done. The compute of the stages from the samples' stamps:
  // every frame has come by now.
  auto& record = p.entry.record;
  record.detect_ms = compute_ms(overview_frame_ns_, candidates_ns_, detect_ms_);
  record.pose_ms = frame_compute_ms(p.capture_id, p.pose_ns, p.pose_ms);
  record.grasp_ms = compute_ms(p.pose_ns, p.plan_ns, p.grasp_ms);
  ++picked_;
  set_mode(out, mode_);  // the count, journaled with the closed pick
  picked_since_overview_ = true;
  looks_ = 0;
  fruitless_overviews_ = 0;
  std::ostringstream report;
  const auto& r = p.entry.record;
  // Stage times from each request to its reply; the record has the compute alone.
  report << "candidate " << p.candidate.id << " score " << fixed(p.candidate.score, 3)
         << "; detect " << fixed(detect_ms_, 0) << " ms, pose " << fixed(p.pose_ms, 0)
         << " ms, grasp " << fixed(p.grasp_ms, 0) << " ms (compute " << fixed(r.detect_ms, 0)
         << " + " << fixed(r.pose_ms, 0) << " + " << fixed(r.grasp_ms, 0) << " ms); grasp "
         << r.grasp_id << (r.grasp.empty() ? "" : " " + r.grasp)
         << (p.plan && p.plan->vertical_approach ? " (vertical approach)" : "") << "; "
         << p.entry.record.attempts << (p.entry.record.attempts == 1 ? " view" : " views");
  event(out, "placed", report.str());
  close_pick(out, msg::Status::ok, "", now);
  if (settings_.max_picks > 0 && picked_ >= settings_.max_picks) {
    end_run(out, now, "max_picks", "max picks reached (" + std::to_string(picked_) + " picked)");
    return;
  }
  if (settings_.rescan == Rescan::after_pick) {
    begin_overview(out, now);
  } else {
    next_candidate(out, now);
  }
}

void Strategy::hold_checked(Output& out, bool holding, Now now) {
  auto& p = *pick_;
  if (holding) {
    p.held = true;
    journal(out, "grasped", p.entry.request_id);
    event(out, "grasped", "");
    const auto next = p.entry.segment + 1;
    if (next < p.entry.segments.size()) {
      send_segment(out, next, p.entry.segments[next].phase, now);
    } else {
      enter_fault(out, "the plan has nothing after the grasp: the part is held in the bin", now);
    }
    return;
  }
  p.missed = true;
  const std::string why = "missed: the gripper closed on nothing";
  save_failure(out, why);
  event(out, "missed", "");
  // Back out along the planned lift (collision-checked) before the next view.
  const auto lift = p.entry.segment + 1;
  if (lift < p.entry.segments.size() && p.entry.segments[lift].phase == "lift") {
    send_segment(out, lift, "retreat", now);
    return;
  }
  close_pick(out, msg::Status::failed, why, now);
  next_candidate(out, now);
}

void Strategy::close_pick(Output& out, msg::Status status, const std::string& reason, Now now) {
  auto& p = *pick_;
  p.entry.record.status = status;
  p.entry.record.reason = reason;
  p.entry.record.finished_ns = now.wall_ns;
  journal(out, "closed", 0);
  out.records.push_back(p.entry.record);
  const auto& at = p.candidate.position;
  if (status != msg::Status::ok) {
    const auto same =
        std::find_if(failed_untouched_.begin(), failed_untouched_.end(), [&](const Failed& f) {
          return std::hypot(at.x - f.position.x, at.y - f.position.y) < kSamePlace;
        });
    if (same == failed_untouched_.end()) {
      failed_untouched_.push_back({at, reason_name(reason)});
    } else {
      same->reason = reason_name(reason);
    }
  }
  if (reason_name(reason) == "collision_surface") {
    refused_untouched_.push_back({at, points_around(overview_surface_, at)});
  }
  event(out, status == msg::Status::ok ? "pick_done" : "pick_failed",
        reason.empty() ? "placed" : reason);
  pick_.reset();
}

void Strategy::save_failure(Output& out, const std::string& reason) {
  if (!settings_.save_failures) return;
  const auto& p = *pick_;
  out.failures.push_back({.pick_id = p.entry.pick_id,
                          .attempt = p.entry.attempt,
                          .overview_request_id = overview_id_,
                          .capture_request_id = p.capture_id,
                          .reason = reason,
                          .candidate = p.candidate,
                          .candidates = candidates_,
                          .pose = p.pose,
                          .plan = p.plan,
                          .overview_surface = overview_surface_});
}

std::string Strategy::failed_summary() const {
  std::map<std::string, int> counts;
  for (const auto& f : failed_untouched_) ++counts[f.reason];
  // The planner's refusals (and other reasons) first, the pose failures apart.
  std::string s;
  for (const auto& [name, count] : counts) {
    if (name != "pose_failed") s += (s.empty() ? "" : ", ") + name + " " + std::to_string(count);
  }
  if (const auto it = counts.find("pose_failed"); it != counts.end()) {
    s += (s.empty() ? "" : "; ") + std::string("pose_failed ") + std::to_string(it->second);
  }
  return s.empty() ? "no candidate tried" : s;
}

void Strategy::end_run(Output& out, Now now, const std::string& kind, const std::string& reason) {
  pending_.reset();
  if (resumed_) {
    // A pick the restart left open, and no candidate came to go on with it.
    pick_ = Pick{.entry = *resumed_};
    resumed_.reset();
    close_pick(out, msg::Status::failed,
               "interrupted: the sequencer restarted before the robot held the part, and no "
               "candidate was left to go on with",
               now);
  }
  set_mode(out, Mode::finished);
  end_reason_ = reason;
  set_status(reason);
  event(out, kind, reason);
}

Output Strategy::peer_ready(const std::string& instance, Now now) {
  Output out;
  if (!pending_ || !pending_->sent || !(pending_->command || pending_->capture)) return out;
  pending_->resend_at = now.t + kPeerSettleTime;
  pending_->courtesy_left = kCourtesyResends;
  pending_->courtesy_gap = 2 * kPeerSettleTime;
  event(out, "resend", instance + " is ready: the pending request again", pending_->id);
  return out;
}

Output Strategy::tick(Now now) {
  Output out;
  if (pending_ && pending_->sent && pending_->resend_at && now.t >= *pending_->resend_at) {
    auto& p = *pending_;
    send(out, p, now, false);
    if (--p.courtesy_left > 0) {
      p.resend_at = now.t + p.courtesy_gap;
      p.courtesy_gap *= 2;
    }
  }
  if (pending_ && pending_->sent && now.t >= pending_->deadline) timed_out(out, now);
  return out;
}

void Strategy::timed_out(Output& out, Now now) {
  auto& p = *pending_;
  if (p.sends < settings_.tries && (p.command || p.capture)) {
    event(out, "resend",
          "try " + std::to_string(p.sends + 1) + " of " + std::to_string(settings_.tries), p.id);
    send(out, p, now);
    return;
  }
  const auto phase = p.phase;
  const auto id = p.id;
  const auto tries = " after " + std::to_string(p.sends) + " tries";
  pending_.reset();
  switch (phase) {
    case Phase::await_robot:
      end_run(out, now, "error", "no RobotState from the robot gateway");
      break;
    case Phase::check_hold:
      enter_fault(out, "no RobotState after the grasp: whether the part is held is unknown", now);
      break;
    case Phase::overview:
      overview_failed(out, "no Candidates for request " + std::to_string(id) + tries, now);
      break;
    case Phase::fine_pose:
      view_failed(out, "pose_failed: no PoseEstimate for request " + std::to_string(id) + tries,
                  now);
      break;
    case Phase::fine_plan: {
      const std::string why = "no_plan: no GraspPlan for request " + std::to_string(id) + tries;
      save_failure(out, why);
      close_pick(out, msg::Status::failed, why, now);
      next_candidate(out, now);
      break;
    }
    default:
      // A robot command without an answer: where the robot is, is unknown. The pick stays
      // open for the next run, which asks the robot's state and resends the same id.
      if (pick_) open_ = pick_->entry;
      pick_.reset();
      end_run(out, now, "error",
              "robot gateway: no result for request " + std::to_string(id) + tries);
      break;
  }
}

}  // namespace binpick::sequencer
