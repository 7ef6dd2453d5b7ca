// The sequencer's settings file (--config): deadlines, tries, the tilted views of the paper's
// retry (Fig. 15), the re-scan policy and the run's limits. Every key is optional.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace binpick::sequencer {

// A view of the fine search turned about the camera's own X or Y axis, through the point it
// looks at, so that the part stays in the middle of the image (paper §6).
struct Tilt {
  char axis = 'x';   // 'x' or 'y'
  double angle = 0;  // [rad]
  bool operator==(const Tilt&) const = default;
};

// When the candidates of an overview are stale. A pick disturbs the pile, so by default the
// bin is looked at again after every pick; `when_spent` trusts the list until it is used up.
enum class Rescan { after_pick, when_spent };

// The order candidates are tried in. A part high in the pile has nothing above it for the
// gripper to meet, and lifting it disturbs nothing beneath; `score` trusts the detector alone.
enum class Priority { height, score };

struct Settings {
  // Deadlines [s] of one try of each request kind: a robot move (RobotCommand to its result),
  // the overview (CaptureRequest to Candidates), the pose (fine CaptureRequest to
  // PoseEstimate), the grasp (PoseEstimate to GraspPlan), and the robot's state after the
  // gripper closed (RobotState that says whether it holds the part).
  double move_deadline = 30;
  double overview_deadline = 10;
  double pose_deadline = 10;
  double grasp_deadline = 10;
  double state_deadline = 2;
  int tries = 3;  // sends of one request id, the first included, before the failure branch
  // 15 degrees each way about X and Y, then 30: a hub tipped over on its hub end lies about
  // 50 degrees askew, beyond the fine search's 30 from a straight view (measured with eval
  // bins, 10 bins of 20 hubs: 120 picked and 2 collisions with the 15s alone, 154 and none
  // with the 30s after them).
  std::vector<Tilt> tilts = {{'x', 0.2617993877991494}, {'x', -0.2617993877991494},
                             {'y', 0.2617993877991494}, {'y', -0.2617993877991494},
                             {'x', 0.5235987755982988}, {'x', -0.5235987755982988},
                             {'y', 0.5235987755982988}, {'y', -0.5235987755982988}};
  // A candidate whose face (Candidate.face_normal) leans more than face_view_min_lean [rad]
  // from straight up is seen along that normal when the straight view fails, before the
  // tilts; the view tilted from straight down by at most face_view_max_tilt. (As the first
  // view it picked fewer: eval bins, 10 bins of 20 hubs, 148 against 155 straight first.)
  double face_view_min_lean = 0.3490658503988659;  // 20°
  double face_view_max_tilt = 0.6981317007977318;  // 40°
  // The robot's workspace, the box its flange origin stays in (base frame [m], the robot
  // gateway's): a view along a face's normal is tilted less rather than leave it.
  std::array<double, 3> workspace_min{-1.0, -1.0, 0.0};
  std::array<double, 3> workspace_max{1.0, 1.0, 1.5};
  int max_candidates = 10;  // tried per overview, in `priority` order
  Priority priority = Priority::height;
  Rescan rescan = Rescan::after_pick;
  int max_picks = 0;  // the run ends after this many placed parts; 0: until the bin is empty
  // Overviews in a row that failed (no Candidates after every try, or a detector failure)
  // before the run ends: a dead camera or detector ends it instead of scanning forever.
  int max_failed_overviews = 3;
  // Overviews in a row whose candidates all failed although the pile was touched (a missed
  // grasp): after this many the parts left are reported as not pickable.
  int max_fruitless_overviews = 3;
  // An overview without candidates is looked at again from up to this many of
  // `overview_tilts` (the overview camera turned about its axis through the bin floor's
  // centre) before the run ends "bin empty": parts the straight view misses (a glint, a
  // steep face) are not left behind. 15° first (the bin's walls hide little); then 30°: a hub
  // tipped over on its rim (~50° askew) is ~20° askew from a look its way, within the
  // detector's affine fit. A look the robot refuses (out of its workspace) is skipped.
  // Counted from the last placed part.
  std::vector<Tilt> overview_tilts = {{'x', 0.2617993877991494}, {'x', -0.2617993877991494},
                                      {'x', 0.5235987755982988}, {'x', -0.5235987755982988},
                                      {'y', 0.5235987755982988}, {'y', -0.5235987755982988}};
  int tilted_overviews = 2;
  // Also when an overview's candidates all failed with the pile untouched, before "none
  // pickable": it reaches deeper into the pile, beside parts the detector did not see, which
  // the planner avoids by the measured surface of the fine view (PoseEstimate.surface).
  bool tilted_when_none_pickable = true;
  // Overviews with both images: the detector sends the bin's surface the pair shows, which the
  // planner keeps out of where the fine view's ~100 mm stereo overlap does not reach.
  bool overview_surface = true;
  // An overview without candidates whose surface has this many points standing over 20 mm on
  // the floor ends the run "parts left, none detected", not "bin empty" (0: never). The empty
  // reference bin shows none; one hub lying flat about 290.
  int parts_left_points = 40;
  bool save_failures = true;  // frames and results of failed attempts under failures/
  double travel_speed = 0.5;  // [m/s] moves to the overview and fine-search views
  double pick_speed = 0;      // [m/s] cap of the plan's waypoints; 0: the planner's speeds
  bool autostart = true;      // start a run at once, without `binpick cell start`
};

// Reads the settings file; an empty path gives the defaults. config::ConfigError on any
// problem (unknown key, bad value).
Settings load_settings(const std::string& path);

// The settings file's documentation (--help).
extern const char* const settings_usage;

}  // namespace binpick::sequencer
