#include "collision.hpp"

namespace binpick::sim {

struct CollisionMonitor::Geometry {
  collision::Obstacles obstacles;
  std::shared_ptr<const collision::PartShape> part;
  std::vector<collision::Proxy> proxies;  // gripper, then forearm
  // Rebuilt at every check from the world's parts; a member so that its storage is reused.
  std::vector<collision::PlacedPart> placed;
};

CollisionMonitor::CollisionMonitor(const SimWorld& world, const CollisionConfig& config)
    : world_(world) {
  CollisionConfig gripper = config;
  gripper.tool_offset = world.config().tool_offset;
  geometry_ = std::make_unique<Geometry>(
      collision::Obstacles(world.bin()),
      std::make_shared<collision::PartShape>(world.model().collision_boxes),
      collision::monitor_proxies(gripper), std::vector<collision::PlacedPart>{});
}

CollisionMonitor::~CollisionMonitor() = default;

std::optional<std::string> CollisionMonitor::contact() const {
  auto& g = *geometry_;
  g.placed.clear();
  for (const WorldPart& p : world_.parts()) g.placed.push_back({p.id, g.part, p.pose});
  // The parts move between checks: the obstacles follow the world's, so contact() stays const.
  g.obstacles.set_parts(g.placed);
  collision::Obstacles::Query query;
  query.except = world_.held();
  for (const auto& proxy : g.proxies) {
    if (const auto c = g.obstacles.contact(collision::at(proxy, world_.flange()), query)) {
      return c->text(proxy.name);
    }
  }
  return std::nullopt;
}

}  // namespace binpick::sim
