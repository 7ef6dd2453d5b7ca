#include "pose_estimator_node.hpp"

#include <algorithm>
#include <chrono>
#include <future>
#include <limits>
#include <optional>
#include <stdexcept>

#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/geometry/pose.hpp"
#include "binpick/log/log.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::pose_estimator {
namespace {

// The image as a CV_8UC1 view of the message's bytes, or the problem.
std::optional<std::string> grey(const msg::Image& image, const char* side, cv::Mat& out) {
  const std::string s(side);
  if (image.width == 0 || image.height == 0) return s + " image: missing";
  if (image.encoding != msg::ImageEncoding::mono8) return s + " image: not mono8";
  if (image.step < image.width ||
      image.data.size() < static_cast<std::size_t>(image.step) * image.height) {
    return s + " image: " + std::to_string(image.data.size()) + " bytes for " +
           std::to_string(image.width) + "x" + std::to_string(image.height) + " step " +
           std::to_string(image.step);
  }
  out = cv::Mat(static_cast<int>(image.height), static_cast<int>(image.width), CV_8UC1,
                const_cast<std::uint8_t*>(image.data.data()), image.step);
  return std::nullopt;
}

msg::Vector3 to_msg(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

CellModels load_cell_models(const cell::CellData& data, const NodeSettings& settings) {
  const auto& search = settings.search;
  CellModels models{.rig = pose::load_rig(data), .parts = {}, .surface = {}};
  const auto parts = data.registered_parts();
  if (parts.empty()) {
    throw config::ConfigError((data.root() / "parts").string(), 0, "",
                              "no registered part (run binpick cell prepare)");
  }
  double nearest = std::numeric_limits<double>::max(), farthest = 0;
  for (const auto& name : parts) {
    auto registration = cell::read_registration(data, name);
    for (const auto& m : registration.fine_models) {
      nearest = std::min(nearest, m.distance);
      farthest = std::max(farthest, m.distance);
    }
    auto fine_models = pose::load_fine_models(data, registration);
    auto part = sim::make_part_model(
        sim::load_part(config::default_config_path("parts/" + name + ".yaml")));
    try {
      models.parts.emplace(name, pose::PartPoseEstimator(std::move(part), std::move(registration),
                                                         std::move(fine_models), search));
    } catch (const vision::VisionError& e) {
      throw config::ConfigError(data.registration_file(name).string(), 0, "", e.what());
    }
  }
  if (auto surface = settings.surface) {
    if (surface->max_depth == 0) {
      surface->min_depth = std::max(0.05, nearest - kSurfaceDepthMargin);
      surface->max_depth = farthest + kSurfaceDepthMargin;
    }
    try {
      models.surface.emplace(models.rig, *surface);
    } catch (const std::invalid_argument& e) {
      throw config::ConfigError(data.stereo_file().string(), 0, "", e.what());
    }
  }
  return models;
}

msg::PoseEstimate estimate(CellModels& models, const msg::StereoFrame& frame,
                           const msg::Header& header) {
  msg::PoseEstimate out;
  out.header = header;
  out.part = frame.hint.part;
  out.candidate_id = frame.hint.candidate_id;
  const auto reject = [&](std::string reason) {
    out.status = msg::Status::rejected;
    out.reason = std::move(reason);
    return out;
  };
  if (frame.status != msg::Status::ok) return reject("the frame has no images: " + frame.reason);
  const auto it = models.parts.find(frame.hint.part);
  if (it == models.parts.end()) return reject("part '" + frame.hint.part + "' is not registered");
  pose::StereoView view;
  view.flange_in_base = geometry::from_msg(frame.flange_pose);
  if (auto p = grey(frame.left, "left", view.left)) return reject(*p);
  if (auto p = grey(frame.right, "right", view.right)) return reject(*p);
  const auto& position = frame.hint.position;
  pose::PoseHint hint{.position_in_base = {position.x, position.y, position.z},
                      .angle = frame.hint.angle};
  auto& estimator = it->second;
  // The overview model that found the candidate tells which face looks up, or that the part
  // stands on its edge.
  if (const auto& overview = estimator.registration().overview_models;
      frame.hint.model_id < overview.size()) {
    hint.face = pose::model_face(overview[frame.hint.model_id]);
    hint.on_edge = overview[frame.hint.model_id].on_edge;
  }
  // The surface is block-matched on the other core while the fine search runs.
  std::future<std::vector<Eigen::Vector3f>> surface;
  if (models.surface) {
    surface = std::async(std::launch::async,
                         [&] { return models.surface->measure(view.left, view.right); });
  }
  pose::PartPose result;
  try {
    result = estimator.estimate(view, models.rig, hint);
  } catch (const vision::VisionError& e) {
    out.status = msg::Status::failed;
    out.reason = std::string("fine search: ") + e.what();
    return out;
  }
  // Bad images are the frame's fault, not the search's.
  if (result.reason.find(" image: ") != std::string::npos) return reject(result.reason);
  out.status = result.ok ? msg::Status::ok : msg::Status::failed;
  out.reason = result.reason;
  const auto& features = estimator.part().part.features;
  const Eigen::Isometry3d left_in_base = view.flange_in_base * models.rig.left_in_flange;
  // With or without a pose: the planner keeps every view's surface until the next overview.
  // Images the rig does not fit leave it empty; the reply stands.
  if (surface.valid()) {
    try {
      for (const Eigen::Vector3f& p : surface.get()) {
        out.surface.push_back(to_msg(left_in_base * p.cast<double>()));
      }
    } catch (const std::invalid_argument& e) {
      LOG_WARN << "no surface: " << e.what();
    }
  }
  for (const auto& f : result.features) {
    if (!f.used) continue;
    msg::FeatureObservation o;
    for (std::size_t i = 0; i < features.size(); ++i) {
      if (features[i].id == f.id) o.feature_id = static_cast<std::uint32_t>(i);
    }
    o.left_px = {f.left_px.x(), f.left_px.y()};
    o.right_px = {f.right_px.x(), f.right_px.y()};
    o.position = to_msg(left_in_base * f.position_in_camera);
    o.fit_residual_px = f.fit_residual_px;
    o.reprojection_residual_px = f.reprojection_residual_px;
    out.features.push_back(o);
  }
  if (result.ok) {
    out.pose = geometry::to_msg(result.object.in_base);
    const auto& o = result.object.offset;
    out.offset = {o.translation.x(), o.translation.y(), o.translation.z(),
                  o.rpy.x(),         o.rpy.y(),         o.rpy.z()};
    out.distance_residual = result.distance_residual;
  }
  return out;
}

PoseEstimatorNode::PoseEstimatorNode(service::Runtime& runtime, CellModels models,
                                     const NodeSettings& settings)
    : runtime_(runtime),
      models_(std::move(models)),
      settings_(settings),
      estimates_out_(runtime.participant(), bus::topics::pose_estimate),
      frames_in_(runtime.participant(), bus::topics::stereo_frame,
                 {.on_data = [this](const msg::StereoFrame& f) { on_frame(f); }}) {}

void PoseEstimatorNode::on_frame(const msg::StereoFrame& frame) {
  if (frame.header.cell_id != runtime_.cell_id()) return;  // another cell's estimator answers
  if (frame.purpose != msg::CapturePurpose::fine) return;
  const auto id = frame.header.request_id;
  for (const auto& r : replies_) {
    if (r.header.request_id == id) {
      estimates_out_.write(r);
      return;
    }
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto reply = estimate(models_, frame, runtime_.header(id));
  const auto ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0);
  if (reply.status == msg::Status::ok) {
    BINPICK_LOG(info, id) << reply.part << " candidate " << reply.candidate_id << ": pose from "
                          << reply.features.size() << " features, distance residual "
                          << reply.distance_residual * 1e3 << " mm, " << ms.count() << " ms";
  } else {
    BINPICK_LOG(warn, id) << reply.part << " candidate " << reply.candidate_id << ": "
                          << (reply.status == msg::Status::rejected ? "rejected: " : "failed: ")
                          << reply.reason;
  }
  // Stamped when written: the estimate's compute belongs to the pose stage, not the plan's.
  reply.header.stamp_ns = service::now_ns();
  if (!estimates_out_.write(reply)) {
    BINPICK_LOG(error, id) << "PoseEstimate not written";
  }
  replies_.push_back(std::move(reply));
  if (replies_.size() > settings_.remembered_replies) replies_.pop_front();
}

}  // namespace binpick::pose_estimator
