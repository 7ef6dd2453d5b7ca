#include "world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include "binpick/geometry/pose.hpp"
#include "binpick/log/log.hpp"

namespace binpick::sim {

Eigen::Isometry3d to_isometry(const protocol::Pose& pose) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.translation() = Eigen::Vector3d(pose.x, pose.y, pose.z);
  out.linear() = Eigen::Quaterniond(pose.qw, pose.qx, pose.qy, pose.qz).normalized().matrix();
  return out;
}

namespace {

// splitmix64: the scenes' own generator (std distributions differ between libraries).
class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed) {}
  double uniform(double lo, double hi) {
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return lo + (hi - lo) * static_cast<double>(z >> 11) * 0x1.0p-53;
  }

 private:
  std::uint64_t state_;
};

}  // namespace

CalibrationTarget place_calibration_target(const Bin& bin, int inner_cols, int inner_rows,
                                           double square, std::uint64_t seed) {
  Random random(seed ^ 0xca11b4a7e);
  CalibrationTarget t{inner_cols, inner_rows, square, Eigen::Isometry3d::Identity()};
  const double turn = random.uniform(-10, 10) * std::numbers::pi / 180;
  const Eigen::Vector3d centre(random.uniform(-0.02, 0.02), random.uniform(-0.02, 0.02), 0.002);
  // Face up: the board's z (into the board) points down the bin's z.
  const Eigen::Matrix3d rotation = (Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()))
                                       .toRotationMatrix();
  const Eigen::Vector3d half((inner_cols - 1) * square / 2, (inner_rows - 1) * square / 2, 0);
  t.pose.linear() = rotation;
  t.pose.translation() = centre - rotation * half;
  t.pose = bin.pose * t.pose;
  return t;
}

Eigen::Isometry3d place_reference_part(const Bin& bin, std::uint64_t seed,
                                       const Eigen::Isometry3d& lying) {
  Random random(seed ^ 0x7ef3e7ce);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() = Eigen::Vector3d(random.uniform(-0.03, 0.03), random.uniform(-0.03, 0.03), 0);
  pose.linear() = Eigen::AngleAxisd(random.uniform(-std::numbers::pi, std::numbers::pi),
                                    Eigen::Vector3d::UnitZ())
                      .toRotationMatrix();
  return bin.pose * pose * lying;
}

SimWorld::SimWorld(PartModel model, const Bin& bin, const PileOptions& pile, WorldConfig config)
    : model_(std::move(model)), bin_(bin), config_(std::move(config)) {
  pile_.emplace(model_, bin_, pile);
  refresh_parts();
}

SimWorld::SimWorld(PartModel model, const Bin& bin,
                   const std::vector<Eigen::Isometry3d>& part_poses,
                   std::optional<CalibrationTarget> target, WorldConfig config)
    : model_(std::move(model)), bin_(bin), config_(std::move(config)), target_(target) {
  for (std::size_t i = 0; i < part_poses.size(); ++i) {
    parts_.push_back({static_cast<int>(i), part_poses[i]});
  }
}

void SimWorld::refresh_parts() {
  parts_.clear();
  for (const PilePart& p : pile_->pile().parts) parts_.push_back({p.id, p.pose});
}

WorldPart* SimWorld::find(int id) {
  for (WorldPart& p : parts_) {
    if (p.id == id) return &p;
  }
  return nullptr;
}

void SimWorld::follow(const protocol::State& state) {
  const Eigen::Isometry3d flange = to_isometry(state.flange);
  const bool closed = state.gripper == protocol::GripperState::closed;
  if (closed != gripper_closed_) {
    gripper_closed_ = closed;
    ++events_;
    ++version_;
  }
  if (flange.isApprox(flange_, 1e-12)) return;
  flange_ = flange;
  if (held_) find(*held_)->pose = flange_ * grip_;
  ++version_;
}

bool SimWorld::grip(const protocol::State& state) {
  follow(state);
  if (gripper_closed_ && !held_) {
    if (const auto id = part_at_tool_centre_point()) {
      held_ = id;
      grip_ = flange_.inverse() * find(*id)->pose;
      ++events_;
      ++version_;
      LOG_INFO << "part " << *id << " attached";
    }
  } else if (!gripper_closed_ && held_) {
    release();
  }
  return held_.has_value();
}

std::optional<int> SimWorld::part_at_tool_centre_point() const {
  const Eigen::Vector3d tcp = tool_centre_point().translation();
  std::optional<int> taught, inside, near;
  double taught_distance = config_.grasp_tolerance;
  double inside_distance = std::numeric_limits<double>::infinity();
  double near_distance = config_.grasp_radius;
  for (const WorldPart& p : parts_) {
    const double distance = (p.pose.translation() - tcp).norm();
    // Taught grasps may put the TCP where the part has no material (inside a bore).
    double to_grasp = std::numeric_limits<double>::infinity();
    for (const Grasp& g : model_.part.grasps) {
      to_grasp = std::min(to_grasp, (p.pose * g.pose.translation() - tcp).norm());
    }
    if (to_grasp <= taught_distance) {
      taught = p.id;
      taught_distance = to_grasp;
    }
    const double near_grasp = std::min(distance, to_grasp);
    if (near_grasp <= near_distance) {
      near = p.id;
      near_distance = near_grasp;
    }
    if (distance >= inside_distance) continue;
    const Eigen::Vector3d in_part = p.pose.inverse() * tcp;
    for (const Box& box : model_.collision_boxes) {
      const Eigen::Vector3d in_box = (box.pose.inverse() * in_part).cwiseAbs();
      if ((in_box.array() <= box.half_extents.array() + config_.grasp_tolerance).all()) {
        inside = p.id;
        inside_distance = distance;
        break;
      }
    }
  }
  // The jaws where a part's grasp was taught hold that part, whatever else lies between them
  // (a rod's eye poking up through the bore they open in); else the part they close in.
  if (taught) return taught;
  return inside ? inside : near;
}

void SimWorld::release() {
  const int id = *held_;
  held_.reset();
  // Whether the part lands outside the bin is decided by the TCP over the bin's footprint.
  const Eigen::Vector3d tcp = bin_.pose.inverse() * tool_centre_point().translation();
  const bool over_bin =
      std::abs(tcp.x()) <= bin_.inner_size_x / 2 && std::abs(tcp.y()) <= bin_.inner_size_y / 2;
  if (pile_) {
    pile_->remove_and_settle(id);
    refresh_parts();
  } else {
    std::erase_if(parts_, [id](const WorldPart& p) { return p.id == id; });
  }
  if (over_bin) {
    ++dropped_;
    LOG_WARN << "part " << id << " released over the bin: the pile cannot take it back, it "
             << "leaves the world";
  } else {
    ++placed_;
    LOG_INFO << "part " << id << " placed (" << placed_ << " so far)";
  }
  ++events_;
  ++version_;
}

msg::sim::World SimWorld::message(std::int64_t stamp_ns) const {
  msg::sim::World w;
  w.header.cell_id = config_.cell_id;
  w.header.source = "binpick-sim";
  w.header.stamp_ns = stamp_ns;
  w.step = version_;
  w.flange_pose = geometry::to_msg(flange_);
  w.gripper_closed = gripper_closed_;
  w.held_part = held_ ? *held_ : -1;
  w.parts.reserve(parts_.size());
  for (const WorldPart& p : parts_) {
    w.parts.push_back(
        {static_cast<std::uint32_t>(p.id), model_.part.name, geometry::to_msg(p.pose)});
  }
  if (target_) {
    w.target_inner_cols = static_cast<std::uint32_t>(target_->inner_cols);
    w.target_inner_rows = static_cast<std::uint32_t>(target_->inner_rows);
    w.target_square = target_->square;
    w.target_pose = geometry::to_msg(target_->pose);
  }
  return w;
}

}  // namespace binpick::sim
