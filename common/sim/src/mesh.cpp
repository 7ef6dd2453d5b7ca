#include "binpick/sim/mesh.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

namespace binpick::sim {
namespace {

std::uint64_t edge_key(int from, int to) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(from)) << 32) |
         static_cast<std::uint32_t>(to);
}

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

double signed_area(const std::vector<Eigen::Vector2d>& points, const std::vector<int>& loop) {
  double area = 0;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    area += cross2(points[loop[i]], points[loop[(i + 1) % loop.size()]]);
  }
  return area / 2;
}

// Inclusive of the boundary: a vertex on an ear's edge would make the ear cut the polygon.
bool in_triangle(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                 const Eigen::Vector2d& c, double eps) {
  return cross2(b - a, p - a) >= -eps && cross2(c - b, p - b) >= -eps &&
         cross2(a - c, p - c) >= -eps;
}

// Whether direction `d` from polygon vertex `p` (neighbours `prev`, `next`, interior on the
// left) points into the polygon; picks the right copy of a vertex that a bridge duplicated.
bool in_wedge(const Eigen::Vector2d& prev, const Eigen::Vector2d& p, const Eigen::Vector2d& next,
              const Eigen::Vector2d& d) {
  const bool left_of_in = cross2(p - prev, d) > 0;
  const bool left_of_out = cross2(next - p, d) > 0;
  return cross2(p - prev, next - p) >= 0 ? (left_of_in && left_of_out)
                                         : (left_of_in || left_of_out);
}

// Splices `hole` (clockwise) into `polygon` (counter-clockwise) through a bridge from the
// hole's rightmost vertex to a polygon vertex it sees (Eberly, "Triangulation by ear
// clipping", §3).
void bridge_hole(const std::vector<Eigen::Vector2d>& points, std::vector<int>& polygon,
                 const std::vector<int>& hole) {
  const auto m_pos = static_cast<std::size_t>(
      std::max_element(hole.begin(), hole.end(),
                       [&](int a, int b) { return points[a].x() < points[b].x(); }) -
      hole.begin());
  const Eigen::Vector2d m = points[hole[m_pos]];
  const std::size_t n = polygon.size();
  // Nearest edge the ray m + t·x hits from the material's side (edges going up).
  double best_x = std::numeric_limits<double>::infinity();
  std::size_t best_edge = n;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d& a = points[polygon[i]];
    const Eigen::Vector2d& b = points[polygon[(i + 1) % n]];
    if (!(a.y() <= m.y() && m.y() <= b.y() && a.y() < b.y())) continue;
    const double x = a.x() + (m.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y());
    if (x >= m.x() && x < best_x) {
      best_x = x;
      best_edge = i;
    }
  }
  if (best_edge == n) throw std::logic_error("triangulate_polygon: a hole is outside the outline");
  const Eigen::Vector2d hit(best_x, m.y());
  const std::size_t after = (best_edge + 1) % n;
  std::size_t p_pos;
  if (points[polygon[best_edge]].y() == m.y() || points[polygon[after]].y() == m.y()) {
    p_pos = points[polygon[best_edge]].y() == m.y() ? best_edge : after;  // the ray hits it
  } else {
    p_pos = points[polygon[best_edge]].x() > points[polygon[after]].x() ? best_edge : after;
  }
  // A reflex vertex inside triangle (m, hit, p) would block the bridge; take the one closest
  // in angle to the ray instead. When the ray hits p itself, p is visible.
  const Eigen::Vector2d p = points[polygon[p_pos]];
  double best_angle = std::numeric_limits<double>::infinity();
  const bool hit_is_vertex = std::abs(cross2(hit - m, p - m)) <= 1e-12 * (p - m).squaredNorm();
  for (std::size_t i = 0; i < n && !hit_is_vertex; ++i) {
    const Eigen::Vector2d& prev = points[polygon[(i + n - 1) % n]];
    const Eigen::Vector2d& v = points[polygon[i]];
    const Eigen::Vector2d& next = points[polygon[(i + 1) % n]];
    if (i == p_pos || cross2(v - prev, next - v) > 0 || v == p) continue;
    if (!in_triangle(v, m, hit, p, 0) && !in_triangle(v, m, p, hit, 0)) continue;
    const Eigen::Vector2d d = v - m;
    const double angle = std::atan2(std::abs(d.y()), d.x());
    if (angle < best_angle) {
      best_angle = angle;
      p_pos = i;
    }
  }
  // A vertex a bridge already uses appears twice; splice at the copy whose wedge holds m.
  for (std::size_t i = 0; i < n; ++i) {
    if (polygon[i] != polygon[p_pos]) continue;
    if (in_wedge(points[polygon[(i + n - 1) % n]], points[polygon[i]], points[polygon[(i + 1) % n]],
                 m - points[polygon[i]])) {
      p_pos = i;
      break;
    }
  }
  std::vector<int> merged;
  merged.reserve(n + hole.size() + 2);
  const auto split = polygon.begin() + static_cast<std::ptrdiff_t>(p_pos);
  merged.insert(merged.end(), polygon.begin(), split + 1);
  for (std::size_t k = 0; k <= hole.size(); ++k) merged.push_back(hole[(m_pos + k) % hole.size()]);
  merged.insert(merged.end(), split, polygon.end());
  polygon = std::move(merged);
}

// Whether `d` lies inside the circle through the counter-clockwise triangle (a, b, c), by
// more than rounding: points on one circle (a ring's vertices) never flip back and forth.
bool in_circumcircle(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                     const Eigen::Vector2d& d) {
  const Eigen::Vector2d ad = a - d, bd = b - d, cd = c - d;
  const double det = ad.squaredNorm() * cross2(bd, cd) - bd.squaredNorm() * cross2(ad, cd) +
                     cd.squaredNorm() * cross2(ad, bd);
  const double scale = std::max({ad.squaredNorm(), bd.squaredNorm(), cd.squaredNorm()});
  return det > 1e-9 * scale * scale;
}

// Lawson's edge flips: turns a triangulation into the constrained Delaunay one, whose
// triangles are as little slivered as the fixed (`constrained`) edges allow. Ear clipping
// alone fans long slivers across a ring, which cost a rasteriser per pixel they touch.
void make_delaunay(const std::vector<Eigen::Vector2d>& points,
                   std::vector<std::array<int, 3>>& triangles,
                   const std::unordered_set<std::uint64_t>& constrained) {
  std::unordered_map<std::uint64_t, std::size_t> owner;  // directed edge -> its triangle
  owner.reserve(3 * triangles.size());
  std::vector<std::pair<int, int>> pending;
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int u = triangles[t][k], v = triangles[t][(k + 1) % 3];
      owner[edge_key(u, v)] = t;
      pending.emplace_back(u, v);
    }
  }
  const auto is_constrained = [&](int u, int v) {
    return constrained.count(edge_key(std::min(u, v), std::max(u, v))) > 0;
  };
  const auto opposite = [&](std::size_t t, int u, int v) {
    const auto& tri = triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] != u && tri[k] != v) return tri[k];
    }
    return -1;
  };
  while (!pending.empty()) {
    const auto [a, b] = pending.back();
    pending.pop_back();
    const auto ab = owner.find(edge_key(a, b)), ba = owner.find(edge_key(b, a));
    if (ab == owner.end() || ba == owner.end() || is_constrained(a, b)) continue;
    const std::size_t t1 = ab->second, t2 = ba->second;
    const int c = opposite(t1, a, b), d = opposite(t2, b, a);
    const Eigen::Vector2d &pa = points[a], &pb = points[b], &pc = points[c], &pd = points[d];
    if (!in_circumcircle(pa, pb, pc, pd) || cross2(pd - pa, pc - pa) <= 0 ||
        cross2(pb - pd, pc - pd) <= 0) {
      continue;
    }
    triangles[t1] = {a, d, c};
    triangles[t2] = {d, b, c};
    owner.erase(ab);
    owner.erase(edge_key(b, a));
    owner[edge_key(a, d)] = t1;
    owner[edge_key(d, c)] = t1;
    owner[edge_key(c, a)] = t1;
    owner[edge_key(d, b)] = t2;
    owner[edge_key(b, c)] = t2;
    owner[edge_key(c, d)] = t2;
    pending.insert(pending.end(), {{a, d}, {d, b}, {b, c}, {c, a}});
  }
}

}  // namespace

WatertightCheck check_watertight(const Mesh& mesh) {
  const auto fail = [](std::string problem) { return WatertightCheck{false, std::move(problem)}; };
  if (mesh.triangles.empty()) return fail("no triangles");
  const auto vertex_count = static_cast<int>(mesh.vertices.size());
  std::unordered_map<std::uint64_t, int> directed;
  directed.reserve(mesh.triangles.size() * 3);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || tri[k] >= vertex_count) {
        return fail("triangle " + std::to_string(t) + " has an invalid vertex index");
      }
    }
    const Eigen::Vector3d& a = mesh.vertices[tri[0]];
    const double area2 = (mesh.vertices[tri[1]] - a).cross(mesh.vertices[tri[2]] - a).norm();
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] || area2 < 1e-14) {
      return fail("triangle " + std::to_string(t) + " is degenerate");
    }
    for (int k = 0; k < 3; ++k) {
      if (++directed[edge_key(tri[k], tri[(k + 1) % 3])] > 1) {
        return fail("edge " + std::to_string(tri[k]) + "-" + std::to_string(tri[(k + 1) % 3]) +
                    " is used twice in the same direction (inconsistent orientation or more "
                    "than two triangles)");
      }
    }
  }
  for (const auto& [key, count] : directed) {
    const auto from = static_cast<int>(key >> 32);
    const auto to = static_cast<int>(key & 0xffffffffu);
    if (!directed.count(edge_key(to, from))) {
      return fail("edge " + std::to_string(from) + "-" + std::to_string(to) +
                  " has no opposite (the surface is open there)");
    }
  }
  // Two vertices at one position would hide an unshared seam behind closed-looking edges.
  std::map<std::array<double, 3>, int> positions;
  for (int i = 0; i < vertex_count; ++i) {
    const Eigen::Vector3d& v = mesh.vertices[i];
    if (!positions.emplace(std::array<double, 3>{v.x(), v.y(), v.z()}, i).second) {
      return fail("vertices " + std::to_string(positions[{v.x(), v.y(), v.z()}]) + " and " +
                  std::to_string(i) + " coincide (unshared vertex)");
    }
  }
  if (volume(mesh) <= 0) return fail("the surface faces inward (volume is not positive)");
  return {true, ""};
}

double volume(const Mesh& mesh) {
  double six_v = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    six_v += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]]));
  }
  return six_v / 6;
}

double top_height(const Mesh& mesh) {
  double top = 0;
  for (const auto& v : mesh.vertices) top = std::max(top, v.z());
  return top;
}

Eigen::Vector3d centre_of_mass(const Mesh& mesh) {
  // Tetrahedra from the origin to each triangle; their signed volumes weight their centroids.
  double six_v = 0;
  Eigen::Vector3d moment = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d& b = mesh.vertices[t[1]];
    const Eigen::Vector3d& c = mesh.vertices[t[2]];
    const double v = a.dot(b.cross(c));
    six_v += v;
    moment += v * (a + b + c) / 4;
  }
  return moment / six_v;
}

std::vector<std::array<int, 3>> triangulate_polygon(const std::vector<Eigen::Vector2d>& points,
                                                    const std::vector<int>& outline,
                                                    const std::vector<std::vector<int>>& holes) {
  std::vector<int> polygon = outline;
  if (signed_area(points, polygon) < 0) std::reverse(polygon.begin(), polygon.end());
  std::vector<std::vector<int>> cw_holes = holes;
  for (auto& hole : cw_holes) {
    if (signed_area(points, hole) > 0) std::reverse(hole.begin(), hole.end());
  }
  // Rightmost holes first, so that later bridges cannot cross earlier ones.
  const auto max_x = [&](const std::vector<int>& loop) {
    double x = -std::numeric_limits<double>::infinity();
    for (int i : loop) x = std::max(x, points[i].x());
    return x;
  };
  std::sort(cw_holes.begin(), cw_holes.end(),
            [&](const auto& a, const auto& b) { return max_x(a) > max_x(b); });
  for (const auto& hole : cw_holes) bridge_hole(points, polygon, hole);

  Eigen::AlignedBox2d bounds;
  for (int i : polygon) bounds.extend(points[i]);
  const double eps = 1e-12 * bounds.sizes().squaredNorm();

  const auto n = static_cast<int>(polygon.size());
  std::vector<int> prev(n), next(n);
  for (int i = 0; i < n; ++i) {
    prev[i] = (i + n - 1) % n;
    next[i] = (i + 1) % n;
  }
  const auto is_ear = [&](int i, bool strict) {
    const int ia = polygon[prev[i]], ib = polygon[i], ic = polygon[next[i]];
    const Eigen::Vector2d &a = points[ia], &b = points[ib], &c = points[ic];
    if (cross2(b - a, c - b) <= eps) return false;
    for (int j = next[next[i]]; j != prev[i]; j = next[j]) {
      const int ij = polygon[j];
      if (ij == ia || ij == ib || ij == ic) continue;
      if (in_triangle(points[ij], a, b, c, strict ? -eps : eps)) return false;
    }
    return true;
  };
  std::vector<std::array<int, 3>> triangles;
  triangles.reserve(n);
  int remaining = n;
  int i = 0;
  int misses = 0;
  bool strict = false;
  while (remaining > 3) {
    if (is_ear(i, strict)) {
      triangles.push_back({polygon[prev[i]], polygon[i], polygon[next[i]]});
      next[prev[i]] = next[i];
      prev[next[i]] = prev[i];
      --remaining;
      i = prev[i];
      misses = 0;
      strict = false;
      continue;
    }
    i = next[i];
    if (++misses > remaining) {
      // Vertices touching an ear's edge (bridge seams) can block every ear; allowing them is
      // safe once no clean ear is left.
      if (strict) throw std::logic_error("triangulate_polygon: no ear left (self-intersection)");
      strict = true;
      misses = 0;
    }
  }
  const int a = polygon[prev[i]], b = polygon[i], c = polygon[next[i]];
  if (cross2(points[b] - points[a], points[c] - points[b]) > eps) triangles.push_back({a, b, c});
  std::unordered_set<std::uint64_t> loop_edges;
  const auto add_loop_edges = [&](const std::vector<int>& loop) {
    for (std::size_t k = 0; k < loop.size(); ++k) {
      const int u = loop[k], v = loop[(k + 1) % loop.size()];
      loop_edges.insert(edge_key(std::min(u, v), std::max(u, v)));
    }
  };
  add_loop_edges(outline);
  for (const auto& hole : holes) add_loop_edges(hole);
  make_delaunay(points, triangles, loop_edges);
  return triangles;
}

Mesh box_mesh(const Eigen::Vector3d& h) {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                            (i & 4) ? h.z() : -h.z());
  }
  // Two triangles a face, counter-clockwise seen from outside.
  m.triangles = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                 {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
  return m;
}

}  // namespace binpick::sim
