// What the twin derives from a part description: mesh, collision boxes, mass, features.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "binpick/sim/part.hpp"
#include "shape.hpp"

namespace binpick::sim {
namespace {

using Loop = std::vector<int>;

// Every loop is counter-clockwise seen from +z; a loop is one ring of shared vertices that
// one wall and one cap both use, which is what closes the solid.
Loop add_loop(Mesh& mesh, const std::vector<Eigen::Vector2d>& points, double z) {
  Loop loop;
  loop.reserve(points.size());
  for (const auto& p : points) {
    loop.push_back(static_cast<int>(mesh.vertices.size()));
    mesh.vertices.emplace_back(p.x(), p.y(), z);
  }
  return loop;
}

template <std::size_t n>
Loop add_loop(Mesh& mesh, const std::array<Eigen::Vector2d, n>& points, double z) {
  return add_loop(mesh, std::vector<Eigen::Vector2d>(points.begin(), points.end()), z);
}

// The vertical wall between two copies of a loop; `outward` for an outline, not for a hole
// (whose wall faces the hole's axis).
void add_wall(Mesh& mesh, const Loop& bottom, const Loop& top, bool outward) {
  const std::size_t n = bottom.size();
  for (std::size_t i = 0; i < n; ++i) {
    const int b0 = bottom[i], b1 = bottom[(i + 1) % n], t0 = top[i], t1 = top[(i + 1) % n];
    if (outward) {
      mesh.triangles.emplace_back(b0, b1, t1);
      mesh.triangles.emplace_back(b0, t1, t0);
    } else {
      mesh.triangles.emplace_back(b0, t1, b1);
      mesh.triangles.emplace_back(b0, t0, t1);
    }
  }
}

// A flat face inside `outline` outside `holes`, all loops at one height.
void add_cap(Mesh& mesh, const Loop& outline, const std::vector<Loop>& holes, bool facing_up) {
  std::vector<Eigen::Vector2d> points;
  std::vector<int> to_mesh;
  const auto local = [&](const Loop& loop) {
    Loop out;
    for (int v : loop) {
      out.push_back(static_cast<int>(points.size()));
      points.push_back(mesh.vertices[v].head<2>());
      to_mesh.push_back(v);
    }
    return out;
  };
  const Loop local_outline = local(outline);
  std::vector<Loop> local_holes;
  local_holes.reserve(holes.size());
  for (const Loop& hole : holes) local_holes.push_back(local(hole));
  for (const auto& t : triangulate_polygon(points, local_outline, local_holes)) {
    if (facing_up) {
      mesh.triangles.emplace_back(to_mesh[t[0]], to_mesh[t[1]], to_mesh[t[2]]);
    } else {
      mesh.triangles.emplace_back(to_mesh[t[0]], to_mesh[t[2]], to_mesh[t[1]]);
    }
  }
}

Mesh stepped_disc_mesh(const SteppedDisc& disc, double chord) {
  Mesh mesh;
  const auto ring = [&](double diameter) {
    return shape::circle_polygon(Eigen::Vector2d::Zero(), diameter / 2, chord);
  };
  const std::size_t n = disc.steps.size();
  const double top = shape::step_top(disc, n - 1);
  const Loop outer_bottom = add_loop(mesh, ring(disc.steps[0].diameter), 0);
  const Loop bore_bottom = add_loop(mesh, ring(disc.bore_diameter), 0);
  const Loop bore_top = add_loop(mesh, ring(disc.bore_diameter), top);
  std::vector<Loop> holes_bottom, holes_top;
  std::size_t hole_step = n;
  if (disc.hole_circle) {
    const HoleCircle& hc = *disc.hole_circle;
    hole_step = *shape::hole_step(disc);
    for (int j = 0; j < hc.count; ++j) {
      const auto hole =
          shape::circle_polygon(shape::hole_centre(hc, j), hc.hole_diameter / 2, chord);
      holes_bottom.push_back(add_loop(mesh, hole, 0));
      holes_top.push_back(add_loop(mesh, hole, shape::step_top(disc, hole_step)));
    }
  }
  std::vector<Loop> bottom_holes = holes_bottom;
  bottom_holes.push_back(bore_bottom);
  add_cap(mesh, outer_bottom, bottom_holes, false);

  Loop wall_bottom = outer_bottom;
  for (std::size_t i = 0; i < n; ++i) {
    const double z = shape::step_top(disc, i);
    const Loop wall_top = add_loop(mesh, ring(disc.steps[i].diameter), z);
    add_wall(mesh, wall_bottom, wall_top, true);
    // The top face of step i is the ring out to the step above (or to the bore).
    std::vector<Loop> cap_holes;
    if (i + 1 < n) {
      wall_bottom = add_loop(mesh, ring(disc.steps[i + 1].diameter), z);
      cap_holes.push_back(wall_bottom);
    } else {
      cap_holes.push_back(bore_top);
    }
    if (i == hole_step) cap_holes.insert(cap_holes.end(), holes_top.begin(), holes_top.end());
    add_cap(mesh, wall_top, cap_holes, true);
  }
  add_wall(mesh, bore_bottom, bore_top, false);
  for (std::size_t j = 0; j < holes_bottom.size(); ++j) {
    add_wall(mesh, holes_bottom[j], holes_top[j], false);
  }
  return mesh;
}

Mesh rod_mesh(const Rod& rod, double chord) {
  Mesh mesh;
  const double t = rod.thickness;
  const auto outline = shape::rod_outline_loops(rod, chord).front();
  const Loop outline_bottom = add_loop(mesh, outline, 0);
  const Loop outline_top = add_loop(mesh, outline, t);
  add_wall(mesh, outline_bottom, outline_top, true);

  std::vector<std::pair<Eigen::Vector2d, double>> holes = {
      {Eigen::Vector2d::Zero(), rod.big_eye.bore_diameter / 2},
      {Eigen::Vector2d(rod.length, 0), rod.small_eye.bore_diameter / 2}};
  for (const Boss& boss : rod.bosses) holes.emplace_back(boss.centre, boss.hole_diameter / 2);
  std::vector<Loop> bottom_holes, top_holes;
  for (const auto& [centre, radius] : holes) {
    const auto circle = shape::circle_polygon(centre, radius, chord);
    bottom_holes.push_back(add_loop(mesh, circle, 0));
    top_holes.push_back(add_loop(mesh, circle, t));
    add_wall(mesh, bottom_holes.back(), top_holes.back(), false);
  }
  const double depth = rod.shank.pocket_depth;
  if (depth > 0) {
    const auto pocket = shape::rod_pocket(rod);
    const Loop top_rim = add_loop(mesh, pocket, t);
    const Loop top_floor = add_loop(mesh, pocket, t - depth);
    add_wall(mesh, top_floor, top_rim, false);
    add_cap(mesh, top_floor, {}, true);
    const Loop bottom_rim = add_loop(mesh, pocket, 0);
    const Loop bottom_floor = add_loop(mesh, pocket, depth);
    add_wall(mesh, bottom_rim, bottom_floor, false);
    add_cap(mesh, bottom_floor, {}, false);
    top_holes.push_back(top_rim);
    bottom_holes.push_back(bottom_rim);
  }
  add_cap(mesh, outline_bottom, bottom_holes, false);
  add_cap(mesh, outline_top, top_holes, true);
  return mesh;
}

Box make_box(const Eigen::Vector3d& centre, double angle, const Eigen::Vector3d& half_extents) {
  Box box;
  box.pose.translation() = centre;
  box.pose.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  box.half_extents = half_extents;
  return box;
}

// A ring as `segments` boxes whose outer faces circumscribe the mesh's polygon, so that the
// compound covers the solid.
void add_ring_boxes(std::vector<Box>& boxes, const Eigen::Vector2d& centre, double inner_radius,
                    double outer_radius, double z0, double z1, int segments, double chord) {
  const double outer =
      shape::polygon_radius(outer_radius, shape::circle_segments(outer_radius, chord));
  const double mid = (inner_radius + outer) / 2;
  for (int k = 0; k < segments; ++k) {
    const double angle = 2 * std::numbers::pi * k / segments;
    const Eigen::Vector2d c = centre + mid * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    boxes.push_back(make_box({c.x(), c.y(), (z0 + z1) / 2}, angle,
                             {(outer - inner_radius) / 2,
                              outer * std::tan(std::numbers::pi / segments), (z1 - z0) / 2}));
  }
}

// How far the corners of a ring of `segments` boxes stand out of a circle of `radius`.
double ring_corner_excess(double radius, int segments) {
  return radius * (1 / std::cos(std::numbers::pi / segments) - 1);
}

// The fewest boxes (a multiple of 4, at most `segments`) for a ring of `radius` whose corners
// stand out no further than those of the part's largest ring, `largest_radius` in `segments`:
// a small ring needs fewer boxes for the same shape, and every box costs in every contact.
int ring_segments(double radius, double largest_radius, int segments) {
  const double excess = ring_corner_excess(largest_radius, segments);
  int k = 4;
  while (k < segments && ring_corner_excess(radius, k) > excess * (1 + 1e-9)) k += 4;
  return k;
}

}  // namespace

Mesh make_mesh(const Part& part) {
  if (const auto* disc = std::get_if<SteppedDisc>(&part.shape)) {
    return stepped_disc_mesh(*disc, part.max_chord_error);
  }
  return rod_mesh(std::get<Rod>(part.shape), part.max_chord_error);
}

std::vector<Box> make_collision_boxes(const Part& part) {
  std::vector<Box> boxes;
  const int k = part.collision_ring_segments;
  const double chord = part.max_chord_error;
  if (const auto* disc = std::get_if<SteppedDisc>(&part.shape)) {
    const double largest = disc->steps.front().diameter / 2;  // steps narrow upwards
    double z = 0;
    for (const Step& step : disc->steps) {
      add_ring_boxes(boxes, Eigen::Vector2d::Zero(), disc->bore_diameter / 2, step.diameter / 2, z,
                     z + step.height, ring_segments(step.diameter / 2, largest, k), chord);
      z += step.height;
    }
    return boxes;
  }
  const Rod& rod = std::get<Rod>(part.shape);
  const double t = rod.thickness;
  const double largest = std::max(rod.big_eye.diameter, rod.small_eye.diameter) / 2;
  add_ring_boxes(boxes, Eigen::Vector2d::Zero(), rod.big_eye.bore_diameter / 2,
                 rod.big_eye.diameter / 2, 0, t,
                 ring_segments(rod.big_eye.diameter / 2, largest, k), chord);
  add_ring_boxes(boxes, Eigen::Vector2d(rod.length, 0), rod.small_eye.bore_diameter / 2,
                 rod.small_eye.diameter / 2, 0, t,
                 ring_segments(rod.small_eye.diameter / 2, largest, k), chord);
  // The shank from well inside one eye's ring to well inside the other's, in a few boxes as
  // wide as its wider end.
  constexpr int shank_boxes = 3;
  const double x0 = 0.8 * rod.big_eye.diameter / 2;
  const double x1 = rod.length - 0.8 * rod.small_eye.diameter / 2;
  const auto width = [&](double x) {
    const double s = x / rod.length;
    return (1 - s) * rod.shank.width_at_big_eye + s * rod.shank.width_at_small_eye;
  };
  for (int i = 0; i < shank_boxes; ++i) {
    const double a = x0 + (x1 - x0) * i / shank_boxes;
    const double b = x0 + (x1 - x0) * (i + 1) / shank_boxes;
    boxes.push_back(make_box({(a + b) / 2, 0, t / 2}, 0,
                             {(b - a) / 2, std::max(width(a), width(b)) / 2, t / 2}));
  }
  // Bosses as rings too: a square block's flat side would stand a rod on its edge, which a
  // round boss does not.
  for (const Boss& boss : rod.bosses) {
    add_ring_boxes(boxes, boss.centre, boss.hole_diameter / 2, boss.diameter / 2, 0, t,
                   std::max(4, k / 8 * 4), chord);
  }
  return boxes;
}

MassProperties mass_properties(const Part& part, const Mesh& mesh) {
  const double v = volume(mesh);
  MassProperties out;
  out.mass = part.mass ? *part.mass : *part.density * v;
  out.centre_of_mass = centre_of_mass(mesh);
  return out;
}

Eigen::MatrixXd feature_distances(const std::vector<Feature>& features) {
  const auto n = static_cast<Eigen::Index>(features.size());
  Eigen::MatrixXd d(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) {
      d(i, j) = (features[i].position - features[j].position).norm();
    }
  }
  return d;
}

double max_feature_offset_from_line(const std::vector<Feature>& features) {
  double best = 0;
  for (const Feature& a : features) {
    for (const Feature& b : features) {
      const Eigen::Vector3d ab = b.position - a.position;
      if (ab.norm() < 1e-9) continue;
      for (const Feature& c : features) {
        best = std::max(best, ab.cross(c.position - a.position).norm() / ab.norm());
      }
    }
  }
  return best;
}

Eigen::Isometry3d turned_over_about_x() {
  return Eigen::Isometry3d(Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()));
}

Eigen::Isometry3d upside_down(const Mesh& mesh) {
  return Eigen::Translation3d(0, 0, top_height(mesh)) * turned_over_about_x();
}

Eigen::Isometry3d tipped_over(const Mesh& mesh) {
  const Eigen::Isometry3d turned = upside_down(mesh);
  // The edge it lies on: the floor-level points' largest x. Tipping by a about it takes a point
  // (dx, dz) from it (dx > 0) to the floor at tan(a) = dz / dx; the first such point stops it.
  constexpr double on_floor = 1e-9;
  double edge = -std::numeric_limits<double>::infinity();
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = turned * v;
    if (p.z() < on_floor) edge = std::max(edge, p.x());
  }
  double angle = std::numbers::pi / 2;
  bool tips = false;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector3d p = turned * v;
    if (p.x() - edge > on_floor) {
      angle = std::min(angle, std::atan2(p.z(), p.x() - edge));
      tips = true;
    }
  }
  if (!tips) throw std::invalid_argument("tipped_over: no point of the mesh beyond its edge");
  // About the edge (x = edge on the floor), its far side going down.
  const Eigen::Isometry3d tip = Eigen::Translation3d(edge, 0, 0) *
                                Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()) *
                                Eigen::Translation3d(-edge, 0, 0);
  Eigen::Isometry3d pose = tip * turned;
  pose.translation().head<2>().setZero();
  return pose;
}

Eigen::Isometry3d propped_on_rim(const Mesh& mesh, double lean) {
  if (!(lean >= 0 && lean <= std::numbers::pi / 2)) {
    throw std::invalid_argument("propped_on_rim: lean " + std::to_string(lean) +
                                " rad, expected 0..pi/2");
  }
  Eigen::Isometry3d pose(Eigen::AngleAxisd(lean, Eigen::Vector3d::UnitY()) * turned_over_about_x());
  double lowest = std::numeric_limits<double>::infinity();
  for (const auto& v : mesh.vertices) lowest = std::min(lowest, (pose * v).z());
  pose.translation().z() = -lowest;
  return pose;
}

Eigen::Isometry3d on_edge(const Mesh& mesh) {
  if (mesh.vertices.empty()) throw std::invalid_argument("on_edge: empty mesh");
  constexpr double on_floor = 1e-9;
  const Eigen::Vector3d com = centre_of_mass(mesh);
  // A quarter turn about x stands it on its -y side; it then rolls about the floor's y (its
  // z) over the point it stands on, towards its centre of mass, until that lies above the
  // span between the points touching the floor (each roll ends on the first point to touch).
  Eigen::Isometry3d pose(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitX()));
  const auto lower = [&] {
    double lowest = std::numeric_limits<double>::infinity();
    for (const auto& v : mesh.vertices) lowest = std::min(lowest, (pose * v).z());
    pose.translation().z() -= lowest;
  };
  lower();
  for (std::size_t roll = 0; roll <= mesh.vertices.size(); ++roll) {
    double min_x = std::numeric_limits<double>::infinity(), max_x = -min_x;
    for (const auto& v : mesh.vertices) {
      const Eigen::Vector3d p = pose * v;
      if (p.z() > on_floor) continue;
      min_x = std::min(min_x, p.x());
      max_x = std::max(max_x, p.x());
    }
    const double c = (pose * com).x();
    if (c >= min_x - on_floor && c <= max_x + on_floor) break;
    const double side = c > max_x ? 1 : -1;
    const double pivot = side > 0 ? max_x : min_x;
    double angle = std::numbers::pi / 2;
    for (const auto& v : mesh.vertices) {
      const Eigen::Vector3d p = pose * v;
      const double out = side * (p.x() - pivot);
      if (out > on_floor) angle = std::min(angle, std::atan2(p.z(), out));
    }
    // Positive about y takes +x down: the far side towards the centre of mass goes down.
    pose = Eigen::Translation3d(pivot, 0, 0) *
           Eigen::AngleAxisd(side * angle, Eigen::Vector3d::UnitY()) *
           Eigen::Translation3d(-pivot, 0, 0) * pose;
    lower();
  }
  pose.translation().head<2>().setZero();
  return pose;
}

double lean_from_flat(const Eigen::Isometry3d& pose_on_floor) {
  return std::acos(std::min(1.0, std::abs(pose_on_floor.linear()(2, 2))));
}

namespace {

bool looks_along(const Feature& f, Face face) {
  return (face == Face::top ? 1 : -1) * f.normal.z() > 0.999;
}

struct Circle {
  Eigen::Vector2d centre;
  double radius = 0;
  bool holds(const Eigen::Vector2d& p) const { return (p - centre).norm() <= radius + 1e-12; }
};

Circle circle_on(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return {(a + b) / 2, (a - b).norm() / 2};
}

// Through three points; of the widest pair when they lie on one line.
Circle circle_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                      const Eigen::Vector2d& c) {
  const Eigen::Vector2d u = b - a, v = c - a;
  const double d = 2 * (u.x() * v.y() - u.y() * v.x());
  if (std::abs(d) < 1e-15) {
    Circle widest = circle_on(a, b);
    for (const Circle& w : {circle_on(a, c), circle_on(b, c)}) {
      if (w.radius > widest.radius) widest = w;
    }
    return widest;
  }
  const Eigen::Vector2d m((v.y() * u.squaredNorm() - u.y() * v.squaredNorm()) / d,
                          (u.x() * v.squaredNorm() - v.x() * u.squaredNorm()) / d);
  return {a + m, m.norm()};
}

// The smallest circle holding `points` (Welzl's incremental construction; a part has a few
// dozen features at most).
Circle smallest_circle(const std::vector<Eigen::Vector2d>& p) {
  Circle c{p.empty() ? Eigen::Vector2d::Zero() : p[0], 0};
  for (std::size_t i = 1; i < p.size(); ++i) {
    if (c.holds(p[i])) continue;
    c = {p[i], 0};
    for (std::size_t j = 0; j < i; ++j) {
      if (c.holds(p[j])) continue;
      c = circle_on(p[i], p[j]);
      for (std::size_t k = 0; k < j; ++k) {
        if (!c.holds(p[k])) c = circle_through(p[i], p[j], p[k]);
      }
    }
  }
  return c;
}

Eigen::Vector2d face_middle(const Part& part, Face face) {
  std::vector<Eigen::Vector2d> centres;
  for (const Feature& f : part.features) {
    if (looks_along(f, face)) centres.push_back(f.position.head<2>());
  }
  return smallest_circle(centres).centre;
}

}  // namespace

std::optional<Eigen::Isometry3d> turned_over_symmetry(const Part& part) {
  const auto* rod = std::get_if<Rod>(&part.shape);
  if (!rod) return std::nullopt;
  for (const Boss& b : rod->bosses) {
    const bool mirrored = std::any_of(rod->bosses.begin(), rod->bosses.end(), [&](const Boss& m) {
      return (m.centre - Eigen::Vector2d(b.centre.x(), -b.centre.y())).norm() < 1e-6 &&
             std::abs(m.diameter - b.diameter) < 1e-6 &&
             std::abs(m.hole_diameter - b.hole_diameter) < 1e-6;
    });
    if (!mirrored) return std::nullopt;
  }
  return Eigen::Translation3d(0, 0, rod->thickness) * turned_over_about_x();
}

Eigen::Vector3d taught_face_centre(const Part& part, Face face) {
  double best_z = 0;
  std::size_t best_count = 0;
  for (const Feature& f : part.features) {
    if (!looks_along(f, face)) continue;
    std::size_t count = 0;
    for (const Feature& g : part.features) {
      count += looks_along(g, face) && std::abs(g.position.z() - f.position.z()) < 1e-5;
    }
    if (count > best_count) {
      best_count = count;
      best_z = f.position.z();
    }
  }
  const Eigen::Vector2d middle = face_middle(part, face);
  return {middle.x(), middle.y(), best_z};
}

double taught_face_radius(const Part& part, Face face) {
  const Eigen::Vector2d middle = face_middle(part, face);
  double radius = 0;
  for (const Feature& f : part.features) {
    if (looks_along(f, face)) {
      radius = std::max(radius, (f.position.head<2>() - middle).norm() + f.radius);
    }
  }
  return radius;
}

std::optional<Rim> face_rim(const Part& part, Face face) {
  const auto* disc = std::get_if<SteppedDisc>(&part.shape);
  if (!disc) return std::nullopt;
  if (face == Face::bottom) return Rim{Eigen::Vector3d::Zero(), disc->steps.front().diameter / 2};
  double height = 0;
  for (const Step& s : disc->steps) height += s.height;
  return Rim{Eigen::Vector3d(0, 0, height), disc->steps.back().diameter / 2};
}

PartModel make_part_model(Part part) {
  PartModel model;
  model.mesh = make_mesh(part);
  model.collision_boxes = make_collision_boxes(part);
  model.mass = mass_properties(part, model.mesh);
  model.feature_distances = feature_distances(part.features);
  model.part = std::move(part);
  return model;
}

}  // namespace binpick::sim
