// binpick-grasp-planner on the bus (DESIGN §2, §6, §9): PoseEstimate in, GraspPlan out. The
// planner (common/grasp) gets the part's estimated pose, the robot's flange from the latest
// RobotState as the start of the path, and the other candidates of the latest overview as the
// other known parts; its grasps are the ones taught in the cell data folder's registration.
// A repeated request id gets the same GraspPlan again.
//
// GraspPlan reasons, besides the planner's ("<refusal>: ..." with grasp::to_string's names):
// FAILED "no pose: <the estimate's reason>" and "no robot state: ..." (not remembered: the same
// estimate may get a plan once RobotState arrives); REJECTED "unknown part ..." and
// "bad input: ..." (a pose that is not finite or whose quaternion is not unit).
#pragma once

#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/grasp/planner.hpp"
#include "binpick/service/service.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::grasp_planner {

struct NodeSettings {
  grasp::PlannerConfig planner;
  // The other candidates of the latest overview become obstacles at their rough positions.
  bool others_from_candidates = true;
  double rough_margin = 0.003;  // those rough neighbours grown by this [m]
  // The surface the pose estimator measured (PoseEstimate.surface, of every fine view since
  // the latest overview) is an obstacle where it is not the part to grasp: neighbours the
  // overview missed, parts on edge.
  bool measured_surface = true;
  std::size_t max_surface_points = 50000;  // kept since the overview; the oldest go first
  std::size_t remembered_plans = 16;       // replies kept for repeated request ids
};

// The part file's model with the grasps of the registration instead of the file's: a taught
// grasp is the tool on the reference part in the base frame, so in the part frame it is
// reference_pose⁻¹ × tool_in_base. A registration without grasps is a ConfigError.
sim::PartModel taught_model(sim::PartModel model, const cell::PartRegistration& registration,
                            const std::string& registration_file);

// One registered part: its model with the taught grasps, and where its reference lay.
struct RegisteredPart {
  std::shared_ptr<const sim::PartModel> model;
  Eigen::Isometry3d reference_pose = Eigen::Isometry3d::Identity();
  // The taught face's centre in the part frame [m] (sim::taught_face_centre): where a
  // candidate's position is (a rod's lies between its eyes, not at its big eye).
  Eigen::Vector3d taught_face_centre = Eigen::Vector3d::Zero();
  // The overview models of the part standing on its edge (their ids, and the heading of the
  // part's x along the bin's floor when each was trained, the overview camera looking down).
  std::map<std::uint32_t, Eigen::Matrix3d> on_edge_models = {};
};

// The registered parts named (all registered ones when `parts` is empty), their part files from
// config/parts/. A missing or bad registration or part file, or no registered part at all, is
// a ConfigError naming the file.
std::vector<RegisteredPart> load_registered_parts(const cell::CellData& data,
                                                  const std::vector<std::string>& parts);

// The other candidates of an overview as the planner's known parts, for planning the one with
// `target_id`. A candidate's rough position is taken as its part frame's origin, the part
// lying flat (part z along the bin's z); each candidate is there twice, upright and upside
// down (its underside where the upright part's taught face would be), each grown by `margin`. Its
// in-image angle turns the reference part about the overview camera's optical axis (the overview
// model was registered on the reference part, so angle 0 is the reference's orientation); that
// turn, about the bin's z, is applied to the reference's heading. Candidates of parts the planner
// does not know, with non-finite numbers, or in `skip` are left out. One near the target's own
// position is kept, not taken for the target seen twice: in a pile one part can lie right on top of
// another. A candidate whose face_normal leans more than 5 degrees from the bin's z leans the
// same: both placements tilted about the face's centre to that normal, and again to its mirror
// about the camera's optical axis (a foreshortened face leans either way), four in all. A
// candidate of an on-edge model (RegisteredPart::on_edge_models) stands on its edge
// (sim::on_edge), its taught face's centre at its position, once: a rod turned over is itself.
std::vector<grasp::KnownPart> rough_neighbours(const msg::Candidates& candidates,
                                               std::uint32_t target_id,
                                               const std::vector<RegisteredPart>& parts,
                                               const Eigen::Isometry3d& overview_camera,
                                               const sim::Bin& bin, double margin,
                                               const std::set<std::uint32_t>& skip = {});

// The candidates that are the target seen again, when the target stands on its edge (its z
// within 10 degrees of the floor, a rod on a boss and its small eye): those whose rough
// position lies over its outline along the floor (its mesh's bounding box in its own frame,
// grown by `margin`). No part lies on top of a part standing on its edge, so they are not
// neighbours; placed flat as rough neighbours they would hide the target behind itself.
// Empty for a target lying on a face.
std::set<std::uint32_t> seen_as_target(const msg::Candidates& candidates, std::uint32_t target_id,
                                       const Eigen::Isometry3d& target_pose,
                                       const sim::Mesh& target_mesh, const sim::Bin& bin,
                                       double margin);

class GraspPlannerNode : public service::Node {
 public:
  // std::invalid_argument from the planner for a config it refuses.
  GraspPlannerNode(service::Runtime& runtime, std::vector<RegisteredPart> parts,
                   const NodeSettings& settings = {});

 private:
  struct Reply {
    msg::GraspPlan plan;
    bool remember = true;  // for a repeated request id
  };
  void on_estimate(const msg::PoseEstimate& estimate);
  // Keeps the finite ones of a measured surface's points (the caller holds mutex_); `whose`
  // names the sender in the warning about the others.
  void add_surface(const std::vector<msg::Vector3>& points, std::uint64_t request_id,
                   const char* whose);
  Reply answer(const msg::PoseEstimate& estimate);

  service::Runtime& runtime_;
  NodeSettings settings_;
  std::vector<RegisteredPart> parts_;
  grasp::Planner planner_;
  Eigen::Isometry3d overview_camera_;
  bus::Publisher<msg::GraspPlan> plans_out_;
  std::deque<msg::GraspPlan> replies_;  // the estimate thread's own

  std::mutex mutex_;
  std::optional<msg::RobotState> robot_;
  std::optional<msg::Candidates> candidates_;
  // Candidates of the latest overview that got a plan: picked since, or disturbed by the try,
  // so their overview positions no longer hold.
  std::set<std::uint32_t> planned_;
  // The surface every fine view since the latest overview measured (the pile stands still until
  // a pick, and each view sees only ~100 mm across): more of the neighbours than one view.
  std::vector<Eigen::Vector3d> surface_;
  bus::Subscriber<msg::RobotState> robot_in_;
  bus::Subscriber<msg::Candidates> candidates_in_;
  bus::Subscriber<msg::PoseEstimate> estimates_in_;  // last: its thread uses everything above
};

}  // namespace binpick::grasp_planner
