#include "bench_detector.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "binpick/cell/cell_config.hpp"
#include "binpick/config/config.hpp"
#include "binpick/scenes/scenes.hpp"
#include "binpick/vision/shape_model.hpp"

namespace binpick::cli {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// Issue 4's scoring.
constexpr double min_visible = 0.70;
constexpr double max_tilt_deg = 30;
constexpr double hit_px = 3;
constexpr double hit_deg = 3;
constexpr double error_max_tilt_deg = 10;  // position and angle errors over these parts only
// Scale range of the matcher's second timing.
constexpr double scale_spread = 0.10;
// The third run ("gpm_pile") searches for what a pile shows: a part high on it is nearer the
// camera, up to 21 % larger than taught in these scenes (the detector service searches this
// range too); a tilted part shows a side wall along its face's edge, which inverts their
// contrast in places (so polarity ignored); and a pile of like parts fills the default
// candidate budget with clutter before every part's true pose is in it.
constexpr double pile_scale_min = 0.97;
constexpr double pile_scale_max = 1.25;
constexpr int pile_max_candidates = 512;
// Such a part also scores lower on the coarse levels than it will at the end.
constexpr double pile_coarse_score_slack = 0.15;

// The views of "gpm_views": tilted this much (between them the parts up to the 30 deg that
// count), in four directions over the face's period: 90 deg apart for a rod, 18 deg for a
// five-hole hub; a plain ring in one.
constexpr double view_tilt_deg[] = {12, 24};
constexpr int view_directions = 4;

std::vector<scenes::TeachTilt> view_tilts(int symmetry) {
  std::vector<scenes::TeachTilt> out;
  const int directions = symmetry == 0 ? 1 : view_directions;
  const double period_deg = symmetry == 0 ? 360 : 360.0 / symmetry;
  for (const double tilt : view_tilt_deg) {
    for (int k = 0; k < directions; ++k) out.push_back({tilt, k * period_deg / directions});
  }
  return out;
}

const char* const part_names[] = {"wheel_hub", "brake_disc", "connecting_rod"};

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const auto n = v.size();
  return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

double rms(const std::vector<double>& squares) {
  if (squares.empty()) return NAN;
  double sum = 0;
  for (double s : squares) sum += s;
  return std::sqrt(sum / static_cast<double>(squares.size()));
}

json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// What any method reports: the model origin in the image and the model's angle there.
struct Detection {
  double x = 0, y = 0, angle_deg = 0, score = 0;
};

struct Tally {
  int scenes = 0;
  int counted = 0;
  int found = 0;
  int false_positives = 0;
  int neutral = 0;  // matches on parts that do not count
  std::vector<double> pos_sq, angle_sq, ms;

  void add(const Tally& o) {
    scenes += o.scenes;
    counted += o.counted;
    found += o.found;
    false_positives += o.false_positives;
    neutral += o.neutral;
    pos_sq.insert(pos_sq.end(), o.pos_sq.begin(), o.pos_sq.end());
    angle_sq.insert(angle_sq.end(), o.angle_sq.begin(), o.angle_sq.end());
    ms.insert(ms.end(), o.ms.begin(), o.ms.end());
  }
  double recall() const { return counted ? static_cast<double>(found) / counted : NAN; }
  double precision() const {
    const int claimed = found + false_positives;
    return claimed ? static_cast<double>(found) / claimed : NAN;
  }
};

bool counts(const scenes::PartTruth& t) {
  return t.visible_fraction >= min_visible && t.tilt_deg <= max_tilt_deg;
}

std::string describe(const scenes::PartTruth& t, double expected_angle) {
  char text[160];
  std::snprintf(text, sizeof text,
                "part %d at (%.1f, %.1f) %.1f deg, %.0f %% visible, tilt %.1f, scale %.3f",
                t.pile_id, t.centre_px.x(), t.centre_px.y(), expected_angle,
                100 * t.visible_fraction, t.tilt_deg, t.scale);
  return text;
}

std::string describe(const Detection& d) {
  char text[96];
  std::snprintf(text, sizeof text, "match (%.1f, %.1f) %.1f deg score %.2f", d.x, d.y, d.angle_deg,
                d.score);
  return text;
}

// What the matcher scores about a missed part's truth (appended to its line), to tell a
// search that passed it by from a pose the model does not fit.
using MissProbe = std::function<std::string(const scenes::PartTruth&, double expected_angle_deg)>;

// Scores one method's detections on one scene (issue 4): matches in score order; a match on
// a counting part not yet found is a hit, a second one on it a false positive, one on a part
// that does not count neither, one on nothing a false positive. "On a part" means within
// 3 px and 3° of its truth or, for a part that does not count, near its face centre or on
// its pixels (a tilted or hidden part's pattern lies off its face centre by more than the
// tolerance; the centre of a disc's face is its bore, which shows what lies below).
Tally score_scene(const scenes::Scene& scene, const scenes::TrainedPattern& pattern,
                  std::vector<Detection> detections, std::vector<std::string>* failures,
                  const MissProbe& probe = {}) {
  Tally t;
  t.scenes = 1;
  std::sort(detections.begin(), detections.end(),
            [](const Detection& a, const Detection& b) { return a.score > b.score; });
  const auto& parts = scene.parts;
  std::vector<double> expected(parts.size());
  std::vector<int> hits(parts.size(), 0);
  for (std::size_t i = 0; i < parts.size(); ++i) {
    expected[i] = parts[i].angle_deg - pattern.x_axis_angle_deg;
    if (counts(parts[i])) ++t.counted;
  }
  const std::string where = "seed " + std::to_string(scene.seed) + " " + scene.part + ": ";
  for (const auto& d : detections) {
    int best = -1;
    double best_distance = std::numeric_limits<double>::infinity();
    bool near_counting = false, near_neutral = false;
    for (std::size_t i = 0; i < parts.size(); ++i) {
      const double distance =
          std::hypot(d.x - parts[i].centre_px.x(), d.y - parts[i].centre_px.y());
      const double angle = scenes::angle_difference_deg(d.angle_deg, expected[i], pattern.symmetry);
      if (distance > hit_px || std::abs(angle) > hit_deg) continue;
      if (!counts(parts[i])) {
        near_neutral = true;
        continue;
      }
      near_counting = true;
      if (hits[i] == 0 && distance < best_distance) {
        best = static_cast<int>(i);
        best_distance = distance;
      }
    }
    if (best >= 0) {
      const auto& p = parts[static_cast<std::size_t>(best)];
      hits[static_cast<std::size_t>(best)] = 1;
      ++t.found;
      if (p.tilt_deg <= error_max_tilt_deg) {
        t.pos_sq.push_back(best_distance * best_distance);
        const double a = scenes::angle_difference_deg(
            d.angle_deg, expected[static_cast<std::size_t>(best)], pattern.symmetry);
        t.angle_sq.push_back(a * a);
      }
      continue;
    }
    if (near_counting) {
      ++t.false_positives;
      if (failures)
        failures->push_back(where + "false positive (second on one part): " + describe(d));
      continue;
    }
    if (near_neutral) {
      ++t.neutral;
      continue;
    }
    const int u = static_cast<int>(std::lround(d.x)), v = static_cast<int>(std::lround(d.y));
    const auto& ids = scene.view.ids;
    const std::uint16_t id =
        u >= 0 && v >= 0 && u < ids.cols && v < ids.rows ? ids.at<std::uint16_t>(v, u) : 0;
    const double near_px = std::min(pattern.roi.width, pattern.roi.height) / 4.0;
    if (std::any_of(parts.begin(), parts.end(), [&](const scenes::PartTruth& p) {
          return !counts(p) && (p.render_id == id || std::hypot(d.x - p.centre_px.x(),
                                                                d.y - p.centre_px.y()) <= near_px);
        })) {
      ++t.neutral;
      continue;
    }
    ++t.false_positives;
    if (failures) {
      // The nearest part, to tell a wrong pose from a match on nothing.
      std::size_t nearest = 0;
      double nearest_distance = std::numeric_limits<double>::infinity();
      for (std::size_t i = 0; i < parts.size(); ++i) {
        const double distance =
            std::hypot(d.x - parts[i].centre_px.x(), d.y - parts[i].centre_px.y());
        if (distance < nearest_distance) {
          nearest = i;
          nearest_distance = distance;
        }
      }
      std::string text = where + "false positive: " + describe(d);
      if (!parts.empty()) text += "; nearest " + describe(parts[nearest], expected[nearest]);
      failures->push_back(text);
    }
  }
  if (failures) {
    for (std::size_t i = 0; i < parts.size(); ++i) {
      if (!counts(parts[i]) || hits[i]) continue;
      std::string text = where + "missed " + describe(parts[i], expected[i]);
      const Detection* nearest = nullptr;
      double nearest_distance = std::numeric_limits<double>::infinity();
      for (const auto& d : detections) {
        const double distance =
            std::hypot(d.x - parts[i].centre_px.x(), d.y - parts[i].centre_px.y());
        if (distance < nearest_distance) {
          nearest = &d;
          nearest_distance = distance;
        }
      }
      if (nearest && nearest_distance < 30) text += "; nearest " + describe(*nearest);
      if (probe) text += probe(parts[i], expected[i]);
      failures->push_back(text);
    }
  }
  return t;
}

// --- gpm ---------------------------------------------------------------------------------

// The best match the search's own options allow within a few pixels, degrees and per cent
// of a part's truth, down to a score of 0.2, rigid and tilted: "; at its truth: rigid 0.62
// (1.4 px), tilted 0.71 (0.5 px)".
std::string probe_truth(vision::ShapeMatcher& matcher, const cv::Mat& image,
                        const vision::ShapeModel& model, const vision::SearchOptions& options,
                        const scenes::PartTruth& t, double expected_deg) {
  constexpr int half_px = 4;
  vision::SearchOptions o = options;
  o.view_groups.clear();  // the flat model alone
  o.min_score = 0.2;
  o.angle_start_deg = expected_deg - 2 * hit_deg;
  o.angle_extent_deg = 4 * hit_deg;
  o.scale_min = std::min(options.scale_min, t.scale * 0.97);
  o.scale_max = std::max(options.scale_max, t.scale * 1.03);
  const cv::Rect around(static_cast<int>(t.centre_px.x()) - half_px,
                        static_cast<int>(t.centre_px.y()) - half_px, 2 * half_px + 1,
                        2 * half_px + 1);
  o.roi = around & cv::Rect(0, 0, image.cols, image.rows);
  std::string text = "; at its truth:";
  for (const double tilt_deg : {0.0, 30.0}) {
    o.max_tilt_deg = tilt_deg;
    const auto found =
        o.roi.empty() ? std::vector<vision::Match>{} : matcher.find(image, {model}, o);
    char part[64];
    if (found.empty()) {
      std::snprintf(part, sizeof part, " %s none", tilt_deg > 0 ? "tilted" : "rigid");
    } else {
      std::snprintf(
          part, sizeof part, " %s %.2f (%.1f px)", tilt_deg > 0 ? "tilted" : "rigid",
          found.front().score,
          std::hypot(found.front().x_px - t.centre_px.x(), found.front().y_px - t.centre_px.y()));
    }
    text += part;
  }
  return text;
}

std::vector<Detection> to_detections(const std::vector<vision::Match>& matches) {
  std::vector<Detection> out;
  for (const auto& m : matches) out.push_back({m.x_px, m.y_px, m.angle_deg, m.score});
  return out;
}

// --- OpenCV GeneralizedHoughGuil -----------------------------------------------------------

// Canny thresholds of template and image alike (OpenCV's defaults are 50/100 on 3x3 Sobel):
// the parts' weakest taught edges (the brake disc's hat on its ring) are ~10 grey levels.
constexpr double guil_canny_low = 20;
constexpr double guil_canny_high = 50;

class GuilDetector {
 public:
  explicit GuilDetector(const scenes::TrainedPattern& p) : guil_(cv::createGeneralizedHoughGuil()) {
    const cv::Mat crop = p.image(p.roi);
    cv::Mat edges;
    cv::Canny(crop, edges, guil_canny_low, guil_canny_high);
    edges &= p.mask(p.roi);
    cv::Mat dx, dy;
    cv::Sobel(crop, dx, CV_32F, 1, 0);
    cv::Sobel(crop, dy, CV_32F, 0, 1);
    const cv::Point2f origin = p.origin_px - cv::Point2f(p.roi.tl());
    centre_ =
        cv::Point(static_cast<int>(std::lround(origin.x)), static_cast<int>(std::lround(origin.y)));
    remainder_ = origin - cv::Point2f(centre_);
    const int template_points = cv::countNonZero(edges);
    guil_->setCannyLowThresh(static_cast<int>(guil_canny_low));
    guil_->setCannyHighThresh(static_cast<int>(guil_canny_high));
    guil_->setMinAngle(0);
    guil_->setMaxAngle(360);
    guil_->setAngleStep(1);
    // Guil needs a scale range: two scales 1 % apart, the narrowest it takes.
    guil_->setMinScale(0.995);
    guil_->setMaxScale(1.005);
    guil_->setScaleStep(0.01);
    // Votes scale with the template's edge points; OpenCV's absolute defaults (15000 angle,
    // 1000 scale, 100 position votes) suit none of these templates.
    // On a planar rod turned by exactly 90° the true pose had ~15 angle, ~0.05 scale and
    // ~0.6 position votes per template point; at other angles ~0.01 position votes were seen.
    guil_->setAngleThresh(std::max(1, template_points * 5));
    guil_->setScaleThresh(std::max(1, template_points / 50));
    guil_->setPosThresh(std::max(1, template_points / 25));
    guil_->setMinDist(std::min(p.roi.width, p.roi.height) / 2.0);
    guil_->setTemplate(edges, dx, dy, centre_);
  }

  std::vector<Detection> detect(const cv::Mat& image) {
    std::vector<cv::Vec4f> positions;
    std::vector<cv::Vec3i> votes;
    guil_->detect(image, positions, votes);
    std::vector<Detection> out;
    for (std::size_t i = 0; i < positions.size(); ++i) {
      const auto& q = positions[i];
      // Guil's angle turns the template clockwise on screen, as the matcher's does (checked on
      // an image turned by cv::rotate).
      const double a = q[3] * M_PI / 180;
      const double x = q[0] + std::cos(a) * remainder_.x - std::sin(a) * remainder_.y;
      const double y = q[1] + std::sin(a) * remainder_.x + std::cos(a) * remainder_.y;
      out.push_back({x, y, q[3], votes.empty() ? 0.0 : static_cast<double>(votes[i][0])});
    }
    return out;
  }

 private:
  cv::Ptr<cv::GeneralizedHoughGuil> guil_;
  cv::Point centre_;
  cv::Point2f remainder_;
};

// --- rotated matchTemplate bank ------------------------------------------------------------

class TemplateBank {
 public:
  TemplateBank(const scenes::TrainedPattern& p, double threshold) : threshold_(threshold) {
    double radius = 0;
    for (int v = 0; v < p.mask.rows; ++v) {
      for (int u = 0; u < p.mask.cols; ++u) {
        if (p.mask.at<std::uint8_t>(v, u)) {
          radius =
              std::max(radius, std::hypot(u - double{p.origin_px.x}, v - double{p.origin_px.y}));
        }
      }
    }
    const int half = static_cast<int>(std::ceil(radius)) + 1;
    suppress_px_ = std::min(p.roi.width, p.roi.height) / 2;
    for (int a = 0; a < 360; ++a) {
      // Teach pixel s goes to centre + R(a) (s - origin): the face turned by +a, as the
      // matcher turns its model. The template is the turned face's bounding box (real floor
      // around it): a square for every angle would keep elongated parts off the border.
      const double r = a * M_PI / 180, c = std::cos(r), s = std::sin(r);
      const cv::Matx23d to_template(c, -s, half - (c * p.origin_px.x - s * p.origin_px.y), s, c,
                                    half - (s * p.origin_px.x + c * p.origin_px.y));
      const cv::Size square(2 * half + 1, 2 * half + 1);
      cv::Mat image, mask;
      cv::warpAffine(p.image, image, to_template, square, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      cv::warpAffine(p.mask, mask, to_template, square, cv::INTER_NEAREST);
      const cv::Rect box = cv::boundingRect(mask);
      templates_.push_back(image(box).clone());
      offsets_.emplace_back(half - box.x, half - box.y);
    }
  }

  std::vector<Detection> detect(const cv::Mat& image) {
    // Responses of every angle in one frame: indexed by the face centre's pixel.
    best_.create(image.size(), CV_32F);
    best_.setTo(-1);
    best_angle_.create(image.size(), CV_16U);
    best_angle_.setTo(0);
    for (int a = 0; a < 360; ++a) {
      const auto& t = templates_[static_cast<std::size_t>(a)];
      if (image.cols < t.cols || image.rows < t.rows) continue;
      cv::matchTemplate(image, t, response_, cv::TM_CCOEFF_NORMED);
      const cv::Rect at(offsets_[static_cast<std::size_t>(a)], response_.size());
      cv::Mat best = best_(at), angle = best_angle_(at);
      const cv::Mat better = response_ > best;
      response_.copyTo(best, better);
      angle.setTo(a, better);
    }
    std::vector<Detection> out;
    cv::Mat remaining = best_.clone();
    for (;;) {
      double peak;
      cv::Point at;
      cv::minMaxLoc(remaining, nullptr, &peak, nullptr, &at);
      if (peak < threshold_) break;
      const int a = best_angle_.at<std::uint16_t>(at);
      // Parabolas through the peak and its neighbours in x, y (best over angles) and angle.
      auto vertex = [](double l, double c, double r) {
        const double d = l - 2 * c + r;
        return d < 0 ? std::clamp(0.5 * (l - r) / d, -0.5, 0.5) : 0.0;
      };
      const float centre = best_.at<float>(at);
      double dx = 0, dy = 0, da = 0;
      if (at.x > 0 && at.x + 1 < best_.cols) {
        dx = vertex(best_.at<float>(at.y, at.x - 1), centre, best_.at<float>(at.y, at.x + 1));
      }
      if (at.y > 0 && at.y + 1 < best_.rows) {
        dy = vertex(best_.at<float>(at.y - 1, at.x), centre, best_.at<float>(at.y + 1, at.x));
      }
      const auto before = score_at(image, at, (a + 359) % 360);
      const auto after = score_at(image, at, (a + 1) % 360);
      if (before && after) da = vertex(*before, centre, *after);
      out.push_back({at.x + dx, at.y + dy, a + da, peak});
      cv::circle(remaining, at, suppress_px_, cv::Scalar(-1), cv::FILLED);
    }
    return out;
  }

 private:
  // The response of template `angle` with the face centre on `at`, when it fits the image.
  std::optional<float> score_at(const cv::Mat& image, cv::Point at, int angle) {
    const auto& t = templates_[static_cast<std::size_t>(angle)];
    const cv::Rect window(at - offsets_[static_cast<std::size_t>(angle)], t.size());
    if ((window & cv::Rect({}, image.size())) != window) return std::nullopt;
    cv::Mat r;
    cv::matchTemplate(image(window), t, r, cv::TM_CCOEFF_NORMED);
    return r.at<float>(0, 0);
  }

  double threshold_;
  int suppress_px_ = 0;
  std::vector<cv::Mat> templates_;
  std::vector<cv::Point> offsets_;  // of the face centre in each template
  cv::Mat response_, best_, best_angle_;
};

// --- output --------------------------------------------------------------------------------

void save_scene(const std::filesystem::path& dir, const scenes::Scene& scene,
                const scenes::TrainedPattern& pattern, const std::vector<vision::Match>& matches) {
  cv::Mat out;
  cv::cvtColor(scene.view.grey, out, cv::COLOR_GRAY2BGR);
  for (const auto& m : matches) {
    for (const auto& q : vision::model_points_at(pattern.model, m)) {
      const cv::Point p(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y)));
      if (p.inside(cv::Rect({}, out.size()))) out.at<cv::Vec3b>(p) = {0, 0, 255};
    }
  }
  for (const auto& t : scene.parts) {
    const cv::Point c(static_cast<int>(std::lround(t.centre_px.x())),
                      static_cast<int>(std::lround(t.centre_px.y())));
    const cv::Scalar colour = counts(t) ? cv::Scalar(0, 255, 0) : cv::Scalar(160, 160, 160);
    cv::drawMarker(out, c, colour, cv::MARKER_CROSS, 10, 1);
    const double a = t.angle_deg * M_PI / 180;
    cv::line(out, c,
             c + cv::Point(static_cast<int>(20 * std::cos(a)), static_cast<int>(20 * std::sin(a))),
             colour, 1);
    cv::putText(out, std::to_string(t.pile_id), c + cv::Point(4, -4), cv::FONT_HERSHEY_PLAIN, 0.8,
                colour);
  }
  const auto stem = dir / ("scene_" + std::to_string(scene.seed));
  if (!cv::imwrite(stem.string() + ".png", scene.view.grey) ||
      !cv::imwrite(stem.string() + "_matches.png", out)) {
    throw std::runtime_error("cannot write images to " + dir.string());
  }
}

json tally_json(const Tally& t) {
  return {{"recall", number_or_null(t.recall())},
          {"precision", number_or_null(t.precision())},
          {"pos_rms_px", number_or_null(rms(t.pos_sq))},
          {"angle_rms_deg", number_or_null(rms(t.angle_sq))},
          {"median_ms", number_or_null(median(t.ms))},
          {"scenes", t.scenes},
          {"counted", t.counted},
          {"found", t.found},
          {"false_positives", t.false_positives},
          {"neutral_matches", t.neutral}};
}

void print_row(const std::string& method, const std::string& part, const Tally& t) {
  std::printf("%-22s %-15s %6d %7d %5d %4d %6.3f %9.3f %7.2f %9.3f %10.1f\n", method.c_str(),
              part.c_str(), t.scenes, t.counted, t.found, t.false_positives, t.recall(),
              t.precision(), rms(t.pos_sq), rms(t.angle_sq), median(t.ms));
}

}  // namespace

int run_detector_bench(const DetectorBenchOptions& o) {
  const auto bench_start = Clock::now();
  cv::setNumThreads(o.threads);
  const auto cell = cell::load_cell_config(
      o.cell_path.empty() ? config::default_config_path("cell.yaml") : o.cell_path);
  std::vector<sim::PartModel> models;
  for (const char* name : part_names) {
    models.push_back(sim::make_part_model(
        sim::load_part(config::default_config_path(std::string("parts/") + name + ".yaml"))));
  }
  scenes::SceneGenerator generator(cell, std::move(models));
  const std::size_t part_count = generator.parts().size();
  if (!o.save_dir.empty()) std::filesystem::create_directories(o.save_dir);

  std::cerr << "bench detector: teaching " << part_count << " parts from rendered images...\n";
  std::vector<scenes::TrainedPattern> patterns;
  for (std::size_t i = 0; i < part_count; ++i) {
    patterns.push_back(generator.train_pattern(i));
    const auto& m = patterns.back().model;
    if (!o.save_dir.empty()) {
      cv::Mat teach;
      cv::cvtColor(patterns.back().image, teach, cv::COLOR_GRAY2BGR);
      teach.setTo(cv::Scalar(0, 160, 0), patterns.back().mask);
      cv::addWeighted(
          teach, 0.3,
          [&] {
            cv::Mat grey;
            cv::cvtColor(patterns.back().image, grey, cv::COLOR_GRAY2BGR);
            return grey;
          }(),
          0.7, 0, teach);
      const auto path = std::filesystem::path(o.save_dir) / ("teach_" + m.name + ".png");
      if (!cv::imwrite(path.string(), teach))
        throw std::runtime_error("cannot write " + path.string());
    }
    std::cerr << "  " << m.name << ": region " << patterns.back().roi.width << "x"
              << patterns.back().roi.height << ", " << m.levels.size() << " levels, "
              << (m.levels.empty() ? 0 : m.levels.front().points.size()) << " points\n";
  }
  // The fourth run ("gpm_views") adds multiple pattern registration (paper Fig. 7): each part
  // also taught tilted, as it lies askew on a pile.
  std::vector<std::vector<scenes::TrainedPattern>> views(part_count);
  std::vector<std::vector<vision::ShapeModel>> view_models(part_count);
  std::vector<std::vector<std::vector<int>>> view_groups(part_count);  // one group: all views
  for (std::size_t i = 0; i < part_count; ++i) {
    views[i].push_back(patterns[i]);
    // One contrast for all views of a part: the search's edges are those of the strictest.
    vision::ModelOptions view_options;
    view_options.contrast = patterns[i].model.contrast;
    view_options.min_contrast = patterns[i].model.min_contrast;
    for (const auto& tilt : view_tilts(patterns[i].symmetry)) {
      views[i].push_back(generator.train_pattern(i, view_options, tilt));
    }
    for (const auto& v : views[i]) view_models[i].push_back(v.model);
    view_groups[i] = {std::vector<int>(view_models[i].size())};
    std::iota(view_groups[i][0].begin(), view_groups[i][0].end(), 0);
  }
  std::cerr << "  views: " << views[0].size() << " (" << part_names[0] << "), " << views[1].size()
            << " (" << part_names[1] << "), " << views[2].size() << " (" << part_names[2]
            << ") models, tilted " << view_tilt_deg[0] << " and " << view_tilt_deg[1] << " deg\n";
  const int guil_scenes = o.guil_scenes < 0 ? o.scenes : std::min(o.guil_scenes, o.scenes);
  const int template_scenes =
      o.template_scenes < 0 ? o.scenes : std::min(o.template_scenes, o.scenes);
  std::vector<std::unique_ptr<GuilDetector>> guils(part_count);
  std::vector<std::unique_ptr<TemplateBank>> banks(part_count);

  vision::ShapeMatcher matcher, probe_matcher;
  vision::SearchOptions search;
  search.min_score = o.min_score;
  search.threads = o.threads;
  search.max_tilt_deg = o.max_tilt_deg;
  search.polarity = o.ignore_polarity ? vision::Polarity::ignore : vision::Polarity::use;
  vision::SearchOptions scaled = search;
  scaled.scale_min = 1 - scale_spread;
  scaled.scale_max = 1 + scale_spread;
  vision::SearchOptions pile = search;
  pile.scale_min = pile_scale_min;
  pile.scale_max = pile_scale_max;
  pile.polarity = vision::Polarity::ignore;
  pile.max_candidates = pile_max_candidates;
  pile.coarse_score_slack = pile_coarse_score_slack;
  std::vector<std::vector<vision::ShapeModel>> flat_model(part_count);
  for (std::size_t i = 0; i < part_count; ++i) flat_model[i] = {patterns[i].model};

  // [method][part]
  std::map<std::string, std::vector<Tally>> tallies;
  for (const char* m :
       {"gpm", "gpm_scaled", "gpm_pile", "gpm_views", "opencv_guil", "opencv_matchtemplate"}) {
    tallies[m].resize(part_count);
  }
  // gpm on the peers' scenes only, for a like-for-like comparison.
  std::vector<Tally> gpm_on_guil(part_count), gpm_on_template(part_count);
  std::vector<std::string> failures, pile_failures, views_failures;
  double scene_ms_total = 0;

  for (int i = 0; i < o.scenes; ++i) {
    const auto spec = generator.bin_scene_spec(o.seed + static_cast<std::uint64_t>(i));
    const auto t_scene = Clock::now();
    const auto scene = generator.bin_scene(spec);
    scene_ms_total += ms_since(t_scene);
    const auto& pattern = patterns[spec.part_index];
    const auto p = spec.part_index;
    int counting = 0;
    for (const auto& t : scene.parts) counting += counts(t) ? 1 : 0;
    std::fprintf(stderr,
                 "scene %d/%d seed %llu: %zu x %s (%d count), noise %.1f blur %.2f exposure %.2f\n",
                 i + 1, o.scenes, static_cast<unsigned long long>(spec.seed), scene.parts.size(),
                 scene.part.c_str(), counting, spec.conditions.noise_sigma,
                 spec.conditions.blur_sigma_px, spec.conditions.exposure);

    std::vector<vision::Match> matches;
    auto run_gpm = [&](const char* name, const vision::SearchOptions& options,
                       std::vector<std::string>* misses) {
      const auto start = Clock::now();
      const bool all_views = std::string(name) == "gpm_views";
      matches = matcher.find(scene.view.grey, all_views ? view_models[p] : flat_model[p], options);
      const double ms = ms_since(start);
      // A view's angle is of its own x axis in its teach image: as the flat model's.
      for (auto& m : matches) {
        m.angle_deg += views[p][static_cast<std::size_t>(m.model_id)].x_axis_angle_deg -
                       pattern.x_axis_angle_deg;
      }
      const MissProbe probe = [&](const scenes::PartTruth& t, double expected_deg) {
        return probe_truth(probe_matcher, scene.view.grey, pattern.model, options, t, expected_deg);
      };
      auto t = score_scene(scene, pattern, to_detections(matches), misses, probe);
      t.ms.push_back(ms);
      tallies[name][p].add(t);
      return t;
    };
    const auto gpm = run_gpm("gpm", search, &failures);
    const auto drawn = matches;  // by --save
    const auto gpm_scaled = run_gpm("gpm_scaled", scaled, nullptr);
    const auto gpm_pile = run_gpm("gpm_pile", pile, &pile_failures);
    vision::SearchOptions views_search = pile;
    views_search.view_groups = view_groups[p];
    const auto gpm_views = run_gpm("gpm_views", views_search, &views_failures);
    std::fprintf(stderr,
                 "  gpm: %d/%d found, %d false, %.1f ms (scale +-10 %%: %d found, %.1f ms; pile "
                 "search: %d found, %d false, %.1f ms; with views: %d found, %d false, %.1f ms)\n",
                 gpm.found, gpm.counted, gpm.false_positives, gpm.ms.front(), gpm_scaled.found,
                 gpm_scaled.ms.front(), gpm_pile.found, gpm_pile.false_positives,
                 gpm_pile.ms.front(), gpm_views.found, gpm_views.false_positives,
                 gpm_views.ms.front());
    if (!o.save_dir.empty()) save_scene(o.save_dir, scene, pattern, drawn);

    // A peer on this scene, and gpm's tally on the same scenes for a like-for-like figure.
    auto run_peer = [&](const char* name, auto& detector, std::vector<Tally>& gpm_on_same) {
      const auto start = Clock::now();
      const auto detections = detector.detect(scene.view.grey);
      const double ms = ms_since(start);
      auto t = score_scene(scene, pattern, detections, nullptr);
      t.ms.push_back(ms);
      tallies[name][p].add(t);
      gpm_on_same[p].add(gpm);
      std::fprintf(stderr, "  %s: %d/%d found, %d false, %.0f ms\n", name, t.found, t.counted,
                   t.false_positives, ms);
    };
    if (i < template_scenes) {
      if (!banks[p]) banks[p] = std::make_unique<TemplateBank>(pattern, o.template_threshold);
      run_peer("opencv_matchtemplate", *banks[p], gpm_on_template);
    }
    if (i < guil_scenes) {
      if (!guils[p]) guils[p] = std::make_unique<GuilDetector>(pattern);
      run_peer("opencv_guil", *guils[p], gpm_on_guil);
    }
  }

  std::cerr << "bench detector: planar set, " << o.planar_per_part << " faces per part...\n";
  std::vector<std::vector<double>> planar_pos(part_count), planar_angle(part_count);
  std::vector<int> planar_found(part_count, 0);
  for (std::size_t p = 0; p < part_count; ++p) {
    for (int k = 0; k < o.planar_per_part; ++k) {
      const auto planar = generator.planar_scene(p, o.seed * 1000 + static_cast<std::uint64_t>(k));
      const auto matches = matcher.find(planar.image, {patterns[p].model}, search);
      if (!o.save_dir.empty()) {
        const auto path = std::filesystem::path(o.save_dir) /
                          ("planar_" + planar.part + "_" + std::to_string(planar.seed) + ".png");
        if (!cv::imwrite(path.string(), planar.image)) {
          throw std::runtime_error("cannot write " + path.string());
        }
      }
      const double expected = planar.truth.angle_deg - patterns[p].x_axis_angle_deg;
      const vision::Match* best = nullptr;
      double best_distance = hit_px;
      for (const auto& m : matches) {
        const double distance =
            std::hypot(m.x_px - planar.truth.centre_px.x(), m.y_px - planar.truth.centre_px.y());
        const double angle =
            scenes::angle_difference_deg(m.angle_deg, expected, patterns[p].symmetry);
        if (distance <= best_distance && std::abs(angle) <= hit_deg) {
          best = &m;
          best_distance = distance;
        }
      }
      if (!best) {
        char text[200];
        std::snprintf(text, sizeof text,
                      "planar seed %llu %s: missed face at (%.2f, %.2f) %.2f deg (%zu matches)",
                      static_cast<unsigned long long>(planar.seed), planar.part.c_str(),
                      planar.truth.centre_px.x(), planar.truth.centre_px.y(), expected,
                      matches.size());
        failures.push_back(text);
        continue;
      }
      ++planar_found[p];
      planar_pos[p].push_back(best_distance * best_distance);
      const double a =
          scenes::angle_difference_deg(best->angle_deg, expected, patterns[p].symmetry);
      planar_angle[p].push_back(a * a);
    }
  }

  // --- report ---
  std::map<std::string, Tally> totals;
  for (const auto& [method, per_part] : tallies) {
    for (const auto& t : per_part) totals[method].add(t);
  }
  Tally gpm_guil_total, gpm_template_total;
  for (std::size_t p = 0; p < part_count; ++p) {
    gpm_guil_total.add(gpm_on_guil[p]);
    gpm_template_total.add(gpm_on_template[p]);
  }
  std::printf(
      "bins: %d scenes (seeds %llu-%llu), counted: >= %.0f %% visible, tilt <= %.0f deg; "
      "found: within %.0f px and %.0f deg; errors over tilt <= %.0f deg\n",
      o.scenes, static_cast<unsigned long long>(o.seed),
      static_cast<unsigned long long>(o.seed + static_cast<std::uint64_t>(o.scenes) - 1),
      100 * min_visible, max_tilt_deg, hit_px, hit_deg, error_max_tilt_deg);
  std::printf("%-22s %-15s %6s %7s %5s %4s %6s %9s %7s %9s %10s\n", "method", "part", "scenes",
              "counted", "found", "FP", "recall", "precision", "pos_px", "angle_deg", "median_ms");
  const char* order[] = {"gpm",       "gpm_scaled",           "gpm_pile",
                         "gpm_views", "opencv_matchtemplate", "opencv_guil"};
  for (const char* method : order) {
    for (std::size_t p = 0; p < part_count; ++p) {
      if (tallies[method][p].scenes) print_row(method, part_names[p], tallies[method][p]);
    }
    print_row(method, "all", totals[method]);
  }
  print_row("gpm (matchtemplate's)", "all", gpm_template_total);
  print_row("gpm (guil's scenes)", "all", gpm_guil_total);
  std::printf("planar: %d faces per part, noise %.1f, blur %.2f px\n", o.planar_per_part,
              cell.sim.image_noise_grey, cell.sim.blur_sigma_px);
  std::vector<double> all_pos, all_angle;
  int all_found = 0;
  for (std::size_t p = 0; p < part_count; ++p) {
    std::printf("  gpm %-15s found %d/%d  pos_rms %.3f px  angle_rms %.4f deg\n", part_names[p],
                planar_found[p], o.planar_per_part, rms(planar_pos[p]), rms(planar_angle[p]));
    all_pos.insert(all_pos.end(), planar_pos[p].begin(), planar_pos[p].end());
    all_angle.insert(all_angle.end(), planar_angle[p].begin(), planar_angle[p].end());
    all_found += planar_found[p];
  }
  std::printf("  gpm %-15s found %d/%zu  pos_rms %.3f px  angle_rms %.4f deg\n", "all", all_found,
              part_count * static_cast<std::size_t>(o.planar_per_part), rms(all_pos),
              rms(all_angle));
  if (!failures.empty()) {
    std::printf("gpm misses and false positives (%zu):\n", failures.size());
    for (const auto& f : failures) std::printf("  %s\n", f.c_str());
  }
  for (const auto& [method, list] :
       {std::pair{"gpm_pile", &pile_failures}, std::pair{"gpm_views", &views_failures}}) {
    if (list->empty()) continue;
    std::printf("%s misses and false positives (%zu):\n", method, list->size());
    for (const auto& f : *list) std::printf("  %s\n", f.c_str());
  }
  const double total_s = ms_since(bench_start) / 1000;
  std::printf("took %.0f s (scene piling, rendering and truth %.0f s)\n", total_s,
              scene_ms_total / 1000);

  if (!o.json_path.empty()) {
    json methods;
    for (const char* method : {"gpm", "opencv_guil", "opencv_matchtemplate"}) {
      json m = tally_json(totals[method]);
      json parts;
      for (std::size_t p = 0; p < part_count; ++p) {
        if (tallies[method][p].scenes) parts[part_names[p]] = tally_json(tallies[method][p]);
      }
      m["parts"] = parts;
      methods[method] = m;
    }
    methods["gpm"]["median_ms_scaled"] = number_or_null(median(totals["gpm_scaled"].ms));
    methods["gpm"]["recall_scaled"] = number_or_null(totals["gpm_scaled"].recall());
    methods["gpm"]["precision_scaled"] = number_or_null(totals["gpm_scaled"].precision());
    for (const char* run : {"gpm_pile", "gpm_views"}) {
      json run_json = tally_json(totals[run]);
      for (std::size_t p = 0; p < part_count; ++p) {
        run_json["parts"][part_names[p]] = tally_json(tallies[run][p]);
      }
      run_json["scale_min"] = pile_scale_min;
      run_json["scale_max"] = pile_scale_max;
      run_json["max_candidates"] = pile_max_candidates;
      run_json["coarse_score_slack"] = pile_coarse_score_slack;
      methods["gpm"][std::string(run) == "gpm_pile" ? "pile" : "views"] = run_json;
    }
    json view_counts;
    for (std::size_t p = 0; p < part_count; ++p) view_counts[part_names[p]] = views[p].size();
    methods["gpm"]["views"]["models"] = view_counts;
    methods["gpm"]["views"]["tilts_deg"] = view_tilt_deg;
    json planar_parts;
    for (std::size_t p = 0; p < part_count; ++p) {
      planar_parts[part_names[p]] = {{"found", planar_found[p]},
                                     {"pos_rms_px", number_or_null(rms(planar_pos[p]))},
                                     {"angle_rms_deg", number_or_null(rms(planar_angle[p]))}};
    }
    const json out = {{"methods", methods},
                      {"planar",
                       {{"gpm",
                         {{"pos_rms_px", number_or_null(rms(all_pos))},
                          {"angle_rms_deg", number_or_null(rms(all_angle))},
                          {"found", all_found},
                          {"faces", part_count * static_cast<std::size_t>(o.planar_per_part)},
                          {"parts", planar_parts}}}}},
                      {"scenes", o.scenes},
                      {"seed", o.seed},
                      {"threads", o.threads},
                      {"min_score", o.min_score},
                      {"max_tilt_deg", o.max_tilt_deg},
                      {"polarity", o.ignore_polarity ? "ignore" : "use"},
                      {"seconds", total_s}};
    std::ofstream file(o.json_path);
    file << out.dump(2) << "\n";
    if (!file) throw std::runtime_error("cannot write " + o.json_path);
  }
  return 0;
}

}  // namespace binpick::cli
