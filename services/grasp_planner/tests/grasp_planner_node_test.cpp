// The grasp planner node over the real bus with fake peers: a fake pose estimator
// (PoseEstimate), a fake detector (Candidates), a fake robot gateway (RobotState) and a fake
// sequencer reading GraspPlan; the taught grasps from a cell data folder written here with
// cell::write_registration. Also: the taught grasps' frames, the rough neighbours from
// candidates, and what rough neighbours cost on a settled pile.
#include "grasp_planner_node.hpp"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <thread>

#include "binpick/cell/cell_config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/sim/pile.hpp"
#include "binpick/sim/random.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

constexpr double pi = std::numbers::pi;
constexpr double deg = pi / 180;

// The part files are the source tree's (config/parts/), as a service finds them.
void use_source_config() {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
}

cell::CellConfig reference_cell() {
  return cell::load_cell_config(testkit::source_dir() + "/config/cell.yaml");
}

Eigen::Isometry3d at(double x, double y, double z, double yaw = 0) {
  return Eigen::Translation3d(x, y, z) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ());
}
const Eigen::Isometry3d tool_down(Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitX()));

// Where the hub lay when its grasp was taught, and the taught grasp: the jaws around the hub
// 30 mm above its bottom (the part file's hub_outside is at 32 mm), so that a plan with the
// file's grasp would show.
const Eigen::Isometry3d hub_reference = at(0.70, 0.02, 0, 0.4);
constexpr double taught_height = 0.030;

cell::PartRegistration hub_registration() {
  cell::PartRegistration r;
  r.part = "wheel_hub";
  r.reference_pose = hub_reference;
  r.reference_flange = at(0.70, 0.02, 0.7) * tool_down;
  r.grasps.push_back({.id = "taught_outside",
                      .tool_in_base = hub_reference * at(0, 0, taught_height) * tool_down,
                      .opening = 0.080,
                      .symmetry_order = 5});
  return r;
}

TEST(TaughtModel, TheRegisteredGraspInThePartFrameReplacesThePartFilesGrasps) {
  use_source_config();
  const auto file =
      sim::make_part_model(sim::load_part(config::default_config_path("parts/wheel_hub.yaml")));
  ASSERT_EQ(file.part.grasps.size(), 4u);
  const auto model = grasp_planner::taught_model(file, hub_registration(), "reg.yaml");
  ASSERT_EQ(model.part.grasps.size(), 1u);
  const auto& g = model.part.grasps[0];
  EXPECT_EQ(g.id, "taught_outside");
  EXPECT_DOUBLE_EQ(g.opening, 0.080);
  EXPECT_EQ(g.rotational_symmetry, 5);
  EXPECT_TRUE(g.pose.isApprox(at(0, 0, taught_height) * tool_down, 1e-12)) << g.pose.matrix();

  auto none = hub_registration();
  none.grasps.clear();
  try {
    grasp_planner::taught_model(file, none, "reg.yaml");
    FAIL() << "a registration without grasps was taken";
  } catch (const config::ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("reg.yaml: grasps: no taught grasp", 0), 0u) << e.what();
  }
}

std::string config_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const config::ConfigError& e) {
    return e.what();
  }
  return "(no ConfigError)";
}

TEST(LoadRegisteredParts, EveryRegisteredPartOrAConfigErrorNamingTheFile) {
  use_source_config();
  const testkit::TempDir dir;
  const cell::CellData data(dir.path());
  EXPECT_NE(config_error([&] {
              grasp_planner::load_registered_parts(data, {});
            }).find(dir.path() + "/parts: (document): no registered part"),
            std::string::npos);
  cell::write_registration(data, hub_registration());
  const auto parts = grasp_planner::load_registered_parts(data, {});
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_EQ(parts[0].model->part.name, "wheel_hub");
  EXPECT_EQ(parts[0].model->part.grasps.at(0).id, "taught_outside");
  EXPECT_TRUE(parts[0].reference_pose.isApprox(hub_reference, 1e-12));

  // A part named in the settings without a registration; a registration without a part file.
  EXPECT_NE(config_error([&] {
              grasp_planner::load_registered_parts(data, {"brake_disc"});
            }).find(data.registration_file("brake_disc").string()),
            std::string::npos);
  auto gear = hub_registration();
  gear.part = "no_such_gear";
  cell::write_registration(data, gear);
  EXPECT_NE(config_error([&] {
              grasp_planner::load_registered_parts(data, {});
            }).find("parts/no_such_gear.yaml"),
            std::string::npos);
}

msg::Candidate candidate(std::uint32_t id, const Eigen::Vector3d& position, double angle,
                         const std::string& part = "wheel_hub") {
  msg::Candidate c;
  c.id = id;
  c.part = part;
  c.position = {position.x(), position.y(), position.z()};
  c.angle = angle;
  c.score = 0.9;
  return c;
}

TEST(RoughNeighbours, OtherCandidatesLieFlatTurnedByTheirImageAngleFromTheReference) {
  use_source_config();
  const auto cell = reference_cell();
  const auto model = std::make_shared<const sim::PartModel>(
      sim::make_part_model(sim::load_part(config::default_config_path("parts/wheel_hub.yaml"))));
  const std::vector<grasp_planner::RegisteredPart> parts{
      {model, hub_reference, Eigen::Vector3d(0, 0, 0.012)}};
  msg::Candidates cs;
  cs.items = {candidate(1, {0.60, 0.05, 0.02}, 0.3), candidate(2, {0.70, -0.05, 0.01}, -0.5),
              candidate(3, {0.65, 0.0, 0.0}, 0.0, "brake_disc"),
              candidate(4, {std::nan(""), 0, 0}, 0), candidate(5, {0.5, 0.1, 0.0}, 1.0)};
  const auto overview = cell::overview_camera_pose(cell);
  const auto others = grasp_planner::rough_neighbours(cs, 2, parts, overview, cell.bin, 0.005, {5});
  // 2 is the target, 3 a part this planner does not know, 4 not finite, 5 skipped; 1 is
  // there upright and upside down.
  ASSERT_EQ(others.size(), 2u);
  for (const auto& other : others) {
    EXPECT_EQ(other.id, 1);
    EXPECT_EQ(other.part, "wheel_hub");
  }
  const Eigen::Isometry3d pose = geometry::from_msg(others[0].pose);
  EXPECT_TRUE(pose.translation().isApprox(Eigen::Vector3d(0.60, 0.05, 0.02), 1e-12));
  EXPECT_NEAR(pose.linear().col(2).dot(Eigen::Vector3d::UnitZ()), 1, 1e-12) << "lying flat";
  // The overview camera looks down: a positive image angle (image x towards y, about the
  // camera's z) turns the part clockwise seen from above, from the reference's heading 0.4.
  EXPECT_NEAR(std::atan2(pose.linear()(1, 0), pose.linear()(0, 0)), 0.4 - 0.3, 1e-12);
  // Upside down, its underside at the taught face (12 mm up), the heading kept.
  const Eigen::Isometry3d flipped = geometry::from_msg(others[1].pose);
  EXPECT_TRUE(flipped.translation().isApprox(Eigen::Vector3d(0.60, 0.05, 0.032), 1e-12));
  EXPECT_NEAR(flipped.linear().col(2).dot(Eigen::Vector3d::UnitZ()), -1, 1e-12);
  EXPECT_NEAR(std::atan2(flipped.linear()(1, 0), flipped.linear()(0, 0)), 0.4 - 0.3, 1e-12);
}

// A candidate whose face leans (its face_normal) leans too, about its face's centre, upright
// and upside down, to its normal and to the normal's mirror about the camera's axis; one
// leaning less than 5 degrees lies flat.
TEST(RoughNeighbours, ACandidateWhoseFaceLeansLeansBothWaysItsForeshorteningAllows) {
  use_source_config();
  const auto cell = reference_cell();
  const auto model = std::make_shared<const sim::PartModel>(
      sim::make_part_model(sim::load_part(config::default_config_path("parts/wheel_hub.yaml"))));
  const Eigen::Vector3d face = sim::taught_face_centre(model->part);
  const std::vector<grasp_planner::RegisteredPart> parts{{model, hub_reference, face}};
  const auto overview = cell::overview_camera_pose(cell);
  const Eigen::Vector3d up = cell.bin.pose.linear().col(2);
  const Eigen::Vector3d n = Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()) * up;
  msg::Candidates cs;
  cs.items = {candidate(1, {0.60, 0.05, 0.02}, 0.3), candidate(2, {0.70, -0.05, 0.01}, -0.5),
              candidate(3, {0.50, -0.05, 0.01}, 0.1)};
  cs.items[0].face_normal = {n.x(), n.y(), n.z()};
  const Eigen::Vector3d slight = Eigen::AngleAxisd(0.06, Eigen::Vector3d::UnitY()) * up;
  cs.items[2].face_normal = {slight.x(), slight.y(), slight.z()};
  const auto others = grasp_planner::rough_neighbours(cs, 2, parts, overview, cell.bin, 0.005, {});
  ASSERT_EQ(others.size(), 6u);
  const Eigen::Vector3d axis = overview.linear().col(2);
  const Eigen::Vector3d mirror = n - 2 * (n - n.dot(axis) * axis);
  const Eigen::Vector3d centre = Eigen::Vector3d(0.60, 0.05, 0.02) + face.z() * up;
  const Eigen::Vector3d underside(face.x(), face.y(), 0);
  for (int k = 0; k < 4; ++k) {
    const Eigen::Isometry3d pose = geometry::from_msg(others[static_cast<std::size_t>(k)].pose);
    EXPECT_EQ(others[static_cast<std::size_t>(k)].id, 1);
    const bool flipped = k % 2 == 1;
    const Eigen::Vector3d seen =
        flipped ? Eigen::Vector3d(-pose.linear().col(2)) : Eigen::Vector3d(pose.linear().col(2));
    EXPECT_NEAR(seen.dot(k < 2 ? n : mirror), 1, 1e-9) << k;
    EXPECT_TRUE((pose * (flipped ? underside : face)).isApprox(centre, 1e-9)) << k;
  }
  for (int k = 4; k < 6; ++k) {
    const Eigen::Isometry3d pose = geometry::from_msg(others[static_cast<std::size_t>(k)].pose);
    EXPECT_EQ(others[static_cast<std::size_t>(k)].id, 3);
    EXPECT_NEAR(std::abs(pose.linear().col(2).dot(up)), 1, 1e-12) << "flat";
  }
}

TEST(RoughNeighbours, ARodLiesWithItsFacesCentreWhereItsCandidateIs) {
  use_source_config();
  const auto cell = reference_cell();
  const auto rod = std::make_shared<const sim::PartModel>(sim::make_part_model(
      sim::load_part(config::default_config_path("parts/connecting_rod.yaml"))));
  const Eigen::Vector3d face = sim::taught_face_centre(rod->part);
  ASSERT_GT(face.x(), 0.05) << "between the eyes";
  const std::vector<grasp_planner::RegisteredPart> parts{
      {rod, Eigen::Isometry3d::Identity(), face}};
  msg::Candidates cs;
  cs.items = {candidate(1, {0.60, 0.05, 0.0}, 0.7, "connecting_rod"),
              candidate(2, {0.70, -0.05, 0.0}, 0, "connecting_rod")};
  const auto others = grasp_planner::rough_neighbours(
      cs, 2, parts, cell::overview_camera_pose(cell), cell.bin, 0.005, {});
  ASSERT_EQ(others.size(), 2u);
  // Upright, the face's centre; upside down, the point of the bottom face under it.
  for (const auto& other : others) {
    const Eigen::Vector3d at =
        geometry::from_msg(other.pose) * Eigen::Vector3d(face.x(), face.y(), 0);
    EXPECT_NEAR(at.x(), 0.60, 1e-12);
    EXPECT_NEAR(at.y(), 0.05, 1e-12);
  }
}

// A candidate an on-edge overview model found stands on its edge, turned from how the model
// was trained by its image angle, its taught face's centre where the candidate is; once.
TEST(RoughNeighbours, ACandidateOfAnOnEdgeModelStandsOnItsEdge) {
  use_source_config();
  const auto cell = reference_cell();
  const auto rod = std::make_shared<const sim::PartModel>(sim::make_part_model(
      sim::load_part(config::default_config_path("parts/connecting_rod.yaml"))));
  const Eigen::Vector3d face = sim::taught_face_centre(rod->part);
  const auto overview = cell::overview_camera_pose(cell);
  const Eigen::Isometry3d trained =
      cell.bin.pose * Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) * sim::on_edge(rod->mesh);
  const std::vector<grasp_planner::RegisteredPart> parts{
      {rod, Eigen::Isometry3d::Identity(), face, {{1, (overview.inverse() * trained).linear()}}}};
  msg::Candidates cs;
  cs.items = {candidate(1, {0.60, 0.05, 0.03}, 0.2, "connecting_rod"),
              candidate(2, {0.70, -0.05, 0.0}, 0, "connecting_rod")};
  cs.items[0].model_id = 1;
  const auto others = grasp_planner::rough_neighbours(cs, 2, parts, overview, cell.bin, 0.005, {});
  ASSERT_EQ(others.size(), 1u);
  const Eigen::Isometry3d pose = geometry::from_msg(others[0].pose);
  EXPECT_NEAR(pose.linear().col(2).dot(Eigen::Vector3d::UnitZ()), 0, 1e-9) << "on its edge";
  EXPECT_TRUE((pose * face).isApprox(Eigen::Vector3d(0.60, 0.05, 0.03), 1e-9));
  // Looking down, a positive image angle turns it clockwise seen from above.
  const Eigen::Vector3d x = pose.linear().col(0);
  EXPECT_NEAR(std::atan2(x.y(), x.x()), 0.5 - 0.2, 1e-9);
}

TEST(SeenAsTarget, OnlyAroundATargetStandingOnItsEdgeAndOnlyOverItsOutline) {
  use_source_config();
  const auto cell = reference_cell();
  const auto rod = sim::make_part_model(
      sim::load_part(config::default_config_path("parts/connecting_rod.yaml")));
  const Eigen::Isometry3d standing = cell.bin.pose * Eigen::Translation3d(0.0, 0.02, 0) *
                                     Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) *
                                     sim::on_edge(rod.mesh);
  const auto at = [&](const Eigen::Vector3d& in_part, double up) -> Eigen::Vector3d {
    return standing * in_part + Eigen::Vector3d(0, 0, up);
  };
  msg::Candidates cs;
  const auto add = [&](std::uint32_t id, const Eigen::Vector3d& p) {
    cs.items.push_back(candidate(id, {p.x(), p.y(), p.z()}, 0, "connecting_rod"));
  };
  add(1, at({0.075, 0, 0.01}, 0));         // the target itself
  add(2, at({0.03, 0, 0.01}, -0.02));      // seen again by another model, lower
  add(3, at({0.075, 0, 0.01 + 0.06}, 0));  // 60 mm beside it, across its plane
  add(4, at({0.23, 0, 0.01}, 0));          // beyond its small end
  const auto seen = grasp_planner::seen_as_target(cs, 1, standing, rod.mesh, cell.bin, 0.015);
  EXPECT_EQ(seen, (std::set<std::uint32_t>{2}));
  const Eigen::Isometry3d flat = cell.bin.pose * Eigen::Translation3d(0.0, 0.02, 0);
  EXPECT_TRUE(grasp_planner::seen_as_target(cs, 1, flat, rod.mesh, cell.bin, 0.015).empty())
      << "a part may lie on top of one lying flat";
  const Eigen::Isometry3d leaning = flat * Eigen::AngleAxisd(70 * std::numbers::pi / 180,
                                                             Eigen::Vector3d::UnitX());
  EXPECT_TRUE(grasp_planner::seen_as_target(cs, 1, leaning, rod.mesh, cell.bin, 0.015).empty())
      << "nor of one leaning on it (a hub propped at 70 deg)";
}

// What a camera above could measure of a part: points about 4 mm apart on its faces that look
// up, in the base frame.
void add_upward_surface(const sim::Mesh& mesh, const Eigen::Isometry3d& pose,
                        std::vector<Eigen::Vector3d>& out) {
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = pose * mesh.vertices[static_cast<std::size_t>(t[0])];
    const Eigen::Vector3d b = pose * mesh.vertices[static_cast<std::size_t>(t[1])];
    const Eigen::Vector3d c = pose * mesh.vertices[static_cast<std::size_t>(t[2])];
    if ((b - a).cross(c - a).z() <= 0) continue;
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    const int n = std::max(1, static_cast<int>(std::ceil(longest / 0.004)));
    for (int i = 0; i <= n; ++i) {
      for (int j = 0; i + j <= n; ++j) {
        out.push_back(a + (b - a) * i / n + (c - a) * j / n);
      }
    }
  }
}

// What rough neighbours cost: settled piles of 20 hubs (the sim's Bullet), every part planned
// at its true pose with the other parts (a) at their true poses, (b) as an overview's candidates
// would put them: lying flat, the heading within 3 degrees, the position within 5 mm sideways
// of the visible face's centre lowered by the taught face's height (the part origin of an
// upright part; the overview model's registered distance is the part origin's), (b1) at that
// height or (b2) at a depth along the overview camera's ray within 3 % (binpick-detector's
// depth is the match scale's: "a few per cent"), (c) not at all.
TEST(RoughNeighbours, OnSettledPilesRoughNeighboursRefuseLittleMoreThanTrueOnes) {
  use_source_config();
  const auto cell = reference_cell();
  const auto hub = std::make_shared<const sim::PartModel>(
      sim::make_part_model(sim::load_part(config::default_config_path("parts/wheel_hub.yaml"))));
  const double face_z = sim::taught_face_centre(hub->part).z();
  const std::vector<grasp_planner::RegisteredPart> parts{
      {hub, Eigen::Isometry3d::Identity(), sim::taught_face_centre(hub->part)}};
  // The grasps from above the part: rough neighbours lie flat, which is what those grasps
  // pass over. The flange's rim grasp reaches in beside a part on its edge, where the
  // neighbours lean too; the measured surface keeps it off them (the last tally).
  sim::PartModel from_above = *hub;
  std::erase_if(from_above.part.grasps, [](const sim::Grasp& g) { return g.id == "flange_rim"; });
  ASSERT_EQ(from_above.part.grasps.size(), hub->part.grasps.size() - 1);
  const grasp::Planner planner(cell.bin, {std::make_shared<const sim::PartModel>(from_above)});
  const grasp::Planner every_grasp(cell.bin, {hub});
  const auto overview = cell::overview_camera_pose(cell);
  sim::Random random(7);
  struct Count {
    int refused = 0;
    int lost = 0;    // refused with these neighbours, planned with the true ones
    int unsafe = 0;  // planned with these, while the true neighbours refuse every grasp
  };
  Count exact_count, height_known, depth_rough, none, with_surface;
  int parts_planned = 0;
  for (const std::uint64_t seed : {3u, 4u}) {
    sim::PileOptions options;
    options.part_count = 20;
    options.seed = seed;
    const sim::Pile pile = sim::make_pile(*hub, cell.bin, options);
    msg::Candidates at_height, at_depth;
    for (const auto& p : pile.parts) {
      const Eigen::Vector3d x = p.pose.linear().col(0);
      // The image angle that maps back to the part's heading (camera looking down).
      const double angle = -std::atan2(x.y(), x.x()) + random.uniform(-3, 3) * deg;
      const bool upright = p.pose.linear()(2, 2) > 0;
      const Eigen::Vector3d face =
          upright ? Eigen::Vector3d(p.pose * Eigen::Vector3d(0, 0, face_z)) : p.pose.translation();
      const Eigen::Vector3d position =
          face - Eigen::Vector3d(0, 0, face_z) +
          Eigen::Vector3d(random.uniform(-5, 5), random.uniform(-5, 5), 0) * 1e-3;
      const auto id = static_cast<std::uint32_t>(p.id);
      // The seen face's normal as the detector gives it: within 8 degrees.
      const Eigen::Vector3d z = p.pose.linear().col(2);
      const Eigen::Vector3d seen = upright ? z : Eigen::Vector3d(-z);
      const Eigen::Vector3d u = seen.unitOrthogonal();
      const double towards = random.uniform(0, 2 * std::numbers::pi);
      const Eigen::Vector3d normal =
          Eigen::AngleAxisd(random.uniform(0, 8) * deg,
                            std::cos(towards) * u + std::sin(towards) * seen.cross(u)) *
          seen;
      auto seen_at = [&](const Eigen::Vector3d& at) {
        msg::Candidate c = candidate(id, at, angle);
        c.face_normal = {normal.x(), normal.y(), normal.z()};
        return c;
      };
      at_height.items.push_back(seen_at(position));
      const Eigen::Vector3d camera = overview.translation();
      at_depth.items.push_back(
          seen_at(camera + (position - camera) * (1 + random.uniform(-0.03, 0.03))));
    }
    for (const auto& target : pile.parts) {
      grasp::Request r;
      r.part = "wheel_hub";
      Eigen::Isometry3d pose = target.pose;
      pose.linear() = Eigen::Quaterniond(target.pose.linear()).normalized().toRotationMatrix();
      r.pose = geometry::to_msg(pose);
      r.start =
          geometry::to_msg(at(pose.translation().x(), pose.translation().y(), 0.7) * tool_down);
      for (const auto& other : pile.parts) {
        if (other.id != target.id)
          r.others.push_back({other.id, "wheel_hub", geometry::to_msg(other.pose)});
      }
      const grasp::Plan exact_plan = planner.plan(r);
      const bool exact = exact_plan.ok();
      exact_count.refused += !exact;
      const auto tally = [&](Count& count, std::vector<grasp::KnownPart> others, const char* what) {
        r.others = std::move(others);
        const grasp::Plan plan = planner.plan(r);
        count.refused += !plan.ok();
        if (exact && !plan.ok()) {
          ++count.lost;
          std::printf("  %s refuse: %s\n", what, plan.reason.c_str());
        }
        count.unsafe += !exact && plan.ok();
        if (!exact && plan.ok()) {
          std::printf("  %s unsafe: target %d up %.2f: plans %s; true: %s\n", what, target.id,
                      target.pose.linear()(2, 2), plan.reason.c_str(), exact_plan.reason.c_str());
        }
      };
      const auto rough = [&](const msg::Candidates& c) {
        return grasp_planner::rough_neighbours(c, static_cast<std::uint32_t>(target.id), parts,
                                               overview, cell.bin,
                                               grasp_planner::NodeSettings{}.rough_margin);
      };
      std::size_t placements = 0;  // 2 for a face lying flat, 4 for one leaning
      for (const auto& c : at_height.items) {
        if (c.id == static_cast<std::uint32_t>(target.id)) continue;
        placements += c.face_normal.z < std::cos(5 * deg) ? 4 : 2;
      }
      ASSERT_EQ(rough(at_height).size(), placements);
      tally(height_known, rough(at_height), "rough neighbours at their height");
      tally(depth_rough, rough(at_depth), "rough neighbours at a rough depth");
      tally(none, {}, "no neighbours");
      // Every grasp, rough neighbours and the surface of the others' faces that look up.
      r.others.clear();
      for (const auto& other : pile.parts) {
        if (other.id != target.id)
          r.others.push_back({other.id, "wheel_hub", geometry::to_msg(other.pose)});
      }
      const bool exact_any = every_grasp.plan(r).ok();
      r.others = rough(at_height);
      r.surface.clear();
      for (const auto& other : pile.parts) {
        if (other.id != target.id) add_upward_surface(hub->mesh, other.pose, r.surface);
      }
      const grasp::Plan seen = every_grasp.plan(r);
      with_surface.refused += !seen.ok();
      with_surface.lost += exact_any && !seen.ok();
      with_surface.unsafe += !exact_any && seen.ok();
      if (!exact_any && seen.ok()) {
        std::printf("  with the surface unsafe: target %d: plans %s\n", target.id,
                    seen.reason.c_str());
      }
      r.surface.clear();
      ++parts_planned;
    }
  }
  std::printf("%d parts refused: %d with the true neighbours\n", parts_planned,
              exact_count.refused);
  for (const auto& [count, what] :
       {std::pair{height_known, "with neighbours rough at their height"},
        std::pair{depth_rough, "with neighbours rough at a rough depth"},
        std::pair{none, "with no neighbours"},
        std::pair{with_surface, "with every grasp, rough neighbours and their surface"}}) {
    std::printf(
        "  %d %s (%d planned only with the true ones, %d planned that the "
        "true ones refuse)\n",
        count.refused, what, count.lost, count.unsafe);
  }
  EXPECT_EQ(none.lost, 0) << "no neighbour cannot refuse more";
  EXPECT_LE(height_known.lost, parts_planned / 10);
  // A rough depth puts each neighbour's two placements (upright and upside down) some
  // centimetres off: the price of not knowing its face, paid in refusals, not in contacts.
  EXPECT_LE(depth_rough.lost, parts_planned / 6);
  EXPECT_EQ(height_known.unsafe, 0);
  EXPECT_EQ(depth_rough.unsafe, 0);
  EXPECT_EQ(with_surface.unsafe, 0);
}

// Grasp planner nodes (grasp-planner-1, -2, ... with these settings) on their own domain with
// the fake peers.
class Cell {
 public:
  explicit Cell(const std::vector<grasp_planner::NodeSettings>& settings =
                    std::vector<grasp_planner::NodeSettings>(1))
      : domain_(testkit::next_domain()),
        peer_({.domain_id = domain_, .name = "peers", .qos = testkit::qos_config()}),
        estimator_(peer_, bus::topics::pose_estimate),
        detector_(peer_, bus::topics::candidates),
        gateway_(peer_, bus::topics::robot_state),
        plans_(peer_, bus::topics::grasp_plan) {
    use_source_config();
    const cell::CellData data(data_dir_.path());
    cell::write_registration(data, hub_registration());
    for (const auto& s : settings) {
      service::CommonOptions o;
      o.domain = domain_;
      o.data_folder = data_dir_.path();
      o.instance = "grasp-planner-" + std::to_string(runtimes_.size() + 1);
      runtimes_.push_back(std::make_unique<service::Runtime>(
          service::Description{
              .program = "binpick-grasp-planner", .service = "grasp-planner", .version = "t"},
          o, reference_cell(), testkit::qos_config()));
      nodes_.push_back(std::make_unique<grasp_planner::GraspPlannerNode>(
          *runtimes_.back(), grasp_planner::load_registered_parts(runtimes_.back()->data(), {}),
          s));
    }
    const int n = static_cast<int>(settings.size());
    EXPECT_TRUE(plans_.wait_for_matched(n, 10s));
    // PoseEstimate and Candidates are volatile: one written before the nodes' readers
    // matched is lost.
    for (auto deadline = Clock::now() + 10s;
         (estimator_.matched() < n || detector_.matched() < n || gateway_.matched() < n) &&
         Clock::now() < deadline;) {
      std::this_thread::sleep_for(10ms);
    }
  }

  // The robot at rest, as the gateway streams it.
  void robot_at(const Eigen::Isometry3d& flange) {
    state_.emplace();
    state_->cell_id = "cell-1";
    state_->instance = "robot-gateway-1";
    state_->header = {.cell_id = "cell-1", .source = "fake-gateway", .stamp_ns = service::now_ns()};
    state_->connected = true;
    state_->flange_pose = geometry::to_msg(flange);
    EXPECT_TRUE(gateway_.write(*state_));
  }

  void overview(std::vector<msg::Candidate> items, std::uint64_t request_id = 1,
                std::vector<msg::Vector3> surface = {}) {
    msg::Candidates c;
    c.header = {.cell_id = "cell-1", .source = "fake-detector", .request_id = request_id};
    c.status = msg::Status::ok;
    c.items = std::move(items);
    c.surface = std::move(surface);
    EXPECT_TRUE(detector_.write(c));
  }

  // Replies received so far are dropped: the next plan() returns one sent after it.
  void forget_replies() {
    received_.clear();
    plans_.take();
  }

  // Sends the estimate (resent with the same id, as a request racing discovery may be lost;
  // RobotState with every try, as the gateway streams it) until the GraspPlan of `source`
  // comes.
  // The reply of `source`; with `wait_until_ready`, a busy reply ("not ready": no RobotState
  // or Candidates yet) is not final (the planner answers a resend anew once it has them).
  msg::GraspPlan plan(const msg::PoseEstimate& estimate,
                      const std::string& source = "grasp-planner-1", bool wait_until_ready = true) {
    const auto deadline = Clock::now() + 10s;
    auto resend = Clock::now();
    while (Clock::now() < deadline) {
      for (auto it = received_.begin(); it != received_.end(); ++it) {
        if (it->header.request_id == estimate.header.request_id && it->header.source == source) {
          auto p = *it;
          received_.erase(it);
          if (wait_until_ready && p.status == msg::Status::busy) break;
          return p;
        }
      }
      if (Clock::now() >= resend) {
        if (state_) gateway_.write(*state_);
        EXPECT_TRUE(estimator_.write(estimate));
        resend += 500ms;
      }
      plans_.wait_for_data(50ms);
      for (auto& p : plans_.take()) received_.push_back(std::move(p));
    }
    ADD_FAILURE() << "no GraspPlan of " << source << " for request " << estimate.header.request_id;
    return {};
  }

 private:
  testkit::TempDir data_dir_;
  int domain_;
  bus::Participant peer_;
  bus::Publisher<msg::PoseEstimate> estimator_;
  bus::Publisher<msg::Candidates> detector_;
  bus::Publisher<msg::RobotState> gateway_;
  bus::Subscriber<msg::GraspPlan> plans_;
  std::vector<std::unique_ptr<service::Runtime>> runtimes_;
  std::vector<std::unique_ptr<grasp_planner::GraspPlannerNode>> nodes_;  // after their runtimes
  std::optional<msg::RobotState> state_;
  std::vector<msg::GraspPlan> received_;
};

msg::PoseEstimate estimate(std::uint64_t id, const Eigen::Isometry3d& pose,
                           std::uint32_t candidate_id = 1) {
  msg::PoseEstimate e;
  e.header = {.cell_id = "cell-1", .source = "fake-estimator", .request_id = id};
  e.status = msg::Status::ok;
  e.part = "wheel_hub";
  e.candidate_id = candidate_id;
  e.pose = geometry::to_msg(pose);
  return e;
}

const Eigen::Isometry3d fine_view = at(0.65, 0, 0.7) * tool_down;  // flange above the bin centre
const Eigen::Isometry3d flat_hub = at(0.65, 0, 0, 0.2);            // in the bin's centre

TEST(GraspPlannerNode, AnswersPoseEstimatesWithPlansRefusalsAndRejections) {
  Cell cell;
  // Before any RobotState: no start for the path, so busy (not a refusal), not remembered.
  const auto early = cell.plan(estimate(10, flat_hub), "grasp-planner-1", false);
  EXPECT_EQ(early.status, msg::Status::busy);
  EXPECT_TRUE(early.reason.starts_with("not ready: no RobotState")) << early.reason;

  cell.robot_at(fine_view);
  // The robot, but no overview's Candidates: it would plan blind to the other parts.
  msg::GraspPlan blind;
  for (auto deadline = Clock::now() + 10s;
       !blind.reason.starts_with("not ready: no Candidates") && Clock::now() < deadline;) {
    blind = cell.plan(estimate(10, flat_hub), "grasp-planner-1", false);  // RobotState may race
  }
  EXPECT_EQ(blind.status, msg::Status::busy);
  EXPECT_TRUE(blind.reason.starts_with("not ready: no Candidates")) << blind.reason;

  msg::GraspPlan plan;
  plan.status = msg::Status::failed;
  for (auto deadline = Clock::now() + 10s;
       plan.status != msg::Status::ok && Clock::now() < deadline;) {
    cell.overview({candidate(1, {0.65, 0, 0}, 0)});
    plan = cell.plan(estimate(10, flat_hub));  // the same id: a plan once both are in
  }
  ASSERT_EQ(plan.status, msg::Status::ok) << plan.reason;
  EXPECT_EQ(plan.header.source, "grasp-planner-1");
  EXPECT_EQ(plan.grasp_id, 0u);
  EXPECT_TRUE(plan.reason.starts_with("taught_outside rotation")) << plan.reason;
  EXPECT_FALSE(plan.vertical_approach);
  const std::vector<msg::WaypointKind> order{msg::WaypointKind::pre_grasp, msg::WaypointKind::grasp,
                                             msg::WaypointKind::lift, msg::WaypointKind::via,
                                             msg::WaypointKind::place};
  ASSERT_EQ(plan.waypoints.size(), order.size());
  for (std::size_t i = 0; i < order.size(); ++i) EXPECT_EQ(plan.waypoints[i].kind, order[i]);
  // The taught grasp, moved by the part's pose: the TCP on the hub's axis 30 mm up, from above.
  const Eigen::Isometry3d tool = geometry::from_msg(plan.waypoints[1].flange_pose) *
                                 grasp::PlannerConfig{}.gripper.tool_offset;
  EXPECT_TRUE(tool.translation().isApprox(Eigen::Vector3d(0.65, 0, taught_height), 1e-9))
      << tool.translation().transpose();
  EXPECT_NEAR(tool.linear().col(2).z(), -1, 1e-9);
  EXPECT_EQ(plan.waypoints[1].gripper, msg::GripperAction::close);
  EXPECT_NEAR(plan.waypoints[0].gripper_opening, 0.080, 1e-12);
  EXPECT_GT(geometry::from_msg(plan.waypoints[2].flange_pose).translation().z(),
            geometry::from_msg(plan.waypoints[1].flange_pose).translation().z());

  // The same request id again, with the robot elsewhere: the same reply, stamp and all.
  cell.robot_at(at(0.5, 0.1, 0.8) * tool_down);
  cell.forget_replies();
  EXPECT_EQ(cell.plan(estimate(10, flat_hub)), plan);

  const auto flipped = cell.plan(estimate(11, at(0.65, 0, 0.047) * tool_down));
  EXPECT_EQ(flipped.status, msg::Status::failed);
  EXPECT_TRUE(flipped.reason.starts_with("flipped: ")) << flipped.reason;
  EXPECT_TRUE(flipped.waypoints.empty());

  auto lost = estimate(12, flat_hub);
  lost.status = msg::Status::failed;
  lost.reason = "hole_2 not found in the right image";
  const auto no_pose = cell.plan(lost);
  EXPECT_EQ(no_pose.status, msg::Status::failed);
  EXPECT_EQ(no_pose.reason, "no pose: hole_2 not found in the right image");

  auto gear = estimate(13, flat_hub);
  gear.part = "gear";
  const auto unknown = cell.plan(gear);
  EXPECT_EQ(unknown.status, msg::Status::rejected);
  EXPECT_EQ(unknown.reason, "unknown part \"gear\" (this planner has wheel_hub)");

  // Bad samples are rejected, and the node answers the next request.
  auto skewed = estimate(14, flat_hub);
  skewed.pose.orientation = {0.5, 0, 0, 0.5};
  const auto not_unit = cell.plan(skewed);
  EXPECT_EQ(not_unit.status, msg::Status::rejected);
  EXPECT_TRUE(not_unit.reason.starts_with("bad input: part pose: quaternion")) << not_unit.reason;
  auto nan = estimate(15, flat_hub);
  nan.pose.position.x = std::nan("");
  const auto not_finite = cell.plan(nan);
  EXPECT_EQ(not_finite.status, msg::Status::rejected);
  EXPECT_NE(not_finite.reason.find("not finite"), std::string::npos) << not_finite.reason;
  const auto next = cell.plan(estimate(16, at(0.60, 0.03, 0, 1.0)));
  EXPECT_EQ(next.status, msg::Status::ok) << next.reason;
}

TEST(GraspPlannerNode, OtherCandidatesAreObstaclesAndTheTargetsOwnIsNot) {
  Cell cell;
  cell.robot_at(fine_view);
  // Candidates 1 and 5 lie 30 mm up and 25 mm to either side of the target (as parts leaning
  // on it would): the jaws touch the one that is not the target.
  std::uint64_t id = 100;
  msg::GraspPlan covered;
  for (auto deadline = Clock::now() + 10s;
       covered.reason.find("collision_part") == std::string::npos && Clock::now() < deadline;) {
    cell.overview({candidate(1, {0.625, 0, 0.03}, 0), candidate(5, {0.675, 0, 0.03}, 0)});
    std::this_thread::sleep_for(20ms);
    covered = cell.plan(estimate(id++, flat_hub, 1));  // Candidates may race the estimate
  }
  EXPECT_EQ(covered.status, msg::Status::failed);
  EXPECT_TRUE(covered.reason.starts_with("collision_part: ")) << covered.reason;
  EXPECT_NE(covered.reason.find("part 5"), std::string::npos) << covered.reason;
  // The same part estimated as candidate 5: candidate 1 is the obstacle now.
  const auto other = cell.plan(estimate(id++, flat_hub, 5));
  EXPECT_NE(other.reason.find("part 1"), std::string::npos) << other.reason;
  // Where nothing else lies, a plan.
  const auto free = cell.plan(estimate(id++, at(0.55, -0.08, 0), 7));
  EXPECT_EQ(free.status, msg::Status::ok) << free.reason;
}

// Part 3 lies free; its candidate's rough position is off, on top of part 1. Once part 3 has
// a plan it is picked (or moved by the try): its overview position is no obstacle until the
// next overview.
TEST(GraspPlannerNode, ACandidateWithAPlanIsNoObstacleUntilTheNextOverview) {
  Cell cell;
  cell.robot_at(fine_view);
  const std::vector<msg::Candidate> seen{candidate(1, {0.65, 0, 0}, 0),
                                         candidate(3, {0.675, 0, 0.03}, 0)};
  const auto refused_for_3 = [&](std::uint64_t overview_id, std::uint64_t& id) {
    msg::GraspPlan plan;
    for (auto deadline = Clock::now() + 10s;
         plan.reason.find("part 3") == std::string::npos && Clock::now() < deadline;) {
      cell.overview(seen, overview_id);
      std::this_thread::sleep_for(20ms);
      plan = cell.plan(estimate(id++, flat_hub, 1));
    }
    return plan;
  };
  std::uint64_t id = 300;
  const auto before = refused_for_3(1, id);
  EXPECT_TRUE(before.reason.starts_with("collision_part: ")) << before.reason;
  const auto part_3 = cell.plan(estimate(id++, at(0.55, -0.08, 0), 3));
  ASSERT_EQ(part_3.status, msg::Status::ok) << part_3.reason;
  const auto after = cell.plan(estimate(id++, flat_hub, 1));
  EXPECT_EQ(after.status, msg::Status::ok) << after.reason;
  const auto next_overview = refused_for_3(2, id);
  EXPECT_TRUE(next_overview.reason.starts_with("collision_part: ")) << next_overview.reason;
}

// A flange's face leaning 28 mm above the hub's top (47 mm), as a part the overview missed:
// measured by a fine view whose pose failed, it still blocks the next estimate's grasps, until
// the next overview.
TEST(GraspPlannerNode, SurfaceOfTheOverviewAndEveryFineViewSinceIsAnObstacle) {
  Cell cell;
  cell.robot_at(fine_view);
  msg::PoseEstimate failed_view = estimate(400, flat_hub, 1);
  failed_view.status = msg::Status::failed;
  failed_view.reason = "too few features";
  // A cover over the hub's flange, 75 mm up.
  std::vector<msg::Vector3> cover;
  for (double x = -0.065; x <= 0.065; x += 0.004) {
    for (double y = -0.065; y <= 0.065; y += 0.004) {
      const double rho = std::hypot(x, y);
      if (rho > 0.0275 && rho < 0.065) cover.push_back({0.65 + x, y, 0.075});
    }
  }
  failed_view.surface = cover;
  failed_view.surface.push_back({std::nan(""), 0, 0});  // a bad point is left out, not fatal
  std::uint64_t id = 401;
  msg::GraspPlan blocked;
  for (auto deadline = Clock::now() + 10s;
       blocked.reason.find("collision_surface") == std::string::npos && Clock::now() < deadline;) {
    cell.overview({candidate(1, {0.65, 0, 0}, 0)});
    std::this_thread::sleep_for(20ms);
    failed_view.header.request_id = id++;
    EXPECT_EQ(cell.plan(failed_view).status, msg::Status::failed);
    blocked = cell.plan(estimate(id++, flat_hub, 1));  // Candidates may race the estimates
  }
  EXPECT_TRUE(blocked.reason.starts_with("collision_surface: ")) << blocked.reason;
  EXPECT_NE(blocked.reason.find("touches the measured surface"), std::string::npos);
  // Overview `overview_id` (with `surface`) until the hub's plan is `done` (Candidates may race
  // the estimates).
  const auto plan_after = [&](std::uint64_t overview_id, const std::vector<msg::Vector3>& surface,
                              bool (*done)(const msg::GraspPlan&)) {
    msg::GraspPlan plan;
    for (auto deadline = Clock::now() + 10s; !done(plan) && Clock::now() < deadline;) {
      cell.overview({candidate(1, {0.65, 0, 0}, 0)}, overview_id, surface);
      std::this_thread::sleep_for(20ms);
      plan = cell.plan(estimate(id++, flat_hub, 1));
    }
    return plan;
  };
  const auto planned = [](const msg::GraspPlan& p) { return p.status == msg::Status::ok; };
  const auto refused = [](const msg::GraspPlan& p) {
    return p.reason.find("collision_surface") != std::string::npos;
  };
  // A new overview: the pile may have changed, the old views' surface is gone.
  const auto after = plan_after(2, {}, planned);
  EXPECT_EQ(after.status, msg::Status::ok) << after.reason;

  // The overview's own surface (Candidates.surface) is an obstacle too, until the next one.
  cover.push_back({0, std::nan(""), 0});
  const auto under_overview = plan_after(3, cover, refused);
  EXPECT_TRUE(under_overview.reason.starts_with("collision_surface: ")) << under_overview.reason;
  const auto clear = plan_after(4, {}, planned);
  EXPECT_EQ(clear.status, msg::Status::ok) << clear.reason;
}

// Two planners on one bus, one without others_from_candidates: once the first refuses for
// the candidate lying on the target, the second, which got the same Candidates, plans.
TEST(GraspPlannerNode, WithoutOthersFromCandidatesTheCandidatesAreNoObstacles) {
  Cell cell({{}, {.others_from_candidates = false}});
  cell.robot_at(fine_view);
  std::uint64_t id = 200;
  msg::GraspPlan covered;
  for (auto deadline = Clock::now() + 10s;
       covered.reason.find("collision_part") == std::string::npos && Clock::now() < deadline;) {
    cell.overview({candidate(1, {0.65, 0, 0}, 0), candidate(5, {0.675, 0, 0.03}, 0)});
    std::this_thread::sleep_for(20ms);
    covered = cell.plan(estimate(++id, flat_hub, 1));
  }
  EXPECT_TRUE(covered.reason.starts_with("collision_part: ")) << covered.reason;
  const auto plan = cell.plan(estimate(id, flat_hub, 1), "grasp-planner-2");
  EXPECT_EQ(plan.status, msg::Status::ok) << plan.reason;
}

}  // namespace
