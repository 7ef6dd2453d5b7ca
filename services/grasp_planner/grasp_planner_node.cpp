#include "grasp_planner_node.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "binpick/cell/cell_config.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/log/log.hpp"

namespace binpick::grasp_planner {

namespace {

std::string known_parts(const std::vector<RegisteredPart>& parts) {
  std::string names;
  for (const auto& p : parts) names += (names.empty() ? "" : ", ") + p.model->part.name;
  return names;
}

const RegisteredPart* find_part(const std::vector<RegisteredPart>& parts, const std::string& name) {
  for (const auto& p : parts) {
    if (p.model->part.name == name) return &p;
  }
  return nullptr;
}

std::vector<std::shared_ptr<const sim::PartModel>> models(
    const std::vector<RegisteredPart>& parts) {
  std::vector<std::shared_ptr<const sim::PartModel>> out;
  for (const auto& p : parts) out.push_back(p.model);
  return out;
}

}  // namespace

sim::PartModel taught_model(sim::PartModel model, const cell::PartRegistration& registration,
                            const std::string& registration_file) {
  if (registration.grasps.empty()) {
    throw config::ConfigError(registration_file, 0, "grasps",
                              "no taught grasp of part '" + registration.part +
                                  "' (teach one with binpick cell prepare)");
  }
  const Eigen::Isometry3d part_inverse = registration.reference_pose.inverse();
  model.part.grasps.clear();
  for (const cell::TaughtGrasp& taught : registration.grasps) {
    sim::Grasp g;
    g.id = taught.id;
    g.pose = part_inverse * taught.tool_in_base;
    g.opening = taught.opening;
    g.rotational_symmetry = taught.symmetry_order;
    model.part.grasps.push_back(std::move(g));
  }
  return model;
}

std::vector<RegisteredPart> load_registered_parts(const cell::CellData& data,
                                                  const std::vector<std::string>& parts) {
  const std::vector<std::string> names = parts.empty() ? data.registered_parts() : parts;
  if (names.empty()) {
    throw config::ConfigError((data.root() / "parts").string(), 0, "",
                              "no registered part (run binpick cell prepare, or give --data)");
  }
  std::vector<RegisteredPart> out;
  for (const std::string& name : names) {
    const cell::PartRegistration registration = cell::read_registration(data, name);
    sim::PartModel model = sim::make_part_model(
        sim::load_part(config::default_config_path("parts/" + name + ".yaml")));
    const Eigen::Vector3d face = sim::taught_face_centre(model.part);
    std::map<std::uint32_t, Eigen::Matrix3d> on_edge;
    for (std::size_t i = 0; i < registration.overview_models.size(); ++i) {
      const auto& m = registration.overview_models[i];
      if (m.on_edge && m.part_in_camera) {
        on_edge.emplace(static_cast<std::uint32_t>(i), m.part_in_camera->linear());
      }
    }
    out.push_back({std::make_shared<const sim::PartModel>(taught_model(
                       std::move(model), registration, data.registration_file(name).string())),
                   registration.reference_pose, face, std::move(on_edge)});
  }
  return out;
}

std::vector<grasp::KnownPart> rough_neighbours(const msg::Candidates& candidates,
                                               std::uint32_t target_id,
                                               const std::vector<RegisteredPart>& parts,
                                               const Eigen::Isometry3d& overview_camera,
                                               const sim::Bin& bin, double margin,
                                               const std::set<std::uint32_t>& skip) {
  const Eigen::Matrix3d bin_rotation = bin.pose.linear();
  const Eigen::Vector3d up = bin_rotation.col(2);
  const double min_lean_cos = std::cos(5 * std::numbers::pi / 180);  // leaning less: flat
  // A positive image angle turns the part about the camera's z (from image x towards y); seen
  // about the bin's z that is the turn with the sign of their dot product (-1 looking down).
  const double sense = overview_camera.linear().col(2).dot(up) < 0 ? -1.0 : 1.0;
  std::vector<grasp::KnownPart> out;
  for (const msg::Candidate& c : candidates.items) {
    if (c.id == target_id || skip.contains(c.id)) continue;
    if (c.id > static_cast<std::uint32_t>(std::numeric_limits<int>::max())) continue;
    const RegisteredPart* part = find_part(parts, c.part);
    if (part == nullptr) continue;
    if (!std::isfinite(c.position.x) || !std::isfinite(c.position.y) ||
        !std::isfinite(c.position.z) || !std::isfinite(c.angle)) {
      continue;
    }
    const Eigen::Vector3d position(c.position.x, c.position.y, c.position.z);
    const Eigen::Vector3d& face = part->taught_face_centre;
    if (const auto edge = part->on_edge_models.find(c.model_id);
        edge != part->on_edge_models.end()) {
      // Standing on its edge as when the model was trained, turned by the match.
      const Eigen::Vector3d x =
          bin_rotation.transpose() * overview_camera.linear() * edge->second.col(0);
      Eigen::Isometry3d at = Eigen::Isometry3d::Identity();
      at.translation() = position;
      at.linear() = bin_rotation * Eigen::AngleAxisd(std::atan2(x.y(), x.x()) + sense * c.angle,
                                                     Eigen::Vector3d::UnitZ())
                                       .toRotationMatrix();
      const Eigen::Isometry3d stance = sim::on_edge(part->model->mesh);
      out.push_back({static_cast<int>(c.id), c.part,
                     geometry::to_msg(at * Eigen::Translation3d(-(stance * face)) * stance),
                     margin});
      continue;
    }
    // The reference's heading: its x projected into the bin's floor plane (a reference
    // standing on edge has none; then the bin's x).
    const Eigen::Vector3d x = bin_rotation.transpose() * part->reference_pose.linear().col(0);
    const double heading = std::hypot(x.x(), x.y()) > 1e-6 ? std::atan2(x.y(), x.x()) : 0.0;
    Eigen::Isometry3d at = Eigen::Isometry3d::Identity();
    at.translation() = position;
    at.linear() =
        bin_rotation *
        Eigen::AngleAxisd(heading + sense * c.angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    // The face's centre, along the floor, where the candidate is.
    const Eigen::Isometry3d pose = at * Eigen::Translation3d(-face.x(), -face.y(), 0);
    // The overview cannot tell an upright part from one upside down (its underside can show
    // the same pattern): the part is also placed flipped, its underside at the matched face
    // (turned over about x, the face's centre moves to -y).
    const Eigen::Isometry3d flipped = at * Eigen::Translation3d(-face.x(), face.y(), face.z()) *
                                      Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX());
    // A face that leans (Candidate::face_normal) leans the part about its centre, both ways
    // the foreshortening allows (the normal and its mirror about the camera's axis): a part
    // leaning on a neighbour raises its rim far above a flat one's.
    const Eigen::Vector3d n(c.face_normal.x, c.face_normal.y, c.face_normal.z);
    std::vector<Eigen::Vector3d> normals{up};
    if (std::isfinite(n.squaredNorm()) && n.norm() > 0.5) {
      const Eigen::Vector3d unit = n.normalized();
      if (unit.dot(up) < min_lean_cos) {
        const Eigen::Vector3d axis = overview_camera.linear().col(2);
        normals = {unit, unit - 2 * (unit - unit.dot(axis) * axis)};
      }
    }
    const Eigen::Vector3d face_centre = position + face.z() * up;  // of both placements
    for (const Eigen::Vector3d& normal : normals) {
      const Eigen::Isometry3d lean = Eigen::Translation3d(face_centre) *
                                     Eigen::Quaterniond::FromTwoVectors(up, normal) *
                                     Eigen::Translation3d(-face_centre);
      out.push_back({static_cast<int>(c.id), c.part, geometry::to_msg(lean * pose), margin});
      out.push_back({static_cast<int>(c.id), c.part, geometry::to_msg(lean * flipped), margin});
    }
  }
  return out;
}

// Of the overview's rough position around a part standing on its edge.
constexpr double kSeenAsTargetMargin = 0.015;

std::set<std::uint32_t> seen_as_target(const msg::Candidates& candidates, std::uint32_t target_id,
                                       const Eigen::Isometry3d& target_pose,
                                       const sim::Mesh& target_mesh, const sim::Bin& bin,
                                       double margin) {
  std::set<std::uint32_t> out;
  const Eigen::Vector3d up = bin.pose.linear().col(2);
  if (std::abs(target_pose.linear().col(2).dot(up)) > std::sin(10 * std::numbers::pi / 180)) {
    return out;
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& v : target_mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  const Eigen::Isometry3d to_part = target_pose.inverse();
  for (const msg::Candidate& c : candidates.items) {
    if (c.id == target_id) continue;
    const Eigen::Vector3d p(c.position.x, c.position.y, c.position.z);
    if (!p.allFinite()) continue;
    // Along the floor only (at the target's origin's height): the candidate's height is the
    // overview's rough guess.
    const Eigen::Vector3d q = to_part * (p - up.dot(p - target_pose.translation()) * up);
    if ((q.array() >= lo.array() - margin).all() && (q.array() <= hi.array() + margin).all()) {
      out.insert(c.id);
    }
  }
  return out;
}

GraspPlannerNode::GraspPlannerNode(service::Runtime& runtime, std::vector<RegisteredPart> parts,
                                   const NodeSettings& settings)
    : runtime_(runtime),
      settings_(settings),
      parts_(std::move(parts)),
      planner_(runtime.cell().bin, models(parts_), settings.planner),
      overview_camera_(cell::overview_camera_pose(runtime.cell())),
      plans_out_(runtime.participant(), bus::topics::grasp_plan),
      robot_in_(runtime.participant(), bus::topics::robot_state,
                {.on_data =
                     [this](const msg::RobotState& s) {
                       if (s.cell_id != runtime_.cell_id()) return;
                       const std::lock_guard lock(mutex_);
                       robot_ = s;
                     }}),
      candidates_in_(
          runtime.participant(), bus::topics::candidates,
          {.on_data =
               [this](const msg::Candidates& c) {
                 if (c.header.cell_id != runtime_.cell_id()) return;
                 if (c.status != msg::Status::ok) return;
                 const std::lock_guard lock(mutex_);
                 // A new overview: every candidate lies where it was seen, and the bin's
                 // surface is the overview pair's.
                 if (!candidates_ || candidates_->header.request_id != c.header.request_id) {
                   planned_.clear();
                   surface_.clear();
                   if (settings_.measured_surface) {
                     add_surface(c.surface, c.header.request_id, "the detector's");
                   }
                 }
                 candidates_ = c;
               }}),
      estimates_in_(runtime.participant(), bus::topics::pose_estimate,
                    {.on_data = [this](const msg::PoseEstimate& e) { on_estimate(e); }}) {
  LOG_INFO << "planning for " << known_parts(parts_)
           << (settings_.others_from_candidates ? ", the other candidates as obstacles"
                                                : ", no other parts as obstacles");
}

void GraspPlannerNode::on_estimate(const msg::PoseEstimate& estimate) {
  if (estimate.header.cell_id != runtime_.cell_id()) return;  // another cell's planner answers
  const auto id = estimate.header.request_id;
  for (const auto& r : replies_) {
    if (r.header.request_id == id) {
      BINPICK_LOG(debug, id) << "repeated request: the same GraspPlan again";
      plans_out_.write(r);
      return;
    }
  }
  auto [plan, remember] = answer(estimate);
  if (!plans_out_.write(plan)) {
    BINPICK_LOG(error, id) << "GraspPlan not written";
  }
  if (!remember) return;
  replies_.push_back(std::move(plan));
  if (replies_.size() > settings_.remembered_plans) replies_.pop_front();
}

void GraspPlannerNode::add_surface(const std::vector<msg::Vector3>& points,
                                   std::uint64_t request_id, const char* whose) {
  std::size_t bad = 0;
  for (const auto& p : points) {
    const Eigen::Vector3d v(p.x, p.y, p.z);
    if (!v.allFinite()) {
      ++bad;
      continue;
    }
    surface_.push_back(v);
  }
  if (surface_.size() > settings_.max_surface_points) {
    surface_.erase(surface_.begin(),
                   surface_.end() - static_cast<std::ptrdiff_t>(settings_.max_surface_points));
  }
  if (bad > 0) {
    BINPICK_LOG(warn, request_id) << bad << " surface points not finite, left out (" << whose
                                  << " bug)";
  }
}

GraspPlannerNode::Reply GraspPlannerNode::answer(const msg::PoseEstimate& estimate) {
  const auto id = estimate.header.request_id;
  msg::GraspPlan reply;
  const auto done = [&](msg::GraspPlan plan, bool remember = true) {
    plan.header = runtime_.header(id);
    return Reply{std::move(plan), remember};
  };
  if (settings_.measured_surface) {
    const std::lock_guard lock(mutex_);
    add_surface(estimate.surface, id, "the estimator's");
  }
  if (estimate.status != msg::Status::ok) {
    reply.status = msg::Status::failed;
    reply.reason = "no pose: " + estimate.reason;
    BINPICK_LOG(info, id) << reply.reason;
    return done(reply);
  }
  if (find_part(parts_, estimate.part) == nullptr) {
    reply.status = msg::Status::rejected;
    reply.reason =
        "unknown part \"" + estimate.part + "\" (this planner has " + known_parts(parts_) + ")";
    BINPICK_LOG(warn, id) << reply.reason;
    return done(reply);
  }
  grasp::Request request;
  request.part = estimate.part;
  request.pose = estimate.pose;
  {
    const std::lock_guard lock(mutex_);
    // Busy, not refused: a planner just (re)started may not have heard the robot or the
    // overview yet, and without the other candidates it would plan blind to them. Not
    // remembered: the same estimate may get a plan after a new look.
    if (!robot_ || (settings_.others_from_candidates && !candidates_)) {
      reply.status = msg::Status::busy;
      reply.reason = !robot_ ? "not ready: no RobotState from the robot gateway yet"
                             : "not ready: no Candidates of this overview seen (restarted?)";
      BINPICK_LOG(warn, id) << reply.reason;
      return done(reply, false);
    }
    request.start = robot_->flange_pose;
    request.surface = surface_;
    if (settings_.others_from_candidates && candidates_) {
      auto skip = planned_;
      skip.merge(seen_as_target(
          *candidates_, estimate.candidate_id, geometry::from_msg(estimate.pose),
          find_part(parts_, estimate.part)->model->mesh, runtime_.cell().bin, kSeenAsTargetMargin));
      request.others =
          rough_neighbours(*candidates_, estimate.candidate_id, parts_, overview_camera_,
                           runtime_.cell().bin, settings_.rough_margin, skip);
    }
  }
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const grasp::Plan plan = planner_.plan(request);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    char timing[96];
    std::snprintf(timing, sizeof timing,
                  " (%zu attempts, %zu other parts, %zu surface points) in %.2f ms",
                  plan.attempts.size(), request.others.size(), request.surface.size(), ms);
    BINPICK_LOG(info, id) << estimate.part << " candidate " << estimate.candidate_id << ": "
                          << (plan.ok() ? "plan " : "refused: ") << plan.reason << timing;
    if (plan.ok()) {
      const std::lock_guard lock(mutex_);
      planned_.insert(estimate.candidate_id);
    }
    reply = grasp::to_message(plan);
  } catch (const std::invalid_argument& e) {
    // A bad sample (a non-finite pose, a quaternion that is not unit): the estimator's bug,
    // not a reason to stop planning.
    reply.status = msg::Status::rejected;
    reply.reason = std::string("bad input: ") + e.what();
    BINPICK_LOG(warn, id) << reply.reason;
  }
  return done(reply);
}

}  // namespace binpick::grasp_planner
