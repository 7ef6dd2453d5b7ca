// Real images (../shared/data/pattern-matching-clips, see its README): e-clips among gears,
// two of them overlapping and one lying over a gear. With the template of each scene every
// e-clip is found once and no gear is.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "binpick/testing/source_tree.hpp"
#include "binpick/vision/shape_model.hpp"

namespace binpick::vision {
namespace {

std::string data_dir() { return testkit::source_path("../shared/data/pattern-matching-clips"); }

cv::Mat read_grey(const std::string& name) {
  const auto path = data_dir() + "/" + name;
  cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (image.empty()) ADD_FAILURE() << path << ": missing or unreadable (test data of the issue)";
  return image;
}

// A model point counts as on the scene's outline when a Canny edge lies within 1.5 px and
// the scene's gradient there points the model's way (dark-to-bright stays dark-to-bright).
// This checks each match's score with another edge operator: a match is where its score
// says, not on a gear that happens to score.
constexpr double edge_distance_px = 1.5;
constexpr double direction_tolerance_deg = 30;
// The score and the fraction on edges differ by the operators' edge positions and direction
// tolerances only.
constexpr double on_edge_below_score = 0.05;

double fraction_on_edges(const cv::Mat& scene, const ShapeModel& model, const Match& m) {
  cv::Mat edges, distance, gx, gy;
  cv::Canny(scene, edges, 50, 150);
  cv::distanceTransform(255 - edges, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Sobel(scene, gx, CV_32F, 1, 0);
  cv::Sobel(scene, gy, CV_32F, 0, 1);
  // The direction the model expects, at the strongest gradient within the edge distance.
  const auto points = model_points_at(model, m);
  const double a = m.angle_deg * CV_PI / 180;
  const double c = std::cos(a), s = std::sin(a);
  const double cos_tolerance = std::cos(direction_tolerance_deg * CV_PI / 180);
  int on = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const int x = cvRound(points[i].x), y = cvRound(points[i].y);
    if (x < 2 || y < 2 || x >= scene.cols - 2 || y >= scene.rows - 2) continue;
    if (distance.at<float>(y, x) > edge_distance_px) continue;
    const auto& d = model.levels.front().directions[i];
    const double mx = c * d.x - s * d.y, my = s * d.x + c * d.y;
    double best = 0, agreement = -1;
    for (int v = y - 1; v <= y + 1; ++v) {
      for (int u = x - 1; u <= x + 1; ++u) {
        const double sx = gx.at<float>(v, u), sy = gy.at<float>(v, u);
        const double norm = std::hypot(sx, sy);
        if (norm > best) {
          best = norm;
          agreement = (sx * mx + sy * my) / norm;
        }
      }
    }
    on += agreement >= cos_tolerance;
  }
  return static_cast<double>(on) / static_cast<double>(points.size());
}

// Overlap as the matcher defines it: the fraction of the worse match's model points lying
// on the better one's (here: within 1.5 px of one of its points).
double overlap(cv::Size size, const ShapeModel& model, const Match& better, const Match& worse) {
  cv::Mat not_explained(size, CV_8UC1, cv::Scalar(255));
  for (const auto& p : model_points_at(model, better)) {
    const cv::Point q(cvRound(p.x), cvRound(p.y));
    if (q.inside(cv::Rect(0, 0, size.width, size.height))) not_explained.at<std::uint8_t>(q) = 0;
  }
  cv::Mat distance;
  cv::distanceTransform(not_explained, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  const auto points = model_points_at(model, worse);
  int shared = 0;
  for (const auto& p : points) {
    const cv::Point q(cvRound(p.x), cvRound(p.y));
    shared += q.inside(cv::Rect(0, 0, size.width, size.height)) && distance.at<float>(q) <= 1.5f;
  }
  return static_cast<double>(shared) / static_cast<double>(points.size());
}

struct Case {
  const char* scene;
  const char* template_name;
  std::size_t clips;
};

// A clip lying under another one or over a (black) gear loses the part of its outline that
// touches black: the clip over a gear in scene_b keeps under 80 % of it. A gear shares little
// of a clip's outline: scored with the clip's model it reaches about 0.2. 0.6 lies between,
// with a margin either way.
constexpr double min_score = 0.6;

void check(const Case& c) {
  SCOPED_TRACE(c.scene);
  const cv::Mat templ = read_grey(c.template_name);
  const cv::Mat scene = read_grey(c.scene);
  ASSERT_FALSE(templ.empty() || scene.empty());
  const auto model = create_shape_model(templ, cv::Rect(0, 0, templ.cols, templ.rows), {},
                                        {.name = c.template_name});
  SearchOptions options;
  options.polarity = Polarity::use;
  options.min_score = min_score;
  const auto matches = find_shape_models(scene, {model}, options);
  EXPECT_EQ(matches.size(), c.clips);
  for (const auto& m : matches) {
    const double on = fraction_on_edges(scene, model, m);
    std::printf("%s: x %.2f y %.2f angle %.2f score %.3f on edges %.3f\n", c.scene, m.x_px, m.y_px,
                m.angle_deg, m.score, on);
    EXPECT_GE(on, std::max(min_score, m.score - on_edge_below_score))
        << "match at " << m.x_px << ", " << m.y_px << " angle " << m.angle_deg << " score "
        << m.score;
  }
  for (std::size_t i = 0; i < matches.size(); ++i) {
    for (std::size_t j = i + 1; j < matches.size(); ++j) {
      const double o = overlap(scene.size(), model, matches[i], matches[j]);
      EXPECT_LE(o, options.max_overlap) << "matches " << i << " and " << j;
    }
  }
}

TEST(RealImages, EveryEClipOfSceneAIsFoundAndNoGear) {
  check({"scene_a.png", "template_a.png", 3});
}

TEST(RealImages, EveryEClipOfSceneBIsFoundAndNoGear) {
  check({"scene_b.png", "template_b.png", 4});
}

}  // namespace
}  // namespace binpick::vision
