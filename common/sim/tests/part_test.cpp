#include "binpick/sim/part.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "binpick/testing/source_tree.hpp"
#include "binpick/testing/temp_dir.hpp"

namespace binpick::sim {
namespace {

constexpr double pi = std::numbers::pi;
constexpr double mm = 1e-3;

std::string part_path(const std::string& name) {
  return testkit::source_path("config/parts/" + name + ".yaml");
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

double disc_mm3(double diameter, double height) { return pi / 4 * diameter * diameter * height; }

// The rod's outline area, independently of the library: per column x, the union of the
// intervals that the eyes, the bosses and the shank's trapezoid cover, integrated over x.
double rod_outline_area_mm2() {
  struct Disc {
    double x, y, r;
  };
  const Disc discs[] = {{0, 0, 30}, {150, 0, 15}, {0, 29, 8}, {0, -29, 8}};
  const double x_min = -30, x_max = 165;
  const int columns = 200000;
  const double dx = (x_max - x_min) / columns;
  double area = 0;
  for (int i = 0; i < columns; ++i) {
    const double x = x_min + (i + 0.5) * dx;
    std::vector<std::pair<double, double>> iv;
    for (const Disc& d : discs) {
      if (std::abs(x - d.x) < d.r) {
        const double s = std::sqrt(d.r * d.r - (x - d.x) * (x - d.x));
        iv.emplace_back(d.y - s, d.y + s);
      }
    }
    if (x >= 0 && x <= 150) {
      const double w = (24 + (14 - 24) * x / 150) / 2;
      iv.emplace_back(-w, w);
    }
    std::sort(iv.begin(), iv.end());
    double low = iv[0].first, high = iv[0].second;
    for (const auto& [a, b] : iv) {
      if (a > high) {
        area += (high - low) * dx;
        low = a;
      }
      high = std::max(high, b);
    }
    area += (high - low) * dx;
  }
  return area;
}

// Analytic volumes of the described solids, in mm³.
double wheel_hub_mm3() {
  return disc_mm3(130, 12) + disc_mm3(70, 35) - disc_mm3(55, 47) - 5 * disc_mm3(13, 12);
}
double brake_disc_mm3() {
  return disc_mm3(280, 22) + disc_mm3(160, 45) - disc_mm3(70, 67) - 5 * disc_mm3(14, 67);
}
double connecting_rod_mm3() {
  const double holes = disc_mm3(40, 20) + disc_mm3(20, 20) + 2 * disc_mm3(8, 20);
  // Pocket x from 30 + 3 to 150 - 15 - 3, half widths (shank half width - flange) at its ends.
  const auto half = [](double x) { return (24 + (14 - 24) * x / 150) / 2 - 3; };
  const double pocket = (132 - 33) * (half(33) + half(132)) * 5;
  return rod_outline_area_mm2() * 20 - holes - 2 * pocket;
}

struct Shipped {
  std::string name;
  double volume_mm3;
};

class ShippedPart : public ::testing::TestWithParam<Shipped> {};

TEST_P(ShippedPart, MeshIsWatertightWithTheDescribedVolume) {
  const auto start = std::chrono::steady_clock::now();
  const PartModel model = make_part_model(load_part(part_path(GetParam().name)));
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const WatertightCheck check = check_watertight(model.mesh);
  EXPECT_TRUE(check.watertight) << check.problem;
  const double expected = GetParam().volume_mm3 * 1e-9;
  const double v = volume(model.mesh);
  EXPECT_NEAR(v / expected, 1, 0.005) << v << " m³ vs " << expected << " m³";
  std::printf("%s: %zu vertices, %zu triangles, volume %.1f cm³ (%.3f %% off), %.2f ms\n",
              GetParam().name.c_str(), model.mesh.vertices.size(), model.mesh.triangles.size(),
              v * 1e6, 100 * (v / expected - 1), ms);
}

TEST_P(ShippedPart, CollisionBoxesCoverTheMesh) {
  const PartModel model = make_part_model(load_part(part_path(GetParam().name)));
  Eigen::AlignedBox3d mesh_bounds, box_bounds;
  for (const auto& v : model.mesh.vertices) mesh_bounds.extend(v);
  double box_volume = 0;
  for (const Box& box : model.collision_boxes) {
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1,
                                 (corner & 4) ? 1 : -1);
      box_bounds.extend(box.pose * Eigen::Vector3d(sign.cwiseProduct(box.half_extents)));
    }
    box_volume += 8 * box.half_extents.prod();
    EXPECT_GT(box.half_extents.minCoeff(), 0);
  }
  const Eigen::Vector3d slack = Eigen::Vector3d::Constant(1e-9);
  EXPECT_TRUE(box_bounds.contains(mesh_bounds.min() + slack) &&
              box_bounds.contains(mesh_bounds.max() - slack))
      << "boxes " << box_bounds.min().transpose() << " .. " << box_bounds.max().transpose()
      << ", mesh " << mesh_bounds.min().transpose() << " .. " << mesh_bounds.max().transpose();
  // Boxes overlap and ignore holes, so they hold more than the solid, but not wildly more.
  const double ratio = box_volume / volume(model.mesh);
  EXPECT_GT(ratio, 1.0);
  EXPECT_LT(ratio, 2.0);
  std::printf("%s: %zu collision boxes, %.2f x the mesh's volume\n", GetParam().name.c_str(),
              model.collision_boxes.size(), ratio);
}

// The hub's flange (130 mm) has the ring_segments' 16 boxes; its 70 mm hub fewer, 12, whose
// corners stand out of their circle no further than the flange's stand out of its.
TEST(CollisionBoxes, ASmallerRingGetsFewerBoxesThatStandOutNoFurther) {
  const PartModel hub = make_part_model(load_part(part_path("wheel_hub")));
  ASSERT_EQ(hub.part.collision_ring_segments, 16);
  // How far each ring's box corners reach beyond its radius, the flange's below z = 12 mm.
  double flange_excess = 0, hub_excess = 0;
  int flange_boxes = 0, hub_boxes = 0;
  for (const Box& box : hub.collision_boxes) {
    const bool flange = box.pose.translation().z() < 12 * mm;
    (flange ? flange_boxes : hub_boxes) += 1;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1,
                                 (corner & 4) ? 1 : -1);
      const Eigen::Vector3d p = box.pose * Eigen::Vector3d(sign.cwiseProduct(box.half_extents));
      const double r = std::hypot(p.x(), p.y());
      if (flange) {
        flange_excess = std::max(flange_excess, r - 65 * mm);
      } else {
        hub_excess = std::max(hub_excess, r - 35 * mm);
      }
    }
  }
  EXPECT_EQ(flange_boxes, 16);
  EXPECT_EQ(hub_boxes, 12);
  EXPECT_GT(flange_excess, 1.2 * mm);
  EXPECT_LE(hub_excess, flange_excess);
  // Eight boxes would stand out further: 12 is the fewest.
  EXPECT_GT(35 * mm * (1 / std::cos(std::numbers::pi / 8) - 1), flange_excess);
}

TEST_P(ShippedPart, HasThreeNonCollinearFeaturesAndGrasps) {
  const PartModel model = make_part_model(load_part(part_path(GetParam().name)));
  EXPECT_GE(model.part.features.size(), 3u);
  EXPECT_GT(max_feature_offset_from_line(model.part.features), 10 * mm);
  EXPECT_FALSE(model.part.grasps.empty());
  const auto n = static_cast<Eigen::Index>(model.part.features.size());
  ASSERT_EQ(model.feature_distances.rows(), n);
  EXPECT_TRUE(model.feature_distances.isApprox(model.feature_distances.transpose()));
  EXPECT_NEAR(model.feature_distances.diagonal().norm(), 0, 1e-12);
  EXPECT_GT(model.mass.mass, 0.1);
}

INSTANTIATE_TEST_SUITE_P(Reference, ShippedPart,
                         ::testing::Values(Shipped{"wheel_hub", wheel_hub_mm3()},
                                           Shipped{"brake_disc", brake_disc_mm3()},
                                           Shipped{"connecting_rod", connecting_rod_mm3()}),
                         [](const auto& p) { return p.param.name; });

TEST(Part, GenerationOfTheThreePartsTakesTensOfMilliseconds) {
  const auto start = std::chrono::steady_clock::now();
  std::size_t triangles = 0;
  for (const char* name : {"wheel_hub", "brake_disc", "connecting_rod"}) {
    triangles += make_part_model(load_part(part_path(name))).mesh.triangles.size();
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::printf("three parts loaded and generated in %.1f ms (%zu triangles)\n", ms, triangles);
}

TEST(Part, WheelHubFeaturesAreTheBoreAndBoltHolesOnTheirFaces) {
  const PartModel hub = make_part_model(load_part(part_path("wheel_hub")));
  const auto& f = hub.part.features;
  ASSERT_EQ(f.size(), 12u);
  EXPECT_EQ(f[0].id, "bore");
  EXPECT_EQ(f[0].kind, FeatureKind::circle);
  EXPECT_TRUE(f[0].position.isApprox(Eigen::Vector3d(0, 0, 47 * mm)));
  EXPECT_DOUBLE_EQ(f[0].radius, 27.5 * mm);
  for (int i = 0; i < 5; ++i) {
    const double a = 2 * pi * i / 5;
    EXPECT_EQ(f[1 + i].id, "hole_" + std::to_string(i));
    EXPECT_NEAR(
        (f[1 + i].position - Eigen::Vector3d(50 * std::cos(a), 50 * std::sin(a), 12) * mm).norm(),
        0, 1e-12);
    EXPECT_TRUE(f[1 + i].normal.isApprox(Eigen::Vector3d::UnitZ()));
    EXPECT_DOUBLE_EQ(f[1 + i].radius, 6.5 * mm);
  }
  // The bottom face (upside down): the same circles at z = 0, seen from -z.
  EXPECT_EQ(f[6].id, "bore_bottom");
  EXPECT_LT(f[6].position.norm(), 1e-12);
  for (int i = 0; i < 6; ++i) {
    EXPECT_NEAR(
        (f[6 + i].position - Eigen::Vector3d(f[i].position.x(), f[i].position.y(), 0)).norm(), 0,
        1e-12)
        << f[6 + i].id;
    EXPECT_TRUE(f[6 + i].normal.isApprox(-Eigen::Vector3d::UnitZ())) << f[6 + i].id;
    EXPECT_DOUBLE_EQ(f[6 + i].radius, f[i].radius);
  }
  const Eigen::MatrixXd& d = hub.feature_distances;
  EXPECT_NEAR(d(1, 2), 100 * std::sin(pi / 5) * mm, 1e-12);
  EXPECT_NEAR(d(1, 3), 100 * std::sin(2 * pi / 5) * mm, 1e-12);
  EXPECT_NEAR(d(0, 4), std::hypot(50, 35) * mm, 1e-12);

  EXPECT_NEAR(hub.mass.mass, 7850 * wheel_hub_mm3() * 1e-9, 0.005 * hub.mass.mass);
  EXPECT_NEAR(hub.mass.centre_of_mass.head<2>().norm(), 0, 1e-6);
  ASSERT_EQ(hub.part.grasps.size(), 4u);
  EXPECT_EQ(hub.part.grasps[0].rotational_symmetry, 5);
  EXPECT_DOUBLE_EQ(hub.part.grasps[0].opening, 80 * mm);
  EXPECT_TRUE(hub.part.grasps[0].pose.translation().isApprox(Eigen::Vector3d(0, 0, 32 * mm)));
  // Approach from above: the tool's z points down the part's axis.
  EXPECT_TRUE((hub.part.grasps[0].pose.linear() * Eigen::Vector3d::UnitZ())
                  .isApprox(-Eigen::Vector3d::UnitZ()));
  // The underside's grasp: tool z along the part's z, from the bottom face into the bore.
  EXPECT_EQ(hub.part.grasps[2].id, "bore_inside_upside_down");
  EXPECT_TRUE(hub.part.grasps[2].pose.isApprox(
      Eigen::Isometry3d(Eigen::Translation3d(0, 0, 10 * mm)), 1e-12));
  // Tipped onto its rim: jaws across the flange (tool y along the part's z) 10 mm in from its
  // edge, approaching the axis, at 24 places round the rim.
  const sim::Grasp& rim = hub.part.grasps[3];
  EXPECT_EQ(rim.id, "flange_rim");
  EXPECT_EQ(rim.rotational_symmetry, 24);
  EXPECT_TRUE(rim.pose.translation().isApprox(Eigen::Vector3d(55, 0, 6) * mm, 1e-12));
  EXPECT_TRUE((rim.pose.linear() * Eigen::Vector3d::UnitZ()).isApprox(-Eigen::Vector3d::UnitX()));
  EXPECT_TRUE((rim.pose.linear() * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d::UnitZ()));
  // The taught face is the flange's top, where the hole circle is.
  EXPECT_TRUE(sim::taught_face_centre(hub.part).isApprox(Eigen::Vector3d(0, 0, 12 * mm), 1e-12));
  EXPECT_NEAR(sim::taught_face_radius(hub.part), (50 + 6.5) * mm, 1e-12);
  EXPECT_NEAR(sim::taught_face_radius(hub.part, Face::bottom), (50 + 6.5) * mm, 1e-12);
}

// The mesh's vertices on the floor (within 1e-9 m of its lowest) at `pose`, and the lowest z.
std::vector<Eigen::Vector3d> on_floor(const Mesh& mesh, const Eigen::Isometry3d& pose,
                                      double& lowest) {
  lowest = 1e9;
  for (const auto& v : mesh.vertices) lowest = std::min(lowest, (pose * v).z());
  std::vector<Eigen::Vector3d> out;
  for (const auto& v : mesh.vertices) {
    if ((pose * v).z() < lowest + 1e-9) out.push_back(pose * v);
  }
  return out;
}

TEST(Part, AHubTippedOverLiesOnItsFlangesRimAndItsHubsEnd) {
  const PartModel hub = make_part_model(load_part(part_path("wheel_hub")));
  const Eigen::Isometry3d tipped = tipped_over(hub.mesh);
  // The hull's cone from the flange's rim (r 65, z 12) to the hub's end (r 35, z 47) on the
  // floor: 90 - atan(30 / 35) degrees below it, 49.4 from upside down.
  EXPECT_NEAR(lean_from_flat(tipped) * 180 / pi, 90 - std::atan2(30, 35) * 180 / pi, 0.01);
  EXPECT_LT(tipped.linear()(2, 2), 0);  // its bottom face looks up
  EXPECT_NEAR(tipped.translation().head<2>().norm(), 0, 1e-12);
  double lowest = 0;
  const auto touching = on_floor(hub.mesh, tipped, lowest);
  EXPECT_NEAR(lowest, 0, 1e-12);
  // On the rim and on the hub's end, 46 mm apart along the cone.
  double apart = 0;
  for (const auto& a : touching) {
    for (const auto& b : touching) apart = std::max(apart, (a - b).norm());
  }
  EXPECT_NEAR(apart, std::hypot(30, 35) * mm, 0.01 * mm);
  // Its origin, the bottom face's centre, 57 mm up: as the piles' tipped hubs lie.
  EXPECT_NEAR(tipped.translation().z(), 0.0572, 0.0005);
  EXPECT_NEAR(lean_from_flat(Eigen::Isometry3d(turned_over_about_x())), 0, 1e-12);
}

TEST(Part, AHubProppedSteeperStandsOnItsFlangesRimAlone) {
  const PartModel hub = make_part_model(load_part(part_path("wheel_hub")));
  const Eigen::Isometry3d tipped = tipped_over(hub.mesh);
  // At tipped_over's own lean, the same pose.
  const Eigen::Isometry3d same = propped_on_rim(hub.mesh, lean_from_flat(tipped));
  EXPECT_LT((same.matrix() - tipped.matrix()).norm(), 1e-9);
  // Steeper, on its flange's rim only: the lowest point 65 mm out from the axis.
  const double lean = 70 * pi / 180;
  const Eigen::Isometry3d propped = propped_on_rim(hub.mesh, lean);
  EXPECT_NEAR(lean_from_flat(propped), lean, 1e-12);
  EXPECT_LT(propped.linear()(2, 2), 0);
  double lowest = 1;
  const auto touching = on_floor(hub.mesh, propped, lowest);
  EXPECT_NEAR(lowest, 0, 1e-12);
  for (const auto& p : touching) {
    const Eigen::Vector3d in_part = propped.inverse() * p;
    EXPECT_NEAR(in_part.head<2>().norm(), 65 * mm, 0.5 * mm);
    EXPECT_LE(in_part.z(), 12 * mm + 1e-9);
  }
  EXPECT_THROW(propped_on_rim(hub.mesh, -0.1), std::invalid_argument);
  EXPECT_THROW(propped_on_rim(hub.mesh, 2), std::invalid_argument);
}

TEST(Part, ARodOnEdgeStandsOnABossAndItsSmallEye) {
  const PartModel rod = make_part_model(load_part(part_path("connecting_rod")));
  const Eigen::Isometry3d standing = on_edge(rod.mesh);
  EXPECT_NEAR(lean_from_flat(standing) * 180 / pi, 90, 1e-9);
  EXPECT_NEAR(standing.translation().head<2>().norm(), 0, 1e-12);
  // Rolled from the boss's bottom (y -37 at x 0) onto the small eye's (y -15 at x 150).
  const Eigen::Vector3d axis = standing.linear().col(0);
  EXPECT_NEAR(std::asin(-axis.z()) * 180 / pi, std::atan2(22, 150) * 180 / pi, 0.05);
  double lowest = 1;
  const auto touching = on_floor(rod.mesh, standing, lowest);
  EXPECT_NEAR(lowest, 0, 1e-12);
  bool on_boss = false, on_small_eye = false;
  for (const auto& p : touching) {
    const Eigen::Vector3d in_part = standing.inverse() * p;
    // On the outlines' polygons, whose vertices lie up to a chord error outside the circles.
    on_boss = on_boss || (in_part.head<2>() - Eigen::Vector2d(0, -29) * mm).norm() < 8.1 * mm;
    on_small_eye =
        on_small_eye || (in_part.head<2>() - Eigen::Vector2d(150, 0) * mm).norm() < 15.1 * mm;
  }
  EXPECT_TRUE(on_boss && on_small_eye);
  // Its centre of mass above the span it stands on.
  const Eigen::Vector3d com = standing * rod.mass.centre_of_mass;
  double min_x = 1, max_x = -1;
  for (const auto& p : touching) {
    min_x = std::min(min_x, p.x());
    max_x = std::max(max_x, p.x());
  }
  EXPECT_GT(com.x(), min_x);
  EXPECT_LT(com.x(), max_x);
  // A hub stands on its rim, its axis level.
  const PartModel hub = make_part_model(load_part(part_path("wheel_hub")));
  EXPECT_NEAR(lean_from_flat(on_edge(hub.mesh)) * 180 / pi, 90, 1e-9);
  EXPECT_THROW(on_edge(Mesh{}), std::invalid_argument);
}

TEST(Part, BrakeDiscHolesOpenOnTheHat) {
  const Part disc = load_part(part_path("brake_disc"));
  ASSERT_EQ(disc.features.size(), 12u);
  EXPECT_TRUE(disc.features[1].position.isApprox(Eigen::Vector3d(57, 0, 67) * mm));
  EXPECT_DOUBLE_EQ(disc.features[1].radius, 7 * mm);
  EXPECT_TRUE(disc.features[0].position.isApprox(Eigen::Vector3d(0, 0, 67) * mm));
  // Through the friction ring too: the underside shows them.
  EXPECT_EQ(disc.features[7].id, "hole_0_bottom");
  EXPECT_TRUE(disc.features[7].position.isApprox(Eigen::Vector3d(57, 0, 0) * mm));
  EXPECT_TRUE(disc.features[7].normal.isApprox(-Eigen::Vector3d::UnitZ()));
}

TEST(Part, ConnectingRodFeaturesAreTheEyesAndCapBolts) {
  const PartModel rod = make_part_model(load_part(part_path("connecting_rod")));
  const auto& f = rod.part.features;
  ASSERT_EQ(f.size(), 4u);
  EXPECT_TRUE(f[0].position.isApprox(Eigen::Vector3d(0, 0, 20) * mm));
  EXPECT_TRUE(f[1].position.isApprox(Eigen::Vector3d(150, 0, 20) * mm));
  EXPECT_TRUE(f[2].position.isApprox(Eigen::Vector3d(0, 29, 20) * mm));
  EXPECT_DOUBLE_EQ(f[0].radius, 20 * mm);
  EXPECT_DOUBLE_EQ(f[1].radius, 10 * mm);
  EXPECT_DOUBLE_EQ(f[2].radius, 4 * mm);
  const Eigen::MatrixXd& d = rod.feature_distances;
  EXPECT_NEAR(d(0, 1), 150 * mm, 1e-12);
  EXPECT_NEAR(d(2, 3), 58 * mm, 1e-12);
  EXPECT_NEAR(d(1, 2), std::hypot(150, 29) * mm, 1e-12);
  // The small eye lies 150 mm off the line through the cap bolts.
  EXPECT_NEAR(max_feature_offset_from_line(f), 150 * mm, 1e-9);
  EXPECT_EQ(rod.part.grasps[0].rotational_symmetry, 1);
  // Symmetric about the rod's axis, heavier at the big end.
  EXPECT_NEAR(rod.mass.centre_of_mass.y(), 0, 1e-6);
  EXPECT_LT(rod.mass.centre_of_mass.x(), 75 * mm);
  // The taught face's middle: the centre of the circle through the small eye and the cap
  // bolts (x² + 29² = (150 - x)²), which also holds the big eye; the big eye's bore reaches
  // furthest from it.
  const double middle_mm = (150.0 * 150 - 29 * 29) / 300;
  EXPECT_TRUE(taught_face_centre(rod.part).isApprox(Eigen::Vector3d(middle_mm, 0, 20) * mm, 1e-12));
  EXPECT_NEAR(taught_face_radius(rod.part), (middle_mm + 20) * mm, 1e-12);
  // Turned over about its axis through its mid-plane, the rod is the same solid: every vertex
  // of its mesh lands on one.
  const auto turn = turned_over_symmetry(rod.part);
  ASSERT_TRUE(turn);
  for (const auto& v : rod.mesh.vertices) {
    double nearest = 1;
    for (const auto& w : rod.mesh.vertices) nearest = std::min(nearest, (*turn * v - w).norm());
    ASSERT_LT(nearest, 1e-9) << v.transpose();
  }
  auto one_boss = rod.part;
  std::get<Rod>(one_boss.shape).bosses.pop_back();
  EXPECT_FALSE(turned_over_symmetry(one_boss));
  EXPECT_FALSE(turned_over_symmetry(load_part(part_path("wheel_hub"))));
}

TEST(Part, ANewPartOfAKnownKindNeedsOnlyAFile) {
  testkit::TempDir dir;
  const auto path = dir.write("flanged_sleeve.yaml", R"(name: flanged_sleeve
kind: stepped_disc
stepped_disc:
  bore_diameter_mm: 20
  steps:
    - {diameter_mm: 90, height_mm: 8}
    - {diameter_mm: 60, height_mm: 10}
    - {diameter_mm: 40, height_mm: 25}
  hole_circle: {diameter_mm: 75, count: 4, hole_diameter_mm: 8, phase_deg: 45}
mass_kg: 0.5
features:
  - {id: bore, kind: circle, from: bore}
  - {id: h0, kind: circle, from: hole, index: 0}
  - {id: h1, kind: circle, from: hole, index: 1}
  - {id: key, kind: pattern, position_mm: [0, 25, 18], normal: [0, 0, 2]}
grasps:
  - {id: top, position_mm: [0, 0, 30], rpy_deg: [180, 0, 0], opening_mm: 50, symmetry: none}
)");
  const PartModel model = make_part_model(load_part(path));
  EXPECT_TRUE(check_watertight(model.mesh).watertight) << check_watertight(model.mesh).problem;
  const double expected =
      disc_mm3(90, 8) + disc_mm3(60, 10) + disc_mm3(40, 25) - disc_mm3(20, 43) - 4 * disc_mm3(8, 8);
  EXPECT_NEAR(volume(model.mesh) / (expected * 1e-9), 1, 0.005);
  EXPECT_DOUBLE_EQ(model.mass.mass, 0.5);
  EXPECT_EQ(model.part.features[3].kind, FeatureKind::pattern);
  EXPECT_TRUE(model.part.features[3].normal.isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE(model.part.features[1].position.isApprox(
      Eigen::Vector3d(37.5 * std::cos(pi / 4), 37.5 * std::sin(pi / 4), 8) * mm));
}

// Coarse and fine circles move every vertex of the caps; the triangulation must cope.
TEST(Part, MeshesStayWatertightAtAnyResolution) {
  for (const char* name : {"wheel_hub", "brake_disc", "connecting_rod"}) {
    Part part = load_part(part_path(name));
    for (const double chord_mm : {0.005, 0.02, 0.2, 1.0, 3.0}) {
      part.max_chord_error = chord_mm * mm;
      const Mesh mesh = make_mesh(part);
      const WatertightCheck check = check_watertight(mesh);
      EXPECT_TRUE(check.watertight) << name << " at " << chord_mm << " mm: " << check.problem;
    }
  }
}

// Hole circles at every phase and count, and bosses anywhere around the big eye, put hole
// vertices level with outline vertices, where bridging holes into the outline is delicate.
TEST(Part, VariantsOfTheShippedPartsStayWatertight) {
  Part hub = load_part(part_path("wheel_hub"));
  auto& disc = std::get<SteppedDisc>(hub.shape);
  for (int count = 3; count <= 8; ++count) {
    for (int phase_deg = 0; phase_deg < 360; phase_deg += 15) {
      disc.hole_circle->count = count;
      disc.hole_circle->phase = phase_deg * pi / 180;
      const WatertightCheck check = check_watertight(make_mesh(hub));
      EXPECT_TRUE(check.watertight) << count << " holes at " << phase_deg << "°: " << check.problem;
    }
  }
  // Bosses behind the eye fall apart from it (the validator says so); the others must mesh.
  const std::string rod_text = read_text(part_path("connecting_rod"));
  testkit::TempDir dir;
  int meshed = 0;
  for (int angle_deg = 10; angle_deg <= 350; angle_deg += 20) {
    const double a = angle_deg * pi / 180;
    std::string text = rod_text;
    for (const double sign : {1.0, -1.0}) {
      const std::string from = sign > 0 ? "[0, 29]" : "[0, -29]";
      const std::string to = "[" + std::to_string(29 * std::cos(a)) + ", " +
                             std::to_string(sign * 29 * std::sin(a)) + "]";
      text.replace(text.find(from), from.size(), to);
    }
    Part rod;
    try {
      rod = load_part(dir.write("rod.yaml", text));
    } catch (const config::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("bosses"), std::string::npos) << e.what();
      std::printf("%d: %s\n", angle_deg, e.what());
      continue;
    }
    const WatertightCheck check = check_watertight(make_mesh(rod));
    EXPECT_TRUE(check.watertight) << "bosses at ±" << angle_deg << "°: " << check.problem;
    ++meshed;
  }
  EXPECT_GE(meshed, 10);
}

TEST(Mesh, CheckerFindsOpenFlippedAndDegenerateMeshes) {
  const Mesh good = make_mesh(load_part(part_path("wheel_hub")));
  ASSERT_TRUE(check_watertight(good).watertight);
  Mesh open = good;
  open.triangles.pop_back();
  EXPECT_FALSE(check_watertight(open).watertight);
  Mesh flipped = good;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  EXPECT_FALSE(check_watertight(flipped).watertight);
  Mesh inside_out = good;
  for (auto& t : inside_out.triangles) std::swap(t[1], t[2]);
  EXPECT_FALSE(check_watertight(inside_out).watertight);
  EXPECT_NE(check_watertight(inside_out).problem.find("inward"), std::string::npos);
  Mesh degenerate = good;
  degenerate.triangles.emplace_back(0, 0, 1);
  EXPECT_FALSE(check_watertight(degenerate).watertight);
}

TEST(Mesh, TriangulatesAnOutlineWithHoles) {
  // A 10 x 10 square with two square holes.
  const std::vector<Eigen::Vector2d> p = {{0, 0}, {10, 0}, {10, 10}, {0, 10}, {2, 2}, {4, 2},
                                          {4, 4}, {2, 4},  {6, 6},   {8, 6},  {8, 8}, {6, 8}};
  const auto triangles = triangulate_polygon(p, {0, 1, 2, 3}, {{4, 5, 6, 7}, {11, 10, 9, 8}});
  double area = 0;
  for (const auto& t : triangles) {
    const double a = ((p[t[1]] - p[t[0]]).x() * (p[t[2]] - p[t[0]]).y() -
                      (p[t[1]] - p[t[0]]).y() * (p[t[2]] - p[t[0]]).x()) /
                     2;
    EXPECT_GT(a, 0);
    area += a;
  }
  EXPECT_NEAR(area, 100 - 8, 1e-12);
  EXPECT_EQ(triangles.size(), 12u + 2 * 2 - 2);  // n + 2h - 2 for n vertices, h holes
}

// Constrained Delaunay: no vertex lies inside the circle through a triangle it can see
// across an edge that is not an outline or hole edge. Ear clipping alone fans slivers
// across a ring, which the hub's flange face showed (340 of its 700 cap triangles were
// longer than 30 mm).
TEST(Mesh, TriangulatesARingWithHolesWithoutSlivers) {
  std::vector<Eigen::Vector2d> p;
  std::vector<int> outline, inner;
  std::vector<std::vector<int>> holes;
  const auto circle = [&](const Eigen::Vector2d& c, double r, int n) {
    std::vector<int> loop;
    for (int i = 0; i < n; ++i) {
      loop.push_back(static_cast<int>(p.size()));
      p.push_back(c + r * Eigen::Vector2d(std::cos(2 * pi * i / n), std::sin(2 * pi * i / n)));
    }
    return loop;
  };
  outline = circle({0, 0}, 65, 80);
  holes.push_back(circle({0, 0}, 35, 44));
  for (int j = 0; j < 5; ++j) {
    holes.push_back(
        circle(50 * Eigen::Vector2d(std::cos(2 * pi * j / 5), std::sin(2 * pi * j / 5)), 6.5, 24));
  }
  const auto triangles = triangulate_polygon(p, outline, holes);
  EXPECT_EQ(triangles.size(), p.size() + 2 * holes.size() - 2);
  std::map<std::pair<int, int>, int> opposite;  // directed edge -> the vertex across it
  for (const auto& t : triangles) {
    for (int k = 0; k < 3; ++k) opposite[{t[k], t[(k + 1) % 3]}] = t[(k + 2) % 3];
  }
  int violations = 0;
  double longest = 0;
  for (const auto& t : triangles) {
    for (int k = 0; k < 3; ++k) {
      longest = std::max(longest, (p[t[k]] - p[t[(k + 1) % 3]]).norm());
      const auto across = opposite.find({t[(k + 1) % 3], t[k]});
      if (across == opposite.end()) continue;  // an outline or hole edge
      const Eigen::Vector2d a = p[t[0]] - p[across->second], b = p[t[1]] - p[across->second],
                            c = p[t[2]] - p[across->second];
      const double det = a.squaredNorm() * (b.x() * c.y() - b.y() * c.x()) -
                         b.squaredNorm() * (a.x() * c.y() - a.y() * c.x()) +
                         c.squaredNorm() * (a.x() * b.y() - a.y() * b.x());
      if (det > 1e-6 * std::pow(std::max({a.squaredNorm(), b.squaredNorm(), c.squaredNorm()}), 2)) {
        ++violations;
      }
    }
  }
  EXPECT_EQ(violations, 0);
  // Across the ring (30 mm) and round a hole, never across the face (130 mm).
  EXPECT_LT(longest, 40);
}

// Each kind of bad part file, with the key its error must name and what it must say.
struct BadFile {
  const char* name;
  const char* base;     // shipped part the file is made from
  const char* replace;  // text of the shipped file ...
  const char* with;     // ... replaced by this
  const char* key;
  const char* problem;
};

class BadPartFile : public ::testing::TestWithParam<BadFile> {};

TEST_P(BadPartFile, GivesAClearError) {
  const BadFile& bad = GetParam();
  std::string text = read_text(part_path(bad.base));
  const auto at = text.find(bad.replace);
  ASSERT_NE(at, std::string::npos) << bad.replace;
  text.replace(at, std::string(bad.replace).size(), bad.with);
  testkit::TempDir dir;
  const auto path = dir.write("bad.yaml", text);
  try {
    load_part(path);
    FAIL() << "no error";
  } catch (const config::ConfigError& e) {
    const std::string what = e.what();
    std::printf("%s\n", what.substr(dir.path().size() + 1).c_str());
    EXPECT_EQ(what.find(path + ":"), 0u) << what;
    EXPECT_GT(e.line(), 0) << what;
    EXPECT_EQ(e.key_path(), bad.key) << what;
    EXPECT_NE(e.problem().find(bad.problem), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos);
  }
}

const BadFile bad_files[] = {
    {"SelfIntersectingRing", "wheel_hub", "diameter_mm: 70", "diameter_mm: 50",
     "stepped_disc.steps[1].diameter_mm", "self-intersect"},
    {"EyeRingSelfIntersects", "connecting_rod", "bore_diameter_mm: 20", "bore_diameter_mm: 31",
     "rod.small_eye.bore_diameter_mm", "self-intersect"},
    {"StepsNotOrdered", "wheel_hub", "diameter_mm: 70", "diameter_mm: 140",
     "stepped_disc.steps[1].diameter_mm", "narrow upwards"},
    {"HolesOutsideTheDisc", "wheel_hub", "diameter_mm: 100", "diameter_mm: 120",
     "stepped_disc.hole_circle", "outside the disc"},
    {"HolesOverlapTheBore", "wheel_hub", "diameter_mm: 100", "diameter_mm: 66",
     "stepped_disc.hole_circle", "overlap the bore"},
    {"HolesOverlapEachOther", "wheel_hub", "count: 5", "count: 30", "stepped_disc.hole_circle",
     "overlap each other"},
    {"HoleCircleDoesNotFit", "wheel_hub", "diameter_mm: 100", "diameter_mm: 76",
     "stepped_disc.hole_circle", "does not fit"},
    {"CollinearFeatures", "connecting_rod",
     "from: boss, index: 0}\n  - {id: bolt_1, kind: circle, from: boss, index: 1}",
     "from: small_eye}", "features", "non-collinear"},
    {"TooFewFeatures", "wheel_hub",
     "  - {id: hole_1, kind: circle, from: hole, index: 1}\n"
     "  - {id: hole_2, kind: circle, from: hole, index: 2}\n"
     "  - {id: hole_3, kind: circle, from: hole, index: 3}\n"
     "  - {id: hole_4, kind: circle, from: hole, index: 4}\n"
     "  # Upside down the hub shows its flange's bottom face, bore and holes in one\n"
     "  # plane; the bore tells the faces apart (from the top it is 35 mm above the holes).\n"
     "  - {id: bore_bottom, kind: circle, from: bore, face: bottom}\n"
     "  - {id: hole_0_bottom, kind: circle, from: hole, index: 0, face: bottom}\n"
     "  - {id: hole_1_bottom, kind: circle, from: hole, index: 1, face: bottom}\n"
     "  - {id: hole_2_bottom, kind: circle, from: hole, index: 2, face: bottom}\n"
     "  - {id: hole_3_bottom, kind: circle, from: hole, index: 3, face: bottom}\n"
     "  - {id: hole_4_bottom, kind: circle, from: hole, index: 4, face: bottom}\n",
     "", "features", "non-collinear"},
    {"FeatureOfNothing", "wheel_hub", "from: hole, index: 4", "from: hole, index: 5",
     "features[5].index", "[0, 4]"},
    {"FeatureFromUnknownGeometry", "connecting_rod", "kind: circle, from: small_eye",
     "kind: circle, from: bore", "features[1].from", "expected one of big_eye, small_eye, boss"},
    {"UnknownKind", "wheel_hub", "\nkind: stepped_disc", "\nkind: cube", "kind",
     "expected one of stepped_disc, rod"},
    {"SectionOfAnotherKind", "wheel_hub", "\nkind: stepped_disc", "\nkind: rod", "stepped_disc",
     "only for kind stepped_disc"},
    {"NegativeHeight", "wheel_hub", "height_mm: 12", "height_mm: -12",
     "stepped_disc.steps[0].height_mm", "must be positive"},
    {"ZeroBore", "wheel_hub", "bore_diameter_mm: 55", "bore_diameter_mm: 0",
     "stepped_disc.bore_diameter_mm", "must be positive"},
    {"ZeroRodThickness", "connecting_rod", "thickness_mm: 20", "thickness_mm: 0",
     "rod.thickness_mm", "must be positive"},
    // Found by fuzz/config_fuzzer: was accepted, after 1.4 s (-O2) of outlining the boss.
    {"HugeBoss", "connecting_rod", "diameter_mm: 16", "diameter_mm: 192233720368547758076",
     "rod.bosses[0].diameter_mm", "must be at most 2000 mm"},
    {"UnknownKey", "wheel_hub", "density_kg_m3:", "colour: red\ndensity_kg_m3:", "colour",
     "unknown key"},
    {"BossNotJoined", "connecting_rod", "position_mm: [0, 29]", "position_mm: [0, 60]",
     "rod.bosses[0]", "not joined"},
    {"BossHoleOverlapsBore", "connecting_rod", "position_mm: [0, 29]", "position_mm: [0, 22]",
     "rod.bosses[0]", "overlaps an eye's bore"},
    {"PocketLeavesNoWeb", "connecting_rod", "pocket_depth_mm: 5", "pocket_depth_mm: 10",
     "rod.shank.pocket_depth_mm", "no web"},
    {"MassAndDensity", "wheel_hub", "density_kg_m3: 7850", "density_kg_m3: 7850\nmass_kg: 2", "",
     "exactly one of density_kg_m3 and mass_kg"},
    {"BadSymmetry", "connecting_rod", "symmetry: none", "symmetry: {rotational: 0}",
     "grasps[0].symmetry.rotational", "[1, 360]"},
};

INSTANTIATE_TEST_SUITE_P(Part, BadPartFile, ::testing::ValuesIn(bad_files),
                         [](const auto& p) { return std::string(p.param.name); });

// Features missing altogether or an empty list: the text from "features:" to "grasps:" goes.
TEST(Part, MissingOrNoFeaturesAreErrors) {
  const std::string text = read_text(part_path("wheel_hub"));
  const auto begin = text.find("\nfeatures:");
  const auto end = text.find("\ngrasps:");
  ASSERT_LT(begin, end);
  const std::pair<std::string, std::string> cases[] = {
      {"", "required key is missing"}, {"\nfeatures: []", "non-collinear features, got none"}};
  for (const auto& [features, problem] : cases) {
    testkit::TempDir dir;
    const auto path = dir.write("bad.yaml", text.substr(0, begin) + features + text.substr(end));
    try {
      load_part(path);
      ADD_FAILURE() << "no error for " << features;
    } catch (const config::ConfigError& e) {
      EXPECT_EQ(e.key_path(), "features") << e.what();
      EXPECT_NE(e.problem().find(problem), std::string::npos) << e.what();
    }
  }
}

TEST(Part, FaceIsTopOrBottomAndOnlyForDerivedFeatures) {
  const std::string text = read_text(part_path("wheel_hub"));
  const std::pair<std::string, std::string> cases[] = {
      {"from: bore, face: bottom}", "from: bore, face: side}"},
      {"{id: hole_0, kind: circle, from: hole, index: 0}",
       "{id: hole_0, kind: circle, position_mm: [50, 0, 12], normal: [0, 0, 1], radius_mm: 6.5, "
       "face: top}"}};
  for (const auto& [good, bad] : cases) {
    const auto at = text.find(good);
    ASSERT_NE(at, std::string::npos) << good;
    testkit::TempDir dir;
    const auto path =
        dir.write("bad.yaml", text.substr(0, at) + bad + text.substr(at + good.size()));
    try {
      load_part(path);
      ADD_FAILURE() << "no error for " << bad;
    } catch (const config::ConfigError& e) {
      EXPECT_NE(e.key_path().find("face"), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
    }
  }
}

TEST(Mesh, BoxIsWatertightWithItsVolume) {
  const auto box = box_mesh({0.1, 0.2, 0.3});
  const auto check = check_watertight(box);
  EXPECT_TRUE(check.watertight) << check.problem;
  EXPECT_NEAR(volume(box), 0.2 * 0.4 * 0.6, 1e-12);
}

}  // namespace
}  // namespace binpick::sim
