// binpick-grasp-planner: parses its flags, loads its settings file, reads the taught grasps of
// the registered parts from the cell data folder and runs the grasp planner node until SIGTERM.
#include <algorithm>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/service/service.hpp"
#include "grasp_planner_node.hpp"

namespace {

using namespace binpick;

const service::Description description{.program = "binpick-grasp-planner",
                                       .service = "grasp-planner",
                                       .version = BINPICK_VERSION,
                                       .usage = R"(usage: binpick-grasp-planner [options]

The grasp planner (DESIGN §9, common/grasp). Answers every PoseEstimate with a GraspPlan (the
same request_id): the part's taught grasps moved by its estimated pose, tried in every
symmetry rotation, the bin-border rule, pre-grasp / grasp / lift / via / place waypoints of
the flange, collision checks of the gripper, forearm and jaws along the whole path (from the
flange of the robot gateway's latest RobotState) against the bin, the other known parts and
the surface the pose estimator measured (PoseEstimate.surface, less the part to grasp's own
points); the best collision-free grasp wins. Otherwise GraspPlan is FAILED with a reason
starting with the refusal's name: no_grasp, flipped, too_steep, on_edge, out_of_reach,
collision_bin, collision_part, collision_surface; "no pose: ..." for an estimate that failed,
"no robot state: ..." before the first RobotState. An unknown part or a bad pose (not finite, quaternion not unit) is REJECTED.
A repeated request_id gets the same GraspPlan again.

Taught grasps come from the cell data folder (--data, or cell.yaml's data_folder):
parts/<part>/registration.yaml of `binpick cell prepare`, the part's geometry from
config/parts/<part>.yaml. A missing or bad file exits with status 2.

The other known parts are the other candidates of the latest overview (binpick/candidates) at
their rough positions: lying flat with the part origin at the candidate's position, turned by
the candidate's image angle from the reference part's heading, once upright and once upside
down, grown by rough_margin_mm (a part leaning on another rises above the flat one). Those are
rough: a neighbour
placed some millimetres off may make a tight grasp refuse (collision_part) that would clear the
real part; without them a grasp may touch a neighbour. Turn them off with
others_from_candidates: false. Candidates this planner already planned for are left out until
the next overview (picked, or moved by the try).

settings file (every key optional; defaults shown):
  parts: []                        # of the registered parts; empty: all registered ones
  others_from_candidates: true
  rough_margin_mm: 3               # those neighbours grown by this
  measured_surface: true           # the overview's surface (Candidates.surface) and every
                                   # fine view's since (PoseEstimate.surface) are obstacles
                                   # (collision_surface)
  surface_target_margin_mm: 6      #   but for its points this near the part to grasp
  surface_target_above_mm: 15      #   and this much more above its top (bright faces)
  unseen_radius_mm: 10             # unmeasured space this near a measured point of something
                                   # else is presumed occupied up to its height (0: off)
  clearance_mm: 3                  # every proxy grown by this against every obstacle
  approach_distance_mm: 100        # pre-grasp: back along the approach
  lift_clearance_mm: 50            # the held part's lowest point above the walls' top
  max_tilt_deg: 60                 # of the approach from straight down
  steep_tilt_deg: 15               # bin-border rule: steeper near a wall -> vertical approach,
  max_vertical_tilt_deg: 35        #   which holds up to this tilt (beyond: on_edge)
  border_width_mm: 0               # 0: the gripper's reach about the TCP plus the part's radius
  place: {position_mm: [650, -440, 300], rpy_deg: [180, 0, 0]}   # the tool at release, base
                                   # frame; default: 250 mm out from the bin's -y wall, 100 mm
                                   # above its top, tool z down (this, for config/cell.yaml)
  speeds: {approach: 0.05, lift: 0.10, transit: 0.50}   # m/s of the tool centre
  workspace: {min: [-1, -1, 0], max: [1, 1, 1.5]}       # m, flange origin (the gateway's)
  max_reach_m: 1.3                 # flange origin from the base origin
  gripper: {tool_offset_mm: 200, max_opening_mm: 85}    # binpick-sim's world.tool_offset_mm
)"};

constexpr double mm = 1e-3;
constexpr double deg = std::numbers::pi / 180;

Eigen::Vector3d vector3(const config::Value& v, double min, double max) {
  const auto n = v.as_numbers(3, min, max);
  return {n[0], n[1], n[2]};
}

grasp_planner::NodeSettings load_settings(const std::string& path,
                                          std::vector<std::string>& parts) {
  grasp_planner::NodeSettings s;
  if (path.empty()) return s;
  const auto top = config::load_file(path).as_map(
      {"parts", "others_from_candidates", "rough_margin_mm", "measured_surface",
       "surface_target_margin_mm", "surface_target_above_mm", "unseen_radius_mm", "clearance_mm",
       "approach_distance_mm", "lift_clearance_mm", "max_tilt_deg", "steep_tilt_deg",
       "max_vertical_tilt_deg", "border_width_mm", "place", "speeds", "workspace", "max_reach_m",
       "gripper"});
  if (const auto v = top.optional("parts")) {
    for (const auto& item : v->as_list()) {
      const std::string name = item.as_string();
      if (name.empty()) item.fail("expected a part name");
      if (std::find(parts.begin(), parts.end(), name) != parts.end()) item.fail("listed twice");
      parts.push_back(name);
    }
  }
  s.others_from_candidates = top.get("others_from_candidates", s.others_from_candidates);
  s.rough_margin = top.get("rough_margin_mm", s.rough_margin / mm, 0, 100) * mm;
  s.measured_surface = top.get("measured_surface", s.measured_surface);
  auto& p = s.planner;
  p.surface_target_margin =
      top.get("surface_target_margin_mm", p.surface_target_margin / mm, 0.1, 100) * mm;
  p.surface_target_above =
      top.get("surface_target_above_mm", p.surface_target_above / mm, 0, 100) * mm;
  p.unseen_radius = top.get("unseen_radius_mm", p.unseen_radius / mm, 0, 200) * mm;
  p.clearance = top.get("clearance_mm", p.clearance / mm, 0.1, 100) * mm;
  p.approach_distance = top.get("approach_distance_mm", p.approach_distance / mm, 1, 1000) * mm;
  p.lift_clearance = top.get("lift_clearance_mm", p.lift_clearance / mm, 1, 1000) * mm;
  p.max_tilt = top.get("max_tilt_deg", p.max_tilt / deg, 1, 90) * deg;
  p.steep_tilt = top.get("steep_tilt_deg", p.steep_tilt / deg, 1, 90) * deg;
  p.max_vertical_tilt = top.get("max_vertical_tilt_deg", p.max_vertical_tilt / deg, 1, 90) * deg;
  p.border_width = top.get("border_width_mm", p.border_width / mm, 0, 1000) * mm;
  if (const auto v = top.optional("place")) {
    const auto m = v->as_map({"position_mm", "rpy_deg"});
    p.place = geometry::pose_from_xyz_rpy(vector3(m.required("position_mm"), -1e4, 1e4) * mm,
                                          vector3(m.required("rpy_deg"), -360, 360) * deg);
  }
  if (const auto v = top.optional("speeds")) {
    const auto m = v->as_map({"approach", "lift", "transit"});
    p.approach_speed = m.get("approach", p.approach_speed, 1e-4, 10);
    p.lift_speed = m.get("lift", p.lift_speed, 1e-4, 10);
    p.transit_speed = m.get("transit", p.transit_speed, 1e-4, 10);
  }
  if (const auto v = top.optional("workspace")) {
    const auto m = v->as_map({"min", "max"});
    p.limits.workspace_min = vector3(m.required("min"), -100, 100);
    const auto max = m.required("max");
    p.limits.workspace_max = vector3(max, -100, 100);
    if ((p.limits.workspace_max.array() <= p.limits.workspace_min.array()).any()) {
      max.fail("every coordinate must be above min's");
    }
  }
  p.limits.max_reach = top.get("max_reach_m", p.limits.max_reach, 0.01, 100);
  if (const auto v = top.optional("gripper")) {
    const auto m = v->as_map({"tool_offset_mm", "max_opening_mm"});
    p.gripper.tool_offset = Eigen::Translation3d(
        0, 0, m.get("tool_offset_mm", p.gripper.tool_offset.translation().z() / mm, 0, 2000) * mm);
    p.gripper.max_opening = m.get("max_opening_mm", p.gripper.max_opening / mm, 1, 1000) * mm;
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const auto options = service::parse_args(description, {argv + 1, argv + argc});
  std::vector<std::string> parts;
  const auto settings =
      service::load_or_exit([&] { return load_settings(options.config_path, parts); });
  return service::run(description, options, [&](service::Runtime& runtime) {
    // Here, not before: the data folder is the cell file's unless --data says otherwise. A
    // ConfigError still exits 2 with its one line.
    return std::make_unique<grasp_planner::GraspPlannerNode>(
        runtime, grasp_planner::load_registered_parts(runtime.data(), parts), settings);
  });
}
