// Domain structs of every topic in idl/binpick.idl and idl/sim.idl. Services use these,
// never vendor types; the bus backends convert. Conventions are the IDL's: metres,
// radians, nanoseconds since the Unix epoch, unit quaternions (x, y, z, w).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace binpick::msg {

struct Vector3 {
  double x = 0, y = 0, z = 0;
  bool operator==(const Vector3&) const = default;
};

struct Quaternion {
  double x = 0, y = 0, z = 0, w = 1;
  bool operator==(const Quaternion&) const = default;
};

struct Pose {
  Vector3 position;
  Quaternion orientation;
  bool operator==(const Pose&) const = default;
};

// The paper's 6-DOF offset: R = Rz(rz) * Ry(ry) * Rx(rx), fixed base axes.
struct Offset6D {
  double tx = 0, ty = 0, tz = 0, rx = 0, ry = 0, rz = 0;
  bool operator==(const Offset6D&) const = default;
};

struct Point2 {
  double x = 0, y = 0;
  bool operator==(const Point2&) const = default;
};

struct Header {
  std::string cell_id;
  std::string source;
  std::uint64_t request_id = 0;
  std::int64_t stamp_ns = 0;
  bool operator==(const Header&) const = default;
};

enum class CapturePurpose : std::uint32_t { overview, fine, calibration, registration, monitor };
enum class Status : std::uint32_t { ok, failed, rejected, busy };

struct CandidateHint {
  std::uint32_t candidate_id = 0;
  std::string part;
  std::uint32_t model_id = 0;
  Point2 image_px;
  double angle = 0;
  Vector3 position;
  bool operator==(const CandidateHint&) const = default;
};

struct CaptureRequest {
  Header header;
  CapturePurpose purpose = CapturePurpose::overview;
  CandidateHint hint;
  double exposure = 0;      // a multiple of the camera's base; 0: as the cell was prepared
  bool with_right = false;  // overview: the right image too
  bool operator==(const CaptureRequest&) const = default;
};

enum class ImageEncoding : std::uint32_t { mono8, mono16, bgr8 };

struct Image {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint32_t step = 0;
  ImageEncoding encoding = ImageEncoding::mono8;
  std::vector<std::uint8_t> data;
  bool operator==(const Image&) const = default;
};

struct StereoFrame {
  Header header;
  CapturePurpose purpose = CapturePurpose::overview;
  CandidateHint hint;
  Pose flange_pose;
  std::int64_t capture_stamp_ns = 0;
  Image left;
  Image right;
  Status status = Status::ok;  // not ok: no images, `reason` says why
  std::string reason;
  bool operator==(const StereoFrame&) const = default;
};

struct Candidate {
  std::uint32_t id = 0;
  std::string part;
  std::uint32_t model_id = 0;
  Point2 image_px;
  double angle = 0;
  double scale = 1;
  double score = 0;
  Vector3 position;
  Vector3 face_normal;  // unit, base frame; zero: not known
  bool operator==(const Candidate&) const = default;
};

struct Candidates {
  Header header;
  Status status = Status::ok;
  std::string reason;
  std::vector<Candidate> items;
  std::vector<Vector3> surface;  // the overview's, base frame
  bool operator==(const Candidates&) const = default;
};

struct FeatureObservation {
  std::uint32_t feature_id = 0;
  Point2 left_px;
  Point2 right_px;
  Vector3 position;
  double fit_residual_px = 0;
  double reprojection_residual_px = 0;
  bool operator==(const FeatureObservation&) const = default;
};

struct PoseEstimate {
  Header header;
  Status status = Status::ok;
  std::string reason;
  std::string part;
  std::uint32_t candidate_id = 0;
  Pose pose;
  Offset6D offset;
  std::vector<FeatureObservation> features;
  double distance_residual = 0;
  std::vector<Vector3> surface;  // measured surface points, base frame [m]
  bool operator==(const PoseEstimate&) const = default;
};

enum class GripperAction : std::uint32_t { none, open, close };
enum class WaypointKind : std::uint32_t { pre_grasp, grasp, lift, place, via };

struct Waypoint {
  WaypointKind kind = WaypointKind::via;
  Pose flange_pose;
  GripperAction gripper = GripperAction::none;
  double gripper_opening = 0;
  double speed = 0;
  bool operator==(const Waypoint&) const = default;
};

struct GraspPlan {
  Header header;
  Status status = Status::ok;
  std::string reason;
  std::uint32_t grasp_id = 0;
  bool vertical_approach = false;
  std::vector<Waypoint> waypoints;
  bool operator==(const GraspPlan&) const = default;
};

enum class RobotCommandKind : std::uint32_t { move, gripper, stop, query_state };

struct RobotCommand {
  Header header;
  RobotCommandKind kind = RobotCommandKind::move;
  std::vector<Waypoint> waypoints;
  bool operator==(const RobotCommand&) const = default;
};

// A failed RobotCommandResult whose reason starts with this: the motion was stopped on its
// path by a safety rule — the gateway's, when the sequencer fell silent, or the controller's,
// when the gateway's link dropped (DESIGN §6) — not by a collision or a fault of the robot.
// The robot stands on the planned path: the sequencer may go on with the rest of the motion,
// as a new request.
inline constexpr const char* kInterruptedMotion = "interrupted: stopped on its path";

struct RobotCommandResult {
  Header header;
  Status status = Status::ok;
  std::string reason;
  Pose flange_pose;
  bool operator==(const RobotCommandResult&) const = default;
};

struct RobotState {
  std::string cell_id;   // key
  std::string instance;  // key
  Header header;
  Pose flange_pose;
  bool moving = false;
  bool holding_part = false;
  double gripper_opening = 0;
  bool connected = false;
  bool fault = false;
  std::string fault_reason;
  std::uint64_t last_command_id = 0;
  bool operator==(const RobotState&) const = default;
};

struct Heartbeat {
  std::string cell_id;   // key
  std::string instance;  // key
  Header header;
  std::string service;
  std::string version;
  std::int64_t started_ns = 0;
  std::uint64_t count = 0;
  bool operator==(const Heartbeat&) const = default;
};

enum class ServiceState : std::uint32_t { starting, ready, degraded, stopping };

struct ServiceStatus {
  std::string cell_id;   // key
  std::string instance;  // key
  Header header;
  ServiceState state = ServiceState::starting;
  std::string detail;
  bool operator==(const ServiceStatus&) const = default;
};

struct CycleEvent {
  Header header;
  std::uint64_t pick_id = 0;
  std::string event;
  std::string detail;
  bool operator==(const CycleEvent&) const = default;
};

enum class CellCommand : std::uint32_t { start, pause, resume, stop, ack };

struct CellControl {
  Header header;
  CellCommand command = CellCommand::start;
  bool operator==(const CellControl&) const = default;
};

struct PickRecord {
  std::string cell_id;        // key
  std::uint64_t pick_id = 0;  // key
  Header header;
  std::string part;
  Status status = Status::ok;
  std::string reason;
  std::uint32_t grasp_id = 0;
  std::string grasp;
  std::uint32_t attempts = 0;
  Pose pick_pose;  // the part's estimated pose
  Offset6D offset;
  std::int64_t started_ns = 0;
  std::int64_t finished_ns = 0;
  std::uint32_t candidate_id = 0;
  double candidate_score = 0;
  double detect_ms = 0;  // compute of the last attempt's stages (binpick.idl)
  double pose_ms = 0;
  double grasp_ms = 0;
  bool operator==(const PickRecord&) const = default;
};

namespace sim {

struct PartPose {
  std::uint32_t id = 0;
  std::string part;
  Pose pose;
  bool operator==(const PartPose&) const = default;
};

struct World {
  Header header;
  std::uint64_t step = 0;
  Pose flange_pose;
  bool gripper_closed = false;
  std::int32_t held_part = -1;
  std::vector<PartPose> parts;
  std::uint32_t target_inner_cols = 0;  // 0: no calibration target
  std::uint32_t target_inner_rows = 0;
  double target_square = 0;
  Pose target_pose;
  bool operator==(const World&) const = default;
};

}  // namespace sim
}  // namespace binpick::msg
