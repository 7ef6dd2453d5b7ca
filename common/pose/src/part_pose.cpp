#include "binpick/pose/part_pose.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "binpick/calib/calib_io.hpp"
#include "binpick/config/config.hpp"
#include "binpick/pose/edge_stance.hpp"
#include "binpick/pose/face_rim.hpp"
#include "binpick/vision/triangulation.hpp"
#include "stereo_features.hpp"

namespace binpick::pose {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

// The first pass predicts features through the 2D match, which cannot follow features off the
// plane its affine map fits (a hub's bore 35 mm above its flange): a wider radial search.
constexpr double kMatchPredictionMarginPx = 10;
constexpr double kMatchPredictionCoverage = 0.5;
// Features of the two faces closer than this are one place of the part.
constexpr double kSamePlace = 1e-4;  // [m]
// Face rims of radii closer than this lie in one outline: neither tells the faces apart.
constexpr double kRimsApart = 5e-3;  // [m]
// The inner rim's edge along this share of it: its face looks up; along at most the other:
// it is plain face, the other face looks up; between, the rim does not tell.
constexpr double kRimShown = 0.35;
constexpr double kRimPlain = 0.15;

cv::Rect square_roi(const Eigen::Vector2d& centre, double radius, const cv::Size& image) {
  const int r = static_cast<int>(std::ceil(radius));
  const cv::Rect roi(static_cast<int>(std::lround(centre.x())) - r,
                     static_cast<int>(std::lround(centre.y())) - r, 2 * r + 1, 2 * r + 1);
  return roi & cv::Rect({0, 0}, image);
}

std::string failure_reason(const vision::ObjectPose& pose) {
  switch (pose.status) {
    case vision::PoseStatus::ok:
      return {};
    case vision::PoseStatus::too_few_features:
      return "too few features: " + pose.reason;
    case vision::PoseStatus::collinear_features:
      return "features collinear: " + pose.reason;
    case vision::PoseStatus::distances_disagree:
      return "feature set failed validation: " + pose.reason;
  }
  return pose.reason;
}

// The part's pose the left match implies, a seed for PnP: as in the reference view the fine
// models were taught from (`taught_in_left`), turned about the optical axis by the match's
// angle, its origin on the ray of the match's origin at the depth its scale gives.
Eigen::Isometry3d match_pose(const vision::Match& match, const cell::RegisteredModel& model,
                             const Eigen::Isometry3d& taught_in_left,
                             const geometry::CameraModel& camera) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(match.angle_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                  model.part_in_camera.value_or(taught_in_left).linear();
  const Eigen::Vector2d ray = vision::undistort_normalized(camera, {match.x_px, match.y_px});
  pose.translation() = Eigen::Vector3d(ray.x(), ray.y(), 1) * model.distance / match.scale;
  return pose;
}

// The part's pose from its features in the left image alone (PnP), to predict them in the
// right image when the right match fails; nullopt with fewer than 4 (3 points leave up to
// four poses). Started from `seed` (match_pose): from the image alone a near-planar feature
// set also fits mirrored, tilted the other way or facing away, and the solver would take
// whichever the algebra gives first.
std::optional<Eigen::Isometry3d> left_image_pose(const std::vector<detail::Measured>& measured,
                                                 const sim::Part& part,
                                                 const geometry::CameraModel& camera,
                                                 const Eigen::Isometry3d& seed) {
  std::vector<cv::Point3d> model;
  std::vector<cv::Point2d> image;
  for (std::size_t i = 0; i < measured.size(); ++i) {
    if (!measured[i].result.found_left) continue;
    const auto& p = part.features[i].position;
    model.emplace_back(p.x(), p.y(), p.z());
    image.emplace_back(measured[i].result.left_px.x(), measured[i].result.left_px.y());
  }
  if (model.size() < 4) return std::nullopt;
  const cv::Matx33d k(camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  const cv::Mat distortion(camera.distortion, false);
  cv::Matx33d seed_rotation;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) seed_rotation(a, b) = seed.linear()(a, b);
  }
  cv::Vec3d rvec, tvec(seed.translation().x(), seed.translation().y(), seed.translation().z());
  cv::Rodrigues(seed_rotation, rvec);
  if (!cv::solvePnP(model, image, k, distortion, rvec, tvec, true, cv::SOLVEPNP_ITERATIVE)) {
    return std::nullopt;
  }
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) pose.linear()(a, b) = r(a, b);
    pose.translation()[a] = tvec[a];
  }
  if (pose.translation().z() <= 0) return std::nullopt;
  return pose;
}

// A face hypothesis measured: the validated frame and the features as measured for it.
struct FaceFit {
  vision::ObjectPose pose;
  std::vector<detail::Measured> measured;
};

// The z of the plane most of one face's features lie in (sim::taught_face_centre's), or
// nullopt when the part declares no feature on that face.
std::optional<double> face_plane(const sim::Part& part, sim::Face face) {
  const double up = face == sim::Face::top ? 1 : -1;
  const bool any = std::any_of(part.features.begin(), part.features.end(),
                               [up](const sim::Feature& f) { return up * f.normal.z() > 0.999; });
  if (!any) return std::nullopt;
  return sim::taught_face_centre(part, face).z();
}

// The part turned over about its x axis, its bottom face's plane where its top face's was: the
// pose of a part lying upside down whose bottom face the top face's features were matched to
// (a coplanar, mirror-symmetric set such as a hole circle fits either face). nullopt when the
// part declares no bottom-face feature.
std::optional<Eigen::Isometry3d> turned_over(const sim::Part& part) {
  const auto top = face_plane(part, sim::Face::top);
  const auto bottom = face_plane(part, sim::Face::bottom);
  if (!top || !bottom) return std::nullopt;
  return Eigen::Translation3d(0, 0, *top) *
         Eigen::AngleAxisd(std::numbers::pi, Eigen::Vector3d::UnitX()) *
         Eigen::Translation3d(0, 0, -*bottom);
}

// Whether feature `id`, of a part with both faces' features, tells them apart: the part turned
// over puts it where the other face has none (the hub's bore; not its hole circle).
bool tells_faces_apart(const sim::Part& part, const std::string& id) {
  const auto turn = turned_over(part);
  const auto& fs = part.features;
  const auto f =
      std::find_if(fs.begin(), fs.end(), [&](const sim::Feature& g) { return g.id == id; });
  if (!turn || f == fs.end()) return false;
  const bool top = f->normal.z() > 0;
  const Eigen::Vector3d turned = (top ? turn->inverse() : *turn) * f->position;
  return std::none_of(fs.begin(), fs.end(), [&](const sim::Feature& g) {
    return (g.normal.z() > 0) != top && (g.position - turned).norm() < kSamePlace;
  });
}

}  // namespace

geometry::StereoRig load_rig(const cell::CellData& data) {
  auto rig = calib::read_stereo_file(data.stereo_file().string());
  rig.left_in_flange = calib::read_hand_eye_file(data.hand_eye_file().string());
  return rig;
}

std::vector<vision::ShapeModel> load_fine_models(const cell::CellData& data,
                                                 const cell::PartRegistration& registration) {
  std::vector<vision::ShapeModel> models;
  for (const auto& m : registration.fine_models) {
    const auto path = data.part_folder(registration.part) / m.file;
    try {
      models.push_back(vision::load_shape_model(path.string()));
    } catch (const vision::VisionError& e) {
      throw config::ConfigError(path.string(), 0, "", e.what());
    }
  }
  return models;
}

sim::Face face_seen(const Eigen::Isometry3d& part_in_camera) {
  return part_in_camera.linear()(2, 2) > 0 ? sim::Face::bottom : sim::Face::top;
}

sim::Face model_face(const cell::RegisteredModel& model) {
  return model.part_in_camera ? face_seen(*model.part_in_camera) : sim::Face::top;
}

int feature_symmetry(const sim::Part& part) {
  const auto& fs = part.features;
  const bool all_on_axis = std::all_of(fs.begin(), fs.end(), [](const sim::Feature& f) {
    return f.position.head<2>().norm() < 1e-4;
  });
  if (all_on_axis) return 0;
  // The largest n for which turning the part by 360°/n maps every feature onto one of its kind.
  for (int n = 12; n >= 2; --n) {
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(2 * std::numbers::pi / n, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const bool maps = std::all_of(fs.begin(), fs.end(), [&](const sim::Feature& f) {
      return std::any_of(fs.begin(), fs.end(), [&](const sim::Feature& g) {
        return g.kind == f.kind && std::abs(g.radius - f.radius) < 1e-5 &&
               (g.position - turn * f.position).norm() < 1e-4 &&
               (g.normal - turn * f.normal).norm() < 1e-4;
      });
    });
    if (maps) return n;
  }
  return 1;
}

PartPoseEstimator::PartPoseEstimator(sim::PartModel part, cell::PartRegistration registration,
                                     std::vector<vision::ShapeModel> fine_models,
                                     FineSearchOptions options)
    : part_(std::move(part)),
      registration_(std::move(registration)),
      models_(std::move(fine_models)),
      options_(std::move(options)),
      part_features_(detail::part_features(part_.part)),
      symmetry_(feature_symmetry(part_.part)),
      faces_told_by_features_(
          std::any_of(part_.part.features.begin(), part_.part.features.end(),
                      [&](const sim::Feature& f) { return tells_faces_apart(part_.part, f.id); })) {
  const auto top = sim::face_rim(part_.part, sim::Face::top);
  const auto bottom = sim::face_rim(part_.part, sim::Face::bottom);
  if (!faces_told_by_features_ && top && bottom &&
      std::abs(top->radius - bottom->radius) > kRimsApart) {
    inner_rim_ = top->radius < bottom->radius ? std::pair{sim::Face::top, *top}
                                              : std::pair{sim::Face::bottom, *bottom};
  }
  if (std::any_of(registration_.overview_models.begin(), registration_.overview_models.end(),
                  [](const cell::RegisteredModel& m) { return m.on_edge; })) {
    edge_stance_ = std::make_shared<const EdgeStance>(part_);
  }
  if (models_.empty()) throw vision::VisionError("registration: no fine model");
  if (models_.size() != registration_.fine_models.size()) {
    throw vision::VisionError("registration: " + std::to_string(registration_.fine_models.size()) +
                              " fine models registered, " + std::to_string(models_.size()) +
                              " given");
  }
  for (const auto& m : registration_.fine_models) {
    if (m.distance <= 0) throw vision::VisionError("registration: model " + m.file + ": distance");
    for (const auto& f : m.features) {
      const bool known = std::any_of(part_.part.features.begin(), part_.part.features.end(),
                                     [&](const sim::Feature& p) { return p.id == f.id; });
      if (!known) {
        throw vision::VisionError("registration: model " + m.file + ": feature '" + f.id +
                                  "' is not one of part " + part_.part.name + "'s");
      }
    }
  }
  for (std::size_t i = 0; i < models_.size(); ++i) {
    single_models_.push_back({models_[i]});
    for (auto* group :
         {&face_models_[static_cast<std::size_t>(model_face(registration_.fine_models[i]))],
          &all_models_}) {
      group->models.push_back(models_[i]);
      group->index.push_back(i);
    }
  }
}

PartPose PartPoseEstimator::estimate(const StereoView& view, const geometry::StereoRig& rig,
                                     const PoseHint& hint) {
  const auto t0 = std::chrono::steady_clock::now();
  PartPose out;
  const auto finish = [&] {
    out.stage_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return out;
  };
  if (auto p = detail::image_problem(view.left, rig.left, "left")) {
    out.reason = *p;
    return finish();
  }
  if (auto p = detail::image_problem(view.right, rig.right, "right")) {
    out.reason = *p;
    return finish();
  }
  const Eigen::Isometry3d left_in_base = view.flange_in_base * rig.left_in_flange;
  if (hint.on_edge && edge_stance_) {
    // The reference part lay flat on the floor: its frame's z = 0 is the floor.
    EdgeStanceFitOptions edge;
    Eigen::Isometry3d floor = registration_.reference_pose;
    if (options_.bin) {
      floor = options_.bin->pose;
      edge.floor_half_size = {options_.bin->inner_size_x / 2, options_.bin->inner_size_y / 2};
    }
    const auto fit = fit_edge_stance(view, rig, *edge_stance_, floor, hint.position_in_base, edge);
    out.ok = fit.ok;
    out.reason = fit.reason;
    if (fit.ok) {
      out.object.in_base = fit.part_in_base;
      out.object.in_camera = left_in_base.inverse() * fit.part_in_base;
      out.object.offset = vision::six_dof_offset(registration_.reference_pose, fit.part_in_base);
    }
    return finish();
  }
  const Eigen::Vector3d hint_in_left = left_in_base.inverse() * hint.position_in_base;
  if (hint_in_left.z() < 0.05) {
    out.reason = "the candidate hint is not in front of the left camera";
    return finish();
  }

  // Left: around the hint's projection, at the scales its depth allows.
  vision::SearchOptions left_search;
  left_search.roi =
      square_roi(geometry::project(rig.left, hint_in_left),
                 rig.left.fx * options_.search_radius / hint_in_left.z(), view.left.size());
  if (left_search.roi.empty()) {
    out.reason = "the candidate hint projects outside the left image";
    return finish();
  }
  if (options_.angle_window_deg > 0 && hint.angle) {
    left_search.angle_start_deg = *hint.angle / kDeg - options_.angle_window_deg / 2;
    left_search.angle_extent_deg = options_.angle_window_deg;
  }
  left_search.min_score = options_.min_score;
  left_search.max_tilt_deg = options_.max_tilt_deg;
  left_search.polarity = options_.polarity;
  left_search.num_matches = 1;
  left_search.threads = options_.threads;
  // The hinted face's models first (half the search), the other face's only without a match;
  // without a hint all at once.
  std::array<const ModelGroup*, 2> groups = {&all_models_, nullptr};
  if (hint.face) {
    const auto first = static_cast<std::size_t>(*hint.face);
    groups = {&face_models_[first], &face_models_[1 - first]};
  }
  std::vector<vision::Match> left;
  for (const ModelGroup* group : groups) {
    if (group == nullptr || group->models.empty()) continue;
    double scale_min = 1e9, scale_max = 0;
    for (const std::size_t i : group->index) {
      const double scale = registration_.fine_models[i].distance / hint_in_left.z();
      scale_min = std::min(scale_min, scale);
      scale_max = std::max(scale_max, scale);
    }
    left_search.scale_min = scale_min * (1 - options_.depth_tolerance);
    left_search.scale_max = scale_max * (1 + options_.depth_tolerance);
    left = matcher_.find(view.left, group->models, left_search);
    if (left.empty()) continue;
    left.front().model_id =
        static_cast<int>(group->index[static_cast<std::size_t>(left.front().model_id)]);
    break;
  }
  if (left.empty()) {
    out.reason = "part not found in left image";
    return finish();
  }
  out.left_match = left.front();
  const auto model_index = static_cast<std::size_t>(out.left_match.model_id);
  const auto& registered = registration_.fine_models[model_index];

  // Right: where the left match's origin lies at the depth its scale says. The part is cut
  // off at the other side of the right image than in the left, so of a symmetric part's
  // equivalent angles another may score best there: the match is turned back by whole
  // symmetry steps to the left's angle, so that both images keep one feature identity.
  const double depth = registered.distance / out.left_match.scale;
  const Eigen::Vector2d origin_ray =
      vision::undistort_normalized(rig.left, {out.left_match.x_px, out.left_match.y_px});
  const Eigen::Vector3d origin_in_right =
      rig.right_in_left.inverse() * (Eigen::Vector3d(origin_ray.x(), origin_ray.y(), 1) * depth);
  const double disparity = rig.right.fx * rig.right_in_left.translation().norm() / depth;
  vision::SearchOptions right_search = left_search;
  right_search.roi =
      square_roi(geometry::project(rig.right, origin_in_right),
                 std::max(30.0, disparity * options_.depth_tolerance), view.right.size());
  const double step_deg = symmetry_ > 0 ? 360.0 / symmetry_ : 360.0;
  if (symmetry_ == 1 || options_.right_angle_window_deg >= step_deg) {
    right_search.angle_start_deg = out.left_match.angle_deg - options_.right_angle_window_deg / 2;
    right_search.angle_extent_deg = std::min(360.0, options_.right_angle_window_deg);
  } else {
    right_search.angle_start_deg = -180;
    right_search.angle_extent_deg = 360;
  }
  right_search.scale_min = out.left_match.scale * 0.9;
  right_search.scale_max = out.left_match.scale * 1.1;
  right_search.min_score = options_.right_min_score;
  const auto right = right_search.roi.empty()
                         ? std::vector<vision::Match>{}
                         : matcher_.find(view.right, single_models_[model_index], right_search);
  // A part at the fine view's border may be cut off too much in the right image to match;
  // its features are then predicted from the left image alone (below).
  bool right_found = !right.empty();
  if (right_found) {
    out.right_match = right.front();
    if (symmetry_ != 1) {
      const double turn =
          symmetry_ == 0
              ? out.right_match.angle_deg - out.left_match.angle_deg
              : step_deg *
                    std::round((out.right_match.angle_deg - out.left_match.angle_deg) / step_deg);
      const double c = std::cos(turn * kDeg), s = std::sin(turn * kDeg);
      out.right_match.transform = out.right_match.transform * cv::Matx22d(c, s, -s, c);
      out.right_match.angle_deg -= turn;
    }
    right_found = std::abs(out.right_match.angle_deg - out.left_match.angle_deg) <=
                  options_.right_angle_window_deg / 2;
  }

  // First pass: the features where the matches put them.
  auto circle = options_.circle;
  circle.search_margin_px = std::max(circle.search_margin_px, kMatchPredictionMarginPx);
  // A tilted hole shows its inner wall on one side; predicted from the 2D match the radial
  // search meets the rim there less often than from a pose, so the first pass takes less.
  circle.min_edge_coverage = std::min(circle.min_edge_coverage, kMatchPredictionCoverage);
  std::vector<detail::Measured> measured(part_.part.features.size());
  detail::for_each_feature(measured.size(), options_.threads, [&](std::size_t i) {
    const auto& f = part_.part.features[i];
    detail::Measured& m = measured[i];
    m.result.id = f.id;
    const auto in_model = std::find_if(registered.features.begin(), registered.features.end(),
                                       [&](const cell::FeatureInModel& r) { return r.id == f.id; });
    if (f.kind != sim::FeatureKind::circle) {
      m.result.problem = "pattern features are not measured (circle features only)";
    } else if (in_model == registered.features.end() || in_model->radius_px <= 0) {
      m.result.problem = "not in the matched model";
    } else {
      const auto predict = [&](const vision::Match& match) {
        const cv::Vec2d p =
            match.transform * cv::Vec2d(in_model->offset_px.x(), in_model->offset_px.y());
        vision::CircleSearch s;
        s.centre_px = {match.x_px + p[0], match.y_px + p[1]};
        s.radius_px = in_model->radius_px * std::sqrt(std::abs(cv::determinant(match.transform)));
        return s;
      };
      const auto find = [&](const cv::Mat& image, const geometry::CameraModel& camera,
                            const vision::Match& match, Eigen::Vector2d& px, double& residual,
                            const char* side) -> bool {
        try {
          const auto c = vision::find_circle_feature(image, camera, predict(match), circle);
          px = c.centre_px;
          residual = c.residual_px;
          return true;
        } catch (const vision::VisionError& e) {
          m.result.problem +=
              std::string(m.result.problem.empty() ? "" : "; ") + side + ": " + e.what();
          return false;
        } catch (const cv::Exception& e) {
          // find_circle_feature lets fitEllipseDirect's assertion out on degenerate edges.
          m.result.problem +=
              std::string(m.result.problem.empty() ? "" : "; ") + side + ": ellipse fit: " + e.err;
          return false;
        }
      };
      double rl = 0, rr = 0;
      m.result.found_left = find(view.left, rig.left, out.left_match, m.result.left_px, rl, "left");
      m.result.found_right = right_found && find(view.right, rig.right, out.right_match,
                                                 m.result.right_px, rr, "right");
      m.result.fit_residual_px = std::sqrt(0.5 * (rl * rl + rr * rr));
    }
  });
  auto best = detail::solve(measured, part_features_, rig, view.flange_in_base,
                            registration_.reference_pose, options_.frame);
  if (best.status != vision::PoseStatus::ok) {
    const Eigen::Isometry3d taught_in_left =
        (registration_.reference_flange * rig.left_in_flange).inverse() *
        registration_.reference_pose;
    if (const auto seed =
            left_image_pose(measured, part_.part, rig.left,
                            match_pose(out.left_match, registered, taught_in_left, rig.left))) {
      measured = detail::measure_predicted(view, rig, part_.part, *seed, options_.circle,
                                           options_.threads);
      best = detail::solve(measured, part_features_, rig, view.flange_in_base,
                           registration_.reference_pose, options_.frame);
    } else if (!right_found) {
      out.features = detail::results(measured);
      out.reason = "part not found in right image";
      return finish();
    }
  }

  // Later passes: ellipses predicted from the pose, so that every facing feature is searched
  // where it is and large holes get the perspective-corrected centre.
  const auto refine = [&](FaceFit fit, Eigen::Isometry3d from, int passes) {
    for (int pass = 0; pass < passes; ++pass) {
      auto m =
          detail::measure_predicted(view, rig, part_.part, from, options_.circle, options_.threads);
      auto pose = detail::solve(m, part_features_, rig, view.flange_in_base,
                                registration_.reference_pose, options_.frame);
      if (pose.status != vision::PoseStatus::ok) break;
      from = pose.in_camera;
      fit = {std::move(pose), std::move(m)};
    }
    return fit;
  };
  const bool first_ok = best.status == vision::PoseStatus::ok;
  const Eigen::Isometry3d first_pose = best.in_camera;
  FaceFit chosen = {std::move(best), std::move(measured)};
  if (first_ok) chosen = refine(std::move(chosen), first_pose, options_.refinement_passes);
  std::string ambiguity;
  // The fine models are of the top face, yet a part lying upside down shows its bottom face,
  // whose coplanar hole circle the top face's holes fit mirrored (z up where it points down).
  // So the other face is measured too, from its own 3D prediction (the bore's depth and image
  // size differ), and the face is decided by the features that tell the two apart: those the
  // part turned over puts where the other face has none. Holes on a circle sit in the same
  // place either way; the hub's bore does not. Only the face that uses such a feature, and
  // whose rival uses none, is the part's: else either could be, and it is not guessed.
  if (const auto turn = turned_over(part_.part); turn && first_ok) {
    FaceFit none;
    none.pose.status = vision::PoseStatus::too_few_features;
    // One pass decides the face (which features the other face finds); the rest of its
    // passes refine it only if it is the part's, as for the first face.
    auto other = refine(std::move(none), chosen.pose.in_camera * *turn, 1);
    const auto take_other = [&] {
      const Eigen::Isometry3d from = other.pose.in_camera;
      chosen = refine(std::move(other), from, options_.refinement_passes - 1);
    };
    const auto tells_apart = [&](const vision::ObjectPose& pose) {
      return pose.status == vision::PoseStatus::ok &&
             std::any_of(pose.features_used.begin(), pose.features_used.end(),
                         [&](const std::string& id) { return tells_faces_apart(part_.part, id); });
    };
    const bool this_face = tells_apart(chosen.pose);
    const bool other_face = tells_apart(other.pose);
    // A part no feature of which tells the faces apart (a brake disc's bore and holes lie in
    // one plane either way up) lies with the face its inner rim shows (the disc's hat, whose
    // edge only an upright disc has there), else with the face both the overview's model and
    // the fine model showed; in a pile those agreed on the wrong face for 15 of 59 discs, the
    // rim for none (binpick eval bins, config/brake-disc-cell, 5 bins of 12). (A hub whose bore
    // was not found is not guessed: its models, mostly of the hole circle, then agree on the
    // wrong face as often.)
    const bool models_agree =
        !faces_told_by_features_ && hint.face && *hint.face == face_seen(chosen.pose.in_camera);
    const auto rim_face = [&]() -> std::optional<sim::Face> {
      if (!inner_rim_ || other.pose.status != vision::PoseStatus::ok) return std::nullopt;
      const auto& [face, rim] = *inner_rim_;
      const auto& shows = face_seen(chosen.pose.in_camera) == face ? chosen : other;
      const auto share = rim_edge_share(view.left, rig.left, shows.pose.in_camera, rim);
      if (!share || (*share > kRimPlain && *share < kRimShown)) return std::nullopt;
      return *share >= kRimShown ? face
                                 : (face == sim::Face::top ? sim::Face::bottom : sim::Face::top);
    }();
    if (rim_face) {
      if (face_seen(chosen.pose.in_camera) != *rim_face) take_other();
    } else if (other_face && !this_face) {
      take_other();
    } else if (this_face == other_face && (this_face || !models_agree)) {
      ambiguity = "face ambiguous: the top face fits with " +
                  std::to_string(chosen.pose.features_used.size()) + " features, the bottom with " +
                  (other.pose.status == vision::PoseStatus::ok
                       ? std::to_string(other.pose.features_used.size())
                       : std::string("none")) +
                  ", and " + (this_face ? "both use" : "neither uses") +
                  " a feature that tells them apart";
    }
  }
  auto& best_measured = chosen.measured;
  best = std::move(chosen.pose);
  out.features = detail::results(best_measured);
  out.distance_residual = best.max_distance_error;
  out.ok = best.status == vision::PoseStatus::ok && ambiguity.empty();
  out.reason = ambiguity.empty() ? failure_reason(best) : ambiguity;
  out.object = std::move(best);
  return finish();
}

}  // namespace binpick::pose
