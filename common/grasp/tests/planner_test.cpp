#include "binpick/grasp/planner.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <initializer_list>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "binpick/cell/cell_config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/sim/pile.hpp"
#include "binpick/testing/source_tree.hpp"

namespace binpick::grasp {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double mm = 1e-3;
constexpr double deg = pi / 180;

std::string source(const std::string& relative) { return testkit::source_path(relative); }

std::shared_ptr<const sim::PartModel> model(const std::string& name) {
  return std::make_shared<const sim::PartModel>(
      sim::make_part_model(sim::load_part(source("config/parts/" + name + ".yaml"))));
}

Eigen::Isometry3d rz(double a) {
  return Eigen::Isometry3d(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()));
}
Eigen::Isometry3d ry(double a) {
  return Eigen::Isometry3d(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()));
}
Eigen::Isometry3d rx(double a) {
  return Eigen::Isometry3d(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()));
}
Eigen::Isometry3d at(double x, double y, double z) {
  return Eigen::Isometry3d(Eigen::Translation3d(x, y, z));
}

// A flat hub's own faces as the camera measures them, every 4 mm: its hub top (47 mm) and
// flange top (12 mm) out to `max_rho` from its axis, where `keep` says.
void add_hub_faces(std::vector<Eigen::Vector3d>& surface, const Eigen::Isometry3d& part,
                   double max_rho, const std::function<bool(double x, double y)>& keep) {
  for (double x = -0.064; x <= 0.064; x += 0.004) {
    for (double y = -0.064; y <= 0.064; y += 0.004) {
      const double rho = std::hypot(x, y);
      if (rho > 0.0275 && rho < max_rho && keep(x, y)) {
        surface.push_back(part * Eigen::Vector3d(x, y, rho < 0.035 ? 0.047 : 0.012));
      }
    }
  }
}

// The other engineers' fixtures are the reference cell (config/cell.yaml) and the shipped parts.
class PlannerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cell_ = new cell::CellConfig(cell::load_cell_config(source("config/cell.yaml")));
    hub_ = new std::shared_ptr<const sim::PartModel>(model("wheel_hub"));
    rod_ = new std::shared_ptr<const sim::PartModel>(model("connecting_rod"));
    disc_ = new std::shared_ptr<const sim::PartModel>(model("brake_disc"));
  }
  static void TearDownTestSuite() {
    delete cell_;
    delete hub_;
    delete rod_;
    delete disc_;
  }

  const sim::Bin& bin() const { return cell_->bin; }
  Planner planner(const PlannerConfig& config = {}) const {
    return Planner(bin(), {*hub_, *rod_, *disc_}, config);
  }
  // A planner for the hub taught without the named grasps.
  Planner hub_planner_without(std::initializer_list<std::string_view> grasps) const {
    sim::PartModel hub = **hub_;
    std::erase_if(hub.part.grasps, [&](const sim::Grasp& g) {
      return std::find(grasps.begin(), grasps.end(), g.id) != grasps.end();
    });
    EXPECT_EQ(hub.part.grasps.size(), (*hub_)->part.grasps.size() - grasps.size());
    return Planner(bin(), {std::make_shared<const sim::PartModel>(std::move(hub))});
  }
  // A pose given in the bin frame, on the wire.
  msg::Pose in_bin(const Eigen::Isometry3d& pose) const {
    return geometry::to_msg(bin().pose * pose);
  }

  // What binpick-sim's monitor would say along the plan: its proxies (gripper and forearm, no
  // jaws, no margin) against the bin and every part, the grasped one until the gripper closes,
  // sampled at 1 mm and 0.05 degrees, independently of the planner's own sampling.
  std::optional<std::string> monitor_contact(const Plan& plan, const Request& request) const {
    collision::Obstacles obstacles(bin());
    const auto shape = [&](const std::string& part) {
      for (const auto& m : {*hub_, *rod_, *disc_}) {
        if (m->part.name == part) return std::make_shared<collision::PartShape>(m->collision_boxes);
      }
      return std::shared_ptr<collision::PartShape>();
    };
    std::vector<collision::PlacedPart> parts{
        {1000, shape(request.part), geometry::from_msg(request.pose)}};
    for (const auto& k : request.others) {
      parts.push_back({k.id, shape(k.part), geometry::from_msg(k.pose)});
    }
    obstacles.set_parts(parts);
    const auto proxies = collision::monitor_proxies(PlannerConfig{}.gripper);
    for (std::size_t i = 0; i + 1 < plan.waypoints.size(); ++i) {
      const auto& a = plan.waypoints[i].flange;
      const auto& b = plan.waypoints[i + 1].flange;
      collision::Obstacles::Query query;
      if (plan.waypoints[i].kind != msg::WaypointKind::pre_grasp) query.except = 1000;  // held
      const double turn = Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
      const int n =
          std::max(1, static_cast<int>(std::max((b.translation() - a.translation()).norm() / 1e-3,
                                                turn / (0.05 * deg))));
      for (int s = 0; s <= n; ++s) {
        const double t = static_cast<double>(s) / n;
        Eigen::Isometry3d f = Eigen::Isometry3d::Identity();
        f.translation() = a.translation() + t * (b.translation() - a.translation());
        f.linear() = Eigen::Quaterniond(a.linear())
                         .slerp(t, Eigen::Quaterniond(b.linear()))
                         .toRotationMatrix();
        for (const auto& p : proxies) {
          if (auto c = obstacles.contact(collision::at(p, f), query)) {
            return c->text(p.name) + " between waypoints " + std::to_string(i) + " and " +
                   std::to_string(i + 1);
          }
        }
      }
    }
    return std::nullopt;
  }

  static cell::CellConfig* cell_;
  static std::shared_ptr<const sim::PartModel>* hub_;
  static std::shared_ptr<const sim::PartModel>* rod_;
  static std::shared_ptr<const sim::PartModel>* disc_;
};

cell::CellConfig* PlannerTest::cell_ = nullptr;
std::shared_ptr<const sim::PartModel>* PlannerTest::hub_ = nullptr;
std::shared_ptr<const sim::PartModel>* PlannerTest::rod_ = nullptr;
std::shared_ptr<const sim::PartModel>* PlannerTest::disc_ = nullptr;

TEST_F(PlannerTest, FlatHubInTheCentreGetsAVerticalPlanTheMonitorDoesNotFlag) {
  const Planner p = planner();
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0.01, -0.02, 0) * rz(10 * deg));
  const Plan plan = p.plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  EXPECT_FALSE(plan.vertical_approach);
  EXPECT_LT(plan.criteria.tilt, 1e-9);
  EXPECT_NEAR(plan.criteria.wall_distance, 0.19 - 0.02, 1e-9);
  ASSERT_EQ(plan.waypoints.size(), 5u);
  const msg::WaypointKind kinds[] = {msg::WaypointKind::pre_grasp, msg::WaypointKind::grasp,
                                     msg::WaypointKind::lift, msg::WaypointKind::via,
                                     msg::WaypointKind::place};
  for (int i = 0; i < 5; ++i) EXPECT_EQ(plan.waypoints[i].kind, kinds[i]);
  EXPECT_EQ(plan.waypoints[0].gripper, msg::GripperAction::open);
  EXPECT_NEAR(plan.waypoints[0].gripper_opening, 0.08, 1e-12);
  EXPECT_EQ(plan.waypoints[1].gripper, msg::GripperAction::close);
  EXPECT_EQ(plan.waypoints[4].gripper, msg::GripperAction::open);

  // Tool = flange x TCP offset is the taught grasp moved by the part's pose, in the chosen
  // symmetry rotation (or that turned half about the approach: parallel jaws).
  const auto& taught = (*hub_)->part.grasps[static_cast<std::size_t>(plan.grasp)];
  const Eigen::Isometry3d expected =
      geometry::from_msg(r.pose) * rz(plan.rotation_angle) * taught.pose;
  const Eigen::Isometry3d tool = plan.waypoints[1].flange * p.config().gripper.tool_offset;
  EXPECT_LT((tool.translation() - expected.translation()).norm(), 1e-9);
  const double off = Eigen::AngleAxisd(expected.linear().transpose() * tool.linear()).angle();
  EXPECT_TRUE(off < 1e-9 || std::abs(off - pi) < 1e-9) << off;
  // Pre-grasp 0.1 m back along the approach; lift clears the walls with the part below.
  const Eigen::Isometry3d pre = plan.waypoints[0].flange * p.config().gripper.tool_offset;
  EXPECT_NEAR((pre.translation() - tool.translation()).norm(), 0.10, 1e-9);
  EXPECT_GT(pre.translation().z(), tool.translation().z() + 0.0999);
  const Eigen::Isometry3d lift = plan.waypoints[2].flange * p.config().gripper.tool_offset;
  EXPECT_GE(lift.translation().z() - tool.translation().z() + 0.0 /* part bottom at 0 */,
            0.2 + 0.05 - 1e-9 - tool.translation().z());
  // The place is outside the bin's footprint (binpick-sim counts a release there as placed).
  const Eigen::Vector3d place =
      bin().pose.inverse() *
      (plan.waypoints[4].flange * p.config().gripper.tool_offset).translation();
  EXPECT_GT(std::abs(place.y()), 0.19 + 0.01);
  EXPECT_FALSE(monitor_contact(plan, r)) << *monitor_contact(plan, r);

  const msg::GraspPlan m = to_message(plan);
  EXPECT_EQ(m.status, msg::Status::ok);
  EXPECT_EQ(m.grasp_id, static_cast<std::uint32_t>(plan.grasp));
  ASSERT_EQ(m.waypoints.size(), 5u);
  EXPECT_LT((geometry::from_msg(m.waypoints[1].flange_pose).translation() -
             plan.waypoints[1].flange.translation())
                .norm(),
            1e-12);
}

// Leaning 30 degrees towards the +x wall, its rim 2 mm from the wall: the taught approach
// (along the part's axis) would put the gripper through the wall; the border rule approaches
// vertically at the same grasp point, and the symmetry rotation puts the jaws along the wall.
TEST_F(PlannerTest, HubLeaningAtTheWallIsTakenVerticallyWithTheJawsAlongTheWall) {
  const double tilt = 30 * deg;
  // The lowest rim point sits on the floor; the highest +x point (flange top rim) 2 mm from the
  // wall. Its yaw puts rotation 0's jaws straight at the wall.
  const double lift = 0.065 * std::sin(tilt);
  const double reach = 0.065 * std::cos(tilt) + 0.012 * std::sin(tilt);
  const Eigen::Isometry3d part = at(0.25 - reach - 0.002, 0.03, lift) * ry(tilt) * rz(90 * deg);
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(part);
  // The robot comes from a fine-search pose whose flange x runs along the bin's y: the wrist
  // would rather have the jaws pointing at the wall, so only the collision check keeps them off.
  r.start = in_bin(at(part.translation().x(), 0.03, 0.5) * rz(90 * deg) * rx(pi));
  // Only the grasp around the hub's outside: the bore grasp's jaws (50 mm) would fit even
  // pointing at the wall.
  auto outside = std::make_shared<sim::PartModel>(**hub_);
  outside->part.grasps.resize(1);
  ASSERT_EQ(outside->part.grasps[0].id, "hub_outside");
  const Planner p(bin(), {outside});
  const Plan plan = p.plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  EXPECT_TRUE(plan.vertical_approach);
  EXPECT_LT(plan.criteria.tilt, 1e-9);
  EXPECT_NEAR(plan.criteria.deviation, tilt, 1 * deg);
  // Same grasp point as taught.
  const auto& taught = (*hub_)->part.grasps[static_cast<std::size_t>(plan.grasp)];
  const Eigen::Isometry3d grasp_point =
      geometry::from_msg(r.pose) * rz(plan.rotation_angle) * taught.pose;
  const Eigen::Isometry3d tool = plan.waypoints[1].flange * p.config().gripper.tool_offset;
  EXPECT_LT((tool.translation() - grasp_point.translation()).norm(), 1e-9);
  // Jaws (tool y) within 20 degrees of the wall's direction (bin y); rotation 0 is not it.
  const Eigen::Vector3d jaws = bin().pose.linear().transpose() * tool.linear().col(1);
  EXPECT_LT(std::abs(jaws.x()), std::sin(20 * deg)) << jaws.transpose();
  EXPECT_NE(plan.rotation, 0);
  // The rule replaced the taught approach: it was never tried (the checks alone would have
  // found the vertical one as a fallback, after trying it).
  for (const auto& a : plan.attempts) EXPECT_TRUE(a.vertical) << a.detail;
  // What made it so: the taught approach's gripper meets the wall, and some vertical attempt
  // with the jaws towards the wall was refused by the border rule.
  collision::Obstacles obstacles(bin());
  const Eigen::Isometry3d taught_flange = grasp_point * p.config().gripper.tool_offset.inverse();
  const auto c = obstacles.contact(
      collision::at(collision::monitor_proxies(p.config().gripper)[0], taught_flange), {});
  ASSERT_TRUE(c);
  EXPECT_EQ(c->text("gripper"), "gripper touches bin wall 1");
  const bool jaw_refused =
      std::any_of(plan.attempts.begin(), plan.attempts.end(), [](const Attempt& a) {
        return a.refusal == Refusal::on_edge &&
               a.detail.find("jaw touches bin wall 1") != std::string::npos;
      });
  EXPECT_TRUE(jaw_refused);
  EXPECT_FALSE(monitor_contact(plan, r)) << *monitor_contact(plan, r);
}

// Near the same wall but tilted away from it: the gripper leans over the bin, not the wall, so
// the border rule leaves the taught approach alone.
TEST_F(PlannerTest, HubNearTheWallTiltedAwayKeepsTheTaughtApproach) {
  const double tilt = -30 * deg;
  const double reach = 0.065 * std::cos(tilt) + 0.012 * std::sin(tilt);  // +x rim, 50 mm
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0.25 - reach - 0.002, 0, 0.065 * std::sin(-tilt)) * ry(tilt));
  const Plan plan = planner().plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  EXPECT_FALSE(plan.vertical_approach);
  EXPECT_NEAR(plan.criteria.tilt, 30 * deg, 1e-9);
  EXPECT_LT(plan.criteria.wall_distance, 0.08);
  EXPECT_FALSE(monitor_contact(plan, r)) << *monitor_contact(plan, r);
}

TEST_F(PlannerTest, HubStandingSteeplyAtTheWallIsTakenByItsFlangesRim) {
  const double tilt = 55 * deg;
  const double lift = 0.065 * std::sin(tilt);
  const double reach = 0.065 * std::cos(tilt) + 0.012 * std::sin(tilt);
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0.25 - reach - 0.002, 0, lift) * ry(tilt));
  // Along its axis the gripper would lean over the wall: the flange's top edge is gripped from
  // above instead, the approach 90 - 55 degrees from straight down, leaning away from the wall.
  const Plan rim = planner().plan(r);
  ASSERT_TRUE(rim.ok()) << rim.reason;
  EXPECT_EQ((*hub_)->part.grasps[static_cast<std::size_t>(rim.grasp)].id, "flange_rim");
  EXPECT_NEAR(rim.criteria.tilt / deg, 35, 0.5);
  EXPECT_FALSE(monitor_contact(rim, r)) << *monitor_contact(rim, r);

  // Taught without it, the border rule refuses the part on edge.
  const Plan plan = hub_planner_without({"flange_rim"}).plan(r);
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.refusal, Refusal::on_edge) << plan.reason;
  EXPECT_EQ(plan.reason.rfind("on_edge: ", 0), 0u) << plan.reason;
  EXPECT_NE(plan.reason.find("55 deg"), std::string::npos) << plan.reason;
  for (const auto& a : plan.attempts) {
    // The grasp taught for the underside would come from below.
    const bool underside =
        (*hub_)->part.grasps[static_cast<std::size_t>(a.grasp)].id == "bore_inside_upside_down";
    EXPECT_EQ(a.refusal, underside ? Refusal::flipped : Refusal::on_edge) << a.detail;
  }
  EXPECT_EQ(to_message(plan).status, msg::Status::failed);
  // Tilted 45 degrees in the middle of the bin, away from the walls: the border rule does not
  // apply and the taught approach along the axis (within max_tilt) clears everything.
  r.pose = in_bin(at(0, 0, 0.065 * std::sin(45 * deg)) * ry(45 * deg));
  const Plan middle = planner().plan(r);
  EXPECT_TRUE(middle.ok()) << middle.reason;
  EXPECT_FALSE(middle.vertical_approach);
  EXPECT_NEAR(middle.criteria.tilt, 45 * deg, 1e-9);
}

// Upside down, the hub's taught grasps from above its top face would come from below; the one
// taught for its bottom face (jaws inside the bore, along part +z) is planned instead.
TEST_F(PlannerTest, UpsideDownHubIsTakenInsideTheBoreFromItsBottomFace) {
  const sim::PartModel& hub = **hub_;
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0.02, -0.01, 0.047) * rx(pi) * rz(20 * deg));  // top face on the floor
  const Plan plan = planner().plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  EXPECT_EQ(hub.part.grasps[static_cast<std::size_t>(plan.grasp)].id, "bore_inside_upside_down");
  EXPECT_LT(plan.criteria.tilt, 1e-9);
  // The TCP 10 mm into the bore from the face on top, 37 mm above the floor, on the axis.
  const Eigen::Vector3d tcp =
      bin().pose.inverse() *
      (plan.waypoints[1].flange * planner().config().gripper.tool_offset).translation();
  EXPECT_LT((tcp - Eigen::Vector3d(0.02, -0.01, 0.037)).norm(), 1e-9);
  EXPECT_NEAR(plan.waypoints[0].gripper_opening, 0.05, 1e-12);
  EXPECT_FALSE(monitor_contact(plan, r)) << *monitor_contact(plan, r);

  // Upright, that grasp would come from below and the top face's grasps win as before.
  r.pose = in_bin(at(0.02, -0.01, 0) * rz(20 * deg));
  const Plan upright = planner().plan(r);
  ASSERT_TRUE(upright.ok()) << upright.reason;
  EXPECT_NE(hub.part.grasps[static_cast<std::size_t>(upright.grasp)].id, "bore_inside_upside_down");
}

// A part without a grasp taught for its underside (here the hub without its bottom-face one).
TEST_F(PlannerTest, UpsideDownPartWithoutAnUndersideGraspIsRefusedAsFlipped) {
  // Only the grasps from above its top face.
  const Planner p = hub_planner_without({"bore_inside_upside_down", "flange_rim"});
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0.047) * rx(pi));  // hub's top face on the floor
  const Plan plan = p.plan(r);
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.refusal, Refusal::flipped) << plan.reason;
  EXPECT_NE(plan.reason.find("from below"), std::string::npos) << plan.reason;
  EXPECT_TRUE(plan.waypoints.empty());
  // Lying on its side (75 degrees): beyond max_tilt (60), not flipped.
  r.pose = in_bin(at(0, 0, 0.065) * ry(75 * deg));
  EXPECT_EQ(p.plan(r).refusal, Refusal::too_steep);
}

// A connecting rod lies across the hub's flange on one side: the jaws must go the other way.
TEST_F(PlannerTest, NeighbourAcrossTheJawsMakesAnotherRotationWin) {
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  // Its shank's middle (75 mm from the big eye) on the flange top (z = 12 mm) at x = 50 mm,
  // running along y.
  r.others.push_back({3, "connecting_rod", in_bin(at(0.055, -0.075, 0.012) * rz(90 * deg))});
  // The robot comes with its flange x along the bin's y: the wrist would rather close the
  // jaws along x, across the rod.
  r.start = in_bin(at(0, 0, 0.5) * rz(90 * deg) * rx(pi));
  const Plan plan = planner().plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  // Jaws (tool y) closing away from the rod: at most 36 degrees off the rod's direction (y);
  // across it (along x) the jaws would stand on the rod.
  const Eigen::Isometry3d tool = plan.waypoints[1].flange * PlannerConfig{}.gripper.tool_offset;
  const Eigen::Vector3d jaws = bin().pose.linear().transpose() * tool.linear().col(1);
  EXPECT_LT(std::abs(jaws.x()), std::sin(37 * deg)) << jaws.transpose();
  // The jaws at the grasp clear the rod (no margin), and the monitor sees nothing.
  collision::Obstacles obstacles(bin());
  obstacles.set_parts({{3, std::make_shared<collision::PartShape>((*rod_)->collision_boxes),
                        geometry::from_msg(r.others[0].pose)}});
  for (const auto& jaw : collision::jaw_proxies(PlannerConfig{}.gripper, 0.08)) {
    EXPECT_FALSE(obstacles.contact(collision::at(jaw, plan.waypoints[1].flange), {}));
  }
  EXPECT_FALSE(monitor_contact(plan, r)) << *monitor_contact(plan, r);
  EXPECT_GT(plan.criteria.clearance, 0);
  // Some attempt with the jaws across the rod was refused for it.
  EXPECT_TRUE(std::any_of(plan.attempts.begin(), plan.attempts.end(), [](const Attempt& a) {
    return a.refusal == Refusal::collision_part && a.detail.find("part 3") != std::string::npos;
  }));
}

TEST_F(PlannerTest, HubCoveredByANeighbourIsRefusedForThePart) {
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  // Another hub lies flat on its hub top (z = 47 mm): every jaw meets its flange.
  r.others.push_back({7, "wheel_hub", in_bin(at(0.0, 0.01, 0.047))});
  const Plan plan = planner().plan(r);
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.refusal, Refusal::collision_part) << plan.reason;
  EXPECT_NE(plan.reason.find("touches part 7"), std::string::npos) << plan.reason;
}

// A neighbour no candidate named, seen only as measured surface: the same hub as above, as
// points on its flange's top; the part's own surface points are its, not obstacles.
TEST_F(PlannerTest, MeasuredSurfaceOverThePartIsRefusedButItsOwnIsNot) {
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  const Eigen::Isometry3d part = geometry::from_msg(r.pose);
  add_hub_faces(r.surface, part, 0.065, [](double, double) { return true; });
  const Plan own = planner().plan(r);
  ASSERT_TRUE(own.ok()) << own.reason;
  // A neighbour's flange leaning over the part, 28 mm above its hub top: its face, measured.
  // (Within surface_target_above of the top a point counts as the part's own.)
  for (double x = -0.06; x <= 0.06; x += 0.004) {
    for (double y = -0.05; y <= 0.07; y += 0.004) {
      const double rho = std::hypot(x, y - 0.01);
      if (rho > 0.0275 && rho < 0.065) r.surface.push_back(part * Eigen::Vector3d(x, y, 0.075));
    }
  }
  const Plan covered = planner().plan(r);
  ASSERT_FALSE(covered.ok());
  EXPECT_EQ(covered.refusal, Refusal::collision_surface) << covered.reason;
  EXPECT_NE(covered.reason.find("touches the measured surface"), std::string::npos)
      << covered.reason;
  r.surface.push_back({0, 0, std::nan("")});
  EXPECT_THROW(planner().plan(r), std::invalid_argument);
}

// A hub tipped onto its rim (sim::tipped_over) shows its bottom face 49 degrees askew; its
// measured surface comes out up to ~15 mm high in front of the face at the bore's rim, where
// the jaws go in (taken inside the bore, not by the flange's rim): those points are its own.
// A face 25 mm over it is something else.
TEST_F(PlannerTest, SurfaceJustOverATippedHubsFaceIsItsOwn) {
  const sim::PartModel& hub = **hub_;
  const Eigen::Isometry3d part = at(0.02, -0.01, 0) * rz(30 * deg) * sim::tipped_over(hub.mesh);
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(part);
  // Points over the face's annulus around the bore, `over` above it along the floor's normal.
  const auto face_ring = [&](double over) {
    std::vector<Eigen::Vector3d> points;
    for (double a = 0; a < 2 * pi; a += pi / 12) {
      for (const double rho : {0.029, 0.034, 0.04}) {
        const Eigen::Vector3d on_face =
            bin().pose * part * Eigen::Vector3d(rho * std::cos(a), rho * std::sin(a), 0);
        points.push_back(on_face + over * bin().pose.linear().col(2));
      }
    }
    return points;
  };
  r.surface = face_ring(0.012);
  const Planner p = hub_planner_without({"flange_rim"});
  const Plan plan = p.plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  EXPECT_EQ(hub.part.grasps[static_cast<std::size_t>(plan.grasp)].id, "bore_inside_upside_down");
  EXPECT_NEAR(plan.criteria.tilt / deg, 49.4, 0.5);
  r.surface = face_ring(0.025);
  const Plan covered = p.plan(r);
  ASSERT_FALSE(covered.ok());
  EXPECT_EQ(covered.refusal, Refusal::collision_surface) << covered.reason;
}

// A neighbour's boss leaning in over the flange beside the part's own hub, 40 mm up: inside
// the bound of the whole part (47 mm high), yet no step of the part is there, so it is an
// obstacle: the jaws on the hub's outside would go down through it, those inside the bore not.
TEST_F(PlannerTest, WhatLeansOverTheFlangeBesideTheHubIsAnObstacle) {
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  const Eigen::Isometry3d part = geometry::from_msg(r.pose);
  // The part's own faces as the camera sees them, inside the neighbour's boss.
  add_hub_faces(r.surface, part, 0.044, [](double, double) { return true; });
  const Plan free = planner().plan(r);
  ASSERT_TRUE(free.ok()) << free.reason;
  for (double a = 0; a < 2 * pi; a += 2 * deg) {
    for (const double rho : {0.046, 0.052, 0.058}) {
      r.surface.push_back(part * Eigen::Vector3d(rho * std::cos(a), rho * std::sin(a), 0.040));
    }
  }
  const Plan plan = planner().plan(r);
  ASSERT_TRUE(plan.ok()) << plan.reason;
  EXPECT_NE(plan.grasp_name, "hub_outside") << plan.reason;
  bool outside_refused = false;
  for (const auto& a : plan.attempts) {
    if ((*hub_)->part.grasps[static_cast<std::size_t>(a.grasp)].id != "hub_outside") continue;
    EXPECT_NE(a.refusal, Refusal::none);
    outside_refused |= a.refusal == Refusal::collision_surface;
  }
  EXPECT_TRUE(outside_refused);
}

// The rim of a hub standing beside the part, a plain face seen edge-on, is not measured, while
// its face a little farther off is: the space between is presumed occupied up to that face's
// height within unseen_radius, and the gripper keeps out of it.
TEST_F(PlannerTest, UnmeasuredSpaceNextToSomethingTallIsPresumedOccupied) {
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  const Eigen::Isometry3d part = geometry::from_msg(r.pose);
  // The part's own faces up to 20 mm beside its axis; the standing neighbour's face 120 mm
  // up, a strip 34 to 38 mm beside the axis along y; nothing measured between.
  add_hub_faces(r.surface, part, 0.065, [](double x, double) { return x < 0.020; });
  for (double y = -0.08; y <= 0.08; y += 0.004) {
    for (const double x : {0.034, 0.038}) r.surface.push_back(part * Eigen::Vector3d(x, y, 0.12));
  }
  PlannerConfig blind;
  blind.unseen_radius = 0;
  const Plan unguarded = planner(blind).plan(r);
  ASSERT_TRUE(unguarded.ok()) << unguarded.reason;
  const Plan plan = planner().plan(r);
  ASSERT_FALSE(plan.ok()) << "planned " << plan.reason;
  EXPECT_EQ(plan.refusal, Refusal::collision_surface) << plan.reason;
}

TEST_F(PlannerTest, BeyondTheArmsReachIsRefused) {
  PlannerConfig config;
  config.limits.max_reach = 0.6;  // the grasp's flange is ~0.69 m from the base
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  Plan plan = planner(config).plan(r);
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.refusal, Refusal::out_of_reach) << plan.reason;
  EXPECT_NE(plan.reason.find("beyond the reach of 0.600 m"), std::string::npos) << plan.reason;
  // And outside the workspace box.
  config = {};
  config.limits.workspace_max.z() = 0.3;  // the grasp's flange is at ~0.23 m, the lift higher
  plan = planner(config).plan(r);
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.refusal, Refusal::out_of_reach) << plan.reason;
  EXPECT_NE(plan.reason.find("outside the workspace"), std::string::npos) << plan.reason;
}

TEST_F(PlannerTest, AGraspWiderThanTheGripperIsNoGrasp) {
  // brake_disc's grasp on the hat's outside opens 175 mm; the gripper (binpick-sim's) opens
  // 85 mm. With that grasp only:
  auto outside = std::make_shared<sim::PartModel>(**disc_);
  outside->part.grasps.resize(1);
  ASSERT_EQ(outside->part.grasps[0].id, "hat_outside");
  Request r;
  r.part = "brake_disc";
  r.pose = in_bin(at(0, 0, 0));
  const Plan plan = Planner(bin(), {outside}).plan(r);
  ASSERT_FALSE(plan.ok());
  EXPECT_EQ(plan.refusal, Refusal::no_grasp);
  EXPECT_NE(plan.reason.find("opening 175.0 mm exceeds the gripper's 85.0 mm"), std::string::npos)
      << plan.reason;
  // The disc's other grasp, inside its bore, is within the gripper's reach.
  const Plan bore = planner().plan(r);
  ASSERT_TRUE(bore.ok()) << bore.reason;
  EXPECT_EQ((*disc_)->part.grasps[static_cast<std::size_t>(bore.grasp)].id, "bore_inside");
}

TEST_F(PlannerTest, BadInputIsAnErrorThatSaysWhatWasWrong) {
  const Planner p = planner();
  Request r;
  r.part = "wheel_hub";
  r.pose = in_bin(at(0, 0, 0));
  const auto message = [&](const Request& q) {
    try {
      p.plan(q);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  Request q = r;
  q.pose.orientation = {0, 0, 0, 1.01};
  EXPECT_NE(message(q).find("part pose: quaternion (0, 0, 0, 1.01) has norm 1.01"),
            std::string::npos)
      << message(q);
  q = r;
  q.part = "gear";
  EXPECT_EQ(message(q),
            "part: unknown part \"gear\" (known: wheel_hub, connecting_rod, brake_disc)");
  q = r;
  q.pose.position.x = std::nan("");
  EXPECT_EQ(message(q), "part pose: a coordinate is not finite");
  q = r;
  q.uncertainty.angle = -1;
  EXPECT_NE(message(q).find("uncertainty"), std::string::npos);
  q = r;
  q.others.push_back({2, "wheel_hub", r.pose});
  q.others.push_back({3, "cog", r.pose});
  EXPECT_NE(message(q).find("others[1]: unknown part \"cog\""), std::string::npos) << message(q);
  q = r;
  q.others.push_back({-4, "wheel_hub", r.pose});
  EXPECT_NE(message(q).find("others[0]: part id -4"), std::string::npos) << message(q);
  q = r;
  q.others.push_back({4, "wheel_hub", r.pose, std::nan("")});
  EXPECT_NE(message(q).find("others[0]: margin nan m"), std::string::npos) << message(q);
  q = r;
  q.start = msg::Pose{{0, 0, 0}, {0, 0, 0, 0}};
  EXPECT_NE(message(q).find("start pose: quaternion"), std::string::npos) << message(q);

  PlannerConfig bad;
  bad.clearance = 0;
  EXPECT_THROW(planner(bad), std::invalid_argument);
  EXPECT_THROW(Planner(bin(), {*hub_, *hub_}), std::invalid_argument);
  EXPECT_THROW(Planner(bin(), {}), std::invalid_argument);
}

TEST_F(PlannerTest, UncertaintyWidensTheClearance) {
  // The rod's grasp holds the TCP 10 mm above the floor, the jaws' tips 5 mm: clear with the
  // 3 mm clearance alone; with 1 mm of position sigma the margin is 3 + 3 = 6 mm and the tips
  // would touch the floor.
  Request r;
  r.part = "connecting_rod";
  r.pose = in_bin(at(-0.075, 0, 0));
  const Plan exact = planner().plan(r);
  ASSERT_TRUE(exact.ok()) << exact.reason;
  EXPECT_FALSE(monitor_contact(exact, r)) << *monitor_contact(exact, r);
  r.uncertainty.position = 0.0005;  // 4.5 mm
  EXPECT_TRUE(planner().plan(r).ok());
  r.uncertainty.position = 0.001;
  const Plan blurred = planner().plan(r);
  ASSERT_FALSE(blurred.ok());
  EXPECT_EQ(blurred.refusal, Refusal::collision_bin) << blurred.reason;
  EXPECT_NE(blurred.reason.find("jaw touches the bin floor"), std::string::npos) << blurred.reason;
}

// A settled pile of 20 hubs (Bullet, the sim's): every part planned with all the others as
// neighbours; every plan is one the monitor does not flag; the planning time per request.
TEST_F(PlannerTest, PlansOfARealPileAreCollisionFreeAndFast) {
  sim::PileOptions options;
  options.part_count = 20;
  options.seed = 3;
  const sim::Pile pile = sim::make_pile(**hub_, bin(), options);
  ASSERT_GE(pile.parts.size(), 15u);
  const Planner p = planner();
  std::vector<Request> requests;
  for (const auto& target : pile.parts) {
    Request r;
    r.part = "wheel_hub";
    // Bullet's single precision: the rotation renormalised, as an estimator's would be.
    Eigen::Isometry3d pose = target.pose;
    pose.linear() = Eigen::Quaterniond(target.pose.linear()).normalized().toRotationMatrix();
    r.pose = geometry::to_msg(pose);
    for (const auto& other : pile.parts) {
      if (other.id != target.id)
        r.others.push_back({other.id, "wheel_hub", geometry::to_msg(other.pose)});
    }
    requests.push_back(r);
  }
  int ok = 0;
  for (const auto& r : requests) {
    const Plan plan = p.plan(r);
    if (!plan.ok()) continue;
    ++ok;
    EXPECT_FALSE(monitor_contact(plan, r)) << *monitor_contact(plan, r);
  }
  // Face-up hubs on top of the pile are pickable: some must be.
  EXPECT_GE(ok, 3) << "of " << requests.size();
  // Each request 15 times: all of them, and the pickable ones alone (a plan checks its whole
  // path; a refusal usually stops at the first collision).
  std::vector<double> all_ms, ok_ms;
  for (int round = 0; round < 15; ++round) {
    for (const auto& r : requests) {
      const auto t0 = std::chrono::steady_clock::now();
      const Plan plan = p.plan(r);
      const double t =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      all_ms.push_back(t);
      if (plan.ok()) ok_ms.push_back(t);
      if (round == 0) std::printf("  %.2f ms: %s\n", t, plan.reason.c_str());
    }
  }
  ASSERT_FALSE(ok_ms.empty());
  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::printf(
      "%zu plans of %zu requests, %d of %zu parts pickable: median %.2f ms (max %.2f), "
      "pickable ones median %.2f ms (max %.2f)\n",
      all_ms.size(), requests.size(), ok, requests.size(), median(all_ms),
      *std::max_element(all_ms.begin(), all_ms.end()), median(ok_ms),
      *std::max_element(ok_ms.begin(), ok_ms.end()));
  // The cell's budget is 150 ms for detect + pose + grasp (issue 6); planning takes a slice.
  EXPECT_LT(median(all_ms), 30.0);
  EXPECT_LT(median(ok_ms), 30.0);
}

}  // namespace
}  // namespace binpick::grasp
