// Collision proxies of the gripper and the robot's forearm, and the obstacles of the cell (bin
// floor and walls, parts), checked with FCL. One model for binpick-sim's on-line monitor (the
// paper's monitor, services/sim) and the grasp planner (common/grasp): the planner checks the
// same boxes, grown by its clearance, so a plan it accepts is one the monitor does not flag.
//
// Proxies, in the flange frame (z out of the flange, towards the tool): the forearm is a box
// behind the flange (negative z); the gripper a box in front of it that ends `finger_length`
// before the tool centre point (TCP). The monitor leaves the jaws out on purpose: they close
// around the part being grasped and would always touch it. The planner adds them (jaw_proxies)
// and checks them against everything but the part it grasps.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"

namespace binpick::collision {

struct GripperModel {
  // TCP in the flange frame: between the jaws, at their grip height. binpick-sim takes its
  // own from its world settings (`world.tool_offset_mm`); the planner must be given the same.
  Eigen::Isometry3d tool_offset{Eigen::Translation3d(0, 0, 0.2)};
  Eigen::Vector3d gripper_size{0.06, 0.03, 0.12};  // m, full sizes
  double finger_length = 0.06;                     // m of jaw between the gripper box and the TCP
  Eigen::Vector3d forearm_size{0.08, 0.08, 0.30};  // m, from the flange backwards
  // The jaws open and close along tool y (config/parts: the rod's jaws close across its shank,
  // which runs along tool x). Each is a box `jaw_thickness` along y, `jaw_width` along x, from
  // the gripper box down to `jaw_tip` beyond the TCP, its inner face at ±opening/2.
  double jaw_thickness = 0.010;
  double jaw_width = 0.020;
  double jaw_tip = 0.005;
  double max_opening = 0.085;  // binpick-sim's gripper.max_opening
};

// A box in some frame: the flange frame (proxies) or the base frame (what is checked).
struct Proxy {
  std::string name;  // "gripper", "forearm", "jaw"
  sim::Box box;
};

// What binpick-sim's monitor checks: the gripper box, then the forearm box.
std::vector<Proxy> monitor_proxies(const GripperModel& gripper);
// The two jaws opened to `opening` (m); std::invalid_argument for a negative opening.
std::vector<Proxy> jaw_proxies(const GripperModel& gripper, double opening);

// What a proxy touches.
struct Contact {
  enum class Kind { floor, wall, part, surface };
  Kind kind = Kind::floor;
  int index = 0;  // wall 1..4 in sim::bin_boxes order, or the part's id
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // the surface point touched [m, base frame]
  // "gripper touches the bin floor", "jaw touches bin wall 2", "forearm touches part 7",
  // "gripper touches the measured surface at (712, 80, 61) mm".
  std::string text(const std::string& proxy) const;
};

// A part's collision boxes (sim::PartModel::collision_boxes) as FCL shapes, shared by every
// placed copy of it.
class PartShape {
 public:
  explicit PartShape(const std::vector<sim::Box>& boxes);
  ~PartShape();
  PartShape(const PartShape&) = delete;
  PartShape& operator=(const PartShape&) = delete;
  const std::vector<sim::Box>& boxes() const { return boxes_; }

 private:
  friend class Obstacles;
  struct Shapes;
  std::vector<sim::Box> boxes_;
  std::unique_ptr<Shapes> shapes_;
};

struct PlacedPart {
  int id = 0;
  std::shared_ptr<const PartShape> shape;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // part frame in the base frame
  double margin = 0;  // every box grown by this [m]: a part whose pose is only roughly known
};

// The bin's floor and four walls and the parts in it, in the robot base frame.
class Obstacles {
 public:
  explicit Obstacles(const sim::Bin& bin);
  ~Obstacles();
  Obstacles(Obstacles&&) noexcept;
  Obstacles& operator=(Obstacles&&) noexcept;

  // Replaces the parts; std::invalid_argument for a part without a shape.
  void set_parts(const std::vector<PlacedPart>& parts);
  // Replaces the measured surface: points (base frame) a box must not contain, for what no
  // part model explains. std::invalid_argument for a point that is not finite.
  void set_surface(const std::vector<Eigen::Vector3d>& points);

  struct Query {
    double margin = 0;          // the box is grown by this on every side
    std::optional<int> except;  // a part id left out (the one held or grasped)
    bool bin = true;            // floor and walls
    bool floor = true;          // the floor, when `bin`
    bool parts = true;
    bool surface = true;  // the measured surface's points
  };
  // The first obstacle `box` (in the base frame) touches, in a fixed order: the floor, walls
  // 1-4, the parts in the order given, then the surface; nullopt when it touches none.
  std::optional<Contact> contact(const sim::Box& box, const Query& query) const;
  // The distance from `box` to the nearest obstacle the query admits (0 when touching), or
  // `cap` when nothing is nearer than that. The margin is ignored.
  double distance(const sim::Box& box, const Query& query, double cap) const;

 private:
  struct Entries;
  std::unique_ptr<Entries> entries_;
};

// A proxy's box (flange frame) at a flange pose (base frame).
sim::Box at(const Proxy& proxy, const Eigen::Isometry3d& flange);

}  // namespace binpick::collision
