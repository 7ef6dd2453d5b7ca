// The detection logic on rendered overviews of the reference cell, with the wheel hub's model
// registered into a cell data folder and loaded back as the service does: hubs placed from the
// floor to the top of a full pile are all found, ranked, at their image positions and rough 3D
// positions (scored against the scene's truth, and against the paper's floor-depth
// back-projection); in seeded piles every candidate lies on a part; the empty bin gives no
// candidate; the bin region, the back-projection and the loading on their own.
#include "detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>

#include "binpick/calib/calib_io.hpp"
#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/camera.hpp"
#include "binpick/testing/temp_dir.hpp"
#include "reference_cell.hpp"

namespace binpick::detector {
namespace {

using testing::reference_cell;

// A cell data folder as `binpick cell prepare` leaves it: calibration and the hub's
// registration with its overview model.
cell::CellData write_data_folder(const std::string& root) {
  auto& cell = reference_cell();
  const cell::CellData data(root);
  calib::StereoCalibration stereo;
  stereo.rig = cell.rig;
  stereo.rig.left_in_flange = Eigen::Isometry3d::Identity();
  std::filesystem::create_directories(data.stereo_file().parent_path());
  calib::write_stereo_file(data.stereo_file().string(), stereo);
  calib::HandEyeCalibration hand_eye;
  hand_eye.camera_in_flange = cell.rig.left_in_flange;
  calib::write_hand_eye_file(data.hand_eye_file().string(), hand_eye, calib::HandEyeMethod::park);
  cell::PartRegistration registration;
  registration.part = "wheel_hub";
  registration.overview_models.push_back(
      {.file = "overview_0.yml.gz", .distance = cell.registration_distance()});
  cell::write_registration(data, registration);
  vision::save_shape_model(cell.hub.model,
                           (data.part_folder("wheel_hub") / "overview_0.yml.gz").string());
  return data;
}

CandidateDetector loaded_detector(const cell::CellData& data) {
  return CandidateDetector(load_overview_models(data, {}), load_left_camera(data),
                           reference_cell().config.bin);
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// A hub lying flat at (x, y, z) of the bin frame (z: of its underside), turned by `angle`.
sim::PilePart hub_at(int id, double x, double y, double z, double angle_rad) {
  sim::PilePart p;
  p.id = id;
  p.pose = reference_cell().config.bin.pose * Eigen::Translation3d(x, y, z) *
           Eigen::AngleAxisd(angle_rad, Eigen::Vector3d::UnitZ());
  return p;
}

// Every candidate is ranked, names the part and lies in the bin region.
void expect_ranked(const Detection& detection, double min_score) {
  const auto& found = detection.candidates;
  for (std::size_t i = 0; i < found.size(); ++i) {
    EXPECT_EQ(found[i].id, i + 1);
    EXPECT_EQ(found[i].part, "wheel_hub");
    EXPECT_EQ(found[i].model_id, 0u);
    EXPECT_GE(found[i].score, min_score);
    if (i > 0) {
      EXPECT_LE(found[i].score, found[i - 1].score) << "ranked best first";
    }
    EXPECT_TRUE(detection.roi.contains(
        cv::Point(static_cast<int>(found[i].image_px.x), static_cast<int>(found[i].image_px.y))));
  }
}

// The candidate within 3 px and 3 deg of the part's taught face, or nullptr.
const msg::Candidate* candidate_on(const Detection& detection, const scenes::PartTruth& t) {
  for (const auto& c : detection.candidates) {
    const double e = std::hypot(c.image_px.x - t.centre_px.x(), c.image_px.y - t.centre_px.y());
    const double de = scenes::angle_difference_deg(
        c.angle * 180 / std::numbers::pi, t.angle_deg - reference_cell().hub.x_axis_angle_deg, 5);
    if (e <= 3 && std::abs(de) <= 3) return &c;
  }
  return nullptr;
}

Eigen::Vector3d position(const msg::Candidate& c) {
  return {c.position.x, c.position.y, c.position.z};
}

TEST(CandidateDetector, FindsHubsOnTheFloorAndHighUpWithTheirPositions) {
  auto& cell = reference_cell();
  const testkit::TempDir dir;
  auto detector = loaded_detector(write_data_folder(dir.path()));
  ASSERT_EQ(detector.models().size(), 1u);
  EXPECT_EQ(detector.models()[0].part, "wheel_hub");

  // Six hubs over the bin, from the floor to 180 mm up (the top of a full pile): they look
  // 1.0 to 1.15 times as large as the registered one.
  const std::vector<sim::PilePart> placed = {
      hub_at(0, -0.17, -0.10, 0, 0.3),    hub_at(1, 0, -0.10, 0.05, 1.2),
      hub_at(2, 0.17, -0.10, 0.10, -2.0), hub_at(3, -0.17, 0.10, 0.15, 2.5),
      hub_at(4, 0, 0.10, 0.18, -0.7),     hub_at(5, 0.19, 0.12, 0, 0.9)};
  scenes::ImageConditions conditions;
  conditions.noise_seed = 7;
  const auto scene = cell.generator.render_parts(0, placed, conditions);
  const auto detection = detector.detect(scene.view.grey, cell.flange);
  expect_ranked(detection, detector.search().min_score);
  EXPECT_EQ(detection.candidates.size(), placed.size());

  const double floor_depth = (scene.camera_pose.inverse() * cell.config.bin.pose.translation()).z();
  std::vector<double> px_errors, mm_errors, mm_errors_at_floor;
  for (const auto& t : scene.parts) {
    const auto* c = candidate_on(detection, t);
    if (c == nullptr) {
      ADD_FAILURE() << "hub " << t.pile_id << " at " << t.centre_px.transpose() << " not found";
      continue;
    }
    px_errors.push_back(
        std::hypot(c->image_px.x - t.centre_px.x(), c->image_px.y - t.centre_px.y()));
    EXPECT_NEAR(c->scale, t.scale, 0.01) << "hub " << t.pile_id;
    mm_errors.push_back(1e3 * (position(*c) - t.pose.translation()).norm());
    // The paper's rough position: back-projected at the bin floor's depth.
    const Eigen::Vector3d at_floor =
        rough_position(cell.rig.left, scene.camera_pose, cell.config.bin,
                       {c->image_px.x, c->image_px.y}, floor_depth);
    mm_errors_at_floor.push_back(1e3 * (at_floor - t.pose.translation()).norm());
  }
  std::cout << "image position error median " << median(px_errors) << " px; rough 3D error median "
            << median(mm_errors) << " mm, max "
            << *std::max_element(mm_errors.begin(), mm_errors.end())
            << " mm (at the floor's depth: median " << median(mm_errors_at_floor) << " mm, max "
            << *std::max_element(mm_errors_at_floor.begin(), mm_errors_at_floor.end()) << " mm)\n";
  ASSERT_EQ(px_errors.size(), placed.size());
  EXPECT_LT(median(px_errors), 0.5);
  EXPECT_LT(*std::max_element(px_errors.begin(), px_errors.end()), 1.5);
  EXPECT_LT(median(mm_errors), 12);
  EXPECT_LT(*std::max_element(mm_errors.begin(), mm_errors.end()), 20);
  EXPECT_GT(*std::max_element(mm_errors_at_floor.begin(), mm_errors_at_floor.end()), 100)
      << "the hub 180 mm up is far from the floor";
}

TEST(CandidateDetector, AHubLyingAskewHasItsFaceNormalUpToItsMirror) {
  auto& cell = reference_cell();
  auto search = default_search();
  search.polarity = vision::Polarity::ignore;
  search.max_tilt_deg = 35;
  CandidateDetector detector({cell.hub_model()}, cell.calibrated_camera(), cell.config.bin, search);
  // Flat, and leaning 15° to 30° about axes all round, raised so that no rim dips below the
  // floor.
  const double deg = std::numbers::pi / 180;
  const std::vector<std::array<double, 5>> placed = {
      // x, y, turn, lean, lean axis [deg]
      {-0.15, -0.09, 20, 0, 0},    {0.0, -0.09, 80, 15, 0},   {0.15, -0.09, 140, 22, 60},
      {-0.15, 0.09, 200, 28, 120}, {0.0, 0.09, 260, 30, 200}, {0.15, 0.09, 320, 25, 290}};
  std::vector<sim::PilePart> parts;
  for (std::size_t i = 0; i < placed.size(); ++i) {
    const auto& [x, y, turn, lean, axis] = placed[i];
    sim::PilePart p;
    p.id = static_cast<int>(i);
    const Eigen::Vector3d about(std::cos(axis * deg), std::sin(axis * deg), 0);
    p.pose = cell.config.bin.pose * Eigen::Translation3d(x, y, 0.07 * std::sin(lean * deg)) *
             Eigen::AngleAxisd(lean * deg, about) *
             Eigen::AngleAxisd(turn * deg, Eigen::Vector3d::UnitZ());
    parts.push_back(p);
  }
  scenes::ImageConditions conditions;
  conditions.noise_seed = 3;
  const auto scene = cell.generator.render_parts(0, parts, conditions);
  const auto detection = detector.detect(scene.view.grey, cell.flange);
  const Eigen::Isometry3d camera_pose = cell.flange * cell.rig.left_in_flange;
  const Eigen::Vector3d axis = camera_pose.linear().col(2);
  int checked = 0;
  for (const auto& t : scene.parts) {
    const msg::Candidate* c = nullptr;
    for (const auto& k : detection.candidates) {
      // A leaning face's match lies a few pixels off its centre's image (its hub hides part
      // of the face): within 8 px, a third of its hole circle's radius.
      if (std::hypot(k.image_px.x - t.centre_px.x(), k.image_px.y - t.centre_px.y()) < 8) c = &k;
    }
    if (c == nullptr) continue;
    ++checked;
    const Eigen::Vector3d truth = t.pose.linear().col(2);
    const Eigen::Vector3d n(c->face_normal.x, c->face_normal.y, c->face_normal.z);
    const Eigen::Vector3d across = n - n.dot(axis) * axis;
    const Eigen::Vector3d mirrored = n - 2 * across;
    const double error_deg = std::min(std::acos(std::min(1.0, n.dot(truth))),
                                      std::acos(std::min(1.0, mirrored.dot(truth)))) /
                             deg;
    std::cout << "hub " << t.pile_id << " leaning "
              << placed[static_cast<std::size_t>(t.pile_id)][3] << " deg: face normal " << error_deg
              << " deg off (up to its mirror)\n";
    EXPECT_NEAR(n.norm(), 1, 1e-9);
    // Within a third of the fine search's 30° of affine fit: a view along it finds the part.
    EXPECT_LT(error_deg, 10) << "hub " << t.pile_id;
  }
  EXPECT_EQ(checked, static_cast<int>(placed.size())) << "every hub found";
}

TEST(CandidateDetector, CandidatesInSeededPilesLieOnParts) {
  auto& cell = reference_cell();
  CandidateDetector detector({cell.hub_model()}, cell.calibrated_camera(), cell.config.bin);
  int found = 0, facing = 0, on_nothing = 0;
  std::vector<double> mm_errors;
  for (const std::uint64_t seed : {4, 7, 11}) {
    scenes::BinSceneSpec spec;
    spec.seed = seed;
    spec.part_index = 0;
    spec.part_count = 20;
    spec.conditions.noise_seed = seed;
    const auto scene = cell.generator.bin_scene(spec);
    const auto detection = detector.detect(scene.view.grey, cell.flange);
    expect_ranked(detection, detector.search().min_score);
    found += static_cast<int>(detection.candidates.size());
    for (const auto& c : detection.candidates) {
      // On a part: near the centre of some part's taught face, seen from either side (an
      // upside-down hub shows the same hole circle), at any angle: within 4 px of a face
      // seen within 15 degrees of face-on, 8 px of one leaning more (the face-on pattern
      // matches a foreshortened face's centre less exactly).
      double nearest = 1e9;  // in units of that tolerance
      const scenes::PartTruth* part = nullptr;
      for (const auto& t : scene.parts) {
        const double lean = std::min(t.tilt_deg, 180 - t.tilt_deg);
        const double e =
            std::hypot(c.image_px.x - t.centre_px.x(), c.image_px.y - t.centre_px.y()) /
            (lean <= 15 ? 4 : 8);
        if (e < nearest) {
          nearest = e;
          part = &t;
        }
      }
      if (nearest > 1) {
        ++on_nothing;
        ADD_FAILURE() << "seed " << seed << ": candidate at " << c.image_px.x << ", "
                      << c.image_px.y << " score " << c.score << " is on no part";
      } else if (part->tilt_deg <= 30) {
        ++facing;
        mm_errors.push_back(1e3 * (position(c) - part->pose.translation()).norm());
      }
    }
  }
  std::cout << found << " candidates in 3 piles of 20 hubs, " << facing
            << " on hubs facing the camera: rough 3D error median " << median(mm_errors) << " mm\n";
  EXPECT_EQ(on_nothing, 0);
  EXPECT_GE(found, 8);
  ASSERT_GE(facing, 3);
  EXPECT_LT(median(mm_errors), 15);
}

// The overview surface's depth range follows the cell: the brake-disc cell's bin lies 2.1 m
// below its overview, beyond the reference cell's 0.9-1.5 m (its surface was empty, so a bin
// with two discs the detector missed ended "bin empty").
TEST(CandidateDetector, TheOverviewSurfaceSpansTheCellsBin) {
  const auto reference = cell::load_cell_config(testkit::source_path("config/cell.yaml"));
  const auto o = detector::with_cell_depth_range(detector::overview_surface_options(), reference);
  EXPECT_NEAR(o.min_depth, 0.9, 1e-9);
  EXPECT_NEAR(o.max_depth, 1.5, 1e-9);
  const auto disc_cell =
      cell::load_cell_config(testkit::source_path("config/brake-disc-cell/cell.yaml"));
  const auto d = detector::with_cell_depth_range(detector::overview_surface_options(), disc_cell);
  EXPECT_NEAR(d.min_depth, 1.6, 1e-9);
  EXPECT_NEAR(d.max_depth, 2.2, 1e-9);
  auto given = detector::overview_surface_options();
  given.min_depth = 0.5;
  given.max_depth = 0.8;
  const auto kept = detector::with_cell_depth_range(given, disc_cell);
  EXPECT_EQ(kept.min_depth, 0.5);
  EXPECT_EQ(kept.max_depth, 0.8);
}

TEST(CandidateDetector, EmptyBinGivesNoCandidates) {
  auto& cell = reference_cell();
  CandidateDetector detector({cell.hub_model()}, cell.calibrated_camera(), cell.config.bin);
  // The bin floor under the cell's imaging conditions and harsher ones.
  const std::pair<double, double> noise_and_exposure[] = {{2, 1}, {4, 0.5}, {1, 1.3}};
  for (const auto& [noise, exposure] : noise_and_exposure) {
    scenes::ImageConditions conditions;
    conditions.noise_sigma = noise;
    conditions.exposure = exposure;
    conditions.noise_seed = 3;
    const auto scene = cell.generator.render_parts(0, {}, conditions);
    const auto detection = detector.detect(scene.view.grey, cell.flange);
    EXPECT_TRUE(detection.candidates.empty())
        << detection.candidates.size() << " candidates on the empty bin (noise " << noise
        << ", exposure " << exposure << "), best score "
        << (detection.candidates.empty() ? 0 : detection.candidates[0].score);
  }
}

TEST(CandidateDetector, WrongImageSizeOrABinOutOfViewIsADetectError) {
  auto& cell = reference_cell();
  CandidateDetector detector({cell.hub_model()}, cell.calibrated_camera(), cell.config.bin);
  EXPECT_THROW(detector.detect(cv::Mat(240, 320, CV_8UC1, cv::Scalar(90)), cell.flange),
               DetectError);
  // The camera turned to look up: the bin is behind it.
  const Eigen::Isometry3d up =
      cell.flange * Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX());
  EXPECT_THROW(detector.detect(cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)), up), DetectError);
  // Moved 3 m aside: in front of the camera, but outside the image.
  Eigen::Isometry3d aside = cell.flange;
  aside.translation().x() += 3;
  EXPECT_THROW(detector.detect(cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)), aside), DetectError);
  EXPECT_THROW(CandidateDetector({}, cell.calibrated_camera(), cell.config.bin),
               std::invalid_argument);
}

TEST(BinRegion, HoldsTheBinsCornersAtFloorAndRimClippedToTheImage) {
  auto& cell = reference_cell();
  const auto& camera = cell.rig.left;
  const Eigen::Isometry3d pose = cell.generator.camera_pose();
  const auto roi = bin_region(camera, pose, cell.config.bin);
  const auto& bin = cell.config.bin;
  // The floor's corners lie inside the image at the overview, and in the region.
  for (const double sx : {-0.5, 0.5}) {
    for (const double sy : {-0.5, 0.5}) {
      const Eigen::Vector3d corner =
          bin.pose * Eigen::Vector3d(sx * bin.inner_size_x, sy * bin.inner_size_y, 0);
      const Eigen::Vector2d px = geometry::project(camera, pose.inverse() * corner);
      EXPECT_TRUE(roi.contains(
          cv::Point(static_cast<int>(std::round(px.x())), static_cast<int>(std::round(px.y())))))
          << px.transpose();
    }
  }
  // The rim, 200 mm nearer, is wider than the image: clipped.
  EXPECT_EQ(roi, cv::Rect(0, 0, camera.width, camera.height) & roi);
  EXPECT_GT(roi.area(), 0.8 * camera.width * camera.height);
  // From higher up, the bin is a smaller part of the image.
  Eigen::Isometry3d higher = pose;
  higher.translation().z() += 1.0;
  const auto far = bin_region(camera, higher, bin);
  EXPECT_LT(far.area(), 0.6 * roi.area());
  EXPECT_TRUE((far & roi) == far);
}

TEST(RoughPosition, BackProjectsThroughTheLensAndStaysInTheBin) {
  auto& cell = reference_cell();
  const auto& camera = cell.rig.left;
  const Eigen::Isometry3d pose = cell.generator.camera_pose();
  const auto& bin = cell.config.bin;
  // A point 20 mm above the floor in a corner: back-projected from its distorted pixel at
  // its depth, it comes back to within a micrometre.
  const Eigen::Vector3d truth = bin.pose * Eigen::Vector3d(0.24, -0.18, 0.02);
  const Eigen::Vector3d in_camera = pose.inverse() * truth;
  const Eigen::Vector2d px = geometry::project(camera, in_camera);
  EXPECT_LT((rough_position(camera, pose, bin, px, in_camera.z()) - truth).norm(), 1e-6);
  // Ignoring the lens would be off by over a millimetre there: distortion matters.
  const Eigen::Vector3d pinhole =
      pose * Eigen::Vector3d((px.x() - camera.cx) / camera.fx * in_camera.z(),
                             (px.y() - camera.cy) / camera.fy * in_camera.z(), in_camera.z());
  EXPECT_GT((pinhole - truth).norm(), 1e-3);
  // Too deep (below the floor) or too shallow (above the rim): moved along the ray onto the
  // floor or the rim plane, so that it still projects onto the same pixel.
  for (const double depth : {in_camera.z() + 0.5, in_camera.z() - 0.5}) {
    const Eigen::Vector3d p = rough_position(camera, pose, bin, px, depth);
    const Eigen::Vector3d in_bin = bin.pose.inverse() * p;
    EXPECT_NEAR(in_bin.z(), depth > in_camera.z() ? 0 : bin.wall_height, 1e-9);
    EXPECT_LT((geometry::project(camera, pose.inverse() * p) - px).norm(), 1e-6);
  }
}

TEST(FaceNormal, TheModelsFaceTurnedAndLeanedByTheMatchAndTheSurfacePicksItsSide) {
  const double deg = std::numbers::pi / 180;
  // Looking straight down, image x along base x (camera y along base -y).
  Eigen::Isometry3d camera_pose = Eigen::Isometry3d::Identity();
  camera_pose.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  camera_pose.translation() = Eigen::Vector3d(0.6, 0, 1.4);
  const cv::Matx22d rigid = cv::Matx22d::eye() * 1.1;
  // A flat model's match without a lean: straight up.
  EXPECT_LT(
      (seen_face_normal(std::nullopt, 0.7, rigid, camera_pose) - Eigen::Vector3d::UnitZ()).norm(),
      1e-9);
  // A model of a face tipped 50° towards the image's +y; the part's z points at the camera
  // or away (upside down): the face towards the camera either way.
  Eigen::Isometry3d tipped = Eigen::Isometry3d::Identity();
  tipped.linear() =
      Eigen::AngleAxisd(50 * deg, Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  tipped.translation() = Eigen::Vector3d(0, 0, 1.3);
  const Eigen::Vector3d n = seen_face_normal(tipped, 0, rigid, camera_pose);
  EXPECT_NEAR(n.z(), std::cos(50 * deg), 1e-9);
  EXPECT_NEAR(n.y(), -std::sin(50 * deg), 1e-9) << "image +y is base -y";
  Eigen::Isometry3d upside_down = tipped;
  upside_down.linear() =
      tipped.linear() * Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitY());
  EXPECT_LT((seen_face_normal(upside_down, 0, rigid, camera_pose) - n).norm(), 1e-9);
  // Matched turned by 90° in the image (from +x towards +y): leaning towards image -x.
  const Eigen::Vector3d turned = seen_face_normal(tipped, 90 * deg, rigid, camera_pose);
  EXPECT_NEAR(turned.x(), -std::sin(50 * deg), 1e-9) << turned.transpose();
  EXPECT_NEAR(turned.z(), std::cos(50 * deg), 1e-9);
  // A flat model matched foreshortened to cos(40°) across the image's x, turned 30°: leaning
  // 40° about the direction kept, image (cos 30°, sin 30°).
  const double a = 30 * deg;
  const cv::Matx22d squeezed = cv::Matx22d(std::cos(a), -std::sin(a), std::sin(a), std::cos(a)) *
                               cv::Matx22d(1.05, 0, 0, 1.05 * std::cos(40 * deg));
  const Eigen::Vector3d leaned = seen_face_normal(std::nullopt, a, squeezed, camera_pose);
  EXPECT_NEAR(leaned.z(), std::cos(40 * deg), 1e-9);
  const Eigen::Vector3d kept_in_base =
      camera_pose.linear() * Eigen::Vector3d(std::cos(a), std::sin(a), 0);
  EXPECT_NEAR(leaned.dot(kept_in_base), 0, 1e-9) << "leaning across the kept direction";

  // Two candidates whose model says "leaning to -y"; the surface around the first rises to
  // -y (its face leans to +y), around the second to +y; a third has too few points near it.
  std::vector<msg::Candidate> candidates(3);
  const double positions[3][2] = {{0.5, 0}, {0.7, 0.1}, {0.6, -0.15}};
  for (std::size_t i = 0; i < 3; ++i) {
    candidates[i].position = {positions[i][0], positions[i][1], 0.05};
    candidates[i].face_normal = {n.x(), n.y(), n.z()};
  }
  std::vector<Eigen::Vector3d> surface;
  for (double dx = -0.04; dx <= 0.04; dx += 0.01) {
    for (double dy = -0.04; dy <= 0.04; dy += 0.01) {
      const double rise = std::tan(50 * deg) * dy;
      surface.emplace_back(0.5 + dx, dy, 0.05 - rise);
      surface.emplace_back(0.7 + dx, 0.1 + dy, 0.05 + rise);
    }
  }
  surface.emplace_back(0.6, -0.15, 0.05);
  resolve_face_normals(candidates, surface, camera_pose);
  const auto normal_of = [](const msg::Candidate& c) {
    return Eigen::Vector3d(c.face_normal.x, c.face_normal.y, c.face_normal.z);
  };
  EXPECT_LT((normal_of(candidates[0]) - Eigen::Vector3d(n.x(), -n.y(), n.z())).norm(), 1e-9)
      << "mirrored to the surface's side";
  EXPECT_LT((normal_of(candidates[1]) - n).norm(), 1e-9) << "the model's side";
  EXPECT_LT((normal_of(candidates[2]) - n).norm(), 1e-9) << "too few points: the model's";
  // A leaning face's depth from its match's scale is rough: one placed 100 mm too high goes
  // down its camera ray to the surface measured around it (50 mm up there).
  std::vector<msg::Candidate> high(1);
  high[0].position = {0.5, 0, 0.15};
  high[0].face_normal = {n.x(), n.y(), n.z()};
  resolve_face_normals(high, surface, camera_pose);
  const Eigen::Vector3d moved(high[0].position.x, high[0].position.y, high[0].position.z);
  EXPECT_NEAR(moved.z(), 0.05, 0.005);  // the mean of an uneven grid of a sloping face
  const Eigen::Vector3d ray =
      (Eigen::Vector3d(0.5, 0, 0.15) - camera_pose.translation()).normalized();
  EXPECT_LT((moved - camera_pose.translation()).normalized().cross(ray).norm(), 1e-9)
      << "on the same ray";
  // A flat face, or none known, is left as it is.
  std::vector<msg::Candidate> flat(2);
  flat[0].position = {0.5, 0, 0.05};
  flat[0].face_normal = {0, 0, 1};
  flat[1].position = {0.5, 0, 0.05};
  resolve_face_normals(flat, surface, camera_pose);
  EXPECT_EQ(flat[0].face_normal, (msg::Vector3{0, 0, 1}));
  EXPECT_EQ(flat[1].face_normal, msg::Vector3{});
}

TEST(LoadOverviewModels, ReadsEveryRegisteredPartOrSaysWhichFileIsWrong) {
  const testkit::TempDir dir;
  const auto data = write_data_folder(dir.path());
  const auto models = load_overview_models(data, {"wheel_hub"});
  ASSERT_EQ(models.size(), 1u);
  EXPECT_EQ(models[0].model.levels.size(), reference_cell().hub.model.levels.size());
  EXPECT_NEAR(models[0].distance_m, reference_cell().registration_distance(), 1e-12);
  const auto camera = load_left_camera(data);
  EXPECT_NEAR(camera.camera.fx, reference_cell().rig.left.fx, 1e-9);
  EXPECT_TRUE(camera.in_flange.isApprox(reference_cell().rig.left_in_flange, 1e-12));

  const auto message = [](const cell::CellData& folder, const std::vector<std::string>& parts) {
    try {
      load_overview_models(folder, parts);
    } catch (const config::ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  const auto unregistered = message(data, {"brake_disc"});
  EXPECT_NE(unregistered.find("brake_disc/registration.yaml"), std::string::npos) << unregistered;
  // A model file that is not a model: the registration and the file are named.
  const auto model_file = data.part_folder("wheel_hub") / "overview_0.yml.gz";
  std::filesystem::remove(model_file);
  std::ofstream(model_file) << "not a model\n";
  const auto bad = message(data, {});
  EXPECT_NE(bad.find("overview_models[0].file"), std::string::npos) << bad;
  EXPECT_NE(bad.find("overview_0.yml.gz"), std::string::npos) << bad;
  const testkit::TempDir empty;
  const auto none = message(cell::CellData(empty.path()), {});
  EXPECT_NE(none.find("no registered part"), std::string::npos) << none;
}

}  // namespace
}  // namespace binpick::detector
