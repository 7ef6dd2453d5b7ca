// Geometric pattern matching (paper §3-4.1; the shape-based matching of Steger, "Similarity
// measures for occlusion, clutter, and illumination invariant object recognition", 2001):
// a model is a set of edge points with gradient directions on several pyramid levels; the
// score of a pose is the mean agreement of the model's directions with the image's, which
// is invariant to contrast and illumination and falls gracefully with occlusion.
//
// Image coordinates: pixel centres at integers, x right, y down. A match at (x, y, angle,
// scale) maps a model point p (relative to the model's origin) to
//   (x, y) + scale * R(angle) * p,   R(a) = [cos a, -sin a; sin a, cos a],
// so a positive angle turns the model from +x towards +y (clockwise on screen).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace binpick::vision {

namespace detail {
struct MatcherBuffers;
}

// Version of the model file format written by save_shape_model.
inline constexpr int shape_model_file_version = 1;

// Raised for bad arguments; the message names the argument and the problem.
class VisionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

enum class Polarity {
  use,     // dark-to-bright must stay dark-to-bright
  ignore,  // contrast inversion (locally or globally) still matches
};
// A point's agreement is the cosine between the model's and the image's gradient direction
// (0 where the image has no edge); ignoring polarity it is |cosine| rescaled so that random
// directions (clutter) average 0 as they do with polarity used: (|cos| - 2/pi) / (1 - 2/pi).
// The score of a pose is the mean agreement over all model points.

// One pyramid level of a model: points relative to the origin, in that level's pixels
// (level l is 2^l times coarser than the image), with unit gradient directions.
struct ModelLevel {
  std::vector<cv::Point2f> points;
  std::vector<cv::Point2f> directions;
  float radius_px = 0;  // max |point|
};

struct ShapeModel {
  std::string name;
  cv::Size template_size;          // of the region the model was trained on
  cv::Point2f origin;              // reference point, in template pixels (default: region centre)
  float contrast = 0;              // gradient magnitude threshold used at training [grey/px]
  float min_contrast = 0;          // search-time default: weaker image gradients are ignored
  double angle_step_deg = 0;       // finest-level angle step of the search
  std::vector<ModelLevel> levels;  // finest first
};

// Training parameters; 0 means automatic.
struct ModelOptions {
  std::string name;
  int pyramid_levels = 0;      // automatic: coarsest level keeps >= 16 points and radius >= 5 px
  double contrast = 0;         // automatic: from the region's gradient histogram
  double min_contrast = 0;     // automatic: contrast / 3, at least 5 grey/px
  double angle_step_deg = 0;   // automatic: atan(1 / radius) on the finest level
  int max_points = 0;          // per level; automatic: 1200 on the finest level
  cv::Point2f origin{-1, -1};  // negative: the region's centre
};

// Trains a model on `image` (CV_8UC1) inside `roi`; pixels where `mask` (CV_8UC1, size of
// `image`, optional) is 0 are left out. Throws VisionError for an empty image, a ROI outside
// the image or too small, a mask of another size or type, or a region with too few edges.
ShapeModel create_shape_model(const cv::Mat& image, const cv::Rect& roi, const cv::Mat& mask = {},
                              const ModelOptions& options = {});

// Versioned model files (OpenCV FileStorage: .yml, .yml.gz, .json). load_shape_model throws
// VisionError naming the file and the problem (missing, unreadable, wrong version, bad data).
void save_shape_model(const ShapeModel& model, const std::string& path);
ShapeModel load_shape_model(const std::string& path);

struct SearchOptions {
  double angle_start_deg = -180;
  double angle_extent_deg = 360;  // full circle by default
  double scale_min = 1;
  double scale_max = 1;
  double min_score = 0.7;  // a match must reach this mean direction agreement (0..1]
  // A match is dropped when more than this fraction of its edge points lie on edges a better
  // match already explains (a second match on one part); overlapping parts share few edges.
  double max_overlap = 0.5;
  int num_matches = 0;  // 0: all above min_score
  Polarity polarity = Polarity::use;
  // 0..1: how early a pose is dropped once it cannot reach min_score (1: fastest, may miss).
  double greediness = 0.9;
  // Coarsest-level candidates followed down the pyramid, best first. On a pile of like parts
  // (polarity ignored above all) clutter fills a small budget before every part's true pose
  // is in it; each one more costs a tracking.
  int max_candidates = 256;
  // How far below min_score a candidate may score on level 3 and coarser before it is dropped
  // (finer levels: 0.05). A part tilted or partly hidden on a pile scores lower there (its
  // features blur into its neighbours') and recovers on the finer levels; 0.15 found 4 more
  // of 75 such parts in `binpick bench detector`'s pile search, at ~1.4x its time.
  double coarse_score_slack = 0.05;
  // > 0: the model may be seen as a plane tilted up to this much from the view it was
  // trained in (a part lying askew): the two finest levels then fit an affine map.
  double max_tilt_deg = 0;
  // Models that are views of one part (taught flat and tilted: multiple pattern registration,
  // paper Fig. 7), as groups of indices into the models searched. On the coarse levels the
  // views of a group differ by a fraction of a pixel: only its first model is searched there,
  // and each of its candidates is tracked with every view from level 2 down (hierarchical
  // views, Ulrich, Wiedemann & Steger 2012), the best view going on. A model in no group is
  // searched on its own.
  std::vector<std::vector<int>> view_groups;
  cv::Rect roi;             // the origin of a match lies inside; empty: the whole image
  double min_contrast = 0;  // 0: the model's
  int threads = 1;
};

struct Match {
  double x_px = 0, y_px = 0;  // the model origin in the image
  double angle_deg = 0;       // of the model's x axis, in [angle_start, angle_start + extent)
  double scale = 1;           // of the plane (not foreshortened by a tilt)
  double tilt_deg = 0;        // of the plane, when searched with max_tilt_deg > 0
  // Model offsets to image offsets: scale * R(angle), or the fitted affine map when tilted.
  cv::Matx22d transform = cv::Matx22d::zeros();
  double score = 0;  // mean agreement over all model points (see Polarity), at most 1
  int model_id = 0;  // index into the models searched
  // Standard errors of the least-squares refinement on the finest level.
  double sigma_x_px = 0, sigma_y_px = 0, sigma_angle_deg = 0, sigma_scale = 0;
  cv::Matx44d covariance = cv::Matx44d::zeros();  // of (x, y, angle [rad], scale)
};

// Finds every model in `image` (CV_8UC1); the best match per location wins across models
// ("multiple pattern registration", paper Fig. 7). Sorted by score, best first. Holds its
// buffers between calls, so one matcher per thread of callers.
class ShapeMatcher {
 public:
  ShapeMatcher();
  ~ShapeMatcher();
  ShapeMatcher(ShapeMatcher&&) noexcept;
  ShapeMatcher& operator=(ShapeMatcher&&) noexcept;

  std::vector<Match> find(const cv::Mat& image, const std::vector<ShapeModel>& models,
                          const SearchOptions& options = {});

 private:
  std::unique_ptr<detail::MatcherBuffers> buffers_;
};

// One-shot convenience over ShapeMatcher.
std::vector<Match> find_shape_models(const cv::Mat& image, const std::vector<ShapeModel>& models,
                                     const SearchOptions& options = {});

// The model's finest-level points placed at `match` (image pixels), for drawing and checks.
std::vector<cv::Point2f> model_points_at(const ShapeModel& model, const Match& match);

}  // namespace binpick::vision
