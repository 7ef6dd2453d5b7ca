// Field lists of the domain structs, in IDL order. The bus backends expand them into
// conversions to and from their generated types, so a field is listed once, here.
// TOPIC_TYPES lists every type that travels as a topic: (domain type, IDL scoped name).
#pragma once

#define BINPICK_FIELDS_Vector3(F) F(x) F(y) F(z)
#define BINPICK_FIELDS_Quaternion(F) F(x) F(y) F(z) F(w)
#define BINPICK_FIELDS_Pose(F) F(position) F(orientation)
#define BINPICK_FIELDS_Offset6D(F) F(tx) F(ty) F(tz) F(rx) F(ry) F(rz)
#define BINPICK_FIELDS_Point2(F) F(x) F(y)
#define BINPICK_FIELDS_Header(F) F(cell_id) F(source) F(request_id) F(stamp_ns)
#define BINPICK_FIELDS_CandidateHint(F) \
  F(candidate_id) F(part) F(model_id) F(image_px) F(angle) F(position)
#define BINPICK_FIELDS_CaptureRequest(F) F(header) F(purpose) F(hint) F(exposure) F(with_right)
#define BINPICK_FIELDS_Image(F) F(width) F(height) F(step) F(encoding) F(data)
#define BINPICK_FIELDS_StereoFrame(F) \
  F(header)                           \
  F(purpose) F(hint) F(flange_pose) F(capture_stamp_ns) F(left) F(right) F(status) F(reason)
#define BINPICK_FIELDS_Candidate(F) \
  F(id) F(part) F(model_id) F(image_px) F(angle) F(scale) F(score) F(position) F(face_normal)
#define BINPICK_FIELDS_Candidates(F) F(header) F(status) F(reason) F(items) F(surface)
#define BINPICK_FIELDS_FeatureObservation(F) \
  F(feature_id) F(left_px) F(right_px) F(position) F(fit_residual_px) F(reprojection_residual_px)
#define BINPICK_FIELDS_PoseEstimate(F) \
  F(header)                            \
  F(status)                            \
  F(reason) F(part) F(candidate_id) F(pose) F(offset) F(features) F(distance_residual) F(surface)
#define BINPICK_FIELDS_Waypoint(F) F(kind) F(flange_pose) F(gripper) F(gripper_opening) F(speed)
#define BINPICK_FIELDS_GraspPlan(F) \
  F(header) F(status) F(reason) F(grasp_id) F(vertical_approach) F(waypoints)
#define BINPICK_FIELDS_RobotCommand(F) F(header) F(kind) F(waypoints)
#define BINPICK_FIELDS_RobotCommandResult(F) F(header) F(status) F(reason) F(flange_pose)
#define BINPICK_FIELDS_RobotState(F) \
  F(cell_id)                         \
  F(instance)                        \
  F(header)                          \
  F(flange_pose)                     \
  F(moving)                          \
  F(holding_part) F(gripper_opening) F(connected) F(fault) F(fault_reason) F(last_command_id)
#define BINPICK_FIELDS_Heartbeat(F) \
  F(cell_id) F(instance) F(header) F(service) F(version) F(started_ns) F(count)
#define BINPICK_FIELDS_ServiceStatus(F) F(cell_id) F(instance) F(header) F(state) F(detail)
#define BINPICK_FIELDS_CycleEvent(F) F(header) F(pick_id) F(event) F(detail)
#define BINPICK_FIELDS_CellControl(F) F(header) F(command)
#define BINPICK_FIELDS_PickRecord(F)                                                             \
  F(cell_id)                                                                                     \
  F(pick_id)                                                                                     \
  F(header)                                                                                      \
  F(part)                                                                                        \
  F(status)                                                                                      \
  F(reason) F(grasp_id) F(grasp) F(attempts) F(pick_pose) F(offset) F(started_ns) F(finished_ns) \
      F(candidate_id) F(candidate_score) F(detect_ms) F(pose_ms) F(grasp_ms)
#define BINPICK_FIELDS_PartPose(F) F(id) F(part) F(pose)
#define BINPICK_FIELDS_World(F) \
  F(header)                     \
  F(step)                       \
  F(flange_pose)                \
  F(gripper_closed)             \
  F(held_part) F(parts) F(target_inner_cols) F(target_inner_rows) F(target_square) F(target_pose)

// Nested (non-topic) structs: X(name) for the binpick module.
#define BINPICK_NESTED_STRUCTS(X) \
  X(Vector3)                      \
  X(Quaternion)                   \
  X(Pose)                         \
  X(Offset6D)                     \
  X(Point2) X(Header) X(CandidateHint) X(Image) X(Candidate) X(FeatureObservation) X(Waypoint)

// Topic types of the binpick module: X(name).
#define BINPICK_TOPIC_TYPES(X) \
  X(CaptureRequest)            \
  X(StereoFrame)               \
  X(Candidates)                \
  X(PoseEstimate)              \
  X(GraspPlan)                 \
  X(RobotCommand)              \
  X(RobotCommandResult)        \
  X(RobotState) X(Heartbeat) X(ServiceStatus) X(CycleEvent) X(CellControl) X(PickRecord)
