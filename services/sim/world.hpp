// The physics world of binpick-sim (DESIGN §7): the pile of parts in the bin, the flange the
// Controller moves, and the part the gripper holds. No I/O: the server loop feeds it the
// controller's measured state, and world_publisher.hpp puts it on the bus.
//
// Grasping, kept simple on purpose: the tool centre point (TCP) is the flange pose times a
// fixed tool offset (default 0.2 m along flange z, between the jaws). When a close stroke ends,
// the part held is the one with one of its taught grasps (config/parts) within
// `grasp_tolerance` of the TCP (the nearest if several); if none, the one with the TCP inside
// one of its collision boxes grown by `grasp_tolerance` (the nearest by origin if several); if
// none, the one whose origin or one of whose taught grasps is nearest the TCP within
// `grasp_radius`.
// A held part moves rigidly with the flange. When an open stroke ends, the part leaves the
// physics world and the rest of the pile settles: outside the bin's footprint it counts as
// placed; inside, PileWorld cannot take a part back, so it counts as dropped (with a warning).
//
// Besides the pile, two still scenes for the preparatory stage (`binpick cell prepare`): a
// chessboard on the bin floor (calibration) and one part lying flat (reference). They have no
// physics: nothing falls, and a released part leaves the world.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "binpick/msg/types.hpp"
#include "binpick/protocol/messages.hpp"
#include "binpick/sim/part.hpp"
#include "binpick/sim/pile.hpp"

namespace binpick::sim {

struct WorldConfig {
  std::string cell_id = "cell-1";
  Eigen::Isometry3d tool_offset{Eigen::Translation3d(0, 0, 0.2)};  // TCP in the flange frame
  double grasp_tolerance = 0.005;                                  // m
  double grasp_radius = 0.02;                                      // m
};

// The calibration scene's chessboard (common/render's Chessboard frame: origin at the first
// inner corner, z into the board).
struct CalibrationTarget {
  int inner_cols = 11;
  int inner_rows = 8;
  double square = 0.012;                                   // m
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // board frame in base
};

// Where the calibration scene puts the board: face up on a 2 mm plate on the bin floor, its
// centre within 20 mm of the floor's centre and turned by up to 10 degrees (seeded), as a
// person lays it down, so that the calibration has to find it.
CalibrationTarget place_calibration_target(const Bin& bin, int inner_cols, int inner_rows,
                                           double square, std::uint64_t seed);
// Where the reference scenes put their part: lying on the floor as `lying` (its pose in the
// floor's frame: flat on its bottom face by default, the face the features are taught on;
// sim::upside_down, sim::tipped_over), within 30 mm of the floor's centre, turned about the
// floor's normal by any angle (seeded).
Eigen::Isometry3d place_reference_part(
    const Bin& bin, std::uint64_t seed,
    const Eigen::Isometry3d& lying = Eigen::Isometry3d::Identity());

struct WorldPart {
  int id = 0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // robot base frame
};

class SimWorld {
 public:
  // Builds and settles the pile (seconds for a big one); throws what PileWorld throws.
  SimWorld(PartModel model, const Bin& bin, const PileOptions& pile, WorldConfig config);
  // A still scene: parts at `part_poses` (ids from 0) and the target, if any.
  SimWorld(PartModel model, const Bin& bin, const std::vector<Eigen::Isometry3d>& part_poses,
           std::optional<CalibrationTarget> target, WorldConfig config);
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  // Follows the controller's measured flange and gripper; moves the held part along.
  void follow(const protocol::State& state);
  // A Controller::GripCheck: at the end of a gripper stroke, attaches (closed) or places
  // (open) a part; returns whether a part is held.
  bool grip(const protocol::State& state);

  Eigen::Isometry3d tool_centre_point() const { return flange_ * config_.tool_offset; }
  const Eigen::Isometry3d& flange() const { return flange_; }
  bool gripper_closed() const { return gripper_closed_; }
  std::optional<int> held() const { return held_; }
  // In the bin or on it, the held one included, by id.
  const std::vector<WorldPart>& parts() const { return parts_; }
  const Bin& bin() const { return bin_; }
  const PartModel& model() const { return model_; }
  const WorldConfig& config() const { return config_; }
  int placed() const { return placed_; }
  int dropped() const { return dropped_; }
  const std::optional<CalibrationTarget>& target() const { return target_; }
  // Whether the pile came to rest when it last settled (a still scene always is).
  bool at_rest() const { return !pile_ || pile_->pile().at_rest; }

  // Counts every change of what message() carries; `step` of the message.
  std::uint64_t version() const { return version_; }
  // Counts the changes other than the flange moving: gripper, held part, the pile.
  std::uint64_t events() const { return events_; }
  msg::sim::World message(std::int64_t stamp_ns) const;

 private:
  std::optional<int> part_at_tool_centre_point() const;
  void release();
  void refresh_parts();
  WorldPart* find(int id);

  PartModel model_;
  Bin bin_;
  WorldConfig config_;
  std::optional<PileWorld> pile_;  // none in a still scene
  std::optional<CalibrationTarget> target_;
  std::vector<WorldPart> parts_;
  Eigen::Isometry3d flange_ = Eigen::Isometry3d::Identity();
  bool gripper_closed_ = false;
  std::optional<int> held_;
  Eigen::Isometry3d grip_ = Eigen::Isometry3d::Identity();  // held part in the flange frame
  int placed_ = 0;
  int dropped_ = 0;
  std::uint64_t version_ = 0;
  std::uint64_t events_ = 0;
};

// The protocol's pose (flange in the base frame) as a transform.
Eigen::Isometry3d to_isometry(const protocol::Pose& pose);

}  // namespace binpick::sim
