#include "settings.hpp"

#include <cmath>

#include "binpick/config/config.hpp"

namespace binpick::sequencer {

const char* const settings_usage =
    R"(settings file (SI units, angles in degrees; every key optional):
  deadlines_s: {move: 30, overview: 10, pose: 10, grasp: 10, state: 2}
                          one try of each request: a robot move; overview capture to
                          Candidates; fine capture to PoseEstimate; PoseEstimate to GraspPlan;
                          the RobotState after the gripper closed
  tries: 3                sends of one request id (resent unchanged) before its failure branch
  tilts:                  views tried, in order, when the pose of a candidate fails
    - {axis: x, deg: 15}  (about the camera's X or Y, through the point it looks at)
    - {axis: x, deg: -15}
    - {axis: y, deg: 15}
    - {axis: y, deg: -15}
    - {axis: x, deg: 30}  (a part tipped over lies ~50 deg askew; a view that the robot
    - {axis: x, deg: -30}  refuses, out of its workspace, is skipped)
    - {axis: y, deg: 30}
    - {axis: y, deg: -30}
  face_view: {min_lean_deg: 20, max_tilt_deg: 40}  a candidate whose face leans more than
                          min_lean (the detector's match, foreshortened) is seen along its
                          normal after the straight view, before the tilts; tilted by at most
                          max_tilt, and less where a wall is in the way or the flange would
                          leave the workspace
  workspace: {min: [-1, -1, 0], max: [1, 1, 1.5]}   the robot's, as the gateway's (flange
                          origin, base frame, m)
  max_candidates: 10      candidates tried per overview, in priority order
  priority: height        height: the highest in the pile first (nothing above it to meet);
                          score: the best match first
  rescan: after_pick      after_pick: a new overview after every pick (a pick disturbs the
                          pile); when_spent: only when the candidates are used up
  max_picks: 0            end the run after this many placed parts (0: no limit)
  max_failed_overviews: 3     overviews in a row without Candidates before the run ends
  max_fruitless_overviews: 3  overviews in a row without a pick before "none pickable"
  overview_tilts:         the tilted looks, in order (about the bin floor's centre; a look
    - {axis: x, deg: 15}  the robot refuses is skipped)
    - {axis: x, deg: -15}
    - {axis: x, deg: 30}
    - {axis: x, deg: -30}
    - {axis: y, deg: 30}
    - {axis: y, deg: -30}
  tilted_overviews: 2     an overview without candidates is repeated from up to this many of
                          the overview_tilts before "bin empty"
  tilted_when_none_pickable: true  also before "none pickable" (pile untouched); reaches
                          deeper, beside parts the detector missed (the planner keeps out of
                          the surface the fine view measured)
  overview_surface: true  overviews of both cameras: the detector measures the bin's surface,
                          which the planner keeps the gripper out of beyond the fine view
  parts_left_points: 40   an overview without candidates whose surface has this many points
                          over 20 mm above the floor: "parts left, none detected", not "bin
                          empty" (0: never)
  save_failures: true     frames, results, the plan's waypoints and the measured surfaces
                          (.xyz) of failed attempts under <data>/failures/
  speeds: {travel: 0.5, pick: 0}  m/s: moves to the views; cap of the plan's waypoints
                          (0: the planner's own)
  autostart: true         run at once; false: wait for `binpick cell start` (a run a
                          restart interrupted goes on either way: the journal has it)
)";

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180;

}  // namespace

Settings load_settings(const std::string& path) {
  Settings s;
  if (path.empty()) return s;
  const auto top = config::load_file(path).as_map(
      {"deadlines_s", "tries", "tilts", "overview_tilts", "face_view", "workspace",
       "max_candidates", "priority", "rescan", "max_picks", "max_failed_overviews",
       "max_fruitless_overviews", "tilted_overviews", "tilted_when_none_pickable",
       "overview_surface", "parts_left_points", "save_failures", "speeds", "autostart"});
  if (const auto v = top.optional("deadlines_s")) {
    const auto m = v->as_map({"move", "overview", "pose", "grasp", "state"});
    s.move_deadline = m.get("move", s.move_deadline, 0.01, 3600);
    s.overview_deadline = m.get("overview", s.overview_deadline, 0.01, 3600);
    s.pose_deadline = m.get("pose", s.pose_deadline, 0.01, 3600);
    s.grasp_deadline = m.get("grasp", s.grasp_deadline, 0.01, 3600);
    s.state_deadline = m.get("state", s.state_deadline, 0.01, 3600);
  }
  s.tries = static_cast<int>(top.get("tries", std::int64_t{s.tries}, 1, 100));
  for (auto [key, tilts] : {std::pair{"tilts", &s.tilts}, {"overview_tilts", &s.overview_tilts}}) {
    if (const auto v = top.optional(key)) {
      tilts->clear();
      for (const auto& item : v->as_list()) {
        const auto m = item.as_map({"axis", "deg"});
        Tilt t;
        t.axis = m.required("axis").as_choice({"x", "y"}) == 0 ? 'x' : 'y';
        t.angle = m.required("deg").as_double(-60, 60) * kDeg;
        tilts->push_back(t);
      }
    }
  }
  if (const auto v = top.optional("face_view")) {
    const auto m = v->as_map({"min_lean_deg", "max_tilt_deg"});
    s.face_view_min_lean = m.get("min_lean_deg", s.face_view_min_lean / kDeg, 0, 90) * kDeg;
    s.face_view_max_tilt = m.get("max_tilt_deg", s.face_view_max_tilt / kDeg, 0, 60) * kDeg;
  }
  if (const auto v = top.optional("workspace")) {
    const auto m = v->as_map({"min", "max"});
    const auto corner = [](const config::Value& c) {
      const auto items = c.as_list();
      if (items.size() != 3) c.fail("expected [x, y, z] in metres");
      return std::array<double, 3>{items[0].as_double(-100, 100), items[1].as_double(-100, 100),
                                   items[2].as_double(-100, 100)};
    };
    s.workspace_min = corner(m.required("min"));
    const auto max = m.required("max");
    s.workspace_max = corner(max);
    for (std::size_t i = 0; i < 3; ++i) {
      if (s.workspace_max[i] <= s.workspace_min[i])
        max.fail("every coordinate must be above min's");
    }
  }
  s.max_candidates =
      static_cast<int>(top.get("max_candidates", std::int64_t{s.max_candidates}, 1, 1000));
  if (const auto v = top.optional("priority")) {
    s.priority = v->as_choice({"height", "score"}) == 0 ? Priority::height : Priority::score;
  }
  if (const auto v = top.optional("rescan")) {
    s.rescan =
        v->as_choice({"after_pick", "when_spent"}) == 0 ? Rescan::after_pick : Rescan::when_spent;
  }
  s.max_picks = static_cast<int>(top.get("max_picks", std::int64_t{s.max_picks}, 0, 1000000));
  s.max_failed_overviews = static_cast<int>(
      top.get("max_failed_overviews", std::int64_t{s.max_failed_overviews}, 1, 1000));
  s.max_fruitless_overviews = static_cast<int>(
      top.get("max_fruitless_overviews", std::int64_t{s.max_fruitless_overviews}, 1, 1000));
  s.tilted_overviews =
      static_cast<int>(top.get("tilted_overviews", std::int64_t{s.tilted_overviews}, 0, 100));
  if (s.tilted_overviews > static_cast<int>(s.overview_tilts.size())) {
    top.required("tilted_overviews")
        .fail("more looks than overview_tilts (" + std::to_string(s.overview_tilts.size()) + ")");
  }
  s.tilted_when_none_pickable = top.get("tilted_when_none_pickable", s.tilted_when_none_pickable);
  s.overview_surface = top.get("overview_surface", s.overview_surface);
  s.parts_left_points =
      static_cast<int>(top.get("parts_left_points", std::int64_t{s.parts_left_points}, 0, 1000000));
  s.save_failures = top.get("save_failures", s.save_failures);
  if (const auto v = top.optional("speeds")) {
    const auto m = v->as_map({"travel", "pick"});
    s.travel_speed = m.get("travel", s.travel_speed, 1e-3, 10);
    s.pick_speed = m.get("pick", s.pick_speed, 0, 10);
  }
  s.autostart = top.get("autostart", s.autostart);
  return s;
}

}  // namespace binpick::sequencer
