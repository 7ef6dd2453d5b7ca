#include "binpick/collision/collision.hpp"

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace binpick::collision {

namespace {

// Axis-aligned bounds of an oriented box, so that most pairs are ruled out before FCL's
// narrow phase (which costs about a microsecond a pair).
struct Bounds {
  Eigen::Vector3d min, max;
};

Bounds bounds(const Eigen::Isometry3d& pose, const Eigen::Vector3d& half_extents) {
  const Eigen::Vector3d reach = pose.linear().cwiseAbs() * half_extents;
  return {pose.translation() - reach, pose.translation() + reach};
}

bool overlap(const Bounds& a, const Bounds& b) {
  return (a.min.array() <= b.max.array()).all() && (b.min.array() <= a.max.array()).all();
}

// Lower bound of the distance between two boxes from their bounds.
double gap(const Bounds& a, const Bounds& b) {
  const Eigen::Vector3d d =
      (a.min - b.max).cwiseMax(b.min - a.max).cwiseMax(Eigen::Vector3d::Zero());
  return d.norm();
}

sim::Box box(const Eigen::Isometry3d& pose, const Eigen::Vector3d& size) {
  sim::Box b;
  b.pose = pose;
  b.half_extents = size / 2;
  return b;
}

}  // namespace

std::vector<Proxy> monitor_proxies(const GripperModel& g) {
  const double gripper_end = g.tool_offset.translation().z() - g.finger_length;
  return {{"gripper",
           box(Eigen::Isometry3d(Eigen::Translation3d(0, 0, gripper_end - g.gripper_size.z() / 2)),
               g.gripper_size)},
          {"forearm", box(Eigen::Isometry3d(Eigen::Translation3d(0, 0, -g.forearm_size.z() / 2)),
                          g.forearm_size)}};
}

std::vector<Proxy> jaw_proxies(const GripperModel& g, double opening) {
  if (!(opening >= 0)) {
    throw std::invalid_argument("jaw opening " + std::to_string(opening) + " m is negative");
  }
  // From the gripper box's end (finger_length before the TCP) to jaw_tip beyond it, along the
  // TCP's z in the flange frame.
  const Eigen::Isometry3d& tcp = g.tool_offset;
  const double length = g.finger_length + g.jaw_tip;
  const double z = -g.finger_length + length / 2;
  const double y = opening / 2 + g.jaw_thickness / 2;
  const Eigen::Vector3d size(g.jaw_width, g.jaw_thickness, length);
  return {{"jaw", box(tcp * Eigen::Translation3d(0, y, z), size)},
          {"jaw", box(tcp * Eigen::Translation3d(0, -y, z), size)}};
}

std::string Contact::text(const std::string& proxy) const {
  switch (kind) {
    case Kind::floor:
      return proxy + " touches the bin floor";
    case Kind::wall:
      return proxy + " touches bin wall " + std::to_string(index);
    case Kind::surface: {
      char at[80];
      std::snprintf(at, sizeof at, " at (%.0f, %.0f, %.0f) mm", point.x() * 1e3, point.y() * 1e3,
                    point.z() * 1e3);
      return proxy + " touches the measured surface" + at;
    }
    case Kind::part:
      break;
  }
  return proxy + " touches part " + std::to_string(index);
}

sim::Box at(const Proxy& proxy, const Eigen::Isometry3d& flange) {
  sim::Box b = proxy.box;
  b.pose = flange * proxy.box.pose;
  return b;
}

struct PartShape::Shapes {
  std::vector<std::shared_ptr<fcl::Boxd>> boxes;
};

PartShape::PartShape(const std::vector<sim::Box>& boxes)
    : boxes_(boxes), shapes_(std::make_unique<Shapes>()) {
  for (const sim::Box& b : boxes) {
    const Eigen::Vector3d size = 2 * b.half_extents;
    shapes_->boxes.push_back(std::make_shared<fcl::Boxd>(size.x(), size.y(), size.z()));
  }
}

PartShape::~PartShape() = default;

struct Obstacles::Entries {
  struct Entry {
    Contact contact;
    std::shared_ptr<const fcl::Boxd> shape;
    fcl::Transform3d pose;
    Bounds bounds;
  };
  std::vector<Entry> bin;    // floor first, then walls 1-4
  std::vector<Entry> parts;  // every part's boxes, part after part
  // A part's run of `parts` and the bounds of all its boxes: one test rules out a far part.
  struct Run {
    int id;
    std::size_t begin, end;
    Bounds bounds;
  };
  std::vector<Run> runs;
  std::vector<std::shared_ptr<const PartShape>> shapes;  // keeps the parts' boxes alive
  // The surface's points, bucketed by a square grid in the base frame's xy.
  std::unordered_map<std::int64_t, std::vector<Eigen::Vector3d>> surface;
  Bounds surface_bounds{Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()),
                        Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity())};
};

namespace {

constexpr double surface_cell = 0.01;  // m, of the surface's grid

std::int64_t surface_key(std::int64_t i, std::int64_t j) { return (i << 32) ^ (j & 0xffffffff); }

std::int64_t surface_index(double v) {
  return static_cast<std::int64_t>(std::floor(v / surface_cell));
}

// Calls visit(point) for the surface points inside `b`'s bounds, until it returns true.
template <typename Visit>
bool any_surface_point(const std::unordered_map<std::int64_t, std::vector<Eigen::Vector3d>>& grid,
                       const Bounds& b, Visit&& visit) {
  for (std::int64_t i = surface_index(b.min.x()); i <= surface_index(b.max.x()); ++i) {
    for (std::int64_t j = surface_index(b.min.y()); j <= surface_index(b.max.y()); ++j) {
      const auto it = grid.find(surface_key(i, j));
      if (it == grid.end()) continue;
      for (const Eigen::Vector3d& p : it->second) {
        if ((p.array() >= b.min.array()).all() && (p.array() <= b.max.array()).all() && visit(p)) {
          return true;
        }
      }
    }
  }
  return false;
}

}  // namespace

Obstacles::Obstacles(const sim::Bin& bin) : entries_(std::make_unique<Entries>()) {
  const std::vector<sim::Box> boxes = sim::bin_boxes(bin);
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const Eigen::Vector3d size = 2 * boxes[i].half_extents;
    const Eigen::Isometry3d pose = bin.pose * boxes[i].pose;
    Contact c;
    c.kind = i == 0 ? Contact::Kind::floor : Contact::Kind::wall;
    c.index = static_cast<int>(i);
    entries_->bin.push_back({c, std::make_shared<fcl::Boxd>(size.x(), size.y(), size.z()), pose,
                             bounds(pose, boxes[i].half_extents)});
  }
}

Obstacles::~Obstacles() = default;
Obstacles::Obstacles(Obstacles&&) noexcept = default;
Obstacles& Obstacles::operator=(Obstacles&&) noexcept = default;

void Obstacles::set_parts(const std::vector<PlacedPart>& parts) {
  auto& e = *entries_;
  e.parts.clear();
  e.runs.clear();
  e.shapes.clear();
  for (const PlacedPart& p : parts) {
    if (!p.shape) {
      throw std::invalid_argument("part " + std::to_string(p.id) + " has no collision shape");
    }
    e.shapes.push_back(p.shape);
    const auto& boxes = p.shape->boxes();
    Entries::Run run{p.id,
                     e.parts.size(),
                     e.parts.size() + boxes.size(),
                     {Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()),
                      Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity())}};
    if (!(p.margin >= 0) || !std::isfinite(p.margin)) {
      throw std::invalid_argument("part " + std::to_string(p.id) + ": margin " +
                                  std::to_string(p.margin) + " must be finite and >= 0");
    }
    for (std::size_t i = 0; i < boxes.size(); ++i) {
      const Eigen::Isometry3d pose = p.pose * boxes[i].pose;
      const Eigen::Vector3d half = boxes[i].half_extents.array() + p.margin;
      e.parts.push_back({{Contact::Kind::part, p.id},
                         p.margin > 0 ? std::make_shared<const fcl::Boxd>(
                                            2 * half.x(), 2 * half.y(), 2 * half.z())
                                      : p.shape->shapes_->boxes[i],
                         pose,
                         bounds(pose, half)});
      run.bounds.min = run.bounds.min.cwiseMin(e.parts.back().bounds.min);
      run.bounds.max = run.bounds.max.cwiseMax(e.parts.back().bounds.max);
    }
    e.runs.push_back(run);
  }
}

void Obstacles::set_surface(const std::vector<Eigen::Vector3d>& points) {
  auto& e = *entries_;
  e.surface.clear();
  e.surface_bounds = {Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()),
                      Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity())};
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d& p = points[i];
    if (!p.allFinite()) {
      throw std::invalid_argument("surface point " + std::to_string(i) + " is not finite");
    }
    e.surface[surface_key(surface_index(p.x()), surface_index(p.y()))].push_back(p);
    e.surface_bounds.min = e.surface_bounds.min.cwiseMin(p);
    e.surface_bounds.max = e.surface_bounds.max.cwiseMax(p);
  }
}

std::optional<Contact> Obstacles::contact(const sim::Box& b, const Query& q) const {
  const Eigen::Vector3d half = b.half_extents.array() + q.margin;
  const fcl::Boxd shape(2 * half.x(), 2 * half.y(), 2 * half.z());
  const Bounds box_bounds = bounds(b.pose, half);
  const auto touches = [&](const Entries::Entry& e) {
    if (!overlap(box_bounds, e.bounds)) return false;
    fcl::CollisionRequestd request;
    fcl::CollisionResultd result;
    return fcl::collide(&shape, b.pose, e.shape.get(), e.pose, request, result) > 0;
  };
  if (q.bin) {
    for (const auto& e : entries_->bin) {
      if (e.contact.kind == Contact::Kind::floor && !q.floor) continue;
      if (touches(e)) return e.contact;
    }
  }
  if (q.parts) {
    for (const auto& run : entries_->runs) {
      if ((q.except && run.id == *q.except) || !overlap(box_bounds, run.bounds)) continue;
      for (std::size_t i = run.begin; i < run.end; ++i) {
        if (touches(entries_->parts[i])) return entries_->parts[i].contact;
      }
    }
  }
  if (q.surface && overlap(box_bounds, entries_->surface_bounds)) {
    const Eigen::Isometry3d to_box = b.pose.inverse();
    Contact touched{Contact::Kind::surface, 0};
    const bool inside = any_surface_point(entries_->surface, box_bounds, [&](const auto& p) {
      touched.point = p;
      return ((to_box * p).cwiseAbs().array() <= half.array()).all();
    });
    if (inside) return touched;
  }
  return std::nullopt;
}

double Obstacles::distance(const sim::Box& b, const Query& q, double cap) const {
  const Eigen::Vector3d size = 2 * b.half_extents;
  const fcl::Boxd shape(size.x(), size.y(), size.z());
  const Bounds box_bounds = bounds(b.pose, b.half_extents);
  double best = cap;
  const auto visit = [&](const Entries::Entry& e) {
    if (best <= 0 || gap(box_bounds, e.bounds) >= best) return;
    fcl::CollisionRequestd crequest;
    fcl::CollisionResultd cresult;
    if (fcl::collide(&shape, b.pose, e.shape.get(), e.pose, crequest, cresult) > 0) {
      best = 0;
      return;
    }
    fcl::DistanceRequestd request;
    fcl::DistanceResultd result;
    const double d = fcl::distance(&shape, b.pose, e.shape.get(), e.pose, request, result);
    if (d >= 0) best = std::min(best, d);
  };
  if (q.bin) {
    for (const auto& e : entries_->bin) {
      if (e.contact.kind == Contact::Kind::floor && !q.floor) continue;
      visit(e);
    }
  }
  if (q.parts) {
    for (const auto& run : entries_->runs) {
      if ((q.except && run.id == *q.except) || gap(box_bounds, run.bounds) >= best) continue;
      for (std::size_t i = run.begin; i < run.end; ++i) visit(entries_->parts[i]);
    }
  }
  if (q.surface && best > 0) {
    const Eigen::Isometry3d to_box = b.pose.inverse();
    const Bounds reach{box_bounds.min.array() - best, box_bounds.max.array() + best};
    any_surface_point(entries_->surface, reach, [&](const auto& p) {
      const Eigen::Vector3d outside = (to_box * p).cwiseAbs() - b.half_extents;
      best = std::min(best, outside.cwiseMax(0.0).norm());
      return best <= 0;
    });
  }
  return best;
}

}  // namespace binpick::collision
