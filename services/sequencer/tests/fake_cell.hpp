// A scripted cell for the sequencer's tests: the peers of the sequencer (robot gateway,
// camera + detector, pose-estimator, grasp-planner) reduced to what they answer, over a bin of
// scripted parts. The strategy test feeds the answers to the Strategy by hand; the node test
// sends them over the real bus.
#pragma once

#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "binpick/msg/types.hpp"

namespace binpick::sequencer::testing {

struct FakePart {
  std::uint32_t id = 0;
  double score = 0.9;
  double height = 0.05;      // m above the base (the overview looks down -z): its candidate's z
  int pose_from_view = 1;    // the first view (1: straight down) whose pose succeeds; 0: none
  msg::Vector3 face_normal;  // its candidate's (zero: not known)
  std::string refusal;       // the planner's reason when it refuses the part ("" plans)
  bool slips = false;        // the gripper closes on nothing
  std::vector<int> hidden_in_overviews;  // overviews (1: the first) that do not see it
  // Overviews whose surface (with the right image) shows it, 50 points at its height.
  std::vector<int> measured_in_overviews;
  // Never a candidate; an overview with the right image shows it in its surface (50 points
  // at its height).
  bool undetected = false;
};

struct Replies {
  std::vector<msg::RobotCommandResult> results;
  std::vector<msg::RobotState> states;
  std::vector<msg::Candidates> candidates;
  std::vector<msg::PoseEstimate> poses;
  std::vector<msg::GraspPlan> plans;
};

class FakeCell {
 public:
  explicit FakeCell(std::initializer_list<FakePart> parts) : parts_(parts) {
    state_.cell_id = "cell-1";
    state_.instance = "robot-gateway-1";
    state_.connected = true;
    state_.flange_pose.orientation = {1, 0, 0, 0};
  }

  // Peers that answer nothing.
  bool gateway_dead = false;
  double max_flange_x = 1e9;  // the gateway refuses a move beyond (its workspace)
  bool detector_dead = false;
  bool pose_estimator_dead = false;
  // The controller reports a collision on the first command of this phase ("approach", ...).
  std::string collide_on;

  Replies answer(const msg::RobotCommand& c) {
    Replies r;
    commands.push_back(c);
    if (gateway_dead) return r;
    const auto id = c.header.request_id;
    msg::RobotCommandResult result;
    result.header.cell_id = "cell-1";
    result.header.request_id = id;
    if (state_.fault) {
      result.status = msg::Status::failed;
      result.reason = "FAULT_LATCHED: " + state_.fault_reason;
      r.results.push_back(result);
      return r;
    }
    const bool out_of_reach = std::any_of(
        c.waypoints.begin(), c.waypoints.end(),
        [&](const msg::Waypoint& w) { return w.flange_pose.position.x > max_flange_x; });
    if (out_of_reach) {
      result.status = msg::Status::rejected;
      result.reason = "flange position outside the workspace";
    } else if (!collide_on.empty() && phase_of(c) == collide_on) {
      state_.fault = true;
      state_.fault_reason = "COLLISION: jaw touches the bin wall";
      result.status = msg::Status::failed;
      result.reason = "MOVE_LINEAR 7: " + state_.fault_reason;
      collide_on.clear();
    } else {
      for (const auto& w : c.waypoints) {
        state_.flange_pose = w.flange_pose;
        if (w.gripper == msg::GripperAction::close) {
          const auto* part = find(target_);
          state_.holding_part = part && !part->slips;
          holding_ = state_.holding_part ? target_ : 0;
        }
        if (w.gripper == msg::GripperAction::open && state_.holding_part) {
          state_.holding_part = false;
          placed.push_back(holding_);
          std::erase_if(parts_, [&](const FakePart& p) { return p.id == holding_; });
        }
      }
    }
    state_.last_command_id = id;
    r.results.push_back(result);
    r.states.push_back(state());
    return r;
  }

  Replies answer(const msg::CaptureRequest& c) {
    Replies r;
    captures.push_back(c);
    const auto id = c.header.request_id;
    if (c.purpose == msg::CapturePurpose::overview) {
      if (detector_dead) return r;
      msg::Candidates out;
      out.header.cell_id = "cell-1";
      out.header.request_id = id;
      // Worst first: the sequencer ranks them itself.
      ++overviews_;
      for (auto it = parts_.rbegin(); it != parts_.rend(); ++it) {
        const bool measured =
            it->undetected || std::count(it->measured_in_overviews.begin(),
                                         it->measured_in_overviews.end(), overviews_);
        for (int i = 0; measured && c.with_right && i < 50; ++i) {
          out.surface.push_back(
              {0.1 * it->id - 0.0225 + 0.005 * (i % 10), 0.005 * (i / 10), it->height});
        }
        if (it->undetected) continue;
        if (std::count(it->hidden_in_overviews.begin(), it->hidden_in_overviews.end(),
                       overviews_)) {
          continue;
        }
        msg::Candidate k;
        k.id = it->id;
        k.part = "wheel_hub";
        k.score = it->score;
        k.position = {0.1 * it->id, 0.05, it->height};
        k.face_normal = it->face_normal;
        out.items.push_back(k);
      }
      r.candidates.push_back(out);
      return r;
    }
    if (pose_estimator_dead) return r;
    target_ = c.hint.candidate_id;
    const auto view = ++views_[target_];
    const auto* part = find(target_);
    msg::PoseEstimate pose;
    pose.header.cell_id = "cell-1";
    pose.header.request_id = id;
    pose.part = "wheel_hub";
    pose.candidate_id = target_;
    const bool ok = part && part->pose_from_view > 0 && view >= part->pose_from_view;
    if (!ok) {
      pose.status = msg::Status::failed;
      pose.reason = "3 features needed, 1 found";
      r.poses.push_back(pose);
      return r;
    }
    pose.pose.position = {0.1 * target_, 0.05, 0.04};
    r.poses.push_back(pose);
    msg::GraspPlan plan;
    plan.header.cell_id = "cell-1";
    plan.header.request_id = id;
    if (!part->refusal.empty()) {
      plan.status = msg::Status::failed;
      plan.reason = part->refusal;
    } else {
      plan.grasp_id = 2;
      plan.reason = "hub_outside rotation 2/5";
      const double x = 0.1 * target_;
      auto wp = [&](msg::WaypointKind k, double z, msg::GripperAction g) {
        msg::Waypoint w;
        w.kind = k;
        w.flange_pose.position = {x, 0.05, z};
        w.flange_pose.orientation = {1, 0, 0, 0};
        w.gripper = g;
        w.gripper_opening = g == msg::GripperAction::open ? 0.06 : 0;
        return w;
      };
      plan.waypoints = {wp(msg::WaypointKind::pre_grasp, 0.3, msg::GripperAction::open),
                        wp(msg::WaypointKind::grasp, 0.2, msg::GripperAction::close),
                        wp(msg::WaypointKind::lift, 0.5, msg::GripperAction::none),
                        wp(msg::WaypointKind::via, 0.6, msg::GripperAction::none),
                        wp(msg::WaypointKind::place, 0.4, msg::GripperAction::open)};
      plan.waypoints.back().flange_pose.position = {-0.5, 0.5, 0.4};
    }
    r.plans.push_back(plan);
    return r;
  }

  void clear_fault() {
    state_.fault = false;
    state_.fault_reason.clear();
  }
  msg::RobotState state() const { return state_; }
  const std::vector<FakePart>& parts() const { return parts_; }

  std::vector<msg::RobotCommand> commands;  // every one received, resends included
  std::vector<msg::CaptureRequest> captures;
  std::vector<std::uint32_t> placed;  // part ids, in order

 private:
  static std::string phase_of(const msg::RobotCommand& c) {
    for (const auto& w : c.waypoints) {
      if (w.kind == msg::WaypointKind::pre_grasp) return "approach";
      if (w.kind == msg::WaypointKind::grasp) return "grasp";
      if (w.kind == msg::WaypointKind::lift) return "lift";
      if (w.kind == msg::WaypointKind::place) return "place";
    }
    return "view";
  }
  const FakePart* find(std::uint32_t id) const {
    const auto it =
        std::find_if(parts_.begin(), parts_.end(), [&](const FakePart& p) { return p.id == id; });
    return it == parts_.end() ? nullptr : &*it;
  }

  std::vector<FakePart> parts_;
  msg::RobotState state_;
  std::uint32_t target_ = 0;
  std::uint32_t holding_ = 0;
  std::map<std::uint32_t, int> views_;  // fine captures per part
  int overviews_ = 0;                   // overview captures so far
};

}  // namespace binpick::sequencer::testing
