// Piles of parts in a bin, from Bullet physics (DESIGN §7): parts dropped in waves from seeded
// random poses, settled until at rest. Deterministic for a seed on one machine: every pile gets a
// fresh single-threaded world, a fixed step and its own random generator.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <vector>

#include "binpick/sim/part.hpp"

namespace binpick::sim {

// An open box. Bin frame: origin at the centre of the floor's inner (top) face, z up out of the
// bin, x along the longer inner side. The reference bin of DESIGN §7 is the default.
struct Bin {
  double inner_size_x = 0.500;
  double inner_size_y = 0.380;
  double wall_height = 0.200;  // above the floor's inner face
  double wall_thickness = 0.010;
  double floor_thickness = 0.010;
  // The bin frame in the robot base frame, whose z is up (gravity is -z of the base); the cell's
  // configuration supplies the real one.
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

struct PileOptions {
  int part_count = 20;
  std::uint64_t seed = 1;
  // Parts spawned together; the next wave comes when this one has landed (or after
  // max_wave_time), so that parts fall onto a pile rather than into each other.
  int wave_size = 5;
  // Gap between the top of what is already in the bin and the lowest spawned part.
  double drop_height = 0.05;
  double max_wave_time = 2.0;  // simulated
  double landed_speed = 0.1;   // a part in contact and slower than this has landed [m/s]
  // Settling ends when every part stays below both speeds for rest_duration (Bullet then puts
  // them to sleep), or at max_settle_time (simulated, after the last wave). Contacts of box
  // compounds keep parts jittering at a few tenths of a rad/s, so the angular threshold is
  // Bullet's default: with 0.1 rad/s, 20 wheel hubs were not at rest after 10 s.
  double max_settle_time = 10.0;
  double rest_linear_speed = 0.05;  // m/s
  double rest_angular_speed = 1.0;  // rad/s
  double rest_duration = 0.25;
  double time_step = 1.0 / 240;
  // Of Bullet's contact solver a step (its default is 10). Piles at 6 come to rest as often and
  // lie alike (as many flat), and the solver is a third of a step's cost.
  int solver_iterations = 6;
  // Slack of the inside check for contact margins and penetration.
  double inside_tolerance = 0.002;
};

struct PilePart {
  int id = 0;                                              // spawn order, from 0
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // part frame in the robot base frame
  // Every corner of every collision box is within the inner walls and above the floor.
  bool inside = false;
};

struct Pile {
  std::vector<PilePart> parts;  // in the bin or resting on it, by id
  // Parts that fell out of the bin; they are taken out of the world and not in `parts`.
  std::vector<int> escaped;
  // Of the last settling: false when max_settle_time ended it before everything was at rest.
  bool at_rest = false;
  double settle_time = 0;     // simulated, waves included for a new pile
  double settle_wall_ms = 0;  // what computing it took

  // No part escaped and every part is inside: a pile fit for a scene.
  bool all_inside() const;
};

// A pile and the world it settled in, kept so that parts can be taken away and the rest
// re-settled. Throws std::invalid_argument naming the option for bad options. Poses carry
// Bullet's single precision (Debian's build). Bullet's sleep timer is a process-wide global
// that a pile sets while it steps: no two threads may build or re-settle piles at once.
class PileWorld {
 public:
  PileWorld(const PartModel& part, const Bin& bin = {}, const PileOptions& options = {});
  ~PileWorld();
  PileWorld(PileWorld&&) noexcept;
  PileWorld& operator=(PileWorld&&) noexcept;

  const Pile& pile() const;
  // Takes out a part (a grasped one) and settles the others; std::invalid_argument when `id`
  // is not in the pile.
  const Pile& remove_and_settle(int id);

 private:
  struct World;
  std::unique_ptr<World> world_;
};

Pile make_pile(const PartModel& part, const Bin& bin = {}, const PileOptions& options = {});

// The bin's floor and four walls as boxes in the bin frame (physics and rendering).
std::vector<Box> bin_boxes(const Bin& bin);

// Whether every corner of the part's collision boxes, at `pose` in the base frame, lies within
// the bin's inner walls and at most `tolerance` below its floor.
bool inside_bin(const std::vector<Box>& boxes, const Eigen::Isometry3d& pose, const Bin& bin,
                double tolerance);

// The body frame Bullet needs: origin at the centre of mass, axes along the principal axes of
// inertia. Inertia is of the collision boxes at uniform density (overlaps counted twice, holes
// ignored) scaled to the part's mass, about the mesh's centre of mass.
struct RigidBody {
  Eigen::Isometry3d principal = Eigen::Isometry3d::Identity();  // body frame in the part frame
  Eigen::Vector3d inertia = Eigen::Vector3d::Zero();            // principal moments [kg m²]
  double mass = 0;
  double bounding_radius = 0;  // of every box corner about the centre of mass
};
RigidBody rigid_body(const PartModel& part);

}  // namespace binpick::sim
