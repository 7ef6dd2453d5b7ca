// The grasp planner's logic (DESIGN §9, paper §5): the taught grasps of a part, moved by its
// estimated pose and tried in every symmetry rotation; the bin-border rule (a steeply tilted
// part near a wall is approached vertically at the same grasp point); pre-grasp, grasp, lift,
// via and place waypoints of the flange; FCL checks of the gripper, forearm and jaw proxies
// (common/collision, the ones binpick-sim's monitor checks, grown by a clearance) along every
// segment against the bin's floor and walls, the other known parts and the measured surface; the
// best collision-free grasp, or a refusal with its reason. No I/O: binpick-grasp-planner's node
// calls it.
//
// Frames: every pose is in the robot base frame; the tool frame is the flange times the
// gripper's tool offset (TCP, tool z = approach direction, jaws along tool y).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "binpick/collision/collision.hpp"
#include "binpick/msg/types.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"

namespace binpick::grasp {

// Why no plan: the names are what GraspPlan.reason starts with and what the sequencer counts.
enum class Refusal {
  none,
  no_grasp,           // no taught grasp the gripper can do (opening beyond the gripper's)
  flipped,            // upside down: every approach would come from below
  too_steep,          // the approach is tilted beyond max_tilt
  on_edge,            // bin-border rule: near a wall, and neither approach clears the wall
  out_of_reach,       // a waypoint's flange is outside the robot's workspace or reach
  collision_bin,      // a proxy touches the bin floor (or a wall away from the border region)
  collision_part,     // a proxy touches another part
  collision_surface,  // a proxy touches the measured surface (what no known part explains)
};
const char* to_string(Refusal refusal);

struct RobotLimits {
  // The flange origin stays in this box (binpick-sim's and the gateway's workspace; a box is
  // convex, so straight moves between waypoints inside it stay inside) ...
  Eigen::Vector3d workspace_min{-1.0, -1.0, 0.0};
  Eigen::Vector3d workspace_max{1.0, 1.0, 1.5};
  // ... and within this distance of the base origin (the arm's reach).
  double max_reach = 1.3;
};

struct PlannerConfig {
  collision::GripperModel gripper;
  RobotLimits limits;
  // Every proxy is grown by this against every obstacle, plus 3 sigma of the pose's
  // uncertainty. Paths are sampled so finely that no proxy point moves more than this between
  // two samples: between samples at least half of it is left.
  double clearance = 0.003;         // m
  double approach_distance = 0.10;  // pre-grasp: back along the approach [m]
  double lift_clearance = 0.05;     // the held part's lowest point above the walls' top [m]
  double max_tilt = 60 * 3.14159265358979 / 180;  // of the approach from straight down
  // Bin-border rule (paper §5): a part whose grasp point is within border_width of a wall
  // (inner face, horizontally) and whose approach is tilted more than steep_tilt, the gripper
  // leaning over that wall, is approached vertically at the same grasp point, which holds for a
  // tilt up to max_vertical_tilt (beyond: on_edge). Elsewhere a steep part gets the vertical
  // approach only as a fallback, scored below the taught one. border_width <= 0: the gripper's
  // reach around the TCP (half the opening plus a jaw, or half the gripper box) plus the part's
  // radius.
  double border_width = 0;
  double steep_tilt = 15 * 3.14159265358979 / 180;
  double max_vertical_tilt = 35 * 3.14159265358979 / 180;
  // Where the part is released: the tool pose. Unset: beside the bin's -y wall, 0.25 m out
  // from its inner face, 0.10 m above its top, tool z down, tool x along the bin's x.
  std::optional<Eigen::Isometry3d> place;
  // Measured surface points this near the part to grasp (the box bounding its collision boxes,
  // grown by this) are its own: the pose is known to a fraction of a millimetre, the surface
  // to a few.
  double surface_target_margin = 0.006;  // m
  // ... and this far above it: a bright flat face is matched from its borders, and its
  // surface comes out up to ~10 mm high where the jaws enter (a face leaning 50 degrees up to
  // 15 mm, at its bore's rim). What lies this close on top of it is the highest candidate of
  // its overview (taken first) and its rough neighbour.
  double surface_target_above = 0.015;  // m
  // Where nothing was measured within this of a measured point of something else, the space
  // is presumed occupied up to that point's height (0: off).
  double unseen_radius = 0.01;   // m
  double approach_speed = 0.05;  // m/s, pre-grasp -> grasp
  double lift_speed = 0.10;      // m/s, grasp -> lift
  double transit_speed = 0.50;   // m/s, to the pre-grasp, lift -> via -> place
};

// 1 sigma of the part pose's error, if the estimator knows it.
struct PoseUncertainty {
  double position = 0;  // m
  double angle = 0;     // rad
};

struct KnownPart {
  int id = 0;  // >= 0; shown in refusals ("jaw touches part 3")
  std::string part;
  msg::Pose pose;
  double margin = 0;  // the part grown by this [m], for a pose known only roughly
};

struct Request {
  std::string part;  // a model the planner was given
  msg::Pose pose;    // the part's estimated pose (PoseEstimate.pose)
  PoseUncertainty uncertainty;
  std::vector<KnownPart> others;  // the other parts whose poses are known
  // Points of the surface the fine stereo pair measured (PoseEstimate.surface), the part's own
  // among them: obstacles wherever they are not the part to grasp's.
  std::vector<Eigen::Vector3d> surface;
  // The flange where the robot is (the fine-search pose): the move to the pre-grasp is
  // checked too, and the wrist turn from it is a criterion.
  std::optional<msg::Pose> start;
};

struct Waypoint {
  msg::WaypointKind kind = msg::WaypointKind::via;
  Eigen::Isometry3d flange = Eigen::Isometry3d::Identity();
  msg::GripperAction gripper = msg::GripperAction::none;  // done on arrival
  double gripper_opening = 0;
  double speed = 0;
};

// What ranks the grasps (all in [0, 1] scaled into `score`, higher is better).
struct Criteria {
  double tilt = 0;           // of the approach from straight down [rad]
  double deviation = 0;      // of the executed tool from the taught one (border rule) [rad]
  double wall_distance = 0;  // TCP to the nearest inner wall face, horizontally [m]
  double clearance = 0;      // proxies at the grasp to the nearest wall or other part [m]
  double wrist_turn = 0;     // tool about its z from the start (or bin x) [rad]
  double score = 0;
};

// One grasp and symmetry rotation tried, and what became of it.
struct Attempt {
  int grasp = 0;     // index in the part's taught grasps
  int rotation = 0;  // k of k * 360°/n about the part's z
  bool vertical = false;
  Refusal refusal = Refusal::none;
  std::string detail;  // what failed, e.g. "jaw touches part 3 on the approach"
  Criteria criteria;
};

struct Plan {
  bool ok() const { return refusal == Refusal::none; }
  Refusal refusal = Refusal::none;
  // ok: "hub_outside rotation 2/5"; refused: "<refusal>: <what failed for the best attempt>".
  std::string reason;
  int grasp = -1;  // index in the part's taught grasps (GraspPlan.grasp_id)
  std::string grasp_name;
  int rotation = 0;
  double rotation_angle = 0;       // about the part's z [rad]
  bool vertical_approach = false;  // the bin-border rule changed the approach
  Eigen::Isometry3d tool = Eigen::Isometry3d::Identity();  // tool pose at the grasp
  std::vector<Waypoint> waypoints;                         // pre-grasp, grasp, lift, via, place
  Criteria criteria;
  std::vector<Attempt> attempts;  // every one tried, best first
};

class Planner {
 public:
  // std::invalid_argument naming the problem for a bad config (a non-positive clearance, ...)
  // or two models of one name.
  Planner(const sim::Bin& bin, std::vector<std::shared_ptr<const sim::PartModel>> models,
          const PlannerConfig& config = {});
  ~Planner();
  Planner(const Planner&) = delete;
  Planner& operator=(const Planner&) = delete;

  // The best grasp, or a refusal (Plan::refusal). Bad input is std::invalid_argument naming
  // what was wrong: an unknown part, a pose that is not finite or whose quaternion is not unit,
  // a negative uncertainty or part id. Stateless between calls; not thread-safe.
  Plan plan(const Request& request) const;

  const PlannerConfig& config() const { return config_; }

 private:
  struct Model;
  sim::Bin bin_;
  PlannerConfig config_;
  Eigen::Isometry3d place_;
  std::vector<std::unique_ptr<Model>> models_;
};

// The plan as the GraspPlan topic carries it (the header is the node's): STATUS_OK, or
// STATUS_FAILED with the reason.
msg::GraspPlan to_message(const Plan& plan);

}  // namespace binpick::grasp
