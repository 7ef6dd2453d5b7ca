// The matcher on drawn scenes with exact sub-pixel truth: every case has bounds on what is
// found and missed and on the position, angle and scale errors of what is found.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "binpick/vision/shape_model.hpp"
#include "drawing.hpp"

namespace binpick::vision {
namespace {

using testing::disc_part;
using testing::draw;
using testing::Pose;
using testing::Shape;

// Bounds of the issue for clean drawn parts at scale 1.
constexpr double position_bound_px = 0.15;
constexpr double angle_bound_deg = 0.1;
// Each degradation below costs some precision; these are its bounds.
constexpr double scaled_position_bound_px = 0.2;
constexpr double scaled_angle_bound_deg = 0.15;
constexpr double scale_bound = 0.005;  // relative
constexpr double degraded_position_bound_px = 0.25;
constexpr double degraded_angle_bound_deg = 0.2;

// A training view: the part at angle 0 in the middle of a 161x161 image, the region a 101x101
// square about it. The origin is given explicitly so the truth does not depend on the
// default's convention (tested on its own below).
constexpr int train_size = 161;
const cv::Rect train_roi(30, 30, 101, 101);

ShapeModel train(const Shape& shape, ModelOptions options = {}) {
  const cv::Mat image = draw({train_size, train_size}, {{shape, Pose{80, 80}}});
  options.origin = {50, 50};
  return create_shape_model(image, train_roi, {}, options);
}

const ShapeModel& model_a() {
  static const ShapeModel m = train(disc_part(), {.name = "a"});
  return m;
}

// The mirror image of A: the same outline with its features on the other side, the
// confusable neighbour a multi-model search must tell apart.
const ShapeModel& model_b() {
  static const ShapeModel m = train(disc_part().mirrored(), {.name = "b"});
  return m;
}

double angle_error_deg(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d < -180) d += 360;
  return std::abs(d);
}

double position_error_px(const Match& m, const Pose& p) {
  return std::hypot(m.x_px - p.x, m.y_px - p.y);
}

// The match nearest to `truth`, or null when none lies within half a part.
const Match* nearest(const std::vector<Match>& matches, const Pose& truth) {
  const Match* best = nullptr;
  for (const auto& m : matches) {
    if (position_error_px(m, truth) < testing::disc_part_radius / 2 &&
        (!best || position_error_px(m, truth) < position_error_px(*best, truth))) {
      best = &m;
    }
  }
  return best;
}

// A deterministic sub-pixel offset in [-0.5, 0.5) for case i, so no case sits on the grid.
double fraction(int i, double phase) { return std::fmod(0.618034 * i + phase, 1.0) - 0.5; }

std::string describe(const Match& m) {
  char text[160];
  std::snprintf(text, sizeof text, "match x %.3f y %.3f angle %.3f scale %.4f score %.3f model %d",
                m.x_px, m.y_px, m.angle_deg, m.scale, m.score, m.model_id);
  return text;
}

std::string describe(const Pose& p) {
  char text[120];
  std::snprintf(text, sizeof text, "truth x %.3f y %.3f angle %.3f scale %.4f", p.x, p.y,
                p.angle_deg, p.scale);
  return text;
}

// The 161x161 scene of one part at `pose`, searched with `options`: exactly one match,
// within the bounds.
struct Single {
  Match match;
  bool found = false;
};

Single find_single(const cv::Mat& image, const Pose& truth, const SearchOptions& options,
                   double position_bound, double angle_bound) {
  const auto matches = find_shape_models(image, {model_a()}, options);
  Single out;
  EXPECT_EQ(matches.size(), 1u) << describe(truth);
  const Match* m = nearest(matches, truth);
  if (!m) {
    ADD_FAILURE() << "not found: " << describe(truth);
    return out;
  }
  out = {*m, true};
  EXPECT_LE(position_error_px(*m, truth), position_bound)
      << describe(*m) << " / " << describe(truth);
  EXPECT_LE(angle_error_deg(m->angle_deg, truth.angle_deg), angle_bound)
      << describe(*m) << " / " << describe(truth);
  return out;
}

TEST(ShapeModel, TrainingGivesLevelsOfUnitDirectionsAndTheDefaultOriginIsTheRegionCentre) {
  const auto& m = model_a();
  EXPECT_EQ(m.name, "a");
  EXPECT_EQ(m.template_size, train_roi.size());
  ASSERT_GE(m.levels.size(), 2u);
  EXPECT_GT(m.contrast, 0);
  EXPECT_GT(m.min_contrast, 0);
  EXPECT_LE(m.min_contrast, m.contrast);
  EXPECT_GT(m.angle_step_deg, 0);
  for (std::size_t l = 0; l < m.levels.size(); ++l) {
    const auto& level = m.levels[l];
    ASSERT_EQ(level.points.size(), level.directions.size()) << "level " << l;
    ASSERT_GE(level.points.size(), 8u) << "level " << l;
    for (std::size_t i = 0; i < level.points.size(); ++i) {
      EXPECT_NEAR(cv::norm(level.directions[i]), 1.0, 1e-4) << "level " << l << " point " << i;
      EXPECT_LE(cv::norm(level.points[i]), level.radius_px + 1e-3) << "level " << l;
    }
    // Level l is 2^l coarser: the outer rim (radius 40 at level 0) shrinks with it.
    EXPECT_NEAR(level.radius_px, 40.0 / (1 << l), 1.0 + 0.5 * (1 << l)) << "level " << l;
  }
  // Finest-level points lie on the drawn edges: the rim, bore, hole and notch.
  int on_edge = 0;
  for (const auto& p : m.levels.front().points) {
    const double r = cv::norm(p);
    const double to_hole = cv::norm(p - cv::Point2f(24, 0));
    if (std::abs(r - 40) < 0.3 || std::abs(r - 12) < 0.3 || std::abs(to_hole - 5) < 0.3 ||
        std::abs(std::abs(p.x) - 5) < 0.3 || std::abs(p.y - 31) < 0.3 ||
        std::abs(p.x * std::cos(200 * CV_PI / 180) + p.y * std::sin(200 * CV_PI / 180) - 34) <
            0.3) {
      ++on_edge;
    }
  }
  EXPECT_GE(on_edge, 0.95 * static_cast<double>(m.levels.front().points.size()));

  // Without an explicit origin it is the region's centre, pixel centres at integers.
  const cv::Mat image = draw({train_size, train_size}, {{disc_part(), Pose{80, 80}}});
  const auto automatic = create_shape_model(image, train_roi);
  EXPECT_FLOAT_EQ(automatic.origin.x, 50);
  EXPECT_FLOAT_EQ(automatic.origin.y, 50);
}

TEST(ShapeModel, ModelPointsAtPlacesTheFinestLevelAtTheMatchPose) {
  const auto& m = model_a();
  Match at;
  at.x_px = 100.25;
  at.y_px = 50.5;
  at.angle_deg = 30;
  at.scale = 1.05;
  const auto points = model_points_at(m, at);
  ASSERT_EQ(points.size(), m.levels.front().points.size());
  const double c = std::cos(30 * CV_PI / 180) * 1.05, s = std::sin(30 * CV_PI / 180) * 1.05;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& p = m.levels.front().points[i];
    EXPECT_NEAR(points[i].x, 100.25 + c * p.x - s * p.y, 1e-3);
    EXPECT_NEAR(points[i].y, 50.5 + s * p.x + c * p.y, 1e-3);
  }
}

TEST(Search, FullCircleEvery7_5DegreesIsFoundWithinBounds) {
  double worst_position = 0, worst_angle = 0;
  int found = 0;
  constexpr int cases = 48;
  for (int i = 0; i < cases; ++i) {
    // Off the 7.5 deg grid by a little, so no case falls on a search angle.
    const Pose truth{80 + fraction(i, 0.1), 80 + fraction(i, 0.6), -180 + 7.5 * i + 0.3};
    const cv::Mat image = draw({train_size, train_size}, {{disc_part(), truth}});
    const auto r = find_single(image, truth, {}, position_bound_px, angle_bound_deg);
    if (!r.found) continue;
    ++found;
    EXPECT_GE(r.match.angle_deg, -180);
    EXPECT_LT(r.match.angle_deg, 180);
    EXPECT_NEAR(r.match.scale, 1, 1e-9) << "no scale range was asked for";
    EXPECT_GT(r.match.score, 0.9) << describe(r.match);
    worst_position = std::max(worst_position, position_error_px(r.match, truth));
    worst_angle = std::max(worst_angle, angle_error_deg(r.match.angle_deg, truth.angle_deg));
  }
  EXPECT_EQ(found, cases);
  std::printf("rotation: %d/%d found, worst position %.4f px, worst angle %.4f deg\n", found, cases,
              worst_position, worst_angle);
}

// The part as a plane tilted by `tilt_deg` about an in-plane axis at `axis_deg`, seen from
// far: foreshortened by cos(tilt) across that axis (an affine map of the drawing).
Shape tilted(const Shape& shape, double tilt_deg, double axis_deg) {
  const double a = axis_deg * CV_PI / 180, c = std::cos(a), s = std::sin(a);
  const double k = std::cos(tilt_deg * CV_PI / 180);
  Shape out = shape;
  for (auto& polygon : out.polygons) {
    for (auto& p : polygon.points) {
      const double u = c * p.x + s * p.y, v = k * (-s * p.x + c * p.y);
      p = {c * u - s * v, s * u + c * v};
    }
  }
  return out;
}

TEST(Search, TiltedPlanesAreFoundWithTheirTiltWhenTiltIsAllowed) {
  constexpr double tilt_deg = 28, axis_deg = 35;
  double worst_position = 0, worst_angle = 0, worst_tilt = 0, rigid_best = 0;
  constexpr int cases = 12;
  for (int i = 0; i < cases; ++i) {
    const Pose truth{80 + fraction(i, 0.3), 80 + fraction(i, 0.8), -180 + 30 * i + 0.7};
    const cv::Mat image =
        draw({train_size, train_size}, {{tilted(disc_part(), tilt_deg, axis_deg), truth}});
    // The model's x axis, foreshortened, then turned by the pose.
    const Shape axis = tilted({{{{{0, 0}, {1, 0}}, true}}}, tilt_deg, axis_deg);
    const double x_axis_deg =
        truth.angle_deg +
        std::atan2(axis.polygons[0].points[1].y, axis.polygons[0].points[1].x) * 180 / CV_PI;
    SearchOptions options;
    options.max_tilt_deg = 35;
    const auto matches = find_shape_models(image, {model_a()}, options);
    ASSERT_EQ(matches.size(), 1u) << describe(truth);
    const Match& m = matches[0];
    worst_position = std::max(worst_position, position_error_px(m, truth));
    worst_angle = std::max(worst_angle, angle_error_deg(m.angle_deg, x_axis_deg));
    worst_tilt = std::max(worst_tilt, std::abs(m.tilt_deg - tilt_deg));
    EXPECT_NEAR(m.scale, 1, 0.005) << "the plane's own scale, not the foreshortened one";
    EXPECT_GT(m.score, 0.9) << describe(m);
    // A rigid model fits the foreshortened part badly: well below the tilted fit.
    const auto rigid = find_shape_models(image, {model_a()}, {.min_score = 0.3});
    for (const auto& r : rigid) rigid_best = std::max(rigid_best, r.score);
  }
  EXPECT_LE(worst_position, position_bound_px);
  EXPECT_LE(worst_angle, angle_bound_deg);
  EXPECT_LE(worst_tilt, 0.5);
  EXPECT_LT(rigid_best, 0.8);
  std::printf(
      "tilt %.0f deg: worst position %.4f px, angle %.4f deg, tilt %.3f deg; rigid best "
      "score %.3f\n",
      tilt_deg, worst_position, worst_angle, worst_tilt, rigid_best);
}

TEST(Search, ScaleSearchFindsScaledPartsWithinHalfAPercent) {
  SearchOptions options;
  options.scale_min = 0.9;
  options.scale_max = 1.1;
  double worst_scale = 0, worst_position = 0, worst_angle = 0;
  const double scales[] = {0.9, 0.935, 0.97, 1.0, 1.03, 1.065, 1.1};
  for (int i = 0; i < 7; ++i) {
    const Pose truth{80 + fraction(i, 0.3), 80 + fraction(i, 0.8), -150 + 47.3 * i, scales[i]};
    const cv::Mat image = draw({train_size, train_size}, {{disc_part(), truth}});
    const auto r =
        find_single(image, truth, options, scaled_position_bound_px, scaled_angle_bound_deg);
    if (!r.found) continue;
    const double error = std::abs(r.match.scale / truth.scale - 1);
    EXPECT_LE(error, scale_bound) << describe(r.match) << " / " << describe(truth);
    worst_scale = std::max(worst_scale, error);
    worst_position = std::max(worst_position, position_error_px(r.match, truth));
    worst_angle = std::max(worst_angle, angle_error_deg(r.match.angle_deg, truth.angle_deg));
  }
  std::printf("scale: worst scale error %.3f %%, position %.4f px, angle %.4f deg\n",
              100 * worst_scale, worst_position, worst_angle);
}

TEST(Search, ThirtyPercentOccludedIsFoundWithALowerScore) {
  const Pose truth{80.3, 79.6, 33};
  const auto clean = find_single(draw({train_size, train_size}, {{disc_part(), truth}}), truth, {},
                                 position_bound_px, angle_bound_deg);
  // A bright cover over the part's left side hides 30 % of its model points.
  Match at;
  at.x_px = truth.x;
  at.y_px = truth.y;
  at.angle_deg = truth.angle_deg;
  auto points = model_points_at(model_a(), at);
  std::vector<float> xs;
  for (const auto& p : points) xs.push_back(p.x);
  std::sort(xs.begin(), xs.end());
  const float cut = xs[static_cast<std::size_t>(0.3 * static_cast<double>(xs.size()))];
  cv::Mat image = draw({train_size, train_size}, {{disc_part(), truth}});
  image(cv::Rect(0, 0, static_cast<int>(std::lround(cut)), train_size)).setTo(230);

  SearchOptions options;
  options.min_score = 0.5;
  const auto occluded =
      find_single(image, truth, options, degraded_position_bound_px, degraded_angle_bound_deg);
  ASSERT_TRUE(clean.found && occluded.found);
  EXPECT_LT(occluded.match.score, clean.match.score - 0.15)
      << "clean " << clean.match.score << ", occluded " << occluded.match.score;
  EXPECT_LT(occluded.match.score, 0.8);
  std::printf("occlusion: clean score %.3f, 30 %% occluded %.3f, position error %.4f px\n",
              clean.match.score, occluded.match.score, position_error_px(occluded.match, truth));
}

TEST(Search, IlluminationGradientDoesNotMoveTheMatch) {
  const Pose truth{79.7, 80.4, -61.2};
  const cv::Mat cover = testing::coverage({train_size, train_size}, {{disc_part(), truth}});
  // Light falls off to 35 % across the image and 80 % down it.
  cv::Mat light(cover.size(), CV_32F);
  for (int y = 0; y < light.rows; ++y) {
    for (int x = 0; x < light.cols; ++x) {
      light.at<float>(y, x) =
          static_cast<float>((1 - 0.65 * x / (light.cols - 1)) * (1 - 0.2 * y / (light.rows - 1)));
    }
  }
  const cv::Mat image = testing::to_u8(testing::compose(cover, light * 60, light * 230));
  find_single(image, truth, {}, position_bound_px, angle_bound_deg);
}

TEST(Search, ContrastInversionIsFoundOnlyWhenPolarityIsIgnored) {
  const Pose truth{80.2, 79.9, 121.4};
  const cv::Mat image = 255 - draw({train_size, train_size}, {{disc_part(), truth}});
  SearchOptions ignore;
  ignore.polarity = Polarity::ignore;
  find_single(image, truth, ignore, position_bound_px, angle_bound_deg);
  SearchOptions use;
  use.polarity = Polarity::use;
  const auto with_use = find_shape_models(image, {model_a()}, use);
  EXPECT_TRUE(with_use.empty()) << with_use.size() << " matches, first "
                                << (with_use.empty() ? "" : describe(with_use.front()));

  // Locally inverted: the background is bright on the left of the part and dark on its right.
  const cv::Mat cover = testing::coverage({train_size, train_size}, {{disc_part(), truth}});
  cv::Mat background(cover.size(), CV_32F, cv::Scalar(40));
  background(cv::Rect(0, 0, 80, train_size)).setTo(220);
  const cv::Mat mixed = testing::to_u8(
      testing::compose(cover, background, cv::Mat(cover.size(), CV_32F, cv::Scalar(130))));
  find_single(mixed, truth, ignore, degraded_position_bound_px, degraded_angle_bound_deg);
  EXPECT_TRUE(find_shape_models(mixed, {model_a()}, use).empty());
}

TEST(Search, GaussianNoiseSigma10IsFoundWithLooserBoundsAndLargerSigmas) {
  double worst_position = 0, worst_angle = 0, clean_sigma = 0, noisy_sigma = 0;
  constexpr int cases = 6;
  for (int i = 0; i < cases; ++i) {
    const Pose truth{80 + fraction(i, 0.2), 80 + fraction(i, 0.7), -170 + 61.7 * i};
    const cv::Mat clean = draw({train_size, train_size}, {{disc_part(), truth}});
    const auto c = find_single(clean, truth, {}, position_bound_px, angle_bound_deg);
    const auto n = find_single(testing::with_noise(clean, 10, 1000 + static_cast<unsigned>(i)),
                               truth, {}, degraded_position_bound_px, degraded_angle_bound_deg);
    if (!c.found || !n.found) continue;
    worst_position = std::max(worst_position, position_error_px(n.match, truth));
    worst_angle = std::max(worst_angle, angle_error_deg(n.match.angle_deg, truth.angle_deg));
    clean_sigma += c.match.sigma_x_px + c.match.sigma_y_px;
    noisy_sigma += n.match.sigma_x_px + n.match.sigma_y_px;
    const auto& m = n.match;
    // Standard errors are the covariance's diagonal, finite and small for a 600-point fit.
    for (const double s : {m.sigma_x_px, m.sigma_y_px, m.sigma_angle_deg}) {
      EXPECT_TRUE(std::isfinite(s) && s > 0 && s < 0.2) << "sigma " << s << " of " << describe(m);
    }
    EXPECT_NEAR(m.sigma_x_px * m.sigma_x_px, m.covariance(0, 0), 1e-6 + 1e-3 * m.covariance(0, 0));
    EXPECT_NEAR(m.sigma_y_px * m.sigma_y_px, m.covariance(1, 1), 1e-6 + 1e-3 * m.covariance(1, 1));
    const double sigma_angle_rad = m.sigma_angle_deg * CV_PI / 180;
    EXPECT_NEAR(sigma_angle_rad * sigma_angle_rad, m.covariance(2, 2),
                1e-12 + 1e-3 * m.covariance(2, 2));
  }
  EXPECT_GT(noisy_sigma, clean_sigma) << "noise must widen the standard errors";
  std::printf(
      "noise 10: worst position %.4f px, angle %.4f deg; mean sigma_xy clean %.4f, "
      "noisy %.4f px\n",
      worst_position, worst_angle, clean_sigma / (2 * cases), noisy_sigma / (2 * cases));
}

// Ten parts on a 640x480 scene, apart from each other, at assorted angles.
std::vector<Pose> ten_parts() {
  std::vector<Pose> out;
  for (int i = 0; i < 10; ++i) {
    out.push_back({70 + 123 * (i % 5) + fraction(i, 0.15), 120 + 240 * (i / 5) + fraction(i, 0.45),
                   -175 + 36.9 * i});
  }
  return out;
}

cv::Mat draw_parts(cv::Size size, const std::vector<Pose>& poses) {
  std::vector<std::pair<Shape, Pose>> parts;
  for (const auto& p : poses) parts.push_back({disc_part(), p});
  return draw(size, parts);
}

TEST(Search, SeveralInstancesAreAllFoundOnceSortedByScore) {
  const auto truth = ten_parts();
  const cv::Mat image = draw_parts({640, 480}, truth);
  const auto matches = find_shape_models(image, {model_a()});
  EXPECT_EQ(matches.size(), truth.size());
  for (const auto& t : truth) {
    int near = 0;
    for (const auto& m : matches) near += position_error_px(m, t) < testing::disc_part_radius;
    EXPECT_EQ(near, 1) << describe(t);
    const Match* m = nearest(matches, t);
    if (!m) continue;
    EXPECT_LE(position_error_px(*m, t), position_bound_px) << describe(*m) << " / " << describe(t);
    EXPECT_LE(angle_error_deg(m->angle_deg, t.angle_deg), angle_bound_deg) << describe(*m);
  }
  for (std::size_t i = 1; i < matches.size(); ++i) {
    EXPECT_GE(matches[i - 1].score, matches[i].score) << "not sorted at " << i;
  }
  // num_matches keeps the best ones.
  SearchOptions best4;
  best4.num_matches = 4;
  const auto four = find_shape_models(image, {model_a()}, best4);
  ASSERT_EQ(four.size(), 4u);
  ASSERT_GE(matches.size(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_NEAR(four[i].x_px, matches[i].x_px, 1e-6);
    EXPECT_NEAR(four[i].score, matches[i].score, 1e-6);
  }
}

TEST(Search, TheCandidateBudgetBoundsThePartsFollowedDownThePyramid) {
  // Ten parts, two coarse candidates: at most two parts can come out, and those that do are
  // placed as exactly as with the default budget (which finds all ten, tested above).
  const auto truth = ten_parts();
  const cv::Mat image = draw_parts({640, 480}, truth);
  SearchOptions two;
  two.max_candidates = 2;
  const auto matches = find_shape_models(image, {model_a()}, two);
  ASSERT_GE(matches.size(), 1u);
  EXPECT_LE(matches.size(), 2u);
  for (const auto& m : matches) {
    const auto at = std::min_element(truth.begin(), truth.end(), [&](const Pose& a, const Pose& b) {
      return position_error_px(m, a) < position_error_px(m, b);
    });
    EXPECT_LE(position_error_px(m, *at), position_bound_px)
        << describe(m) << " / " << describe(*at);
    EXPECT_LE(angle_error_deg(m.angle_deg, at->angle_deg), angle_bound_deg) << describe(m);
  }
}

TEST(Search, AModelWithFewCoarsePointsDoesNotCrowdAnotherOutOfTheBudget) {
  // Ten parts of A, searched with A and with B (A's mirror image) trained on one level more,
  // so that B's coarsest level has a handful of points: its coarse scores spread wide and
  // its clutter outscores A's true poses (ranked by score, 2 of the 10 parts came through).
  // The budget holds sixteen candidates; the ten that are A's parts must be among them.
  const auto truth = ten_parts();
  const cv::Mat image = testing::with_noise(draw_parts({640, 480}, truth), 4, 7);
  ModelOptions more_levels{.name = "b"};
  more_levels.pyramid_levels = static_cast<int>(model_a().levels.size()) + 1;
  const ShapeModel sparse_b = train(disc_part().mirrored(), more_levels);
  ASSERT_LT(sparse_b.levels.back().points.size() * 2, model_a().levels.back().points.size());
  SearchOptions sixteen;
  sixteen.max_candidates = 16;
  const auto matches = find_shape_models(image, {sparse_b, model_a()}, sixteen);
  for (const auto& t : truth) {
    const Match* m = nearest(matches, t);
    ASSERT_NE(m, nullptr) << describe(t);
    EXPECT_EQ(m->model_id, 1) << describe(*m) << " / " << describe(t);
    EXPECT_LE(position_error_px(*m, t), position_bound_px) << describe(*m) << " / " << describe(t);
  }
}

TEST(Search, OverlappingPartsAreBothKept) {
  // Two parts 55 px apart (radius 40): the second lies over the first and hides a quarter of
  // its rim. Their outlines only cross, so they share few edges.
  const std::vector<Pose> truth{{120.3, 100.6, 0}, {175.7, 100.2, 90}};
  const cv::Mat image = draw_parts({300, 200}, truth);
  SearchOptions options;
  options.min_score = 0.5;
  for (const double max_overlap : {0.5, 0.2}) {
    options.max_overlap = max_overlap;
    const auto both = find_shape_models(image, {model_a()}, options);
    EXPECT_EQ(both.size(), 2u) << "max_overlap " << max_overlap;
    for (const auto& t : truth) {
      const Match* m = nearest(both, t);
      ASSERT_NE(m, nullptr) << describe(t);
      EXPECT_LE(position_error_px(*m, t), degraded_position_bound_px) << describe(*m);
      EXPECT_LE(angle_error_deg(m->angle_deg, t.angle_deg), degraded_angle_bound_deg)
          << describe(*m);
    }
  }
}

// A link with two eyes, 88 px long and 28 px wide: it looks the same turned by 180 deg.
Shape link_part() {
  Shape link;
  std::vector<cv::Point2d> outline;
  for (int i = 0; i <= 180; ++i) {  // two half circles of radius 14 joined by straight sides
    const double t = CV_PI * (i / 180.0 - 0.5);
    outline.push_back({30 + 14 * std::cos(t), 14 * std::sin(t)});
  }
  for (int i = 0; i <= 180; ++i) {
    const double t = CV_PI * (i / 180.0 + 0.5);
    outline.push_back({-30 + 14 * std::cos(t), 14 * std::sin(t)});
  }
  link.polygons = {
      {outline, true}, {testing::circle({30, 0}, 6), false}, {testing::circle({-30, 0}, 6), false}};
  return link;
}

TEST(Search, ASymmetricPartGivesOneMatchNotOnePerEquallyGoodAngle) {
  // A washer looks the same at every angle and a link with two eyes at two: each is still
  // one part, so one match.
  Shape washer;
  washer.polygons = {{testing::circle({0, 0}, 35), true}, {testing::circle({0, 0}, 15), false}};
  Shape link = link_part();
  for (const auto* shape : {&washer, &link}) {
    const ShapeModel model = train(*shape);
    const Pose truth{80.35, 79.8, 33};
    const auto matches =
        find_shape_models(draw({train_size, train_size}, {{*shape, truth}}), {model});
    ASSERT_EQ(matches.size(), 1u) << (shape == &washer ? "washer" : "link");
    EXPECT_LE(position_error_px(matches.front(), truth), position_bound_px)
        << describe(matches.front());
    if (shape == &link) {
      // Either end first is right.
      EXPECT_LE(std::min(angle_error_deg(matches.front().angle_deg, truth.angle_deg),
                         angle_error_deg(matches.front().angle_deg, truth.angle_deg + 180)),
                angle_bound_deg)
          << describe(matches.front());
    }
  }
}

TEST(Search, TwoElongatedPartsCrossingWithTheirOriginsCloseAreBothFound) {
  // Links crossing at 60 deg, their centres 8 px apart: well inside a link's radius (44 px),
  // but two parts all the same, as their outlines only cross.
  const Shape link = link_part();
  const ShapeModel model = train(link);
  const std::vector<Pose> truth{{100.3, 100.6, 20}, {106.6, 95.7, 80}};
  const cv::Mat image = draw({200, 200}, {{link, truth[0]}, {link, truth[1]}});
  SearchOptions options;
  options.min_score = 0.5;
  const auto matches = find_shape_models(image, {model}, options);
  EXPECT_EQ(matches.size(), 2u);
  for (const auto& t : truth) {
    const auto m =
        std::min_element(matches.begin(), matches.end(), [&](const Match& a, const Match& b) {
          return position_error_px(a, t) < position_error_px(b, t);
        });
    ASSERT_NE(m, matches.end()) << describe(t);
    EXPECT_LE(position_error_px(*m, t), degraded_position_bound_px)
        << describe(*m) << " / " << describe(t);
    EXPECT_LE(std::min(angle_error_deg(m->angle_deg, t.angle_deg),
                       angle_error_deg(m->angle_deg, t.angle_deg + 180)),
              degraded_angle_bound_deg)
        << describe(*m) << " / " << describe(t);
  }
}

TEST(Search, OnlyMatchesWhoseOriginIsInsideTheRoiAreReported) {
  // Two of them straddle the ROI's right edge at x = 320: one's centre inside, one's outside.
  const std::vector<Pose> truth{{60.4, 100.3, 10},   {170.6, 100.8, 75},   {295.2, 100.1, -40},
                                {350.3, 300.7, 140}, {480.8, 300.4, -110}, {600.1, 300.2, 20},
                                {150.5, 300.5, -150}};
  const cv::Mat image = draw_parts({640, 400}, truth);
  SearchOptions options;
  options.roi = cv::Rect(10, 20, 310, 360);
  const auto matches = find_shape_models(image, {model_a()}, options);
  EXPECT_EQ(matches.size(), 4u);
  for (const auto& t : truth) {
    const bool inside =
        options.roi.contains(cv::Point(static_cast<int>(t.x), static_cast<int>(t.y)));
    const Match* m = nearest(matches, t);
    EXPECT_EQ(m != nullptr, inside) << describe(t);
    if (m) {
      EXPECT_LE(position_error_px(*m, t), position_bound_px) << describe(*m);
    }
  }
}

TEST(Search, APartPartlyOutsideTheImageIsFoundWithAPartialScore) {
  const Pose truth{24.6, 80.3, 152};
  const cv::Mat image = draw({train_size, train_size}, {{disc_part(), truth}});
  Match at;
  at.x_px = truth.x;
  at.y_px = truth.y;
  at.angle_deg = truth.angle_deg;
  int inside = 0;
  const auto points = model_points_at(model_a(), at);
  for (const auto& p : points) inside += p.x >= 0 && p.x <= train_size - 1;
  const double visible = static_cast<double>(inside) / static_cast<double>(points.size());
  ASSERT_LT(visible, 0.85) << "the case must cut off a good part of the model";
  SearchOptions options;
  options.min_score = 0.5;
  const auto r =
      find_single(image, truth, options, degraded_position_bound_px, degraded_angle_bound_deg);
  if (!r.found) return;
  // Points off the image count as disagreeing: the score is at most the visible fraction.
  EXPECT_LE(r.match.score, visible + 0.02) << describe(r.match);
  EXPECT_GE(r.match.score, visible - 0.15) << describe(r.match);
  std::printf("border: visible %.3f, score %.3f, position error %.4f px\n", visible, r.match.score,
              position_error_px(r.match, truth));
}

TEST(Search, OfSeveralModelsTheRightOneWinsAtEachPart) {
  const Pose a{80.4, 80.2, 25}, b{240.7, 79.6, -60};
  const cv::Mat image = draw({320, 161}, {{disc_part(), a}, {disc_part().mirrored(), b}});
  // Each model alone also matches the other part above the minimum score: the search has to
  // choose at each location.
  const auto a_alone = find_shape_models(image, {model_a()});
  ASSERT_NE(nearest(a_alone, b), nullptr) << "the case must be confusable";
  EXPECT_LT(nearest(a_alone, b)->score, 0.9);
  for (const bool a_first : {true, false}) {
    const std::vector<ShapeModel> models =
        a_first ? std::vector{model_a(), model_b()} : std::vector{model_b(), model_a()};
    const int id_a = a_first ? 0 : 1, id_b = a_first ? 1 : 0;
    const auto matches = find_shape_models(image, models);
    EXPECT_EQ(matches.size(), 2u) << "a first: " << a_first;
    const Match* at_a = nearest(matches, a);
    const Match* at_b = nearest(matches, b);
    ASSERT_TRUE(at_a && at_b) << "a first: " << a_first;
    EXPECT_EQ(at_a->model_id, id_a) << describe(*at_a);
    EXPECT_EQ(at_b->model_id, id_b) << describe(*at_b);
    EXPECT_LE(position_error_px(*at_a, a), position_bound_px) << describe(*at_a);
    EXPECT_LE(position_error_px(*at_b, b), position_bound_px) << describe(*at_b);
    EXPECT_LE(angle_error_deg(at_a->angle_deg, a.angle_deg), angle_bound_deg) << describe(*at_a);
    EXPECT_LE(angle_error_deg(at_b->angle_deg, b.angle_deg), angle_bound_deg) << describe(*at_b);
  }
}

TEST(Search, ViewsOfAPartSearchedAsAGroupFindATiltedPartByItsTiltedView) {
  // Multiple pattern registration: the part taught flat and taught tilted, as two views.
  constexpr double tilt_deg = 28, axis_deg = 35;
  const ShapeModel tilted_view = train(tilted(disc_part(), tilt_deg, axis_deg), {.name = "t"});
  const Pose at_tilt{80.4, 80.2, 25}, flat{240.7, 79.6, -60};
  const cv::Mat image =
      draw({320, 161}, {{tilted(disc_part(), tilt_deg, axis_deg), at_tilt}, {disc_part(), flat}});
  const std::vector<ShapeModel> views{model_a(), tilted_view};
  SearchOptions grouped;
  grouped.view_groups = {{0, 1}};
  const auto matches = find_shape_models(image, views, grouped);
  ASSERT_EQ(matches.size(), 2u);
  const Match* m_tilt = nearest(matches, at_tilt);
  const Match* m_flat = nearest(matches, flat);
  ASSERT_TRUE(m_tilt && m_flat);
  EXPECT_EQ(m_tilt->model_id, 1) << describe(*m_tilt);
  EXPECT_EQ(m_flat->model_id, 0) << describe(*m_flat);
  for (const auto& [m, truth] : {std::pair{m_tilt, at_tilt}, std::pair{m_flat, flat}}) {
    EXPECT_LE(position_error_px(*m, truth), position_bound_px) << describe(*m);
    EXPECT_LE(angle_error_deg(m->angle_deg, truth.angle_deg), angle_bound_deg) << describe(*m);
  }
  // The flat view alone fits the tilted part far worse; the views searched one by one find
  // what the group finds.
  const auto flat_alone = find_shape_models(image, {model_a()}, {.min_score = 0.3});
  const Match* flat_at_tilt = nearest(flat_alone, at_tilt);
  if (flat_at_tilt) {
    EXPECT_LT(flat_at_tilt->score, m_tilt->score - 0.1) << describe(*flat_at_tilt);
  }
  const auto one_by_one = find_shape_models(image, views);
  ASSERT_EQ(one_by_one.size(), matches.size());
  for (std::size_t i = 0; i < matches.size(); ++i) {
    EXPECT_EQ(one_by_one[i].model_id, matches[i].model_id);
    EXPECT_NEAR(one_by_one[i].x_px, matches[i].x_px, 1e-6);
    EXPECT_NEAR(one_by_one[i].y_px, matches[i].y_px, 1e-6);
  }
}

TEST(Search, AnAngleRangeFindsOnlyPartsTurnedWithinIt) {
  // Two of them lie just outside the ranges below (-10 deg = 350 deg).
  const std::vector<Pose> truth{
      {80.3, 80.6, 45.5}, {240.2, 80.4, 120}, {400.7, 79.8, -10}, {560.4, 80.3, -25}};
  const cv::Mat image = draw_parts({640, 161}, truth);
  SearchOptions options;
  options.angle_start_deg = 0;
  options.angle_extent_deg = 90;
  const auto matches = find_shape_models(image, {model_a()}, options);
  EXPECT_EQ(matches.size(), 1u);
  for (const auto& m : matches) {
    EXPECT_GE(m.angle_deg, 0) << describe(m);
    EXPECT_LT(m.angle_deg, 90) << describe(m);
  }
  const Match* at_45 = nearest(matches, truth[0]);
  ASSERT_NE(at_45, nullptr);
  EXPECT_LE(position_error_px(*at_45, truth[0]), position_bound_px) << describe(*at_45);
  EXPECT_LE(angle_error_deg(at_45->angle_deg, truth[0].angle_deg), angle_bound_deg);

  // Angles are reported in the range asked for, also when it runs past 180 deg.
  options.angle_start_deg = 100;
  options.angle_extent_deg = 245;
  const auto wrapped = find_shape_models(image, {model_a()}, options);
  EXPECT_EQ(wrapped.size(), 2u);
  for (const auto& m : wrapped) {
    EXPECT_GE(m.angle_deg, 100) << describe(m);
    EXPECT_LT(m.angle_deg, 345) << describe(m);
  }
  const Match* at_minus_25 = nearest(wrapped, truth[3]);
  ASSERT_NE(at_minus_25, nullptr);
  EXPECT_NEAR(at_minus_25->angle_deg, 335, angle_bound_deg) << describe(*at_minus_25);
  EXPECT_NE(nearest(wrapped, truth[1]), nullptr);
}

TEST(Search, ThreadsAndGreedinessDoNotChangeWhatIsFound) {
  const auto truth = ten_parts();
  const cv::Mat image = draw_parts({640, 480}, truth);
  const auto one = find_shape_models(image, {model_a()});
  SearchOptions two_threads;
  two_threads.threads = 2;
  SearchOptions thorough;
  thorough.greediness = 0;
  for (const auto* options : {&two_threads, &thorough}) {
    const auto other = find_shape_models(image, {model_a()}, *options);
    ASSERT_EQ(other.size(), one.size());
    for (const auto& t : truth) {
      const Match* a = nearest(one, t);
      const Match* b = nearest(other, t);
      ASSERT_TRUE(a && b) << describe(t);
      EXPECT_NEAR(a->x_px, b->x_px, 1e-3) << describe(t);
      EXPECT_NEAR(a->y_px, b->y_px, 1e-3) << describe(t);
      EXPECT_NEAR(a->angle_deg, b->angle_deg, 1e-3) << describe(t);
    }
  }
}

TEST(ShapeModel, AMaskLeavesItsZeroPixelsOut) {
  const cv::Mat image = draw({train_size, train_size}, {{disc_part(), Pose{80, 80}}});
  // Only the part's right half (x > 80 in the image, x > 0 in the model).
  cv::Mat mask(image.size(), CV_8UC1, cv::Scalar(0));
  mask(cv::Rect(81, 0, train_size - 81, train_size)).setTo(255);
  ModelOptions options;
  options.origin = {50, 50};
  const auto m = create_shape_model(image, train_roi, mask, options);
  ASSERT_FALSE(m.levels.empty());
  ASSERT_GT(m.levels.front().points.size(), 50u);
  for (const auto& p : m.levels.front().points) EXPECT_GT(p.x, -1.5) << p;
  // The half-model still finds the whole part.
  const Pose truth{80.4, 79.7, 64};
  const auto found = find_shape_models(draw({train_size, train_size}, {{disc_part(), truth}}), {m});
  ASSERT_EQ(found.size(), 1u);
  EXPECT_LE(position_error_px(found[0], truth), position_bound_px) << describe(found[0]);
  EXPECT_LE(angle_error_deg(found[0].angle_deg, truth.angle_deg), angle_bound_deg);
}

TEST(Search, OneMatcherGivesTheSameResultsAsTheOneShotCallOnRepeatedUse) {
  const auto truth = ten_parts();
  const cv::Mat image = draw_parts({640, 480}, truth);
  const auto expected = find_shape_models(image, {model_a()});
  ShapeMatcher matcher;
  for (int round = 0; round < 2; ++round) {
    // A small image between uses must not leave stale buffers behind.
    matcher.find(draw({train_size, train_size}, {{disc_part(), Pose{80, 80, 10}}}), {model_a()});
    const auto again = matcher.find(image, {model_a()});
    ASSERT_EQ(again.size(), expected.size());
    for (std::size_t i = 0; i < again.size(); ++i) {
      EXPECT_DOUBLE_EQ(again[i].x_px, expected[i].x_px);
      EXPECT_DOUBLE_EQ(again[i].angle_deg, expected[i].angle_deg);
      EXPECT_DOUBLE_EQ(again[i].score, expected[i].score);
    }
  }
}

// The message of the VisionError `f` throws, or a failure when it throws none.
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const VisionError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no VisionError";
  return "";
}

TEST(Errors, BadTrainingInputsNameTheArgument) {
  const cv::Mat image = draw({train_size, train_size}, {{disc_part(), Pose{80, 80}}});
  EXPECT_NE(error_of([] { create_shape_model(cv::Mat(), cv::Rect(0, 0, 10, 10)); }).find("image"),
            std::string::npos);
  cv::Mat colour;
  cv::merge(std::vector<cv::Mat>{image, image, image}, colour);
  EXPECT_NE(error_of([&] { create_shape_model(colour, train_roi); }).find("image"),
            std::string::npos);
  cv::Mat wide;
  image.convertTo(wide, CV_16U);
  EXPECT_NE(error_of([&] { create_shape_model(wide, train_roi); }).find("image"),
            std::string::npos);
  EXPECT_NE(error_of([&] { create_shape_model(image, cv::Rect(100, 100, 101, 101)); }).find("roi"),
            std::string::npos);
  EXPECT_NE(error_of([&] { create_shape_model(image, cv::Rect(-5, 0, 50, 50)); }).find("roi"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              create_shape_model(image, train_roi, cv::Mat(10, 10, CV_8UC1));
            }).find("mask"),
            std::string::npos);
  const cv::Mat flat(train_size, train_size, CV_8UC1, cv::Scalar(128));
  EXPECT_NE(error_of([&] { create_shape_model(flat, train_roi); }).find("roi"), std::string::npos);
}

TEST(Errors, BadSearchInputsNameTheArgument) {
  const cv::Mat image = draw({train_size, train_size}, {{disc_part(), Pose{80, 80}}});
  const std::vector<ShapeModel> models{model_a()};
  EXPECT_NE(error_of([&] { find_shape_models(cv::Mat(), models); }).find("image"),
            std::string::npos);
  cv::Mat colour;
  cv::merge(std::vector<cv::Mat>{image, image, image}, colour);
  EXPECT_NE(error_of([&] { find_shape_models(colour, models); }).find("image"), std::string::npos);
  cv::Mat floating;
  image.convertTo(floating, CV_32F);
  EXPECT_NE(error_of([&] { find_shape_models(floating, models); }).find("image"),
            std::string::npos);
  EXPECT_NE(error_of([&] { find_shape_models(image, {}); }).find("models"), std::string::npos);
  EXPECT_NE(error_of([&] { find_shape_models(image, {ShapeModel{}}); }).find("models[0]"),
            std::string::npos);
  auto with = [&](auto change) {
    SearchOptions o;
    change(o);
    return error_of([&] { find_shape_models(image, models, o); });
  };
  EXPECT_NE(with([](SearchOptions& o) { o.roi = cv::Rect(150, 150, 50, 50); }).find("roi"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.roi = cv::Rect(-1, 0, 50, 50); }).find("roi"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.min_score = 1.5; }).find("min_score"), std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.min_score = 0; }).find("min_score"), std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) {
              o.scale_min = 1.1;
              o.scale_max = 0.9;
            }).find("scale"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.angle_extent_deg = 0; }).find("angle_extent"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.max_overlap = 2; }).find("max_overlap"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.num_matches = -1; }).find("num_matches"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.max_candidates = 0; }).find("max_candidates"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.coarse_score_slack = -0.1; }).find("coarse_score_slack"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) { o.view_groups = {{}}; }).find("view_groups[0]: empty"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) {
              o.view_groups = {{0, 1}};
            }).find("view_groups[0]: model 1 is not among the 1 models"),
            std::string::npos);
  EXPECT_NE(with([](SearchOptions& o) {
              o.view_groups = {{0}, {0}};
            }).find("view_groups[1]: model 0 is in two groups"),
            std::string::npos);
}

}  // namespace
}  // namespace binpick::vision
