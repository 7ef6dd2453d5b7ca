#include "binpick/pose/edge_stance.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "binpick/vision/shape_model.hpp"
#include "binpick/vision/triangulation.hpp"
#include "stereo_features.hpp"

namespace binpick::pose {
namespace {

constexpr double kNone = std::numeric_limits<double>::quiet_NaN();

// The stance centred: its footprint's bounding box about the stance frame's origin.
Eigen::Isometry3d centred(const sim::Mesh& mesh, const Eigen::Isometry3d& stance) {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (const auto& p : mesh.vertices) {
    const Eigen::Vector3d q = stance * p;
    lo = lo.cwiseMin(q.head<2>());
    hi = hi.cwiseMax(q.head<2>());
  }
  const Eigen::Vector2d mid = (lo + hi) / 2;
  return Eigen::Translation3d(-mid.x(), -mid.y(), 0) * stance;
}

// The top of the mesh placed by `part_in_stance`, seen from above, and its outline.
EdgeStance::Stance top_of(const sim::Mesh& mesh, const Eigen::Isometry3d& part_in_stance,
                          double cell) {
  std::vector<Eigen::Vector3d> v(mesh.vertices.size());
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (std::size_t i = 0; i < v.size(); ++i) {
    v[i] = part_in_stance * mesh.vertices[i];
    lo = lo.cwiseMin(v[i].head<2>());
    hi = hi.cwiseMax(v[i].head<2>());
  }
  const Eigen::Vector2d origin = lo - Eigen::Vector2d::Constant(cell);
  const int cols = static_cast<int>(std::ceil((hi.x() - origin.x()) / cell)) + 2;
  const int rows = static_cast<int>(std::ceil((hi.y() - origin.y()) / cell)) + 2;
  std::vector<double> top(static_cast<std::size_t>(cols) * rows, kNone);
  const auto at = [&](int i, int j) -> double& {
    return top[static_cast<std::size_t>(j) * cols + i];
  };
  const auto centre = [&](int i, int j) -> Eigen::Vector2d {
    return origin + cell * Eigen::Vector2d(i + 0.5, j + 0.5);
  };
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d& a = v[static_cast<std::size_t>(t[0])];
    const Eigen::Vector3d& b = v[static_cast<std::size_t>(t[1])];
    const Eigen::Vector3d& c = v[static_cast<std::size_t>(t[2])];
    const Eigen::Vector2d e1 = (b - a).head<2>(), e2 = (c - a).head<2>();
    const double area = e1.x() * e2.y() - e1.y() * e2.x();
    if (std::abs(area) < 1e-12) continue;  // seen edge-on from above
    const Eigen::Vector2d tlo = a.head<2>().cwiseMin(b.head<2>()).cwiseMin(c.head<2>());
    const Eigen::Vector2d thi = a.head<2>().cwiseMax(b.head<2>()).cwiseMax(c.head<2>());
    const int i0 = std::max(0, static_cast<int>(std::floor((tlo.x() - origin.x()) / cell)));
    const int i1 = std::min(cols - 1, static_cast<int>(std::ceil((thi.x() - origin.x()) / cell)));
    const int j0 = std::max(0, static_cast<int>(std::floor((tlo.y() - origin.y()) / cell)));
    const int j1 = std::min(rows - 1, static_cast<int>(std::ceil((thi.y() - origin.y()) / cell)));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d d = centre(i, j) - a.head<2>();
        const double l1 = (d.x() * e2.y() - d.y() * e2.x()) / area;
        const double l2 = (e1.x() * d.y() - e1.y() * d.x()) / area;
        if (l1 < -1e-9 || l2 < -1e-9 || l1 + l2 > 1 + 1e-9) continue;
        const double z = a.z() + l1 * (b.z() - a.z()) + l2 * (c.z() - a.z());
        double& h = at(i, j);
        if (std::isnan(h) || z > h) h = z;
      }
    }
  }
  EdgeStance::Stance s;
  s.part_in_stance = part_in_stance;
  // Edges seen from above: the outline, where the top ends, and inside it, where the top
  // falls steeper than 60 degrees (the rims of a rod's eyes and bosses, whose shading changes
  // there): at the upper cell's side, facing down the slope.
  const double steep = std::tan(60 * std::numbers::pi / 180) * cell;
  const std::array<std::array<int, 2>, 4> sides = {{{1, 0}, {-1, 0}, {0, 1}, {0, -1}}};
  for (int j = 1; j + 1 < rows; ++j) {
    for (int i = 1; i + 1 < cols; ++i) {
      const double h = at(i, j);
      if (std::isnan(h)) continue;
      s.top.emplace_back(centre(i, j).x(), centre(i, j).y(), h);
      s.mean_height += h;
      // Lit from above: the top's brightness falls with its slope (its normal's z).
      const auto slope = [&](int di, int dj) {
        const double a = at(i + di, j + dj), b = at(i - di, j - dj);
        if (std::isnan(a) || std::isnan(b)) return 0.0;
        return (a - b) / (2 * cell);
      };
      s.shade.push_back(1 / std::hypot(1.0, slope(1, 0), slope(0, 1)));
      Eigen::Vector2d out = Eigen::Vector2d::Zero();
      for (const auto& [di, dj] : sides) {
        const double n = at(i + di, j + dj);
        if (std::isnan(n) || h - n > steep) out += Eigen::Vector2d(di, dj);
      }
      if (out.squaredNorm() == 0) continue;
      out.normalize();
      const Eigen::Vector2d p = centre(i, j) + 0.5 * cell * out;
      s.outline.push_back({{p.x(), p.y(), h}, {out.x(), out.y(), 0}});
    }
  }
  if (!s.top.empty()) s.mean_height /= static_cast<double>(s.top.size());
  // Each way the outline faces weighs alike: a rod's two long sides would otherwise outweigh
  // its ends ten to one, and leave it free to slide along its length.
  constexpr int kBins = 8;
  std::array<int, kBins> count{};
  const auto bin = [](const Eigen::Vector3d& n) {
    const double a = std::atan2(n.y(), n.x()) + std::numbers::pi;
    return std::min(kBins - 1, static_cast<int>(a / (2 * std::numbers::pi) * kBins));
  };
  for (const auto& e : s.outline) ++count[static_cast<std::size_t>(bin(e.normal))];
  int used = 0;
  for (const int c : count) used += c > 0 ? 1 : 0;
  for (auto& e : s.outline) {
    e.weight = 1.0 / (used * count[static_cast<std::size_t>(bin(e.normal))]);
  }
  return s;
}

// A hypothesis: the stance's centre at (x, y) along the floor, `height` above it, turned by
// `turn` about the floor's normal.
struct Hypothesis {
  std::size_t stance = 0;
  std::array<double, 4> p{};  // x, y, height, turn
};

Eigen::Isometry3d stance_in_floor(const Hypothesis& h) {
  return Eigen::Translation3d(h.p[0], h.p[1], h.p[2]) *
         Eigen::AngleAxisd(h.p[3], Eigen::Vector3d::UnitZ());
}

float sample(const cv::Mat& m, double x, double y) {
  const int i = static_cast<int>(std::floor(x)), j = static_cast<int>(std::floor(y));
  if (i < 0 || j < 0 || i + 1 >= m.cols || j + 1 >= m.rows) return 0;
  const auto a = static_cast<float>(x - i), b = static_cast<float>(y - j);
  const float* r0 = m.ptr<float>(j);
  const float* r1 = m.ptr<float>(j + 1);
  return (1 - b) * ((1 - a) * r0[i] + a * r0[i + 1]) + b * ((1 - a) * r1[i] + a * r1[i + 1]);
}

// The refinement's blurs [px], widest first: each widens the edges' reach for the next.
constexpr std::array<double, 3> kBlurs = {4, 2, 0};

// One image: its camera, its pose in the floor frame, its gradients at each blur.
struct Image {
  const geometry::CameraModel* camera = nullptr;
  Eigen::Isometry3d floor_to_camera = Eigen::Isometry3d::Identity();
  std::array<cv::Mat, kBlurs.size()> gx, gy;  // CV_32F, grey/px
};

Image image_of(const cv::Mat& grey, const geometry::CameraModel& camera,
               const Eigen::Isometry3d& camera_in_floor) {
  Image im{&camera, camera_in_floor.inverse(), {}, {}};
  for (std::size_t k = 0; k < kBlurs.size(); ++k) {
    cv::Mat blurred;
    if (kBlurs[k] > 0) {
      cv::GaussianBlur(grey, blurred, {0, 0}, kBlurs[k]);
    } else {
      blurred = grey;
    }
    cv::Sobel(blurred, im.gx[k], CV_32F, 1, 0, 3, 1.0 / 8);
    cv::Sobel(blurred, im.gy[k], CV_32F, 0, 1, 3, 1.0 / 8);
  }
  return im;
}

// Agreement of the outline's normals, projected, with the image's gradients at blur `level`
// (weighted mean, 0..1).
double score(const Image& im, const EdgeStance::Stance& s, const Hypothesis& h, double min_contrast,
             std::size_t level = kBlurs.size() - 1) {
  const Eigen::Isometry3d to_camera = im.floor_to_camera * stance_in_floor(h);
  double sum = 0;
  for (const auto& e : s.outline) {
    const Eigen::Vector3d p = to_camera * e.point;
    const Eigen::Vector3d q = p + 1e-3 * (to_camera.linear() * e.normal);
    if (p.z() <= 0 || q.z() <= 0) continue;
    const Eigen::Vector2d a = geometry::project(*im.camera, p);
    const Eigen::Vector2d n = (geometry::project(*im.camera, q) - a).normalized();
    const double gx = sample(im.gx[level], a.x(), a.y()), gy = sample(im.gy[level], a.x(), a.y());
    const double g = std::hypot(gx, gy);
    if (g < min_contrast) continue;
    sum += e.weight * std::abs(gx * n.x() + gy * n.y()) / g;
  }
  return sum;
}

// Where the ray through `pixel` meets the plane `height` above the floor (floor frame).
Eigen::Vector3d on_plane(const Image& im, const Eigen::Vector2d& pixel, double height) {
  const Eigen::Vector2d n = vision::undistort_normalized(*im.camera, pixel);
  const Eigen::Isometry3d camera_in_floor = im.floor_to_camera.inverse();
  const Eigen::Vector3d o = camera_in_floor.translation();
  const Eigen::Vector3d d = camera_in_floor.linear() * Eigen::Vector3d(n.x(), n.y(), 1);
  return o + d * ((height - o.z()) / d.z());
}

// The shape matcher's model of the stance's top, lit from above, drawn as a camera like
// `im`'s (its focal lengths, no distortion, on a canvas twice its image) sees it straight
// below its optical axis, turned 0: the whole top in the model wherever the part is in the
// image, which a match then turns and scales. `along` is the image direction of the stance's
// x axis there.
std::optional<vision::ShapeModel> drawn_model(const Image& im, const EdgeStance::Stance& s,
                                              double cell, double& along) {
  geometry::CameraModel canvas = *im.camera;
  canvas.width *= 2;
  canvas.height *= 2;
  canvas.cx = (canvas.width - 1) / 2.0;
  canvas.cy = (canvas.height - 1) / 2.0;
  canvas.distortion = {};
  const Eigen::Isometry3d camera_in_floor = im.floor_to_camera.inverse();
  const Eigen::Vector3d o = camera_in_floor.translation(), d = camera_in_floor.linear().col(2);
  if (d.z() > -1e-3) return std::nullopt;  // not looking down at the floor
  const Eigen::Vector3d below = o + d * ((s.mean_height - o.z()) / d.z());
  const Eigen::Isometry3d to_camera =
      im.floor_to_camera * stance_in_floor({0, {below.x(), below.y(), 0, 0}});
  cv::Mat drawn = cv::Mat::zeros(canvas.height, canvas.width, CV_8UC1);
  const double half = cell / 2;
  const std::array<Eigen::Vector3d, 4> corners_at = {
      {{-half, -half, 0}, {half, -half, 0}, {half, half, 0}, {-half, half, 0}}};
  for (std::size_t i = 0; i < s.top.size(); ++i) {
    std::array<cv::Point, 4> corners;
    for (std::size_t k = 0; k < 4; ++k) {
      const Eigen::Vector3d p = to_camera * (s.top[i] + corners_at[k]);
      if (p.z() <= 0) return std::nullopt;
      const Eigen::Vector2d q = geometry::project(canvas, p);
      corners[k] = {static_cast<int>(std::lround(q.x())), static_cast<int>(std::lround(q.y()))};
    }
    cv::fillConvexPoly(drawn, corners.data(), 4, cv::Scalar(40 + 200 * s.shade[i]));
  }
  cv::GaussianBlur(drawn, drawn, {5, 5}, 1.0);
  const Eigen::Vector2d origin =
      geometry::project(canvas, to_camera * Eigen::Vector3d(0, 0, s.mean_height));
  const Eigen::Vector2d ahead =
      geometry::project(canvas, to_camera * Eigen::Vector3d(0.02, 0, s.mean_height));
  along = std::atan2(ahead.y() - origin.y(), ahead.x() - origin.x());
  cv::Rect roi = cv::boundingRect(drawn);
  roi -= cv::Point(4, 4);
  roi += cv::Size(8, 8);
  roi &= cv::Rect(0, 0, canvas.width, canvas.height);
  vision::ModelOptions options;
  options.name = "edge stance";
  options.origin =
      cv::Point2f(static_cast<float>(origin.x() - roi.x), static_cast<float>(origin.y() - roi.y));
  try {
    return vision::create_shape_model(drawn, roi, {}, options);
  } catch (const vision::VisionError&) {
    return std::nullopt;
  }
}

// The slide along the stance's length (within `range`, in 1.5 mm steps) that the widest
// blur's edges agree with best: a long part's outline fixes its sides sharply but its place
// along its length only by its ends and the rims inside, several of which look alike.
void slide_along(const std::array<Image, 2>& images, const EdgeStance::Stance& s, Hypothesis& h,
                 double min_contrast, double range) {
  const double contrast = min_contrast / (1 + kBlurs[0] / 2);
  const Eigen::Vector2d along(std::cos(h.p[3]), std::sin(h.p[3]));
  const Hypothesis start = h;
  double best = -1;
  for (double d = -range; d <= range + 1e-9; d += 1.5e-3) {
    Hypothesis g = start;
    g.p[0] += d * along.x();
    g.p[1] += d * along.y();
    const double v = score(images[0], s, g, contrast, 0) + score(images[1], s, g, contrast, 0);
    if (v > best) {
      best = v;
      h = g;
    }
  }
}

// Pattern search on the sum of both images' scores, from blur `first` to none; the height
// kept when `hold_height`.
double refine(const std::array<Image, 2>& images, const EdgeStance::Stance& s, Hypothesis& h,
              double min_contrast, std::size_t first = 0, bool hold_height = false) {
  double best = 0;
  for (std::size_t level = first; level < kBlurs.size(); ++level) {
    // A blurred edge is weaker: its contrast threshold with it.
    const double contrast = min_contrast / (1 + kBlurs[level] / 2);
    const auto total = [&](const Hypothesis& g) {
      return score(images[0], s, g, contrast, level) + score(images[1], s, g, contrast, level);
    };
    // Steps from a quarter of the blur's reach (0.5 mm per pixel at a rod's fine view) down.
    const double reach = 0.5e-3 * (1 + kBlurs[level]);
    std::array<double, 4> step = {reach, reach, 2 * reach, 0.5 * std::numbers::pi / 180};
    const std::array<double, 4> least = {reach / 8, reach / 8, reach / 4,
                                         0.02 * std::numbers::pi / 180 * (1 + kBlurs[level])};
    best = total(h);
    for (int evaluations = 0; evaluations < 300;) {
      bool moved = false;
      for (std::size_t p = 0; p < 4; ++p) {
        if (hold_height && p == 2) continue;
        for (const double sign : {1.0, -1.0}) {
          Hypothesis g = h;
          g.p[p] += sign * step[p];
          const double v = total(g);
          ++evaluations;
          if (v > best + 1e-9) {
            best = v;
            h = g;
            moved = true;
          }
        }
      }
      if (moved) continue;
      bool done = true;
      for (std::size_t p = 0; p < 4; ++p) {
        step[p] /= 2;
        done = done && step[p] < least[p];
      }
      if (done) break;
    }
  }
  return best;
}

}  // namespace

EdgeStance::EdgeStance(const sim::PartModel& part, double cell) : cell_(cell) {
  if (part.mesh.triangles.empty()) throw std::invalid_argument("EdgeStance: the part has no mesh");
  if (!(cell >= 0.5e-3 && cell <= 5e-3)) {
    throw std::invalid_argument("EdgeStance: cell " + std::to_string(cell) +
                                " m is outside 0.0005..0.005");
  }
  std::vector<Eigen::Isometry3d> stances = {sim::on_edge(part.mesh)};
  if (!sim::turned_over_symmetry(part.part)) {
    const Eigen::Isometry3d turn = sim::turned_over_about_x();
    sim::Mesh turned = part.mesh;
    for (auto& v : turned.vertices) v = turn * v;
    stances.push_back(sim::on_edge(turned) * turn);
  }
  for (const auto& s : stances) stances_.push_back(top_of(part.mesh, centred(part.mesh, s), cell));
}

EdgeStanceFit fit_edge_stance(const StereoView& view, const geometry::StereoRig& rig,
                              const EdgeStance& stance, const Eigen::Isometry3d& floor_in_base,
                              const Eigen::Vector3d& hint_in_base, const EdgeStanceFitOptions& o) {
  EdgeStanceFit out;
  for (const auto& [image, camera, name] :
       {std::tuple{&view.left, &rig.left, "left"}, std::tuple{&view.right, &rig.right, "right"}}) {
    if (auto p = detail::image_problem(*image, *camera, name)) {
      out.reason = *p;
      return out;
    }
  }
  const Eigen::Isometry3d base_to_floor = floor_in_base.inverse();
  const Eigen::Isometry3d left_in_floor = base_to_floor * view.flange_in_base * rig.left_in_flange;
  const std::array<Image, 2> images = {
      image_of(view.left, rig.left, left_in_floor),
      image_of(view.right, rig.right, left_in_floor * rig.right_in_left)};
  const Eigen::Vector3d hint = base_to_floor * hint_in_base;

  Hypothesis best;
  double best_total = -1;
  int found = 0;
  vision::ShapeMatcher matcher;
  for (std::size_t si = 0; si < stance.stances().size(); ++si) {
    const auto& s = stance.stances()[si];
    double along_angle = 0;
    const auto model = drawn_model(images[0], s, stance.cell(), along_angle);
    if (!model) continue;
    const Eigen::Vector3d hint_in_left =
        images[0].floor_to_camera * Eigen::Vector3d(hint.x(), hint.y(), s.mean_height);
    if (hint_in_left.z() <= 0) continue;
    const Eigen::Vector2d at = geometry::project(rig.left, hint_in_left);
    const double radius_px = o.search_radius * rig.left.fx / hint_in_left.z();
    vision::SearchOptions search;
    search.scale_min = 0.92;
    search.scale_max = 1.08;
    search.min_score = 0.4;
    search.polarity = vision::Polarity::ignore;
    search.num_matches = o.coarse_matches;
    search.roi =
        cv::Rect(static_cast<int>(at.x() - radius_px), static_cast<int>(at.y() - radius_px),
                 static_cast<int>(2 * radius_px), static_cast<int>(2 * radius_px)) &
        cv::Rect(0, 0, view.left.cols, view.left.rows);
    if (search.roi.empty()) continue;
    for (const auto& m : matcher.find(view.left, {*model}, search)) {
      ++found;
      const double a = along_angle + m.angle_deg * std::numbers::pi / 180;
      const Eigen::Vector2d px(m.x_px, m.y_px);
      Eigen::Vector3d c, d;
      try {
        c = on_plane(images[0], px, s.mean_height);
        d = on_plane(images[0], px + 20 * Eigen::Vector2d(std::cos(a), std::sin(a)), s.mean_height);
      } catch (const vision::VisionError&) {
        continue;
      }
      const double turn = std::atan2(d.y() - c.y(), d.x() - c.x());
      for (const double flip : {0.0, std::numbers::pi}) {
        Hypothesis h{si, {c.x(), c.y(), 0, turn + flip}};
        slide_along(images, s, h, o.min_contrast, o.slide_range);
        const double total = refine(images, s, h, o.min_contrast);
        if (total > best_total) {
          best_total = total;
          best = h;
        }
      }
    }
  }
  std::ostringstream why;
  if (found == 0) {
    why << "no part standing on its edge near the hint: its top's outline not found in the left "
           "image within "
        << std::lround(o.search_radius * 1e3) << " mm";
    out.reason = why.str();
    return out;
  }
  const auto& s = stance.stances()[best.stance];
  out.height_offset = best.p[2];
  // The images place the top's edges a few millimetres high (the face the camera sees aside
  // widens the outline as height would): what stands within reach of the floor stands on it,
  // and is refined there.
  if (std::abs(out.height_offset) <= o.max_height_offset) {
    best.p[2] = 0;
    refine(images, s, best, o.min_contrast, 1, true);
  }
  out.score = score(images[0], s, best, o.min_contrast);
  out.right_score = score(images[1], s, best, o.min_contrast);
  out.part_in_base = floor_in_base * stance_in_floor(best) * s.part_in_stance;
  why.setf(std::ios::fixed);
  why.precision(2);
  const auto fails = [&](const char* what) {
    why << "no part standing on its edge fits the images: " << what << " (scores " << out.score
        << " left, " << out.right_score << " right; " << out.height_offset * 1e3
        << " mm above the floor)";
    out.reason = why.str();
    return out;
  };
  if (o.floor_half_size.x() > 0) {
    const Eigen::Isometry3d top_in_floor = stance_in_floor(best);
    for (const auto& t : s.top) {
      const Eigen::Vector3d p = top_in_floor * t;
      if (std::abs(p.x()) > o.floor_half_size.x() || std::abs(p.y()) > o.floor_half_size.y()) {
        return fails("it reaches beyond the floor, into a wall");
      }
    }
  }
  if (out.score < o.min_score) return fails("its outline disagrees with the left image");
  if (out.right_score < o.right_min_score)
    return fails("its outline disagrees with the right image");
  if (std::abs(out.height_offset) > o.max_height_offset) return fails("not on the floor");
  out.ok = true;
  return out;
}

}  // namespace binpick::pose
