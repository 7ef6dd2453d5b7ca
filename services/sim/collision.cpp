#include "collision.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <sstream>

#include "binpick/log/log.hpp"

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
    const sim::Box box = collision::at(proxy, world_.flange());
    if (const auto c = g.obstacles.contact(box, query)) {
      // Where it happened, for the diagnosis the one-line fault leaves out.
      std::ostringstream where;
      where << std::fixed << std::setprecision(1) << c->text(proxy.name) << ": " << proxy.name
            << " box centre (" << 1e3 * box.pose.translation().transpose() << ") mm";
      for (const WorldPart& p : world_.parts()) {
        if (c->kind != collision::Contact::Kind::part || p.id != c->index) continue;
        const double tilt =
            std::acos(std::clamp(p.pose.linear()(2, 2), -1.0, 1.0)) * 180 / std::numbers::pi;
        where << ", part " << p.id << " at (" << 1e3 * p.pose.translation().transpose()
              << ") mm, its z " << tilt << " deg from the base z";
      }
      LOG_WARN << where.str();
      return c->text(proxy.name);
    }
  }
  return std::nullopt;
}

}  // namespace binpick::sim
