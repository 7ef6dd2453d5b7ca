// Piles from Bullet, with the pitfalls of DESIGN §7 avoided: small margins, bin walls as separate
// static boxes, parts as compounds of boxes in their principal frame, no overlapping spawns, waves,
// a fresh world per pile, a fixed step and our own random generator.
#include "binpick/sim/pile.hpp"

#include <btBulletDynamicsCommon.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

#include "binpick/sim/random.hpp"

namespace binpick::sim {
namespace {

// Bullet's default of 4 cm would round the parts' edges away; 0.5 mm keeps contacts stable.
constexpr double collision_margin = 0.5e-3;
constexpr double linear_damping = 0.2;
constexpr double angular_damping = 0.8;
constexpr double friction = 0.5;  // steel on steel, dry
constexpr double gravity = 9.81;
// Between the bounding boxes of parts spawned together.
constexpr double spawn_clearance = 5e-3;
// Random positions tried in one layer of a wave before the next part goes a layer higher.
constexpr int spawn_tries = 50;
// A manifold point this close counts as touching.
constexpr double contact_distance = 1e-3;

// Uniformly distributed over all rotations (Shoemake, Graphics Gems III).
Eigen::Quaterniond random_rotation(Random& random) {
  const double u1 = random.uniform();
  const double a = 2 * std::numbers::pi * random.uniform();
  const double b = 2 * std::numbers::pi * random.uniform();
  const double s = std::sqrt(1 - u1);
  const double t = std::sqrt(u1);
  return Eigen::Quaterniond(t * std::cos(b), s * std::sin(a), s * std::cos(a), t * std::sin(b));
}

btVector3 to_bt(const Eigen::Vector3d& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()),
                   static_cast<btScalar>(v.z()));
}

btTransform to_bt(const Eigen::Isometry3d& pose) {
  const Eigen::Matrix3d& r = pose.linear();
  const btMatrix3x3 basis(static_cast<btScalar>(r(0, 0)), static_cast<btScalar>(r(0, 1)),
                          static_cast<btScalar>(r(0, 2)), static_cast<btScalar>(r(1, 0)),
                          static_cast<btScalar>(r(1, 1)), static_cast<btScalar>(r(1, 2)),
                          static_cast<btScalar>(r(2, 0)), static_cast<btScalar>(r(2, 1)),
                          static_cast<btScalar>(r(2, 2)));
  return btTransform(basis, to_bt(Eigen::Vector3d(pose.translation())));
}

Eigen::Isometry3d from_bt(const btTransform& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) pose.linear()(row, col) = t.getBasis()[row][col];
    pose.translation()[row] = t.getOrigin()[row];
  }
  return pose;
}

Eigen::Vector3d box_corner(const Box& box, int corner) {
  const Eigen::Vector3d sign((corner & 1) ? 1 : -1, (corner & 2) ? 1 : -1, (corner & 4) ? 1 : -1);
  return box.pose * Eigen::Vector3d(sign.cwiseProduct(box.half_extents));
}

std::string number(double value) {
  std::ostringstream s;
  s << value;
  return s.str();
}

void require(bool ok, const std::string& option, double value, const char* condition) {
  if (!ok) {
    throw std::invalid_argument(option + " must be " + condition + " (got " + number(value) + ")");
  }
}

void validate(const Bin& bin) {
  require(bin.inner_size_x > 0, "Bin.inner_size_x", bin.inner_size_x, "positive");
  require(bin.inner_size_y > 0, "Bin.inner_size_y", bin.inner_size_y, "positive");
  require(bin.wall_height > 0, "Bin.wall_height", bin.wall_height, "positive");
  require(bin.wall_thickness > 0, "Bin.wall_thickness", bin.wall_thickness, "positive");
  require(bin.floor_thickness > 0, "Bin.floor_thickness", bin.floor_thickness, "positive");
}

void validate(const PileOptions& o) {
  require(o.part_count > 0, "PileOptions.part_count", o.part_count, "positive");
  require(o.wave_size > 0, "PileOptions.wave_size", o.wave_size, "positive");
  require(o.drop_height >= 0, "PileOptions.drop_height", o.drop_height, "non-negative");
  require(o.max_wave_time > 0, "PileOptions.max_wave_time", o.max_wave_time, "positive");
  require(o.landed_speed > 0, "PileOptions.landed_speed", o.landed_speed, "positive");
  require(o.max_settle_time > 0, "PileOptions.max_settle_time", o.max_settle_time, "positive");
  require(o.rest_linear_speed > 0, "PileOptions.rest_linear_speed", o.rest_linear_speed,
          "positive");
  require(o.rest_angular_speed > 0, "PileOptions.rest_angular_speed", o.rest_angular_speed,
          "positive");
  require(o.rest_duration > 0, "PileOptions.rest_duration", o.rest_duration, "positive");
  require(o.time_step > 0, "PileOptions.time_step", o.time_step, "positive");
  require(o.solver_iterations > 0, "PileOptions.solver_iterations", o.solver_iterations,
          "positive");
  require(o.inside_tolerance >= 0, "PileOptions.inside_tolerance", o.inside_tolerance,
          "non-negative");
}

// Spawns keep each part's bounding box within the inner walls, which needs room for the part at
// any orientation: its bounding sphere.
void validate_fit(const PartModel& part, const RigidBody& body, const Bin& bin) {
  if (part.collision_boxes.empty()) {
    throw std::invalid_argument("part '" + part.part.name + "' has no collision boxes");
  }
  require(body.mass > 0, "mass of part '" + part.part.name + "'", body.mass, "positive");
  const double diameter = 2 * body.bounding_radius;
  const auto fits = [&](double size, const char* option) {
    if (size < diameter) {
      throw std::invalid_argument(std::string(option) + " (" + number(size) +
                                  " m) is too small to drop part '" + part.part.name +
                                  "' (bounding sphere " + number(diameter) + " m)");
    }
  };
  fits(bin.inner_size_x, "Bin.inner_size_x");
  fits(bin.inner_size_y, "Bin.inner_size_y");
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

bool Pile::all_inside() const {
  return escaped.empty() &&
         std::all_of(parts.begin(), parts.end(), [](const PilePart& p) { return p.inside; });
}

bool inside_bin(const std::vector<Box>& boxes, const Eigen::Isometry3d& pose, const Bin& bin,
                double tolerance) {
  const Eigen::Isometry3d in_bin = bin.pose.inverse() * pose;
  for (const Box& box : boxes) {
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d p = in_bin * box_corner(box, corner);
      if (std::abs(p.x()) > bin.inner_size_x / 2 + tolerance ||
          std::abs(p.y()) > bin.inner_size_y / 2 + tolerance || p.z() < -tolerance) {
        return false;
      }
    }
  }
  return true;
}

RigidBody rigid_body(const PartModel& part) {
  const Eigen::Vector3d com = part.mass.centre_of_mass;
  double box_mass = 0;
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  RigidBody out;
  for (const Box& box : part.collision_boxes) {
    const Eigen::Vector3d h2 = box.half_extents.cwiseAbs2();
    const double m = 8 * box.half_extents.prod();  // unit density; scaled below
    const Eigen::Vector3d own =
        m / 3 * Eigen::Vector3d(h2.y() + h2.z(), h2.x() + h2.z(), h2.x() + h2.y());
    const Eigen::Matrix3d& r = box.pose.linear();
    const Eigen::Vector3d d = box.pose.translation() - com;
    inertia += r * own.asDiagonal() * r.transpose() +
               m * (d.squaredNorm() * Eigen::Matrix3d::Identity() - d * d.transpose());
    box_mass += m;
    for (int corner = 0; corner < 8; ++corner) {
      out.bounding_radius = std::max(out.bounding_radius, (box_corner(box, corner) - com).norm());
    }
  }
  out.mass = part.mass.mass;
  if (box_mass > 0) inertia *= out.mass / box_mass;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(inertia);
  Eigen::Matrix3d axes = eigen.eigenvectors();
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);  // a rotation, not a reflection
  out.principal.linear() = axes;
  out.principal.translation() = com;
  out.inertia = eigen.eigenvalues();
  return out;
}

// Bullet puts a body to sleep after it has been slower than its sleeping thresholds for
// gDeactivationTime, a process-wide global: a pile sets it to its rest_duration while it steps
// (and restores it), so that another user of Bullet in the process cannot change the pile. Two
// threads must therefore not step piles at the same time.
class DeactivationTime {
 public:
  explicit DeactivationTime(double seconds) : saved_(gDeactivationTime) {
    gDeactivationTime = static_cast<btScalar>(seconds);
  }
  ~DeactivationTime() { gDeactivationTime = saved_; }
  DeactivationTime(const DeactivationTime&) = delete;
  DeactivationTime& operator=(const DeactivationTime&) = delete;

 private:
  btScalar saved_;
};

// One pile's Bullet world, in the bin frame.
struct PileWorld::World {
  struct Part {
    int id;
    std::unique_ptr<btRigidBody> body;
  };

  Bin bin;
  PileOptions options;
  std::vector<Box> boxes;
  RigidBody model;
  std::vector<Eigen::Vector3d> body_corners;  // of the collision boxes, in the body frame
  btDefaultCollisionConfiguration configuration;
  btCollisionDispatcher dispatcher{&configuration};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &configuration};
  std::vector<std::unique_ptr<btBoxShape>> shapes;
  btCompoundShape part_shape;
  std::vector<std::unique_ptr<btRigidBody>> statics;
  std::vector<Part> parts;  // by id
  Pile pile;

  World(const PartModel& part, const Bin& b, const PileOptions& o)
      : bin(b), options(o), boxes(part.collision_boxes), model(rigid_body(part)) {
    const Eigen::Vector3d g = bin.pose.linear().transpose() * Eigen::Vector3d(0, 0, -gravity);
    world.setGravity(to_bt(g));  // the world is the bin frame
    world.getSolverInfo().m_numIterations = options.solver_iterations;
    add_bin();
    const Eigen::Isometry3d body_in_part_inverse = model.principal.inverse();
    for (const Box& box : boxes) {
      part_shape.addChildShape(to_bt(body_in_part_inverse * box.pose), &add_box(box.half_extents));
      for (int corner = 0; corner < 8; ++corner) {
        body_corners.push_back(body_in_part_inverse * box_corner(box, corner));
      }
    }
  }

  ~World() {
    for (const Part& p : parts) world.removeRigidBody(p.body.get());
    for (const auto& s : statics) world.removeRigidBody(s.get());
  }

  btBoxShape& add_box(const Eigen::Vector3d& half_extents) {
    shapes.push_back(std::make_unique<btBoxShape>(to_bt(half_extents)));
    // btBoxShape keeps its outer size when the margin changes.
    shapes.back()->setMargin(static_cast<btScalar>(collision_margin));
    return *shapes.back();
  }

  // Floor and walls as separate static boxes: one compound bin would make every contact with it
  // compound-against-compound.
  void add_bin() {
    for (const auto& box : bin_boxes(bin)) {
      btRigidBody::btRigidBodyConstructionInfo info(0, nullptr, &add_box(box.half_extents));
      info.m_startWorldTransform.setIdentity();
      info.m_startWorldTransform.setOrigin(to_bt(box.pose.translation()));
      info.m_friction = static_cast<btScalar>(friction);
      statics.push_back(std::make_unique<btRigidBody>(info));
      statics.back()->setUserIndex(-1);
      world.addRigidBody(statics.back().get());
    }
  }

  void add_part(int id, const Eigen::Isometry3d& body_pose) {
    const btVector3 inertia = to_bt(model.inertia);
    btRigidBody::btRigidBodyConstructionInfo info(static_cast<btScalar>(model.mass), nullptr,
                                                  &part_shape, inertia);
    info.m_startWorldTransform = to_bt(body_pose);
    info.m_linearDamping = static_cast<btScalar>(linear_damping);
    info.m_angularDamping = static_cast<btScalar>(angular_damping);
    info.m_friction = static_cast<btScalar>(friction);
    auto body = std::make_unique<btRigidBody>(info);
    body->setUserIndex(id);
    body->setSleepingThresholds(static_cast<btScalar>(options.rest_linear_speed),
                                static_cast<btScalar>(options.rest_angular_speed));
    world.addRigidBody(body.get());
    parts.push_back({id, std::move(body)});
  }

  // The top of everything in the bin, in the bin frame (the floor when empty).
  double top() const {
    double z = 0;
    for (const Part& p : parts) {
      btVector3 low, high;
      p.body->getAabb(low, high);
      z = std::max(z, static_cast<double>(high.z()));
    }
    return z;
  }

  // The wave's axis-aligned bounding boxes apart from each other and above the pile, within the
  // walls, so that no part spawns inside another: random poses in a layer, and a new layer
  // above the last when a part finds no room. Boxes rather than spheres pack a layer denser, so
  // parts fall less far and hit the pile slower.
  void spawn_wave(int first_id, int count, Random& random) {
    double layer_bottom = top() + options.drop_height;
    double layer_top = layer_bottom;  // of what the layer holds
    std::vector<Eigen::AlignedBox3d> layer;
    for (int id = first_id; id < first_id + count; ++id) {
      Eigen::Isometry3d body_pose = Eigen::Isometry3d::Identity();
      Eigen::AlignedBox3d placed;
      for (bool found = false; !found;) {
        for (int attempt = 0; attempt < spawn_tries && !found; ++attempt) {
          body_pose.linear() = random_rotation(random).toRotationMatrix();
          Eigen::AlignedBox3d local;
          for (const Eigen::Vector3d& c : body_corners) local.extend(body_pose.linear() * c);
          // Non-empty ranges: the bounding sphere fits the bin (validate_fit).
          body_pose.translation() =
              Eigen::Vector3d(random.uniform(-bin.inner_size_x / 2 - local.min().x(),
                                             bin.inner_size_x / 2 - local.max().x()),
                              random.uniform(-bin.inner_size_y / 2 - local.min().y(),
                                             bin.inner_size_y / 2 - local.max().y()),
                              layer_bottom - local.min().z());
          placed = local.translated(body_pose.translation());
          const Eigen::AlignedBox3d padded(
              placed.min() - Eigen::Vector3d::Constant(spawn_clearance),
              placed.max() + Eigen::Vector3d::Constant(spawn_clearance));
          found = std::none_of(layer.begin(), layer.end(),
                               [&](const Eigen::AlignedBox3d& b) { return b.intersects(padded); });
        }
        if (!found) {
          layer_bottom = layer_top + spawn_clearance;
          layer.clear();
        }
      }
      layer.push_back(placed);
      layer_top = std::max(layer_top, placed.max().z());
      add_part(id, body_pose);
    }
  }

  // Parts below the floor have fallen past the walls: out of the world and on record.
  void remove_escaped() {
    const double below = -bin.floor_thickness - model.bounding_radius;
    for (auto it = parts.begin(); it != parts.end();) {
      if (it->body->getCenterOfMassPosition().z() < below) {
        world.removeRigidBody(it->body.get());
        pile.escaped.push_back(it->id);
        it = parts.erase(it);
      } else {
        ++it;
      }
    }
  }

  void step() {
    const auto dt = static_cast<btScalar>(options.time_step);
    world.stepSimulation(dt, 0, dt);
    pile.settle_time += options.time_step;
    remove_escaped();
  }

  std::vector<int> touching_ids() {
    std::vector<int> ids;
    for (int i = 0; i < dispatcher.getNumManifolds(); ++i) {
      const btPersistentManifold* m = dispatcher.getManifoldByIndexInternal(i);
      for (int c = 0; c < m->getNumContacts(); ++c) {
        if (m->getContactPoint(c).getDistance() < contact_distance) {
          ids.push_back(m->getBody0()->getUserIndex());
          ids.push_back(m->getBody1()->getUserIndex());
          break;
        }
      }
    }
    return ids;
  }

  // Until every part of the wave (ids from first_id) touches something and has slowed down.
  void land_wave(int first_id) {
    const double end = pile.settle_time + options.max_wave_time;
    std::vector<int> landed;
    while (pile.settle_time < end) {
      step();
      const std::vector<int> touching = touching_ids();
      bool all = true;
      for (const Part& p : parts) {
        if (p.id < first_id) continue;
        const bool touches = std::find(touching.begin(), touching.end(), p.id) != touching.end();
        if (touches && p.body->getLinearVelocity().length() < options.landed_speed) {
          if (std::find(landed.begin(), landed.end(), p.id) == landed.end()) {
            landed.push_back(p.id);
          }
        }
        all = all && std::find(landed.begin(), landed.end(), p.id) != landed.end();
      }
      if (all) return;
    }
  }

  // Asleep, or as slow as Bullet requires for sleep.
  bool quiet() const {
    return std::all_of(parts.begin(), parts.end(), [&](const Part& p) {
      return p.body->getActivationState() == ISLAND_SLEEPING ||
             (p.body->getLinearVelocity().length() < options.rest_linear_speed &&
              p.body->getAngularVelocity().length() < options.rest_angular_speed);
    });
  }

  void settle() {
    const double end = pile.settle_time + options.max_settle_time;
    double quiet_since = pile.settle_time;
    pile.at_rest = false;
    while (pile.settle_time < end) {
      step();
      if (!quiet()) {
        quiet_since = pile.settle_time;
      } else if (pile.settle_time - quiet_since >= options.rest_duration - 1e-9) {
        pile.at_rest = true;
        return;
      }
    }
  }

  void record_poses() {
    pile.parts.clear();
    const Eigen::Isometry3d part_in_body = model.principal.inverse();
    for (const Part& p : parts) {
      const Eigen::Isometry3d pose =
          bin.pose * from_bt(p.body->getCenterOfMassTransform()) * part_in_body;
      pile.parts.push_back({p.id, pose, inside_bin(boxes, pose, bin, options.inside_tolerance)});
    }
  }
};

PileWorld::PileWorld(const PartModel& part, const Bin& bin, const PileOptions& options) {
  validate(bin);
  validate(options);
  validate_fit(part, rigid_body(part), bin);
  const auto start = std::chrono::steady_clock::now();
  world_ = std::make_unique<World>(part, bin, options);
  const DeactivationTime deactivation(options.rest_duration);
  Random random(options.seed);
  for (int first = 0; first < options.part_count; first += options.wave_size) {
    world_->spawn_wave(first, std::min(options.wave_size, options.part_count - first), random);
    world_->land_wave(first);
  }
  world_->settle();
  world_->record_poses();
  world_->pile.settle_wall_ms = 1e3 * seconds_since(start);
}

PileWorld::~PileWorld() = default;
PileWorld::PileWorld(PileWorld&&) noexcept = default;
PileWorld& PileWorld::operator=(PileWorld&&) noexcept = default;

const Pile& PileWorld::pile() const { return world_->pile; }

const Pile& PileWorld::remove_and_settle(int id) {
  auto& parts = world_->parts;
  const auto it =
      std::find_if(parts.begin(), parts.end(), [id](const World::Part& p) { return p.id == id; });
  if (it == parts.end()) {
    throw std::invalid_argument("remove_and_settle: part " + std::to_string(id) +
                                " is not in the pile");
  }
  const auto start = std::chrono::steady_clock::now();
  const DeactivationTime deactivation(world_->options.rest_duration);
  world_->world.removeRigidBody(it->body.get());
  parts.erase(it);
  // Sleeping parts would hang in the air where the removed one held them.
  for (const World::Part& p : parts) p.body->activate(true);
  world_->pile.settle_time = 0;
  world_->settle();
  world_->record_poses();
  world_->pile.settle_wall_ms = 1e3 * seconds_since(start);
  return world_->pile;
}

std::vector<Box> bin_boxes(const Bin& bin) {
  const double t = bin.wall_thickness;
  const double h = bin.wall_height;
  const double x = bin.inner_size_x / 2;
  const double y = bin.inner_size_y / 2;
  const auto box = [](const Eigen::Vector3d& centre, const Eigen::Vector3d& half_extents) {
    Box b;
    b.pose.translation() = centre;
    b.half_extents = half_extents;
    return b;
  };
  return {box({0, 0, -bin.floor_thickness / 2}, {x + t, y + t, bin.floor_thickness / 2}),
          box({x + t / 2, 0, h / 2}, {t / 2, y + t, h / 2}),
          box({-x - t / 2, 0, h / 2}, {t / 2, y + t, h / 2}),
          box({0, y + t / 2, h / 2}, {x, t / 2, h / 2}),
          box({0, -y - t / 2, h / 2}, {x, t / 2, h / 2})};
}

Pile make_pile(const PartModel& part, const Bin& bin, const PileOptions& options) {
  return PileWorld(part, bin, options).pile();
}

}  // namespace binpick::sim
