// A connecting rod standing on its edge, measured from the edges of the rendered fine pair
// (the reference cell, the rod's fine view distance). Truth places the rods, gives the
// detector's rough hint (a few centimetres off) and scores.
#include "binpick/pose/edge_stance.hpp"

#include <gtest/gtest.h>

#include <iostream>

#include "rendered_cell.hpp"

namespace binpick::pose {
namespace {

using test_cell::Cell;
using test_cell::kDeg;
using test_cell::Placed;

class EdgeStanceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    cell_ = new Cell();
    rod_ = new sim::PartModel(sim::make_part_model(
        sim::load_part(config::default_config_path("parts/connecting_rod.yaml"))));
    stance_ = new EdgeStance(*rod_);
    distance_ = fine_view_distance(rod_->part, cell_->calibrated(), 0.5);
  }
  static void TearDownTestSuite() {
    delete stance_;
    delete rod_;
    delete cell_;
  }

  Eigen::Isometry3d standing(double x, double y, double turn_deg) const {
    return cell_->cell().bin.pose * Eigen::Translation3d(x, y, 0) *
           Eigen::AngleAxisd(turn_deg * kDeg, Eigen::Vector3d::UnitZ()) * sim::on_edge(rod_->mesh);
  }

  // The fine view above `aim`, as the sequencer takes it, fitted.
  EdgeStanceFit fit(const Eigen::Vector3d& aim, const Eigen::Vector3d& hint,
                    const std::vector<Placed>& parts, std::uint64_t seed) const {
    const auto view = cell_->render(cell_->flange_above(aim, distance_), parts, seed);
    return fit_edge_stance(view, cell_->calibrated(), *stance_, cell_->cell().bin.pose, hint);
  }

  // Position error of the shank's middle [mm] and rotation error under the rod's turn onto
  // itself [deg].
  static std::pair<double, double> errors(const Eigen::Isometry3d& truth,
                                          const Eigen::Isometry3d& fit) {
    const Eigen::Vector3d shank(0.075, 0, 0.01);
    const double mm = ((fit * shank) - (truth * shank)).norm() * 1e3;
    const Eigen::Matrix3d turned = truth.linear() * sim::turned_over_symmetry(rod_->part)->linear();
    const double deg =
        std::min(Eigen::AngleAxisd(truth.linear().transpose() * fit.linear()).angle(),
                 Eigen::AngleAxisd(turned.transpose() * fit.linear()).angle()) /
        kDeg;
    return {mm, deg};
  }

  static Cell* cell_;
  static sim::PartModel* rod_;
  static EdgeStance* stance_;
  static double distance_;
};

Cell* EdgeStanceTest::cell_ = nullptr;
sim::PartModel* EdgeStanceTest::rod_ = nullptr;
EdgeStance* EdgeStanceTest::stance_ = nullptr;
double EdgeStanceTest::distance_ = 0;

TEST_F(EdgeStanceTest, TheStancesTopIsTheRodsEdgeSeenFromAbove) {
  // The rod turns onto itself about its x axis: one way to stand.
  ASSERT_EQ(stance_->stances().size(), 1u);
  const auto& s = stance_->stances().front();
  double highest = 0;
  for (const auto& t : s.top) highest = std::max(highest, t.z());
  // On a boss (37 mm off the axis) and the small eye, the other boss is the top: ~74 mm up.
  EXPECT_NEAR(highest, 0.074, 0.003);
  // Its top: the rod's 195 mm length by its 20 mm thickness, in 1 mm cells. Its edges: the
  // outline (both sides and the ends, ~0.43 m) and the rims of its eyes and bosses across it.
  EXPECT_NEAR(static_cast<double>(s.top.size()) * 1e-6, 0.195 * 0.020, 0.195 * 0.020 * 0.15);
  EXPECT_GT(s.outline.size(), 430u);
  EXPECT_LT(s.outline.size(), 800u);
  double weights = 0;
  for (const auto& e : s.outline) weights += e.weight;
  EXPECT_NEAR(weights, 1.0, 1e-9);
  EXPECT_THROW(EdgeStance(*rod_, 0.02), std::invalid_argument);
}

TEST_F(EdgeStanceTest, ARodOnItsEdgeIsMeasuredFromBothImagesEdges) {
  struct Case {
    double x, y, turn_deg;
    Eigen::Vector3d hint_offset;
  };
  const Case cases[] = {{0.0, 0.0, 20, {0.02, -0.01, 0}},
                        {0.05, -0.04, 137, {-0.03, 0.02, 0}},
                        {-0.06, 0.05, -75, {0.0, 0.03, 0.02}},
                        {0.02, 0.06, 200, {0.015, 0.015, -0.01}}};
  std::uint64_t seed = 3;
  for (const auto& c : cases) {
    const Eigen::Isometry3d truth = standing(c.x, c.y, c.turn_deg);
    const Eigen::Vector3d hint = truth * Eigen::Vector3d(0.075, 0, 0.01) + c.hint_offset;
    const auto f = fit(hint, hint, {{rod_, truth}}, seed++);
    const auto [mm, deg] = errors(truth, f.part_in_base);
    std::cout << "turned " << c.turn_deg << " deg: " << (f.ok ? "ok" : f.reason) << ", scores "
              << f.score << " / " << f.right_score << ", " << f.height_offset * 1e3
              << " mm up; error " << mm << " mm, " << deg << " deg\n";
    EXPECT_TRUE(f.ok) << f.reason;
    // The jaws close across its 20 mm thickness from 30 mm: 5 mm either side. Measured here:
    // 0.1-0.8 mm, under 0.1 deg.
    EXPECT_LT(mm, 1.5);
    EXPECT_LT(deg, 0.5);
  }
}

TEST_F(EdgeStanceTest, ANeighbourLyingBesideItDoesNotMoveTheFit) {
  const Eigen::Isometry3d truth = standing(0.0, 0.0, 60);
  const Eigen::Isometry3d beside = cell_->cell().bin.pose * Eigen::Translation3d(-0.03, 0.07, 0) *
                                   Eigen::AngleAxisd(-20 * kDeg, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d centre = truth * Eigen::Vector3d(0.075, 0, 0.01);
  const auto f = fit(centre, centre, {{rod_, truth}, {rod_, beside}}, 21);
  ASSERT_TRUE(f.ok) << f.reason;
  const auto [mm, deg] = errors(truth, f.part_in_base);
  std::cout << "beside a lying rod: scores " << f.score << " / " << f.right_score << "; error "
            << mm << " mm, " << deg << " deg\n";
  EXPECT_LT(mm, 1.5);
  EXPECT_LT(deg, 1.0);
}

// The bin's walls: a stance reaching beyond the floor is not taken (a wall's top is a long
// strip like a rod's edge, seen from above).
TEST_F(EdgeStanceTest, AStanceReachingBeyondTheFloorIsNotTaken) {
  const Eigen::Isometry3d truth = standing(0.0, 0.0, 20);
  const Eigen::Vector3d hint = truth * Eigen::Vector3d(0.075, 0, 0.01);
  const auto view = cell_->render(cell_->flange_above(hint, distance_), {{rod_, truth}}, 51);
  EdgeStanceFitOptions in_bin;
  in_bin.floor_half_size = {0.25, 0.19};
  EXPECT_TRUE(
      fit_edge_stance(view, cell_->calibrated(), *stance_, cell_->cell().bin.pose, hint, in_bin)
          .ok);
  EdgeStanceFitOptions small = in_bin;
  small.floor_half_size = {0.25, 0.02};
  const auto f =
      fit_edge_stance(view, cell_->calibrated(), *stance_, cell_->cell().bin.pose, hint, small);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.reason.find("beyond the floor"), std::string::npos) << f.reason;
}

// On its edge 30 mm up (on another part): not where the stance on the floor would put it in
// the images, so not taken (the matcher does not find the stance's top there, or the stereo
// pair puts it off the floor).
TEST_F(EdgeStanceTest, ARodOnItsEdgeAboveTheFloorIsNotTaken) {
  const Eigen::Isometry3d raised = Eigen::Translation3d(0, 0, 0.03) * standing(0.01, -0.02, 45);
  const Eigen::Vector3d hint = raised * Eigen::Vector3d(0.075, 0, 0.01);
  const auto f = fit(hint, hint, {{rod_, raised}}, 31);
  std::cout << "raised: " << f.reason << "\n";
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.reason.find("no part standing on its edge"), std::string::npos) << f.reason;
}

TEST_F(EdgeStanceTest, ARodLyingFlatOrNoneIsNotTakenForOneOnItsEdge) {
  const Eigen::Isometry3d flat = cell_->cell().bin.pose * Eigen::Translation3d(-0.07, 0.0, 0) *
                                 Eigen::AngleAxisd(30 * kDeg, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d hint = flat * Eigen::Vector3d(0.075, 0, 0.02);
  const auto lying = fit(hint, hint, {{rod_, flat}}, 11);
  EXPECT_FALSE(lying.ok);
  EXPECT_NE(lying.reason.find("no part standing on its edge"), std::string::npos) << lying.reason;
  std::cout << "lying flat: " << lying.reason << "\n";
  const auto empty = fit(hint, hint, {}, 12);
  EXPECT_FALSE(empty.ok);
  EXPECT_NE(empty.reason.find("no part standing on its edge"), std::string::npos) << empty.reason;
  std::cout << "none: " << empty.reason << "\n";
  StereoView bad;
  EXPECT_NE(fit_edge_stance(bad, cell_->calibrated(), *stance_, cell_->cell().bin.pose, hint)
                .reason.find("left image"),
            std::string::npos);
}

// The fine search of a candidate an on-edge overview model found: the rod's pose from its
// edges, its 6-DOF offset from the reference pose (the rod registered lying flat); the same
// candidate from a flat model is searched for its face's features, which are not there.
TEST_F(EdgeStanceTest, TheFineSearchMeasuresACandidateOfAnOnEdgeModelByItsEdges) {
  const Eigen::Isometry3d flat = cell_->cell().bin.pose * Eigen::Translation3d(0.01, 0.0, 0) *
                                 Eigen::AngleAxisd(10 * kDeg, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d rough = flat * Eigen::Vector3d(0.075, 0, 0);
  const auto reference_view = cell_->render(
      cell_->flange_above(rough + Eigen::Vector3d(0, 0, 0.02), distance_), {{rod_, flat}}, 41);
  const auto fine = register_fine_view(reference_view, cell_->calibrated(), *rod_,
                                       cell_->cell().bin.pose, rough, "fine_0.yml");
  ASSERT_TRUE(fine.ok) << fine.reason;
  cell::PartRegistration registration;
  registration.part = "connecting_rod";
  registration.fine_models = {fine.registered};
  registration.overview_models = {{.file = "overview_0.yml", .distance = 1.3, .features = {}},
                                  {.file = "overview_1.yml",
                                   .distance = 1.3,
                                   .features = {},
                                   .part_in_camera = {},
                                   .on_edge = true}};
  registration.reference_pose = fine.reference_pose;
  registration.reference_flange = fine.reference_flange;
  PartPoseEstimator estimator(*rod_, registration, {fine.model});

  const Eigen::Isometry3d truth = standing(-0.02, 0.03, 75);
  const Eigen::Vector3d hint =
      truth * Eigen::Vector3d(0.075, 0, 0.01) + Eigen::Vector3d(0.01, -0.02, 0);
  const auto view = cell_->render(cell_->flange_above(hint, distance_), {{rod_, truth}}, 42);
  const auto on_edge =
      estimator.estimate(view, cell_->calibrated(), {.position_in_base = hint, .on_edge = true});
  ASSERT_TRUE(on_edge.ok) << on_edge.reason;
  const auto [mm, deg] = errors(truth, on_edge.object.in_base);
  EXPECT_LT(mm, 1.5);
  EXPECT_LT(deg, 0.5);
  const auto offset = vision::six_dof_offset(fine.reference_pose, on_edge.object.in_base);
  EXPECT_TRUE(offset.translation.isApprox(on_edge.object.offset.translation, 1e-12));
  const Eigen::Isometry3d left = view.flange_in_base * cell_->calibrated().left_in_flange;
  EXPECT_TRUE((left * on_edge.object.in_camera).isApprox(on_edge.object.in_base, 1e-9));

  const auto lying = estimator.estimate(view, cell_->calibrated(), {.position_in_base = hint});
  EXPECT_FALSE(lying.ok);
}

}  // namespace
}  // namespace binpick::pose
