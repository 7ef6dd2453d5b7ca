// The strategy without I/O, against a scripted cell (fake_cell.hpp): bins emptied, the
// paper's tilted retries, refusals, dead peers, a collision, pause/resume/stop, the journal.
#include "strategy.hpp"

#include <gtest/gtest.h>

#include <deque>
#include <fstream>
#include <numbers>

#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/testing/source_tree.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "fake_cell.hpp"
#include "journal.hpp"
#include "settings.hpp"

using namespace binpick;
using namespace binpick::sequencer;
using sequencer::testing::FakeCell;
using sequencer::testing::FakePart;
using sequencer::testing::Replies;

namespace {

Geometry test_geometry() {
  Geometry g;
  g.overview_camera.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;  // looking down
  g.overview_camera.translation() = Eigen::Vector3d(0, 0, 1.4);
  g.camera_in_flange.translation() = Eigen::Vector3d(0, 0.08, 0.05);
  g.fine_distance = 0.5;
  g.bin.inner_size_x = 1.6;  // FakeCell's candidates lie 0.1 m apart along x
  return g;
}

bool has_kind(const msg::RobotCommand& c, msg::WaypointKind kind) {
  return std::any_of(c.waypoints.begin(), c.waypoints.end(),
                     [&](const msg::Waypoint& w) { return w.kind == kind; });
}

// Drives a Strategy with a FakeCell: every request is answered (or not, by a dead peer) and
// the clock advances only while nothing is left to answer.
class Harness {
 public:
  explicit Harness(Settings settings = {}, const JournalContents& journal = {},
                   PickJournal* file = nullptr, const Geometry& geometry = test_geometry())
      : strategy(std::move(settings), geometry, journal, 1000), file_(file) {}

  Now now() const { return {t, 1'800'000'000'000'000'000 + static_cast<std::int64_t>(t * 1e9)}; }

  void take(Output o) {
    // In the node's order: the journal before anything goes out.
    for (const auto& e : o.journal) order.push_back("J" + std::to_string(e.request_id));
    if (file_) file_->append(o.journal, o.run);
    if (o.run) runs.push_back(*o.run);
    journaled.insert(journaled.end(), o.journal.begin(), o.journal.end());
    records.insert(records.end(), o.records.begin(), o.records.end());
    failures.insert(failures.end(), o.failures.begin(), o.failures.end());
    events.insert(events.end(), o.events.begin(), o.events.end());
    for (const auto& c : o.commands) {
      order.push_back("C" + std::to_string(c.header.request_id));
      commands.push_back(c);
      sent_commands.push_back(c);
    }
    for (const auto& c : o.captures) captures.push_back(c);
  }
  void feed(const Replies& r) {
    for (const auto& x : r.results) take(strategy.command_result(x, now()));
    for (const auto& x : r.states) take(strategy.robot_state(x, now()));
    // A hot-standby pair answers each vision request twice.
    for (int copy = 0; copy < (standby_pair ? 2 : 1); ++copy) {
      for (const auto& x : r.candidates) take(strategy.candidates(x, now()));
      for (const auto& x : r.poses) take(strategy.pose(x, now()));
    }
    for (const auto& x : r.plans) take(strategy.plan(x, now()));
  }
  void start(FakeCell& cell) {
    take(strategy.robot_state(cell.state(), now()));
    take(strategy.control(msg::CellCommand::start, 1, now()));
  }
  // Answers the oldest request; false when none waits.
  bool step(FakeCell& cell) {
    if (!commands.empty()) {
      const auto c = commands.front();
      commands.pop_front();
      feed(cell.answer(c));
      return true;
    }
    if (!captures.empty()) {
      const auto c = captures.front();
      captures.pop_front();
      feed(cell.answer(c));
      return true;
    }
    return false;
  }
  // Steps until the next request to answer is a motion with a `kind` waypoint.
  void step_until(FakeCell& cell, msg::WaypointKind kind) {
    while (!(commands.size() == 1 && has_kind(commands.front(), kind))) {
      ASSERT_TRUE(step(cell)) << "no such motion";
    }
  }
  // Answers until the run is over (or `seconds` of clock passed).
  void run(FakeCell& cell, double seconds = 600, bool until_over = true) {
    const double end = t + seconds;
    while (t < end) {
      if (until_over && over()) return;
      if (!step(cell)) {
        t += 0.1;
        take(strategy.tick(now()));
      }
    }
  }
  bool over() const {
    return strategy.mode() == Mode::finished || strategy.mode() == Mode::fault ||
           strategy.mode() == Mode::waiting;
  }
  bool saw(const std::string& event) const {
    return std::any_of(events.begin(), events.end(),
                       [&](const Event& e) { return e.event == event; });
  }
  std::string control_answer() const {
    for (auto it = events.rbegin(); it != events.rend(); ++it) {
      if (it->event == "control") return it->detail;
    }
    return "";
  }

  Strategy strategy;
  bool standby_pair = false;  // two detectors and two pose-estimators
  double t = 0;
  std::vector<PickEntry> journaled;
  std::vector<RunEntry> runs;
  std::vector<msg::PickRecord> records;
  std::vector<FailedAttempt> failures;
  std::vector<Event> events;
  std::deque<msg::RobotCommand> commands;  // not answered yet
  std::deque<msg::CaptureRequest> captures;
  std::vector<msg::RobotCommand> sent_commands;
  std::vector<std::string> order;  // "J<id>" journal entries, "C<id>" commands, as emitted

 private:
  PickJournal* file_;
};

TEST(Geometry, TiltedViewsLookAtTheSamePointFromTheSameDistance) {
  auto g = test_geometry();
  g.rig_centre_in_camera = Eigen::Vector3d(0.05, 0, 0);  // a 100 mm baseline
  const Eigen::Vector3d target(0.1, -0.05, 0.06);
  for (const Tilt& tilt : Settings{}.tilts) {
    const auto camera = fine_camera(g, target, 0.5, &tilt);
    // The rig's centre, not the left camera, looks at the target.
    const Eigen::Vector3d seen = camera * (g.rig_centre_in_camera + Eigen::Vector3d(0, 0, 0.5));
    EXPECT_LT((seen - target).norm(), 1e-9);
    const double angle = std::acos(camera.linear().col(2).dot(Eigen::Vector3d(0, 0, -1)));
    EXPECT_NEAR(angle, std::abs(tilt.angle), 1e-9);
    // The flange carries the camera there through the hand-eye.
    const auto flange = flange_for_camera(g, camera);
    EXPECT_LT(((flange * g.camera_in_flange).matrix() - camera.matrix()).norm(), 1e-9);
  }
  const auto straight = fine_camera(g, target, 0.5, nullptr);
  // Looking down with image x along the bin's x: the left camera sits half a baseline to -x.
  EXPECT_LT((straight.translation() - (target + Eigen::Vector3d(-0.05, 0, 0.5))).norm(), 1e-9);
}

TEST(Geometry, ATippedFaceIsSeenAlongItsNormalUpToTheMostTilt) {
  auto g = test_geometry();
  g.rig_centre_in_camera = Eigen::Vector3d(0.05, 0, 0);
  g.bin.inner_size_x = g.bin.inner_size_y = 2;  // walls far away (see the next test)
  const Eigen::Vector3d target(0.1, -0.05, 0.06);
  const double deg = 3.14159265358979323846 / 180;
  const auto look = [&](const Eigen::Isometry3d& camera) { return camera.linear().col(2); };
  const auto seen = [&](const Eigen::Isometry3d& camera) {
    return camera * (g.rig_centre_in_camera + Eigen::Vector3d(0, 0, 0.5));
  };
  // Leaning 30° towards +x: the view looks back along the normal, from +x of the target.
  const Eigen::Vector3d normal(std::sin(30 * deg), 0, std::cos(30 * deg));
  const auto along = face_camera(g, target, 0.5, normal, 40 * deg);
  EXPECT_LT((look(along) + normal).norm(), 1e-9);
  EXPECT_LT((seen(along) - target).norm(), 1e-9);
  EXPECT_GT(along.translation().x(), target.x() + 0.2);
  // Leaning 60°: turned by the most tilt only, towards the normal.
  const Eigen::Vector3d steep(0, -std::sin(60 * deg), std::cos(60 * deg));
  const auto capped = face_camera(g, target, 0.5, steep, 40 * deg);
  EXPECT_NEAR(std::acos(-look(capped).z()), 40 * deg, 1e-9);
  EXPECT_NEAR(look(capped).y(), std::sin(40 * deg), 1e-9) << "turned towards the normal's side";
  EXPECT_LT((seen(capped) - target).norm(), 1e-9);
  // Straight up, or pointing away from the camera: the straight view.
  const auto straight = fine_camera(g, target, 0.5, nullptr);
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.3, 0, -0.9)}) {
    EXPECT_LT((face_camera(g, target, 0.5, n, 40 * deg).matrix() - straight.matrix()).norm(), 1e-9);
  }
}

// A face leaning towards a near wall: along its normal the camera would look at the wall's
// inside from beyond it (and the robot reach out of the cell); the view turns back until its
// line of sight passes 50 mm over the wall's top.
TEST(Geometry, AFaceLeaningTowardsANearWallIsSeenOverTheWall) {
  auto g = test_geometry();  // the bin 500 x 380 mm, walls 200 mm high, floor centre at 0
  g.rig_centre_in_camera = Eigen::Vector3d(0.05, 0, 0);
  const double deg = 3.14159265358979323846 / 180;
  const auto look = [&](const Eigen::Isometry3d& camera) { return camera.linear().col(2); };
  const auto centre = [&](const Eigen::Isometry3d& camera) {
    return Eigen::Vector3d(camera * g.rig_centre_in_camera);
  };
  const Eigen::Vector3d target(0, 0.13, 0.08);  // 60 mm from the +y wall
  const Eigen::Vector3d normal(0, std::sin(49 * deg), std::cos(49 * deg));
  const auto view = face_camera(g, target, 0.5, normal, 40 * deg);
  const double tilt = std::acos(-look(view).z());
  EXPECT_LT(tilt, 40 * deg);
  EXPECT_GT(tilt, 5 * deg);
  EXPECT_LT(look(view).y(), 0) << "still looking back along the normal, from the wall's side";
  EXPECT_LT(
      (centre(view) - (target + 0.5 * Eigen::Vector3d(0, std::sin(tilt), std::cos(tilt)))).norm(),
      1e-9);
  EXPECT_TRUE(sees_over_the_walls(g.bin, target, centre(view), 0.05));
  // 5 degrees more would have looked at the wall.
  const double more = tilt + 5 * deg;
  EXPECT_FALSE(sees_over_the_walls(
      g.bin, target, target + 0.5 * Eigen::Vector3d(0, std::sin(more), std::cos(more)), 0.05));
  // Leaning the other way, towards the middle of the bin: the whole 40 degrees.
  const Eigen::Vector3d inwards(0, -normal.y(), normal.z());
  EXPECT_NEAR(std::acos(-look(face_camera(g, target, 0.5, inwards, 40 * deg)).z()), 40 * deg, 1e-9);
  // Sight lines: inside the bin, or over the wall's top with room to spare.
  EXPECT_TRUE(sees_over_the_walls(g.bin, target, {0.1, 0.1, 0.5}, 0.05));
  EXPECT_TRUE(sees_over_the_walls(g.bin, target, {0, 0.4, 0.9}, 0.05));
  EXPECT_FALSE(sees_over_the_walls(g.bin, target, {0, 0.4, 0.3}, 0.05));
  // From beyond the wall's inner face there is no wall in front to look over.
  const Eigen::Vector3d on_wall(0, g.bin.inner_size_y / 2 + 0.005, 0.2);
  EXPECT_TRUE(sees_over_the_walls(g.bin, on_wall, {0, 0.4, 0.3}, 0.05));
}

// A face leaning away from the robot: along its normal the flange would leave the robot's
// workspace (which the robot refuses); the view turns back until the flange is within it.
TEST(Geometry, AFaceLeaningAwayFromTheRobotIsSeenFromWithinItsWorkspace) {
  auto g = test_geometry();
  g.rig_centre_in_camera = Eigen::Vector3d(0.05, 0, 0);
  g.bin.inner_size_x = g.bin.inner_size_y = 2;  // walls far away
  g.workspace_max = Eigen::Vector3d(0.35, 1, 1.5);
  const double deg = 3.14159265358979323846 / 180;
  const Eigen::Vector3d target(0.1, 0, 0.06);
  const Eigen::Vector3d normal(std::sin(40 * deg), 0, std::cos(40 * deg));
  const auto view = face_camera(g, target, 0.5, normal, 40 * deg);
  const double tilt = std::acos(-view.linear().col(2).z());
  EXPECT_GT(tilt, 5 * deg);
  EXPECT_LT(tilt, 40 * deg);
  EXPECT_LT(view.linear().col(2).x(), 0) << "still looking back along the normal";
  EXPECT_LE(flange_for_camera(g, view).translation().x(), 0.35);
  // 5 degrees more would have left the workspace; with room for the whole 40, all 40.
  g.workspace_max.x() = 1;
  const auto whole = face_camera(g, target, 0.5, normal, 40 * deg);
  EXPECT_NEAR(std::acos(-whole.linear().col(2).z()), 40 * deg, 1e-9);
  const Eigen::Isometry3d more = Eigen::Translation3d(target) *
                                 Eigen::AngleAxisd(5 * deg, Eigen::Vector3d::UnitY()) *
                                 Eigen::Translation3d(-target) * view;
  EXPECT_GT(flange_for_camera(g, more).translation().x(), 0.35);
}

// A tilted fine view whose flange would leave the workspace turns back (in 5 degree steps) until
// it is within it; a tilt towards a near wall, blocked at every angle, is not taken.
TEST(Geometry, ATiltedViewTurnsBackIntoReachOrIsNotTaken) {
  auto g = test_geometry();
  g.bin.inner_size_x = g.bin.inner_size_y = 2;  // walls far away
  const double deg = 3.14159265358979323846 / 180;
  const Eigen::Vector3d target(0.1, 0, 0.06);
  const Tilt tilt{'y', 30 * deg};
  const auto whole = tilted_camera(g, target, 0.5, tilt);
  ASSERT_TRUE(whole.has_value());
  EXPECT_TRUE(whole->isApprox(fine_camera(g, target, 0.5, &tilt), 1e-12));
  const double x_whole = flange_for_camera(g, *whole).translation().x();
  const double x_straight =
      flange_for_camera(g, fine_camera(g, target, 0.5, nullptr)).translation().x();
  ASSERT_GT(std::abs(x_whole - x_straight), 0.1);
  (x_whole > x_straight ? g.workspace_max.x() : g.workspace_min.x()) = (x_whole + x_straight) / 2;
  const auto in_workspace = [&](const Eigen::Isometry3d& camera) {
    const Eigen::Vector3d f = flange_for_camera(g, camera).translation();
    return (f.array() >= g.workspace_min.array()).all() &&
           (f.array() <= g.workspace_max.array()).all();
  };
  const auto less = tilted_camera(g, target, 0.5, tilt);
  ASSERT_TRUE(less.has_value());
  EXPECT_TRUE(in_workspace(*less));
  const double angle =
      Eigen::AngleAxisd(less->linear().transpose() * g.overview_camera.linear()).angle();
  EXPECT_GT(angle, 4 * deg);
  EXPECT_LT(angle, 26 * deg);
  EXPECT_NEAR(std::remainder(angle, 5 * deg), 0, 1e-9);
  const Tilt more{'y', angle + 5 * deg};
  EXPECT_FALSE(in_workspace(fine_camera(g, target, 0.5, &more))) << "turned back no further";
  const Tilt other_way{'y', -30 * deg};
  const auto away = tilted_camera(g, target, 0.5, other_way);
  ASSERT_TRUE(away.has_value());
  EXPECT_TRUE(away->isApprox(fine_camera(g, target, 0.5, &other_way), 1e-12));

  // 10 mm from the +y wall (the reference bin's): a tilt about x by a negative angle moves the
  // rig towards +y, and the wall hides the part at every angle down to 5 degrees.
  const auto walled = test_geometry();
  const Eigen::Vector3d by_wall(0, walled.bin.inner_size_y / 2 - 0.01, 0.02);
  EXPECT_FALSE(tilted_camera(walled, by_wall, 0.5, {'x', -15 * deg}).has_value());
  const Tilt from_wall{'x', 15 * deg};
  const auto clear = tilted_camera(walled, by_wall, 0.5, from_wall);
  ASSERT_TRUE(clear.has_value());
  EXPECT_TRUE(clear->isApprox(fine_camera(walled, by_wall, 0.5, &from_wall), 1e-12));
}

TEST(Geometry, APartRegisteredWithItsOwnFineDistanceIsSeenFromThere) {
  auto g = test_geometry();
  g.part_fine_distance["connecting_rod"] = 0.77;
  EXPECT_DOUBLE_EQ(fine_distance_of(g, "connecting_rod"), 0.77);
  EXPECT_DOUBLE_EQ(fine_distance_of(g, "wheel_hub"), g.fine_distance) << "the cell file's";
}

TEST(Segments, ViasGoWithThePhaseTheyLeadTo) {
  auto w = [](msg::WaypointKind k) {
    msg::Waypoint x;
    x.kind = k;
    return x;
  };
  using K = msg::WaypointKind;
  const auto s = segments_of({w(K::via), w(K::pre_grasp), w(K::grasp), w(K::lift), w(K::via),
                              w(K::via), w(K::place), w(K::via)});
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0].phase, "approach");
  EXPECT_EQ(s[0].waypoints.size(), 2u);
  EXPECT_EQ(s[1].phase, "grasp");
  EXPECT_EQ(s[2].phase, "lift");
  EXPECT_EQ(s[2].waypoints.size(), 1u);
  EXPECT_EQ(s[3].phase, "place");
  EXPECT_EQ(s[3].waypoints.size(), 4u);  // two vias before, one after
  EXPECT_EQ(reason_name("on_edge: near wall 2"), "on_edge");
  EXPECT_EQ(reason_name("flipped"), "flipped");
}

// The highest part first (nothing above it for the gripper to meet), whatever its score;
// priority: score takes the best match first.
TEST(Strategy, HighestCandidateFirstUnlessPriorityIsScore) {
  for (const Priority priority : {Priority::height, Priority::score}) {
    FakeCell cell(
        {{.id = 1, .score = 0.95, .height = 0.02}, {.id = 2, .score = 0.6, .height = 0.09}});
    Settings s;
    s.priority = priority;
    Harness h(s);
    h.start(cell);
    h.run(cell);
    EXPECT_EQ(h.strategy.end_reason(), "bin empty (2 picked)");
    EXPECT_EQ(cell.placed, priority == Priority::height ? (std::vector<std::uint32_t>{2, 1})
                                                        : (std::vector<std::uint32_t>{1, 2}));
  }
}

// A part the detector never names but the overview's surface shows standing on the floor:
// "parts left, none detected", not "bin empty". Without overview pairs the bin looks empty.
TEST(Strategy, APartOnlyTheOverviewSurfaceShowsLeavesTheBinNotEmpty) {
  for (const bool surface : {true, false}) {
    FakeCell cell({{.id = 1, .score = 0.9}, {.id = 2, .height = 0.06, .undetected = true}});
    Settings s;
    s.overview_surface = surface;
    Harness h(s);
    h.start(cell);
    h.run(cell);
    EXPECT_EQ(cell.placed, std::vector<std::uint32_t>{1});
    if (surface) {
      EXPECT_TRUE(h.saw("none_pickable"));
      EXPECT_EQ(h.strategy.end_reason(),
                "parts left, none detected: 50 points of the overview's surface up to 60 mm "
                "above the floor");
    } else {
      EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
    }
  }
  // Points on the floor or at the walls are no part.
  sim::Bin bin;
  const std::vector<msg::Vector3> floor_and_walls = {
      {0, 0, 0.005}, {0.245, 0, 0.15}, {0, -0.185, 0.1}, {0.1, 0.1, 0.03}};
  const auto standing = standing_on_floor(floor_and_walls, bin);
  EXPECT_EQ(standing.points, 1);
  EXPECT_DOUBLE_EQ(standing.max_height, 0.03);
}

TEST(Strategy, EmptiesATwoPartBinAndSaysBinEmpty) {
  FakeCell cell({{.id = 1, .score = 0.8}, {.id = 2, .score = 0.95}});
  Harness h;
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.mode(), Mode::finished);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (2 picked)");
  EXPECT_TRUE(h.saw("bin_empty"));
  EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{2, 1}));  // best score first
  ASSERT_EQ(h.records.size(), 2u);
  EXPECT_NE(h.records[0].pick_id, h.records[1].pick_id);
  for (const auto& r : h.records) {
    EXPECT_EQ(r.status, msg::Status::ok) << r.reason;
    EXPECT_EQ(r.grasp_id, 2u);
    EXPECT_EQ(r.grasp, "hub_outside");
    EXPECT_EQ(r.attempts, 1u);
    EXPECT_GE(r.finished_ns, r.started_ns);
  }
  // Rescan after every pick: three overviews (two picks, then the empty bin), and the empty
  // bin confirmed from two tilted ones.
  EXPECT_EQ(std::count_if(cell.captures.begin(), cell.captures.end(),
                          [](const auto& c) { return c.purpose == msg::CapturePurpose::overview; }),
            5);
  // Every robot command of a pick was journaled before it went out.
  for (const auto& e : h.journaled) {
    if (e.request_id == 0) continue;
    const auto j = std::find(h.order.begin(), h.order.end(), "J" + std::to_string(e.request_id));
    const auto c = std::find(h.order.begin(), h.order.end(), "C" + std::to_string(e.request_id));
    ASSERT_NE(c, h.order.end());
    EXPECT_LT(j, c);
  }
  // The per-pick report: score and stage times.
  const auto placed = std::find_if(h.events.begin(), h.events.end(),
                                   [](const Event& e) { return e.event == "placed"; });
  ASSERT_NE(placed, h.events.end());
  EXPECT_NE(placed->detail.find("score 0.950"), std::string::npos) << placed->detail;
  EXPECT_NE(placed->detail.find("detect"), std::string::npos);
  EXPECT_NE(placed->detail.find("grasp 2 hub_outside"), std::string::npos);
  EXPECT_EQ(h.records[0].candidate_id, 2u);
  EXPECT_EQ(h.records[0].candidate_score, 0.95);
  // The plan is executed phase by phase: approach, grasp, lift, place per pick.
  int grasps = 0;
  for (const auto& c : h.sent_commands) grasps += has_kind(c, msg::WaypointKind::grasp);
  EXPECT_EQ(grasps, 2);
}

// Hot standby (DESIGN §6): the first reply of a request id is used, the standby's second one
// changes nothing; the bin is emptied as with one instance of each.
TEST(Strategy, AStandbyPairsSecondRepliesChangeNothing) {
  FakeCell cell({{.id = 1, .score = 0.8}, {.id = 2, .score = 0.95}});
  Harness h;
  h.standby_pair = true;
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (2 picked)");
  EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{2, 1}));
  ASSERT_EQ(h.records.size(), 2u);
  for (const auto& r : h.records) EXPECT_EQ(r.attempts, 1u);
  int grasps = 0;
  for (const auto& c : h.sent_commands) grasps += has_kind(c, msg::WaypointKind::grasp);
  EXPECT_EQ(grasps, 2);
  EXPECT_EQ(cell.captures.size(), 5u + 2u);  // as with one instance: 5 overviews, 2 fine views
}

// A part the straight overview misses (here: the second overview's) is found from a tilted one;
// the bin is empty only when the straight view and both tilted ones see nothing.
TEST(Strategy, AnEmptyOverviewIsConfirmedFromTiltedViewsBeforeTheBinIsEmpty) {
  FakeCell cell({{.id = 1, .score = 0.9}, {.id = 2, .score = 0.8, .hidden_in_overviews = {2}}});
  Harness h;
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (2 picked)");
  EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{1, 2}));
  const auto overviews = [](const FakeCell& c) {
    return std::count_if(c.captures.begin(), c.captures.end(),
                         [](const auto& k) { return k.purpose == msg::CapturePurpose::overview; });
  };
  // Overviews: 1 and 2 seen; none seen (2 hidden); 2 seen tilted, picked; none; none tilted
  // twice.
  EXPECT_EQ(overviews(cell), 6);
  // The tilted view looks at the bin floor's centre, 15 degrees about the camera's x.
  const auto g = test_geometry();
  const Tilt tilt{'x', 15 * std::numbers::pi / 180};
  const Eigen::Isometry3d tilted = overview_view(g, &tilt);
  const Eigen::Vector3d centre = g.overview_camera * Eigen::Vector3d(0, 0, g.overview_distance);
  EXPECT_LT((tilted * Eigen::Vector3d(0, 0, g.overview_distance) - centre).norm(), 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(tilted.linear().transpose() * g.overview_camera.linear()).angle(),
              tilt.angle, 1e-12);
  EXPECT_TRUE(overview_view(g, nullptr).isApprox(g.overview_camera));
  const Eigen::Isometry3d flange = flange_for_camera(g, tilted);
  EXPECT_TRUE(std::any_of(h.sent_commands.begin(), h.sent_commands.end(), [&](const auto& c) {
    return c.waypoints.size() == 1 &&
           geometry::from_msg(c.waypoints[0].flange_pose).isApprox(flange, 1e-9);
  })) << "the robot took the camera to the tilted overview";
  // A look the robot refuses (out of its workspace) is skipped: the next one is taken.
  FakeCell walled({{.id = 1, .score = 0.9}});
  walled.max_flange_x = 0.3;
  Settings six;
  six.tilted_overviews = 6;
  Harness hw(six);
  hw.start(walled);
  hw.run(walled);
  EXPECT_EQ(hw.strategy.end_reason(), "bin empty (1 picked)");
  EXPECT_EQ(overviews(walled), 7) << "the pick's, the empty one, then five of the six looks";
  EXPECT_EQ(
      std::count_if(hw.events.begin(), hw.events.end(),
                    [](const Event& e) { return e.detail.rfind("tilted look skipped", 0) == 0; }),
      1);
  // With tilted_overviews 0 the first empty overview ends the run.
  Settings at_once;
  at_once.tilted_overviews = 0;
  FakeCell lone({{.id = 1, .score = 0.9}});
  Harness h0(at_once);
  h0.start(lone);
  h0.run(lone);
  EXPECT_EQ(std::count_if(lone.captures.begin(), lone.captures.end(),
                          [](const auto& c) { return c.purpose == msg::CapturePurpose::overview; }),
            2);
}

TEST(Strategy, PoseFailureTiltsTheCameraThenTakesTheNextCandidate) {
  // 3 never gives a pose; 2 gives one from its third view; 1 at once.
  FakeCell cell({{.id = 1, .score = 0.7},
                 {.id = 2, .score = 0.8, .pose_from_view = 3},
                 {.id = 3, .score = 0.9, .pose_from_view = 0}});
  Settings s;
  s.rescan = Rescan::when_spent;
  Harness h(s);
  h.start(cell);
  h.run(cell);
  ASSERT_GE(h.records.size(), 3u);
  EXPECT_EQ(h.records[0].status, msg::Status::failed);
  EXPECT_EQ(h.records[0].attempts, 9u);  // straight down, then the eight tilts
  EXPECT_EQ(h.records[0].reason.rfind("pose_failed: ", 0), 0u) << h.records[0].reason;
  EXPECT_EQ(h.records[1].status, msg::Status::ok);
  EXPECT_EQ(h.records[1].attempts, 3u);
  EXPECT_EQ(h.records[2].status, msg::Status::ok);
  EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{2, 1}));
  // A failed view of each candidate saved: 5 of part 3, 2 of part 2, then part 3 again.
  ASSERT_GE(h.failures.size(), 7u);
  EXPECT_EQ(h.failures[0].attempt, 1u);
  EXPECT_EQ(h.failures[4].attempt, 5u);
  EXPECT_EQ(h.failures[0].candidates.size(), 3u);
  ASSERT_TRUE(h.failures[0].pose.has_value());
  EXPECT_EQ(h.failures[0].pose->reason, "3 features needed, 1 found");
  EXPECT_TRUE(h.saw("tilt"));
  // Part 3 is left: seen again, fails again, nothing touched since: not pickable.
  EXPECT_EQ(h.strategy.mode(), Mode::finished);
  EXPECT_EQ(h.strategy.end_reason(), "parts left, none pickable: pose_failed 1");
  EXPECT_TRUE(h.saw("none_pickable"));
}

// The robot's workspace ends just beyond the straight view's flange in +x: the tilts that
// would leave it there (one of each pair about y) are not sent; the rest are.
TEST(Strategy, ATiltOutOfTheRobotsReachIsSkippedNotSent) {
  auto g = test_geometry();
  const Eigen::Vector3d target(0.1, 0.05, 0.05);  // FakeCell's candidate 1
  g.workspace_max.x() =
      flange_for_camera(g, fine_camera(g, target, g.fine_distance, nullptr)).translation().x() +
      0.01;
  FakeCell cell({{.id = 1, .score = 0.9, .pose_from_view = 0}});
  cell.max_flange_x = g.workspace_max.x();
  Harness h({}, {}, nullptr, g);
  h.start(cell);
  h.run(cell);
  ASSERT_FALSE(h.records.empty());
  EXPECT_EQ(h.records[0].status, msg::Status::failed);
  EXPECT_EQ(h.records[0].reason.rfind("pose_failed: ", 0), 0u) << h.records[0].reason;
  const auto fine_views =
      std::count_if(cell.captures.begin(), cell.captures.end(),
                    [](const auto& c) { return c.purpose == msg::CapturePurpose::fine; });
  const auto with = [&](const std::string& text) {
    return std::count_if(h.events.begin(), h.events.end(),
                         [&](const Event& e) { return e.detail.find(text) != std::string::npos; });
  };
  EXPECT_GT(with("view 3 tilted -15.0 deg about x"), 0);
  EXPECT_EQ(with("turned back"), 0) << "out of reach at every angle: skipped, not turned back";
  const auto picks = static_cast<std::ptrdiff_t>(h.records.size());
  EXPECT_EQ(fine_views, picks * (1 + 6)) << "straight, then six of the eight tilts, each pick";
  EXPECT_EQ(std::count_if(h.events.begin(), h.events.end(),
                          [](const Event& e) {
                            return e.detail.find("skipped: every tilt about y") !=
                                   std::string::npos;
                          }),
            picks * 2);
}

TEST(Strategy, ALeaningCandidateIsSeenAlongItsFaceNormalWhenTheStraightViewFails) {
  // 1 leans 50° and gives a pose from its second view (turned 40°, the most); 2 lies flat
  // (its normal known); 3 leans and never gives a pose: one view more than a flat part.
  FakeCell cell({{.id = 1,
                  .score = 0.9,
                  .height = 0.1,
                  .pose_from_view = 2,
                  .face_normal = {0.766, 0, 0.643}},
                 {.id = 2, .score = 0.8, .face_normal = {0, 0, 1}},
                 {.id = 3,
                  .score = 0.7,
                  .height = 0.01,
                  .pose_from_view = 0,
                  .face_normal = {0, 0.5, 0.866}}});
  Settings s;
  s.rescan = Rescan::when_spent;
  Harness h(s);
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{1, 2}));
  std::vector<double> view_tilts_deg;
  for (const auto& c : h.sent_commands) {
    if (c.waypoints.size() != 1 || c.waypoints[0].kind != msg::WaypointKind::via) continue;
    const auto flange = geometry::from_msg(c.waypoints[0].flange_pose);
    const Eigen::Vector3d look = (flange * test_geometry().camera_in_flange).linear().col(2);
    view_tilts_deg.push_back(std::acos(-look.z()) * 180 / 3.14159265358979323846);
  }
  // The overview, 1 straight down, then along its normal; 2 straight down.
  ASSERT_GE(view_tilts_deg.size(), 5u);
  EXPECT_NEAR(view_tilts_deg[1], 0, 1e-6);
  EXPECT_NEAR(view_tilts_deg[2], 40, 1e-6);
  EXPECT_NEAR(view_tilts_deg[4], 0, 1e-6);
  const auto tilt = std::find_if(h.events.begin(), h.events.end(),
                                 [](const Event& e) { return e.event == "tilt"; });
  ASSERT_NE(tilt, h.events.end());
  EXPECT_NE(tilt->detail.find("view 2 along the face's normal, tilted 40.0 deg"), std::string::npos)
      << tilt->detail;
  ASSERT_GE(h.records.size(), 3u);
  EXPECT_EQ(h.records[0].attempts, 2u);
  EXPECT_EQ(h.records[2].status, msg::Status::failed);
  EXPECT_EQ(h.records[2].attempts, 10u) << "straight down, along the normal, the eight tilts";
}

TEST(Strategy, AllRefusedIsPartsLeftNonePickableWithTheReasonsCounted) {
  FakeCell cell(
      {{.id = 1, .score = 0.9, .refusal = "on_edge: near wall 2, neither approach clears it"},
       {.id = 2, .score = 0.8, .refusal = "flipped: every approach from below"},
       {.id = 3, .score = 0.7, .refusal = "on_edge: near wall 0"}});
  Harness h;
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.mode(), Mode::finished);
  EXPECT_EQ(h.strategy.end_reason(), "parts left, none pickable: flipped 1, on_edge 2");
  // Nothing was touched: the overview and its two tilted re-looks (tilted_when_none_pickable)
  // see the same three, refused each time; no grasp.
  EXPECT_EQ(std::count_if(cell.captures.begin(), cell.captures.end(),
                          [](const auto& c) { return c.purpose == msg::CapturePurpose::overview; }),
            3);
  ASSERT_EQ(h.records.size(), 9u);
  for (const auto& r : h.records) EXPECT_EQ(r.status, msg::Status::rejected);
  EXPECT_EQ(h.records[0].reason, "on_edge: near wall 2, neither approach clears it");
  EXPECT_EQ(cell.captures.front().purpose, msg::CapturePurpose::overview);
  for (const auto& c : h.sent_commands) EXPECT_FALSE(has_kind(c, msg::WaypointKind::grasp));
  EXPECT_EQ(h.failures.size(), 9u);
  ASSERT_TRUE(h.failures[0].plan.has_value());
}

// "None pickable" counts every part that failed since the pile was last touched, one per
// place: 1 is refused in the straight overview and hidden from the tilted looks, 2 is seen
// only by the first tilted look and gives no pose, 3 fails in every look.
TEST(Strategy, NonePickableReportsEveryPlaceThatFailedSinceThePileWasTouched) {
  FakeCell cell(
      {{.id = 1, .score = 0.9, .refusal = "on_edge: near wall 2", .hidden_in_overviews = {2, 3}},
       {.id = 2, .score = 0.8, .pose_from_view = 0, .hidden_in_overviews = {1, 3}},
       {.id = 3, .score = 0.7, .refusal = "flipped: every approach from below"}});
  Harness h;
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.mode(), Mode::finished);
  EXPECT_EQ(h.strategy.end_reason(),
            "parts left, none pickable: flipped 1, on_edge 1; pose_failed 1");
  EXPECT_TRUE(cell.placed.empty());
}

// tilted_when_none_pickable: a part the straight overview sees but cannot pick, while another
// is seen only tilted: the tilted look finds it; "none pickable" at last, after two tilted
// looks that pick nothing. Overviews: straight (1 refused), tilted (2 picked), straight,
// tilted, tilted. A part refused for touching the surface measured around it is tried again
// by a tilted look at the same pile only where that measures as much around it; after a grasp
// touched the pile, from the next straight overview.
TEST(Strategy, AllFailedTheTiltedOverviewFindsAnotherPart) {
  struct Case {
    std::string refusal;
    std::vector<int> measured_in_overviews;
    long tries_of_1;
  };
  const std::string surface = "collision_surface: jaw touches the measured surface";
  for (const auto& [refusal, measured, tries_of_1] :
       {Case{"on_edge: near wall 1", {}, 5}, Case{surface, {1, 2, 3, 4, 5}, 5},
        Case{surface, {1, 3}, 2}}) {
    FakeCell cell({{.id = 1, .score = 0.9, .refusal = refusal, .measured_in_overviews = measured},
                   {.id = 2, .score = 0.8, .hidden_in_overviews = {1}}});
    Settings s;
    s.tilted_when_none_pickable = true;
    Harness h(s);
    h.start(cell);
    h.run(cell);
    EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{2})) << refusal;
    EXPECT_EQ(h.strategy.end_reason(), "parts left, none pickable: " + reason_name(refusal) + " 1");
    EXPECT_EQ(
        std::count_if(cell.captures.begin(), cell.captures.end(),
                      [](const auto& c) { return c.purpose == msg::CapturePurpose::overview; }),
        5)
        << refusal;
    EXPECT_EQ(std::count_if(h.records.begin(), h.records.end(),
                            [](const auto& r) { return r.candidate_id == 1; }),
              tries_of_1)
        << refusal << ", measured in " << measured.size() << " overviews";
  }
}

TEST(Strategy, DeadPoseEstimatorIsResentWithTheSameIdThenTheFailureBranch) {
  FakeCell cell({{.id = 1}});
  cell.pose_estimator_dead = true;
  Settings s;
  s.tries = 3;
  s.pose_deadline = 2;
  s.tilts = {{'x', 0.26}};
  s.tilted_overviews = 0;
  Harness h(s);
  h.start(cell);
  h.run(cell, 120);
  // Two views of the one candidate, each sent 3 times with one id, then the list is spent.
  ASSERT_EQ(cell.captures.size(), 1u + 6u);
  for (int view = 0; view < 2; ++view) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(cell.captures[1 + view * 3 + k].header.request_id,
                cell.captures[1 + view * 3].header.request_id);
    }
  }
  EXPECT_NE(cell.captures[1].header.request_id, cell.captures[4].header.request_id);
  ASSERT_EQ(h.records.size(), 1u);
  EXPECT_EQ(h.records[0].reason.rfind("pose_failed: no PoseEstimate", 0), 0u)
      << h.records[0].reason;
  EXPECT_EQ(h.strategy.end_reason(), "parts left, none pickable: pose_failed 1");
  EXPECT_LT(h.t, 60);  // 6 deadlines of 2 s, not forever
}

TEST(Strategy, DeadDetectorEndsTheRunAfterTheFailedOverviews) {
  FakeCell cell({{.id = 1}});
  cell.detector_dead = true;
  Settings s;
  s.tries = 2;
  s.overview_deadline = 1;
  s.max_failed_overviews = 2;
  Harness h(s);
  h.start(cell);
  h.run(cell, 120);
  EXPECT_EQ(h.strategy.mode(), Mode::finished);
  EXPECT_EQ(h.strategy.end_reason().rfind("overview failed 2 times in a row: no Candidates", 0), 0u)
      << h.strategy.end_reason();
  ASSERT_EQ(cell.captures.size(), 4u);
  EXPECT_EQ(cell.captures[0].header.request_id, cell.captures[1].header.request_id);
  EXPECT_NE(cell.captures[1].header.request_id, cell.captures[2].header.request_id);
}

TEST(Strategy, DeadGatewayEndsTheRunWithoutHanging) {
  FakeCell cell({{.id = 1}});
  cell.gateway_dead = true;
  Settings s;
  s.tries = 3;
  s.move_deadline = 5;
  Harness h(s);
  h.start(cell);
  h.run(cell, 120);
  EXPECT_EQ(h.strategy.mode(), Mode::finished);
  EXPECT_NE(h.strategy.end_reason().find("no result for request"), std::string::npos);
  ASSERT_EQ(cell.commands.size(), 3u);
  EXPECT_EQ(cell.commands[0], cell.commands[2]);  // the same request, resent
  EXPECT_LT(h.t, 20);
}

TEST(Strategy, CollisionStopsAndNothingMovesUntilAck) {
  FakeCell cell({{.id = 1}, {.id = 2, .score = 0.5}});
  cell.collide_on = "approach";
  Harness h;
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.mode(), Mode::fault);
  EXPECT_TRUE(h.saw("fault"));
  ASSERT_EQ(h.records.size(), 1u);
  EXPECT_EQ(h.records[0].status, msg::Status::failed);
  EXPECT_EQ(h.records[0].reason.rfind("fault: ", 0), 0u) << h.records[0].reason;
  const auto moves = cell.commands.size();
  h.run(cell, 60, false);
  h.take(h.strategy.control(msg::CellCommand::start, 2, h.now()));
  EXPECT_EQ(h.control_answer().rfind("refused", 0), 0u) << h.control_answer();
  h.take(h.strategy.control(msg::CellCommand::resume, 3, h.now()));
  h.run(cell, 10, false);
  EXPECT_EQ(cell.commands.size(), moves);  // nothing moved
  // The robot still reports the collision: ack is refused.
  h.take(h.strategy.robot_state(cell.state(), h.now()));
  h.take(h.strategy.control(msg::CellCommand::ack, 4, h.now()));
  EXPECT_EQ(h.control_answer().rfind("refused", 0), 0u);
  EXPECT_EQ(h.strategy.mode(), Mode::fault);
  // Cleared at the controller, acknowledged, started: the cell moves again and finishes.
  cell.clear_fault();
  h.take(h.strategy.robot_state(cell.state(), h.now()));
  h.take(h.strategy.control(msg::CellCommand::ack, 5, h.now()));
  EXPECT_EQ(h.strategy.mode(), Mode::waiting);
  EXPECT_EQ(cell.commands.size(), moves);
  h.take(h.strategy.control(msg::CellCommand::start, 6, h.now()));
  h.run(cell);
  EXPECT_GT(cell.commands.size(), moves);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (2 picked)");
}

TEST(Strategy, FaultStateAloneStopsTheRun) {
  FakeCell cell({{.id = 1}});
  Harness h;
  h.start(cell);
  auto faulted = cell.state();
  faulted.fault = true;
  faulted.fault_reason = "EMERGENCY_STOP";
  h.take(h.strategy.robot_state(faulted, h.now()));
  EXPECT_EQ(h.strategy.mode(), Mode::fault);
  EXPECT_NE(h.strategy.status().find("EMERGENCY_STOP"), std::string::npos);
  // A link that is down is no fault of the robot's: it does not stop the cell.
  FakeCell cell2({{.id = 1}});
  Harness h2;
  h2.start(cell2);
  auto down = cell2.state();
  down.connected = false;
  down.fault = true;
  down.fault_reason = "controller link down: connection refused";
  h2.take(h2.strategy.robot_state(down, h2.now()));
  EXPECT_EQ(h2.strategy.mode(), Mode::running);
}

TEST(Strategy, PauseFinishesTheMotionAndHoldsResumeContinues) {
  FakeCell cell({{.id = 1}});
  Harness h;
  h.start(cell);
  ASSERT_EQ(h.commands.size(), 1u);  // the move to the overview pose is out
  h.take(h.strategy.control(msg::CellCommand::pause, 2, h.now()));
  EXPECT_EQ(h.strategy.mode(), Mode::paused);
  EXPECT_EQ(h.control_answer(), "paused");
  h.run(cell, 30, false);  // the move finishes; then nothing is sent however long
  EXPECT_EQ(cell.commands.size(), 1u);
  EXPECT_TRUE(cell.captures.empty());
  EXPECT_NE(h.strategy.status().find("holding"), std::string::npos) << h.strategy.status();
  h.take(h.strategy.control(msg::CellCommand::resume, 3, h.now()));
  EXPECT_EQ(h.strategy.mode(), Mode::running);
  EXPECT_EQ(h.captures.size(), 1u);  // the overview capture goes out now
  EXPECT_EQ(h.strategy.status(), "running: overview: capturing");
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
}

TEST(Strategy, StopBeforeTheGraspEndsAfterTheMotionStopInTheBinPlacesFirst) {
  {
    FakeCell cell({{.id = 1}, {.id = 2}});
    Harness h;
    h.start(cell);
    h.step_until(cell, msg::WaypointKind::pre_grasp);  // the approach is out: stop
    h.take(h.strategy.control(msg::CellCommand::stop, 2, h.now()));
    EXPECT_EQ(h.strategy.mode(), Mode::stopping);
    h.run(cell);
    EXPECT_EQ(h.strategy.mode(), Mode::finished);
    EXPECT_EQ(h.strategy.end_reason(), "stopped by the operator");
    EXPECT_TRUE(cell.placed.empty());
    for (const auto& c : h.sent_commands) EXPECT_FALSE(has_kind(c, msg::WaypointKind::grasp));
    ASSERT_EQ(h.records.size(), 1u);
    EXPECT_EQ(h.records[0].reason, "stopped: by the operator");
  }
  {
    FakeCell cell({{.id = 1}, {.id = 2}});
    Harness h;
    h.start(cell);
    h.step_until(cell, msg::WaypointKind::grasp);
    h.take(h.strategy.control(msg::CellCommand::stop, 2, h.now()));
    h.run(cell);
    EXPECT_EQ(h.strategy.end_reason(), "stopped by the operator");
    EXPECT_EQ(cell.placed.size(), 1u);  // the part in the gripper was placed
    ASSERT_EQ(h.records.size(), 1u);
    EXPECT_EQ(h.records[0].status, msg::Status::ok);
  }
}

TEST(Strategy, MissedGraspBacksOutAlongTheLiftAndLooksAgain) {
  FakeCell cell({{.id = 1, .slips = true}});
  Harness h;
  h.start(cell);
  h.run(cell);
  ASSERT_GE(h.records.size(), 1u);
  EXPECT_EQ(h.records[0].reason, "missed: the gripper closed on nothing");
  EXPECT_TRUE(h.saw("retreat"));
  // The pile was touched: looked at again, up to max_fruitless_overviews, then not pickable.
  EXPECT_EQ(h.strategy.end_reason(), "parts left, none pickable: missed 1");
  EXPECT_EQ(h.records.size(), 3u);
}

TEST(Journal, RestartNeverReusesAPickIdAndContinuesTheOpenPick) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/sequencer-1.jsonl";
  std::uint64_t first_pick = 0;
  std::uint64_t grasp_request = 0;
  {
    PickJournal journal(path);
    FakeCell cell({{.id = 1, .score = 0.9}, {.id = 2, .score = 0.8}});
    Harness h({}, journal.recovered(), &journal);
    h.start(cell);
    // Run until the grasp command is out, then "crash" before it is answered.
    h.step_until(cell, msg::WaypointKind::grasp);
    first_pick = h.journaled.back().pick_id;
    grasp_request = h.commands.front().header.request_id;
    // The gateway did run it (the robot holds the part), but the answer never came back.
    cell.answer(h.commands.front());
    ASSERT_TRUE(cell.state().holding_part);
    std::ofstream(path, std::ios::app) << "{\"pick\": 99, \"sta";  // torn by the crash
    // The restarted sequencer: the same pick goes on, the grasp request resent as it was.
    PickJournal reopened(path);
    ASSERT_TRUE(reopened.recovered().open.has_value());
    EXPECT_EQ(reopened.recovered().open->pick_id, first_pick);
    EXPECT_EQ(reopened.recovered().open->state, "grasp");
    Harness r({}, reopened.recovered(), &reopened);
    // The fake gateway remembers: the same id gets the first result (DESIGN §6).
    r.start(cell);
    ASSERT_EQ(r.commands.size(), 1u);
    EXPECT_EQ(r.commands.front().header.request_id, grasp_request);
    r.commands.pop_front();
    auto again = cell.state();
    msg::RobotCommandResult first;
    first.header.request_id = grasp_request;
    r.take(r.strategy.command_result(first, r.now()));
    r.take(r.strategy.robot_state(again, r.now()));
    r.run(cell);
    EXPECT_EQ(r.strategy.end_reason(), "bin empty (2 picked)");
    ASSERT_EQ(r.records.size(), 2u);
    EXPECT_EQ(r.records[0].pick_id, first_pick);  // continued, not a new pick
    EXPECT_EQ(r.records[0].status, msg::Status::ok);
    EXPECT_GT(r.records[1].pick_id, first_pick);
    // Only one grasp of the first part: the resend was answered, not run again.
    EXPECT_EQ(cell.placed, (std::vector<std::uint32_t>{1, 2}));
  }
  // A third start: every pick id so far is above, request ids too.
  PickJournal third(path);
  EXPECT_GE(third.recovered().last_pick_id, first_pick + 1);
  EXPECT_FALSE(third.recovered().open.has_value());
  ASSERT_TRUE(third.recovered().last_closed.has_value());
  FakeCell cell({{.id = 5}});
  Harness h({}, third.recovered());
  h.start(cell);
  h.run(cell);
  ASSERT_EQ(h.records.size(), 1u);
  EXPECT_GT(h.records[0].pick_id, third.recovered().last_pick_id);
  EXPECT_GT(h.sent_commands.front().header.request_id, third.recovered().last_request_id);
}

TEST(Journal, AnOpenPickBeforeTheGraspGoesOnUnderItsIdAfterARestart) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/j.jsonl";
  PickEntry e;
  e.pick_id = 7;
  e.state = "fine_search";
  e.request_id = 1234;
  e.attempt = 2;
  e.record.pick_id = 7;
  e.record.part = "wheel_hub";
  e.record.started_ns = 1'700'000'000'000'000'000;
  {
    PickJournal j(path);
    j.append({e});
  }
  PickJournal j(path);
  ASSERT_TRUE(j.recovered().open.has_value());
  EXPECT_EQ(*j.recovered().open, e);
  FakeCell cell({{.id = 1}});
  Harness h({}, j.recovered());
  h.start(cell);
  h.run(cell);
  EXPECT_TRUE(h.saw("recover"));
  // Nothing touched the part: a new look, and its first candidate is pick 7, started when
  // pick 7 did. One part, one record.
  ASSERT_EQ(h.records.size(), 1u);
  EXPECT_EQ(h.records[0].pick_id, 7u);
  EXPECT_EQ(h.records[0].status, msg::Status::ok);
  EXPECT_EQ(h.records[0].started_ns, e.record.started_ns);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
}

TEST(Journal, AnOpenPickAtTheLiftWithAnEmptyGripperIsClosedAsDropped) {
  PickEntry e;
  e.pick_id = 4;
  e.state = "lift";
  e.request_id = 555;
  e.record.pick_id = 4;
  e.record.part = "wheel_hub";
  msg::Waypoint up;
  up.flange_pose.position = {0, 0, 1.0};
  e.segments = {{"approach", {up}}, {"grasp", {up}}, {"lift", {up}}, {"place", {up}}};
  e.segment = 2;
  FakeCell cell({{.id = 1}});
  ASSERT_FALSE(cell.state().holding_part);
  Harness h({}, JournalContents{.last_pick_id = 4, .last_request_id = 555, .open = e});
  h.start(cell);
  ASSERT_GE(h.records.size(), 1u);
  EXPECT_EQ(h.records[0].pick_id, 4u);
  EXPECT_EQ(h.records[0].reason.rfind("dropped: ", 0), 0u) << h.records[0].reason;
  for (const auto& c : h.sent_commands) EXPECT_NE(c.header.request_id, 555u) << "no lift again";
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
}

TEST(Strategy, AMotionTheGatewayStoppedForSilenceGoesOnUnderANewId) {
  FakeCell cell({{.id = 1}});
  Harness h;
  h.start(cell);
  h.step_until(cell, msg::WaypointKind::grasp);
  const auto stopped = h.commands.front();
  h.commands.pop_front();
  msg::RobotCommandResult r;
  r.header.request_id = stopped.header.request_id;
  r.status = msg::Status::failed;
  r.reason = std::string(msg::kInterruptedMotion) +
             " (the sequencer fell silent); MOVE_LINEAR 9: STOPPED: stopped by STOP";
  h.take(h.strategy.command_result(r, h.now()));
  EXPECT_TRUE(h.saw("resume"));
  ASSERT_EQ(h.commands.size(), 1u);
  EXPECT_NE(h.commands.front().header.request_id, stopped.header.request_id);
  EXPECT_EQ(h.commands.front().waypoints, stopped.waypoints);
  EXPECT_EQ(h.journaled.back().request_id, h.commands.front().header.request_id)
      << "journaled before it goes out";
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
  ASSERT_EQ(h.records.size(), 1u);
  EXPECT_EQ(h.records[0].status, msg::Status::ok);
}

TEST(Strategy, ARestartedPeerGetsThePendingRequestAgainWithoutWaitingItsDeadline) {
  FakeCell cell({{.id = 1}});
  cell.detector_dead = true;
  Harness h;
  h.start(cell);
  while (h.step(cell)) {
  }
  ASSERT_EQ(cell.captures.size(), 1u);  // the overview's, which no detector answered
  const auto first = cell.captures.front().header.request_id;
  cell.detector_dead = false;  // restarted
  h.take(h.strategy.peer_ready("detector-1", h.now()));
  h.t += 0.5;
  h.take(h.strategy.tick(h.now()));
  ASSERT_EQ(h.captures.size(), 1u);
  EXPECT_EQ(h.captures.front().header.request_id, first) << "the same request again";
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
  // Not a try: no deadline ran out before the restarted detector answered.
  for (const auto& ev : h.events) EXPECT_NE(ev.detail.rfind("try ", 0), 0u) << ev.detail;
}

TEST(Journal, LinesRoundTrip) {
  PickEntry e;
  e.pick_id = 3;
  e.state = "lift";
  e.request_id = 99;
  e.attempt = 2;
  e.record.pick_id = 3;
  e.record.part = "brake_disc";
  e.record.offset = {0.001, 0.002, 0.003, 0.1, 0.2, 0.3};
  e.record.grasp = "hub_outside";
  e.record.candidate_id = 4;
  e.record.candidate_score = 0.87;
  e.record.detect_ms = 12.5;
  e.record.pose_ms = 30.25;
  e.record.grasp_ms = 4.125;
  msg::Waypoint w;
  w.kind = msg::WaypointKind::lift;
  w.flange_pose.position = {0.1, 0.2, 0.3};
  w.gripper = msg::GripperAction::open;
  w.gripper_opening = 0.05;
  w.speed = 0.2;
  e.segments = {{"approach", {w}}, {"lift", {w, w}}};
  e.segment = 1;
  const auto back = from_line(to_line(e));
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back, e);
  EXPECT_FALSE(from_line("{\"pick\": 1}").has_value());
  EXPECT_FALSE(from_line("not json").has_value());

  const RunEntry run{4, "paused", 11};
  const auto run_back = run_from_line(to_line(run));
  ASSERT_TRUE(run_back.has_value());
  EXPECT_EQ(*run_back, run);
  // Neither kind of line is taken for the other.
  EXPECT_FALSE(from_line(to_line(run)).has_value());
  EXPECT_FALSE(run_from_line(to_line(e)).has_value());
}

TEST(Journal, ARunARestartInterruptedGoesOnWithItsCountWhateverAutostartSays) {
  const testkit::TempDir dir;
  const auto path = dir.path() + "/sequencer-1.jsonl";
  Settings s;
  s.max_picks = 3;
  s.autostart = false;
  FakeCell cell({{.id = 1}, {.id = 2}, {.id = 3}, {.id = 4}, {.id = 5}});
  {
    PickJournal journal(path);
    Harness h(s, journal.recovered(), &journal);
    h.start(cell);
    // Two parts placed, then a crash.
    while (h.records.size() < 2) {
      if (!h.step(cell)) {
        h.t += 0.1;
        h.take(h.strategy.tick(h.now()));
      }
    }
    ASSERT_FALSE(h.runs.empty());
    EXPECT_EQ(h.runs.back(), (RunEntry{1, "running", 2}));
  }
  // Opened twice: the compacted journal keeps the run.
  { const PickJournal compacting(path); }
  PickJournal reopened(path);
  ASSERT_TRUE(reopened.recovered().run.has_value());
  EXPECT_EQ(*reopened.recovered().run, (RunEntry{1, "running", 2}));
  Harness r(s, reopened.recovered(), &reopened);
  r.take(r.strategy.robot_state(cell.state(), r.now()));
  r.take(r.strategy.startup(r.now()));
  EXPECT_TRUE(r.saw("run_resumed"));
  EXPECT_EQ(r.strategy.mode(), Mode::running) << "autostart off, yet the run goes on";
  r.run(cell);
  // max_picks counts the picks before the crash: one more, not three.
  EXPECT_EQ(r.strategy.end_reason(), "max picks reached (3 picked)");
  EXPECT_EQ(r.records.size(), 1u);
  EXPECT_EQ(cell.parts().size(), 2u);
  ASSERT_FALSE(r.runs.empty());
  EXPECT_EQ(r.runs.back(), (RunEntry{1, "ended", 3}));

  // A run that ended is not gone on with: without autostart the next start waits.
  PickJournal third(path);
  Harness w(s, third.recovered(), &third);
  w.take(w.strategy.robot_state(cell.state(), w.now()));
  w.take(w.strategy.startup(w.now()));
  EXPECT_EQ(w.strategy.mode(), Mode::waiting);
  EXPECT_TRUE(w.commands.empty() && w.captures.empty());
  // Started, it is a new run, counted from 0.
  w.take(w.strategy.control(msg::CellCommand::start, 1, w.now()));
  w.run(cell);
  EXPECT_EQ(w.strategy.end_reason(), "bin empty (2 picked)");
  EXPECT_EQ(w.runs.back(), (RunEntry{2, "ended", 2}));
}

TEST(Settings, EveryKeyIsReadAndAMistakeIsAConfigError) {
  const testkit::TempDir dir;
  const auto s = load_settings(dir.write("s.yaml", R"(
deadlines_s: {move: 20, overview: 5, pose: 4, grasp: 3, state: 1}
tries: 4
tilts: [{axis: y, deg: 10}, {axis: x, deg: -20}]
overview_tilts: [{axis: y, deg: 25}]
face_view: {min_lean_deg: 15, max_tilt_deg: 30}
workspace: {min: [-0.5, -0.8, 0.1], max: [0.9, 0.8, 1.2]}
max_candidates: 3
rescan: when_spent
max_picks: 7
max_failed_overviews: 2
max_fruitless_overviews: 1
tilted_overviews: 1
tilted_when_none_pickable: false
priority: score
save_failures: false
speeds: {travel: 0.3, pick: 0.1}
autostart: false
)"));
  EXPECT_EQ(s.move_deadline, 20);
  EXPECT_EQ(s.grasp_deadline, 3);
  EXPECT_EQ(s.tries, 4);
  ASSERT_EQ(s.tilts.size(), 2u);
  EXPECT_EQ(s.tilts[0].axis, 'y');
  EXPECT_NEAR(s.tilts[1].angle, -20 * 3.14159265358979 / 180, 1e-12);
  ASSERT_EQ(s.overview_tilts.size(), 1u);
  EXPECT_NEAR(s.overview_tilts[0].angle, 25 * 3.14159265358979 / 180, 1e-12);
  EXPECT_NEAR(s.face_view_min_lean, 15 * 3.14159265358979 / 180, 1e-12);
  EXPECT_NEAR(s.face_view_max_tilt, 30 * 3.14159265358979 / 180, 1e-12);
  EXPECT_EQ(s.workspace_min, (std::array<double, 3>{-0.5, -0.8, 0.1}));
  EXPECT_EQ(s.workspace_max, (std::array<double, 3>{0.9, 0.8, 1.2}));
  EXPECT_EQ(s.rescan, Rescan::when_spent);
  EXPECT_EQ(s.max_picks, 7);
  EXPECT_EQ(s.tilted_overviews, 1);
  EXPECT_FALSE(s.tilted_when_none_pickable);
  EXPECT_EQ(s.priority, Priority::score);
  EXPECT_FALSE(s.save_failures);
  EXPECT_EQ(s.pick_speed, 0.1);
  EXPECT_FALSE(s.autostart);
  EXPECT_EQ(load_settings("").tries, Settings{}.tries);
  // The reference cell's: all six tilted looks.
  const auto shipped = load_settings(testkit::source_path("config/sequencer.yaml"));
  EXPECT_EQ(shipped.tilted_overviews, 6);
  EXPECT_EQ(shipped.overview_tilts, Settings{}.overview_tilts);
  for (const auto* bad :
       {"tries: 0\n", "rescan: sometimes\n", "tilts: [{axis: z, deg: 5}]\n",
        "deadline_s: {move: 1}\n", "speeds: {travel: -1}\n",
        "overview_tilts: [{axis: x, deg: 5}]\ntilted_overviews: 2\n",
        "face_view: {max_tilt_deg: 70}\n", "workspace: {min: [0, 0, 0], max: [1, 1]}\n",
        "workspace: {min: [0, 0, 0], max: [1, -1, 1]}\n"}) {
    EXPECT_THROW(load_settings(dir.write("bad.yaml", bad)), config::ConfigError) << bad;
  }
}

TEST(Strategy, MaxPicksEndsTheRun) {
  FakeCell cell({{.id = 1}, {.id = 2}, {.id = 3}});
  Settings s;
  s.max_picks = 2;
  Harness h(s);
  h.start(cell);
  h.run(cell);
  EXPECT_EQ(h.strategy.end_reason(), "max picks reached (2 picked)");
  EXPECT_EQ(cell.parts().size(), 1u);
}

}  // namespace

namespace {

TEST(Journal, AfterARestartAPartLostFromTheGripperIsBackedOutOfTheBin) {
  // The journal says the part was held; the robot says it is not (it slipped meanwhile).
  FakeCell cell({{.id = 1}});
  PickEntry e;
  e.pick_id = 4;
  e.state = "grasped";
  e.request_id = 500;
  e.record.pick_id = 4;
  e.record.part = "wheel_hub";
  msg::Waypoint w;
  w.kind = msg::WaypointKind::grasp;
  w.flange_pose.orientation = {1, 0, 0, 0};
  e.segments = {{"approach", {w}}, {"grasp", {w}}, {"lift", {w}}, {"place", {w}}};
  e.segment = 1;
  JournalContents j;
  j.last_pick_id = 4;
  j.last_request_id = 500;
  j.open = e;
  Harness h({}, j);
  h.start(cell);
  ASSERT_EQ(h.commands.size(), 1u);
  EXPECT_EQ(h.commands.front().waypoints, e.segments[2].waypoints);  // out along the lift
  EXPECT_EQ(h.journaled.back().state, "retreat");
  h.run(cell);
  ASSERT_GE(h.records.size(), 2u);
  EXPECT_EQ(h.records[0].pick_id, 4u);
  EXPECT_EQ(h.records[0].reason, "missed: the gripper closed on nothing");
  EXPECT_EQ(h.records[1].pick_id, 5u);
  EXPECT_EQ(h.strategy.end_reason(), "bin empty (1 picked)");
}

TEST(Strategy, APartInTheGripperThatNoPickExplainsIsAFault) {
  FakeCell cell({{.id = 1}});
  auto holding = cell.state();
  holding.holding_part = true;
  Harness h;
  h.take(h.strategy.robot_state(holding, h.now()));
  h.take(h.strategy.control(msg::CellCommand::start, 1, h.now()));
  EXPECT_EQ(h.strategy.mode(), Mode::fault);
  EXPECT_TRUE(h.commands.empty());
  EXPECT_NE(h.strategy.status().find("holds a part"), std::string::npos);
}

}  // namespace
