#include "shape.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace binpick::sim::shape {
namespace {

constexpr double eps = 1e-9;  // metres; far below any modelled dimension

struct Disc {
  Eigen::Vector2d centre;
  double radius;
};

// The rod as primitives whose union it is: discs (eyes, bosses) and the shank's trapezoid.
struct RodPrimitives {
  std::vector<Disc> discs;
  std::array<Eigen::Vector2d, 4> shank;  // counter-clockwise
};

RodPrimitives rod_primitives(const Rod& rod) {
  RodPrimitives p;
  p.discs.push_back({Eigen::Vector2d::Zero(), rod.big_eye.diameter / 2});
  p.discs.push_back({Eigen::Vector2d(rod.length, 0), rod.small_eye.diameter / 2});
  for (const Boss& boss : rod.bosses) p.discs.push_back({boss.centre, boss.diameter / 2});
  const double w0 = rod.shank.width_at_big_eye / 2;
  const double w1 = rod.shank.width_at_small_eye / 2;
  p.shank = {Eigen::Vector2d(0, -w0), Eigen::Vector2d(rod.length, -w1),
             Eigen::Vector2d(rod.length, w1), Eigen::Vector2d(0, w0)};
  return p;
}

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

bool strictly_inside(const Eigen::Vector2d& p, const Disc& d) {
  return (p - d.centre).norm() < d.radius - eps;
}

bool strictly_inside(const Eigen::Vector2d& p, const std::array<Eigen::Vector2d, 4>& poly) {
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d edge = poly[(i + 1) % poly.size()] - poly[i];
    if (cross2(edge, p - poly[i]) / edge.norm() < eps) return false;
  }
  return true;
}

// Circle-circle and circle-segment crossings, the corners of the union's outline.
void add_crossings(const Disc& a, const Disc& b, std::vector<Eigen::Vector2d>& out) {
  const Eigen::Vector2d d = b.centre - a.centre;
  const double dist = d.norm();
  if (dist < eps || dist > a.radius + b.radius || dist < std::abs(a.radius - b.radius)) return;
  const double along = (dist * dist + a.radius * a.radius - b.radius * b.radius) / (2 * dist);
  const double h = std::sqrt(std::max(0.0, a.radius * a.radius - along * along));
  const Eigen::Vector2d base = a.centre + along * d / dist;
  const Eigen::Vector2d perp(-d.y() / dist, d.x() / dist);
  out.push_back(base + h * perp);
  out.push_back(base - h * perp);
}

void add_crossings(const Disc& c, const Eigen::Vector2d& p, const Eigen::Vector2d& q,
                   std::vector<Eigen::Vector2d>& out) {
  const Eigen::Vector2d d = q - p;
  const Eigen::Vector2d f = p - c.centre;
  const double a = d.squaredNorm(), b = 2 * f.dot(d), k = f.squaredNorm() - c.radius * c.radius;
  const double disc = b * b - 4 * a * k;
  if (disc < 0) return;
  for (const double sign : {-1.0, 1.0}) {
    const double t = (-b + sign * std::sqrt(disc)) / (2 * a);
    if (t >= 0 && t <= 1) out.push_back(p + t * d);
  }
}

}  // namespace

int circle_segments(double radius, double max_chord_error) {
  const double half_angle = std::acos(std::clamp(1 - max_chord_error / radius, -1.0, 1.0));
  const int n = static_cast<int>(std::ceil(std::numbers::pi / std::max(half_angle, 1e-6)));
  return std::max(12, (n + 3) / 4 * 4);
}

double polygon_radius(double radius, int segments) {
  const double step = 2 * std::numbers::pi / segments;
  return radius * std::sqrt(step / std::sin(step));
}

std::vector<Eigen::Vector2d> circle_polygon(const Eigen::Vector2d& centre, double radius,
                                            double max_chord_error) {
  const int n = circle_segments(radius, max_chord_error);
  const double r = polygon_radius(radius, n);
  std::vector<Eigen::Vector2d> out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    const double angle = 2 * std::numbers::pi * i / n;
    out.push_back(centre + r * Eigen::Vector2d(std::cos(angle), std::sin(angle)));
  }
  return out;
}

double step_top(const SteppedDisc& disc, std::size_t i) {
  double z = 0;
  for (std::size_t k = 0; k <= i; ++k) z += disc.steps[k].height;
  return z;
}

std::optional<std::size_t> hole_step(const SteppedDisc& disc) {
  const HoleCircle& hc = *disc.hole_circle;
  const double inner = hc.diameter / 2 - hc.hole_diameter / 2;
  const double outer = hc.diameter / 2 + hc.hole_diameter / 2;
  for (std::size_t i = 0; i < disc.steps.size(); ++i) {
    const double ring_inner =
        i + 1 < disc.steps.size() ? disc.steps[i + 1].diameter / 2 : disc.bore_diameter / 2;
    if (inner >= ring_inner + min_wall && outer <= disc.steps[i].diameter / 2 - min_wall) return i;
  }
  return std::nullopt;
}

Eigen::Vector2d hole_centre(const HoleCircle& circle, int index) {
  const double angle = circle.phase + 2 * std::numbers::pi * index / circle.count;
  return circle.diameter / 2 * Eigen::Vector2d(std::cos(angle), std::sin(angle));
}

std::array<Eigen::Vector2d, 4> rod_pocket(const Rod& rod) {
  const double x0 = rod.big_eye.diameter / 2 + rod.shank.flange_width;
  const double x1 = rod.length - rod.small_eye.diameter / 2 - rod.shank.flange_width;
  const auto half_width = [&](double x) {
    const double t = x / rod.length;
    return ((1 - t) * rod.shank.width_at_big_eye + t * rod.shank.width_at_small_eye) / 2 -
           rod.shank.flange_width;
  };
  return {Eigen::Vector2d(x0, -half_width(x0)), Eigen::Vector2d(x1, -half_width(x1)),
          Eigen::Vector2d(x1, half_width(x1)), Eigen::Vector2d(x0, half_width(x0))};
}

std::vector<std::vector<Eigen::Vector2d>> rod_outline_loops(const Rod& rod,
                                                            double max_chord_error) {
  const RodPrimitives prims = rod_primitives(rod);
  const std::size_t disc_count = prims.discs.size();
  const std::size_t shank = disc_count;  // primitive index of the shank's trapezoid
  // A point on a primitive's boundary: its parameter along the boundary (angle on a disc,
  // edge index + fraction on the trapezoid) and an id shared by the primitives it lies on.
  struct Mark {
    double t;
    int id;
  };
  std::vector<Eigen::Vector2d> points;
  std::vector<std::vector<Mark>> marks(disc_count + 1);
  const auto disc_t = [](const Disc& d, const Eigen::Vector2d& p) {
    const double a = std::atan2(p.y() - d.centre.y(), p.x() - d.centre.x());
    return a < 0 ? a + 2 * std::numbers::pi : a;
  };
  const auto shank_t = [&](const Eigen::Vector2d& p) {
    double best = std::numeric_limits<double>::infinity(), t = 0;
    for (std::size_t k = 0; k < 4; ++k) {
      const Eigen::Vector2d a = prims.shank[k], b = prims.shank[(k + 1) % 4];
      const double f = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
      const double d = (a + f * (b - a) - p).norm();
      if (d < best) {
        best = d;
        t = static_cast<double>(k) + std::min(f, 1 - 1e-12);
      }
    }
    return t;
  };
  const auto param = [&](std::size_t prim, const Eigen::Vector2d& p) {
    return prim == shank ? shank_t(p) : disc_t(prims.discs[prim], p);
  };
  const auto add_point = [&](const Eigen::Vector2d& p, std::initializer_list<std::size_t> on) {
    const int id = static_cast<int>(points.size());
    points.push_back(p);
    for (const std::size_t prim : on) marks[prim].push_back({param(prim, p), id});
  };
  // Crossings first, so that samples too close to one can be left out (they would give
  // slivers).
  for (std::size_t i = 0; i < disc_count; ++i) {
    std::vector<Eigen::Vector2d> found;
    for (std::size_t j = i + 1; j < disc_count; ++j) {
      found.clear();
      add_crossings(prims.discs[i], prims.discs[j], found);
      for (const auto& p : found) add_point(p, {i, j});
    }
    found.clear();
    for (std::size_t k = 0; k < 4; ++k) {
      add_crossings(prims.discs[i], prims.shank[k], prims.shank[(k + 1) % 4], found);
    }
    for (const auto& p : found) add_point(p, {i, shank});
  }
  for (std::size_t i = 0; i < disc_count; ++i) {
    const Disc& d = prims.discs[i];
    const auto samples = circle_polygon(d.centre, d.radius, max_chord_error);
    const double step = 2 * std::numbers::pi / static_cast<double>(samples.size());
    const std::vector<Mark> crossings = marks[i];
    for (const auto& p : samples) {
      const double t = disc_t(d, p);
      const bool near_crossing =
          std::any_of(crossings.begin(), crossings.end(), [&](const Mark& m) {
            const double dt = std::abs(m.t - t);
            return std::min(dt, 2 * std::numbers::pi - dt) < 0.1 * step;
          });
      if (!near_crossing) add_point(p, {i});
    }
  }
  for (const auto& corner : prims.shank) add_point(corner, {shank});

  // Pieces of boundary between consecutive marks that lie outside every other primitive
  // make up the union's outline, each running counter-clockwise like its primitive.
  const auto inside_other = [&](const Eigen::Vector2d& p, std::size_t own) {
    if (own != shank && strictly_inside(p, prims.shank)) return true;
    for (std::size_t i = 0; i < disc_count; ++i) {
      if (i != own && strictly_inside(p, prims.discs[i])) return true;
    }
    return false;
  };
  std::vector<int> next(points.size(), -1);
  for (std::size_t prim = 0; prim <= disc_count; ++prim) {
    auto& m = marks[prim];
    std::sort(m.begin(), m.end(), [](const Mark& a, const Mark& b) { return a.t < b.t; });
    for (std::size_t k = 0; k < m.size(); ++k) {
      const Mark& a = m[k];
      const Mark& b = m[(k + 1) % m.size()];
      Eigen::Vector2d mid;
      if (prim == shank) {
        mid = (points[a.id] + points[b.id]) / 2;
      } else {
        const double tb = b.t <= a.t ? b.t + 2 * std::numbers::pi : b.t;
        const double t = (a.t + tb) / 2;
        mid = prims.discs[prim].centre +
              prims.discs[prim].radius * Eigen::Vector2d(std::cos(t), std::sin(t));
      }
      if (!inside_other(mid, prim)) next[a.id] = b.id;
    }
  }
  std::vector<std::vector<Eigen::Vector2d>> loops;
  std::vector<bool> used(points.size(), false);
  for (std::size_t start = 0; start < points.size(); ++start) {
    if (next[start] < 0 || used[start]) continue;
    std::vector<Eigen::Vector2d> loop;
    for (int id = static_cast<int>(start); !used[id]; id = next[id]) {
      used[id] = true;
      loop.push_back(points[id]);
      if (next[id] < 0) break;
    }
    loops.push_back(std::move(loop));
  }
  return loops;
}

double distance_to_convex(const Eigen::Vector2d& p, const std::array<Eigen::Vector2d, 4>& poly) {
  bool inside = true;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < poly.size(); ++i) {
    const Eigen::Vector2d& a = poly[i];
    const Eigen::Vector2d& b = poly[(i + 1) % poly.size()];
    if (cross2(b - a, p - a) < 0) inside = false;
    const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    best = std::min(best, (p - (a + t * (b - a))).norm());
  }
  return inside ? 0 : best;
}

}  // namespace binpick::sim::shape
