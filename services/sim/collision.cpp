#include "collision.hpp"

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>

#include <algorithm>

namespace binpick::sim {

namespace {

std::shared_ptr<fcl::Boxd> box_shape(const Eigen::Vector3d& size) {
  return std::make_shared<fcl::Boxd>(size.x(), size.y(), size.z());
}

bool touch(const fcl::CollisionObjectd& a, const fcl::CollisionObjectd& b) {
  fcl::CollisionRequestd request;
  fcl::CollisionResultd result;
  return fcl::collide(&a, &b, request, result) > 0;
}

}  // namespace

struct CollisionMonitor::Geometry {
  struct Shape {
    std::shared_ptr<fcl::Boxd> box;
    Eigen::Isometry3d pose;  // in the bin frame (bin) or the part frame (part boxes)
  };
  std::vector<Shape> bin;
  std::vector<Shape> part;
  double part_radius = 0;  // of every box corner about the part's origin
  Shape gripper, forearm;  // in the flange frame
};

CollisionMonitor::CollisionMonitor(const SimWorld& world, const CollisionConfig& config)
    : world_(world), config_(config), geometry_(std::make_unique<Geometry>()) {
  auto& g = *geometry_;
  for (const Box& b : bin_boxes(world.bin())) {
    g.bin.push_back({box_shape(2 * b.half_extents), b.pose});
  }
  for (const Box& b : world.model().collision_boxes) {
    g.part.push_back({box_shape(2 * b.half_extents), b.pose});
    g.part_radius = std::max(g.part_radius, b.pose.translation().norm() + b.half_extents.norm());
  }
  const double gripper_end = world.config().tool_offset.translation().z() - config.finger_length;
  g.gripper = {
      box_shape(config.gripper_size),
      Eigen::Isometry3d(Eigen::Translation3d(0, 0, gripper_end - config.gripper_size.z() / 2))};
  g.forearm = {box_shape(config.forearm_size),
               Eigen::Isometry3d(Eigen::Translation3d(0, 0, -config.forearm_size.z() / 2))};
}

CollisionMonitor::~CollisionMonitor() = default;

std::optional<std::string> CollisionMonitor::contact() const {
  const auto& g = *geometry_;
  const Eigen::Isometry3d& flange = world_.flange();
  const Geometry::Shape* proxies[] = {&g.gripper, &g.forearm};
  const char* names[] = {"gripper", "forearm"};
  for (int i = 0; i < 2; ++i) {
    const fcl::CollisionObjectd proxy(proxies[i]->box, flange * proxies[i]->pose);
    const Eigen::Vector3d centre = (flange * proxies[i]->pose).translation();
    const double proxy_radius = proxies[i]->box->side.norm() / 2;
    for (std::size_t w = 0; w < g.bin.size(); ++w) {
      const fcl::CollisionObjectd wall(g.bin[w].box, world_.bin().pose * g.bin[w].pose);
      if (touch(proxy, wall)) {
        return std::string(names[i]) +
               (w == 0 ? " touches the bin floor" : " touches bin wall " + std::to_string(w));
      }
    }
    for (const WorldPart& p : world_.parts()) {
      if (world_.held() == p.id) continue;
      // Most parts are far from the proxy: a sphere test spares FCL's narrow phase.
      if ((p.pose.translation() - centre).norm() > g.part_radius + proxy_radius) continue;
      for (const auto& s : g.part) {
        if (touch(proxy, fcl::CollisionObjectd(s.box, p.pose * s.pose))) {
          return std::string(names[i]) + " touches part " + std::to_string(p.id);
        }
      }
    }
  }
  return std::nullopt;
}

}  // namespace binpick::sim
