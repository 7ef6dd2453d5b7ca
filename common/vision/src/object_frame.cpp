#include "binpick/vision/object_frame.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include "binpick/geometry/pose.hpp"
#include "projection.hpp"

namespace binpick::vision {
namespace {

constexpr std::size_t max_observations = 16;  // 2^16 subsets are still quick to try

std::string mm(double metres) {
  char text[32];
  std::snprintf(text, sizeof text, "%.2f mm", metres * 1e3);
  return text;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// Largest distance of any point from the line through any two others (0 for fewer than 3).
double max_offset_from_line(const std::vector<Eigen::Vector3d>& p) {
  double best = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::size_t j = i + 1; j < p.size(); ++j) {
      const Eigen::Vector3d d = p[j] - p[i];
      if (d.norm() == 0) continue;
      const Eigen::Vector3d u = d.normalized();
      for (std::size_t k = 0; k < p.size(); ++k) {
        best = std::max(best, (p[k] - p[i]).cross(u).norm());
      }
    }
  }
  return best;
}

// A seen feature that survived triangulation: its model position and measured position.
struct Candidate {
  std::size_t observation = 0;
  Eigen::Vector3d model = Eigen::Vector3d::Zero();
  Eigen::Vector3d measured = Eigen::Vector3d::Zero();
};

double distance_error(const Candidate& a, const Candidate& b) {
  return std::abs((a.measured - b.measured).norm() - (a.model - b.model).norm());
}

struct Subset {
  std::vector<std::size_t> members;  // indices into the candidates
  double max_error = 0;
};

// The largest subset (three or more) whose pairwise distances all agree with the model and
// that is not collinear; among equally large ones the one that agrees best.
std::optional<Subset> largest_consistent_subset(const std::vector<Candidate>& c,
                                                const ObjectFrameOptions& options) {
  const std::size_t n = c.size();
  std::optional<Subset> best;
  for (std::uint32_t mask = 1; mask < (1u << n); ++mask) {
    const auto size = static_cast<std::size_t>(std::popcount(mask));
    if (size < 3 || (best && size < best->members.size())) continue;
    Subset s;
    bool consistent = true;
    for (std::size_t i = 0; i < n && consistent; ++i) {
      if (!(mask >> i & 1)) continue;
      for (std::size_t j : s.members) {
        s.max_error = std::max(s.max_error, distance_error(c[i], c[j]));
        if (s.max_error > options.distance_tolerance) consistent = false;
      }
      s.members.push_back(i);
    }
    if (!consistent) continue;
    std::vector<Eigen::Vector3d> model;
    for (std::size_t i : s.members) model.push_back(c[i].model);
    if (max_offset_from_line(model) < options.min_offset_from_line) continue;
    if (!best || size > best->members.size() || s.max_error < best->max_error) best = s;
  }
  return best;
}

// Stacked stereo reprojection residuals of the model features at `pose` (part in the left
// camera), and their Jacobian for the update R <- exp(w) R, t <- t + dt with (w, dt).
Eigen::VectorXd stereo_residuals(const geometry::StereoRig& rig, const Eigen::Isometry3d& pose,
                                 const std::vector<Eigen::Vector3d>& model,
                                 const std::vector<const FeatureObservation*>& seen,
                                 Eigen::MatrixXd* jacobian) {
  const Eigen::Isometry3d left_in_right = rig.right_in_left.inverse();
  Eigen::VectorXd r(4 * model.size());
  if (jacobian) jacobian->resize(4 * model.size(), 6);
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Eigen::Vector3d rotated = pose.linear() * model[i];
    const Eigen::Vector3d p = rotated + pose.translation();
    Eigen::Matrix<double, 2, 3> jl, jr;
    const auto row = static_cast<Eigen::Index>(4 * i);
    r.segment<2>(row) = detail::project(rig.left, p, jacobian ? &jl : nullptr) - seen[i]->left_px;
    r.segment<2>(row + 2) =
        detail::project(rig.right, left_in_right * p, jacobian ? &jr : nullptr) - seen[i]->right_px;
    if (jacobian) {
      Eigen::Matrix<double, 3, 6> dp;
      dp << -skew(rotated), Eigen::Matrix3d::Identity();
      jacobian->block<2, 6>(row, 0) = jl * dp;
      jacobian->block<2, 6>(row + 2, 0) = jr * left_in_right.linear() * dp;
    }
  }
  return r;
}

Eigen::Isometry3d refine_on_reprojection(const geometry::StereoRig& rig, Eigen::Isometry3d pose,
                                         const std::vector<Eigen::Vector3d>& model,
                                         const std::vector<const FeatureObservation*>& seen,
                                         int max_iterations) {
  Eigen::VectorXd r = stereo_residuals(rig, pose, model, seen, nullptr);
  for (int it = 0; it < max_iterations; ++it) {
    Eigen::MatrixXd j;
    stereo_residuals(rig, pose, model, seen, &j);
    const Eigen::Matrix<double, 6, 1> step = (j.transpose() * j).ldlt().solve(-j.transpose() * r);
    bool improved = false;
    double scale = 1;
    for (int h = 0; h < 8 && !improved; ++h, scale /= 2) {
      Eigen::Isometry3d candidate = pose;
      const Eigen::Vector3d w = scale * step.head<3>();
      if (w.norm() > 0) {
        candidate.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()) * pose.linear();
      }
      candidate.translation() += scale * step.tail<3>();
      const Eigen::VectorXd rc = stereo_residuals(rig, candidate, model, seen, nullptr);
      if (rc.squaredNorm() <= r.squaredNorm()) {
        pose = candidate;
        r = rc;
        improved = true;
      }
    }
    if (!improved || step.norm() < 1e-12) break;
  }
  return pose;
}

// The paper's frame on the three used features that span the largest triangle in the model
// (the best conditioned choice of F1, F2, F3), expressed as the part's pose.
Eigen::Isometry3d paper_pose(const std::vector<Eigen::Vector3d>& model,
                             const std::vector<Eigen::Vector3d>& measured) {
  std::size_t a = 0, b = 1, c = 2;
  double best = -1;
  for (std::size_t i = 0; i < model.size(); ++i) {
    for (std::size_t j = i + 1; j < model.size(); ++j) {
      for (std::size_t k = j + 1; k < model.size(); ++k) {
        const double area = (model[j] - model[i]).cross(model[k] - model[i]).norm();
        if (area > best) {
          best = area;
          a = i, b = j, c = k;
        }
      }
    }
  }
  const Eigen::Isometry3d in_part = three_feature_frame(model[a], model[b], model[c]);
  const Eigen::Isometry3d in_camera = three_feature_frame(measured[a], measured[b], measured[c]);
  return in_camera * in_part.inverse();
}

ObjectPose failure(ObjectPose out, PoseStatus status, std::string reason) {
  out.status = status;
  out.reason = std::move(reason);
  return out;
}

}  // namespace

Eigen::Isometry3d three_feature_frame(const Eigen::Vector3d& f1, const Eigen::Vector3d& f2,
                                      const Eigen::Vector3d& f3) {
  const double scale = std::max({(f2 - f1).norm(), (f3 - f1).norm(), 1e-300});
  const Eigen::Vector3d along = f2 - f1;
  const Eigen::Vector3d to_third = f3 - f1;
  if (along.norm() < 1e-9 * scale || along.cross(to_third).norm() < 1e-9 * scale * scale) {
    throw VisionError(
        "three_feature_frame: features F1, F2, F3 are collinear; the frame needs "
        "three features off one line");
  }
  const Eigen::Vector3d x = along.normalized();
  const Eigen::Vector3d y = (to_third - to_third.dot(x) * x).normalized();
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  frame.linear() << x, y, x.cross(y);
  frame.translation() = f1;
  return frame;
}

Eigen::Isometry3d fit_model_pose(const std::vector<Eigen::Vector3d>& model,
                                 const std::vector<Eigen::Vector3d>& measured) {
  if (model.size() != measured.size()) {
    throw VisionError("fit_model_pose: model has " + std::to_string(model.size()) +
                      " positions but measured has " + std::to_string(measured.size()));
  }
  if (model.size() < 3) {
    throw VisionError("fit_model_pose: model has " + std::to_string(model.size()) +
                      " positions; at least 3 are needed");
  }
  double extent = 0;
  for (const auto& p : model) extent = std::max(extent, (p - model[0]).norm());
  if (max_offset_from_line(model) <= 1e-9 * extent) {
    throw VisionError(
        "fit_model_pose: model positions are collinear; the rotation about their "
        "line is undetermined");
  }
  Eigen::Matrix3Xd src(3, model.size()), dst(3, measured.size());
  for (std::size_t i = 0; i < model.size(); ++i) {
    src.col(static_cast<Eigen::Index>(i)) = model[i];
    dst.col(static_cast<Eigen::Index>(i)) = measured[i];
  }
  return Eigen::Isometry3d(Eigen::umeyama(src, dst, false));
}

SixDofOffset six_dof_offset(const Eigen::Isometry3d& reference_in_base,
                            const Eigen::Isometry3d& current_in_base) {
  const Eigen::Isometry3d relative = reference_in_base.inverse() * current_in_base;  // eq. 11
  return {relative.translation(), geometry::rpy_from_rotation(relative.rotation())};
}

Eigen::Isometry3d estimated_flange_motion(const Eigen::Isometry3d& object_in_reference_flange,
                                          const Eigen::Isometry3d& object_in_current_flange) {
  return object_in_reference_flange * object_in_current_flange.inverse();  // eq. 13
}

ObjectPose estimate_object_pose(const std::vector<PartFeature>& part_features,
                                const std::vector<FeatureObservation>& observations,
                                const geometry::StereoRig& rig,
                                const Eigen::Isometry3d& flange_in_base,
                                const Eigen::Isometry3d& reference_in_base,
                                const ObjectFrameOptions& options) {
  if (part_features.size() < 3) {
    throw VisionError("estimate_object_pose: part_features has " +
                      std::to_string(part_features.size()) + " features; a frame needs 3");
  }
  std::map<std::string, Eigen::Vector3d> model;
  for (const auto& f : part_features) {
    if (!model.emplace(f.id, f.position).second) {
      throw VisionError("estimate_object_pose: part_features: id '" + f.id + "' appears twice");
    }
  }
  if (observations.size() > max_observations) {
    throw VisionError("estimate_object_pose: observations has " +
                      std::to_string(observations.size()) + " features; at most " +
                      std::to_string(max_observations) + " are tried");
  }

  ObjectPose out;
  std::vector<Candidate> candidates;
  std::map<std::string, std::size_t> seen_ids;
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const FeatureObservation& o = observations[i];
    const auto m = model.find(o.id);
    if (m == model.end()) {
      out.dropped.push_back({o.id, "not a feature of the part model"});
      continue;
    }
    if (!seen_ids.emplace(o.id, i).second) {
      out.dropped.push_back({o.id, "seen twice; the first observation is kept"});
      continue;
    }
    TriangulatedPoint t;
    try {
      t = triangulate(rig, o.left_px, o.right_px);
    } catch (const VisionError& e) {
      out.dropped.push_back({o.id, e.what()});
      continue;
    }
    if (t.residual_px > options.max_triangulation_residual_px) {
      char text[128];
      std::snprintf(text, sizeof text,
                    "left and right images disagree: triangulation residual %.2f px > %.2f px",
                    t.residual_px, options.max_triangulation_residual_px);
      out.dropped.push_back({o.id, text});
      continue;
    }
    candidates.push_back({i, m->second, t.position});
  }
  const auto id_of = [&](const Candidate& c) { return observations[c.observation].id; };
  if (candidates.size() < 3) {
    return failure(std::move(out), PoseStatus::too_few_features,
                   "3 features are needed and " + std::to_string(candidates.size()) +
                       " are usable (" + std::to_string(observations.size()) + " seen)");
  }

  const std::optional<Subset> subset = largest_consistent_subset(candidates, options);
  if (!subset) {
    std::vector<Eigen::Vector3d> all_model;
    for (const auto& c : candidates) all_model.push_back(c.model);
    const double offset = max_offset_from_line(all_model);
    if (offset < options.min_offset_from_line) {
      return failure(std::move(out), PoseStatus::collinear_features,
                     "the " + std::to_string(candidates.size()) + " usable features lie within " +
                         mm(offset) + " of one line (at least " + mm(options.min_offset_from_line) +
                         " off it needed)");
    }
    std::size_t a = 0, b = 1;
    for (std::size_t i = 0; i < candidates.size(); ++i) {
      for (std::size_t j = i + 1; j < candidates.size(); ++j) {
        if (distance_error(candidates[i], candidates[j]) >
            distance_error(candidates[a], candidates[b])) {
          a = i, b = j;
        }
      }
    }
    return failure(std::move(out), PoseStatus::distances_disagree,
                   "no 3 non-collinear features agree with the part model within " +
                       mm(options.distance_tolerance) + " (worst: " + id_of(candidates[a]) + "-" +
                       id_of(candidates[b]) + " off by " +
                       mm(distance_error(candidates[a], candidates[b])) + ")");
  }

  std::vector<bool> used(candidates.size(), false);
  for (std::size_t i : subset->members) used[i] = true;
  std::vector<std::size_t> members;
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    if (used[i]) {
      members.push_back(i);
      continue;
    }
    // Name the used feature it disagrees with most: that is the distance an operator checks.
    std::size_t worst = subset->members.front();
    for (std::size_t j : subset->members) {
      if (distance_error(candidates[i], candidates[j]) >
          distance_error(candidates[i], candidates[worst])) {
        worst = j;
      }
    }
    out.dropped.push_back(
        {id_of(candidates[i]), "distance to " + id_of(candidates[worst]) + " is off by " +
                                   mm(distance_error(candidates[i], candidates[worst])) +
                                   " from the part model (tolerance " +
                                   mm(options.distance_tolerance) + ")"});
  }

  // Distances that agree within millimetres can still hold a feature measured a pixel off
  // (a rim partly hidden by its hole's wall, fitted off-centre): at the pose it misses its
  // images by more than a right one does, and pulls the pose with it. The worst such is
  // left out, and the pose fitted again, while more than three remain.
  std::vector<Eigen::Vector3d> used_model, used_measured;
  std::vector<const FeatureObservation*> used_seen;
  Eigen::VectorXd r;
  for (;;) {
    used_model.clear();
    used_measured.clear();
    used_seen.clear();
    for (std::size_t i : members) {
      used_model.push_back(candidates[i].model);
      used_measured.push_back(candidates[i].measured);
      used_seen.push_back(&observations[candidates[i].observation]);
    }
    switch (options.method) {
      case FrameMethod::paper_three_features:
        out.in_camera = paper_pose(used_model, used_measured);
        break;
      case FrameMethod::least_squares:
        out.in_camera = fit_model_pose(used_model, used_measured);
        break;
      case FrameMethod::stereo_refined:
        out.in_camera = refine_on_reprojection(rig, fit_model_pose(used_model, used_measured),
                                               used_model, used_seen, options.max_iterations);
        break;
    }
    r = stereo_residuals(rig, out.in_camera, used_model, used_seen, nullptr);
    out.reprojection_residual_px.clear();
    for (std::size_t i = 0; i < members.size(); ++i) {
      out.reprojection_residual_px.push_back(
          std::sqrt(r.segment<4>(static_cast<Eigen::Index>(4 * i)).squaredNorm() / 2));
    }
    const auto worst = static_cast<std::size_t>(
        std::max_element(out.reprojection_residual_px.begin(), out.reprojection_residual_px.end()) -
        out.reprojection_residual_px.begin());
    const double miss_px = out.reprojection_residual_px[worst];
    if (members.size() <= 3 || miss_px <= options.max_feature_reprojection_px) break;
    char text[128];
    std::snprintf(text, sizeof text, "misses its images at the pose by %.2f px (tolerance %.2f px)",
                  miss_px, options.max_feature_reprojection_px);
    out.dropped.push_back({id_of(candidates[members[worst]]), text});
    members.erase(members.begin() + static_cast<std::ptrdiff_t>(worst));
  }
  out.max_distance_error = 0;
  for (std::size_t a = 0; a < members.size(); ++a) {
    out.features_used.push_back(id_of(candidates[members[a]]));
    out.fit_residual.push_back((out.in_camera * used_model[a] - used_measured[a]).norm());
    for (std::size_t b = a + 1; b < members.size(); ++b) {
      out.max_distance_error = std::max(
          out.max_distance_error, distance_error(candidates[members[a]], candidates[members[b]]));
    }
  }
  out.rms_reprojection_px = std::sqrt(r.squaredNorm() / static_cast<double>(r.size() / 2));
  out.in_base = flange_in_base * rig.left_in_flange * out.in_camera;  // eq. 10
  out.offset = six_dof_offset(reference_in_base, out.in_base);
  return out;
}

}  // namespace binpick::vision
