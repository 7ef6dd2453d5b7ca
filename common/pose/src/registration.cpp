// The preparatory stage's registration (paper §5-§6): the reference part's pose found from
// its features alone, and the models the fine search and the detector match.
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "binpick/pose/part_pose.hpp"
#include "stereo_features.hpp"

namespace binpick::pose {
namespace {

constexpr double kDeg = std::numbers::pi / 180;

// Centre of the part's bounding box in its xy plane: what segmenting it from above finds.
// Of the mesh lying on the floor as `lying`.
Eigen::Vector2d outline_centre(const sim::Mesh& mesh, const Eigen::Isometry3d& lying) {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e9), hi = -lo;
  for (const auto& v : mesh.vertices) {
    const Eigen::Vector2d p = (lying * v).head<2>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return 0.5 * (lo + hi);
}

// The model's region: the taught face's triangles as the camera sees them, less what rises above it
// (the whole outline's hull for a part without such a face), grown by `margin` so the edges at the
// face's border stay in, and the mask's bounding box.
bool face_region(const sim::Mesh& mesh, const geometry::CameraModel& camera,
                 const Eigen::Isometry3d& part_in_camera, double face_z, double margin,
                 const cv::Size& size, cv::Rect& roi, cv::Mat& mask) {
  // A face seen edge-on (a part standing on its edge) shows no region: the whole outline is
  // the model, as for a part without a face.
  const bool edge_on = std::abs(part_in_camera.linear()(2, 2)) < std::cos(80 * kDeg);
  std::vector<cv::Point> px(mesh.vertices.size());
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d p = part_in_camera * mesh.vertices[i];
    if (p.z() <= 0) return false;
    const Eigen::Vector2d q = geometry::project(camera, p);
    px[i] = {static_cast<int>(std::lround(q.x())), static_cast<int>(std::lround(q.y()))};
  }
  mask = cv::Mat::zeros(size, CV_8UC1);
  cv::Mat above = cv::Mat::zeros(size, CV_8UC1);
  bool face = false;
  for (const auto& t : mesh.triangles) {
    const std::array<std::size_t, 3> i = {static_cast<std::size_t>(t[0]),
                                          static_cast<std::size_t>(t[1]),
                                          static_cast<std::size_t>(t[2])};
    const auto& a = mesh.vertices[i[0]];
    const auto& b = mesh.vertices[i[1]];
    const auto& c = mesh.vertices[i[2]];
    const cv::Point corners[3] = {px[i[0]], px[i[1]], px[i[2]]};
    const double top = std::max({a.z(), b.z(), c.z()});
    if (top > face_z + 1e-6) {
      // What rises above the face hides it where it projects onto it (seen from above), and
      // its own edges move against the face with the view: neither belongs in the model.
      cv::fillConvexPoly(above, corners, 3, cv::Scalar(255));
    } else if (top > face_z - 1e-6 && std::min({a.z(), b.z(), c.z()}) > face_z - 1e-6 &&
               (b - a).cross(c - a).z() > 0) {
      cv::fillConvexPoly(mask, corners, 3, cv::Scalar(255));
      face = true;
    }
  }
  const int m = static_cast<int>(std::ceil(margin));
  const cv::Mat grow = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * m + 1, 2 * m + 1});
  if (face && !edge_on) {
    cv::dilate(mask, mask, grow);
    cv::dilate(above, above, grow);
    mask.setTo(0, above);
  } else {
    std::vector<cv::Point> hull;
    cv::convexHull(px, hull);
    cv::fillConvexPoly(mask, hull, cv::Scalar(255));
    cv::dilate(mask, mask, grow);
  }
  roi = cv::boundingRect(mask);
  return !roi.empty();
}

// Trains the model on `image` with the part at `part_in_camera`; the features' offsets are
// their measured left positions relative to the model's origin.
TrainedModel train(const cv::Mat& image, const geometry::CameraModel& camera,
                   const sim::PartModel& part, const Eigen::Isometry3d& part_in_camera,
                   const std::vector<detail::Measured>& measured, const std::string& model_file,
                   const RegistrationOptions& options) {
  TrainedModel out;
  out.registered.file = model_file;
  out.features = detail::results(measured);
  cv::Mat mask;
  const Eigen::Vector3d face = sim::taught_face_centre(part.part, options.face);
  // The region is found in the frame whose z the taught face looks along.
  const Eigen::Isometry3d up =
      options.face == sim::Face::top ? Eigen::Isometry3d::Identity() : sim::turned_over_about_x();
  sim::Mesh mesh = part.mesh;
  for (auto& v : mesh.vertices) v = up * v;
  if (!face_region(mesh, camera, part_in_camera * up.inverse(), (up * face).z(),
                   options.face_margin_px, image.size(), out.region, mask)) {
    out.reason = "the part's taught face is not in front of the camera or not in the image";
    return out;
  }
  const Eigen::Vector2d origin = geometry::project(camera, part_in_camera * face);
  auto model_options = options.model;
  if (model_options.name.empty()) model_options.name = part.part.name;
  model_options.origin = cv::Point2f(static_cast<float>(origin.x() - out.region.x),
                                     static_cast<float>(origin.y() - out.region.y));
  try {
    out.model = vision::create_shape_model(image, out.region, mask, model_options);
  } catch (const vision::VisionError& e) {
    out.reason = std::string("model training: ") + e.what();
    return out;
  }
  out.mask = mask;
  out.registered.distance = part_in_camera.translation().z();
  out.registered.part_in_camera = part_in_camera;
  for (const auto& m : measured) {
    if (!m.result.found_left) continue;
    out.registered.features.push_back({m.result.id, m.result.left_px - origin, m.left_radius_px});
  }
  out.ok = true;
  return out;
}

std::optional<std::string> stereo_problem(const StereoView& view, const geometry::StereoRig& rig) {
  if (auto p = detail::image_problem(view.left, rig.left, "left")) return p;
  return detail::image_problem(view.right, rig.right, "right");
}

// Ellipse fits predicted from `pose`, solved again, while that keeps the frame valid.
void refine(const StereoView& view, const geometry::StereoRig& rig, const sim::Part& part,
            const std::vector<vision::PartFeature>& part_features,
            const RegistrationOptions& options, int passes, vision::ObjectPose& pose,
            std::vector<detail::Measured>& measured) {
  for (int pass = 0; pass < passes && pose.status == vision::PoseStatus::ok; ++pass) {
    auto m = detail::measure_predicted(view, rig, part, pose.in_camera, options.circle);
    auto p = detail::solve(m, part_features, rig, view.flange_in_base,
                           Eigen::Isometry3d::Identity(), options.frame);
    if (p.status != vision::PoseStatus::ok) return;
    pose = std::move(p);
    measured = std::move(m);
  }
}

}  // namespace

double fine_view_distance(const sim::Part& part, const geometry::StereoRig& rig,
                          double least_distance, double margin_px) {
  // A face without features has radius 0.
  const double radius = std::max(sim::taught_face_radius(part, sim::Face::top),
                                 sim::taught_face_radius(part, sim::Face::bottom));
  const Eigen::Vector3d rig_centre = rig.right_in_left.translation() / 2;
  const Eigen::Isometry3d left_in_right = rig.right_in_left.inverse();
  const auto inside = [margin_px](const geometry::CameraModel& camera, const Eigen::Vector3d& p) {
    if (p.z() <= 0) return false;
    const Eigen::Vector2d q = geometry::project(camera, p);
    return q.x() >= margin_px && q.y() >= margin_px && q.x() <= camera.width - 1 - margin_px &&
           q.y() <= camera.height - 1 - margin_px;
  };
  constexpr double kStep = 0.005, kFurthest = 5;
  constexpr int kRound = 72;
  for (double d = least_distance; d <= kFurthest; d += kStep) {
    bool fits = true;
    for (int i = 0; i < kRound && fits; ++i) {
      const double a = 2 * std::numbers::pi * i / kRound;
      const Eigen::Vector3d p =
          rig_centre + Eigen::Vector3d(radius * std::cos(a), radius * std::sin(a), d);
      fits = inside(rig.left, p) && inside(rig.right, left_in_right * p);
    }
    if (fits) return d;
  }
  throw vision::VisionError("fine_view_distance: " + part.name + ": its features (" +
                            std::to_string(radius * 1e3) + " mm about the face's centre) fit " +
                            "in both images nowhere up to 5 m");
}

FineRegistration register_fine_view(const StereoView& view, const geometry::StereoRig& rig,
                                    const sim::PartModel& part,
                                    const Eigen::Isometry3d& floor_in_base,
                                    const Eigen::Vector3d& rough_position_in_base,
                                    const std::string& model_file,
                                    const RegistrationOptions& options) {
  FineRegistration out;
  out.registered.file = model_file;
  if (auto p = stereo_problem(view, rig)) {
    out.reason = *p;
    return out;
  }
  const auto part_features = detail::part_features(part.part);
  const Eigen::Isometry3d base_in_left = (view.flange_in_base * rig.left_in_flange).inverse();
  const int symmetry = feature_symmetry(part.part);
  const double range_deg = symmetry == 0 ? 0 : 360.0 / symmetry;
  const int angles =
      symmetry == 0 ? 1 : static_cast<int>(std::ceil(range_deg / options.rotation_step_deg));
  const Eigen::Vector2d rough_on_floor =
      (floor_in_base.inverse() * rough_position_in_base).head<2>();
  const Eigen::Isometry3d lying =
      options.lying.value_or(options.face == sim::Face::bottom ? sim::upside_down(part.mesh)
                                                               : Eigen::Isometry3d::Identity());
  // The turns about the floor's normal: none flat (one about the part's z is the same);
  // leaning, the way it leans turns too: all round, or about where its face is known to lean
  // (lying's face leans towards `face_azimuth`).
  std::vector<double> turns{0};
  if (std::abs(lying.linear()(2, 2)) < 0.999) {
    const Eigen::Vector3d face_normal =
        lying.linear() * Eigen::Vector3d(0, 0, options.face == sim::Face::top ? 1 : -1);
    const double face_azimuth = std::atan2(face_normal.y(), face_normal.x()) / kDeg;
    const double from = options.lean_azimuth_deg ? *options.lean_azimuth_deg - face_azimuth -
                                                       options.lean_azimuth_range_deg
                                                 : 0;
    const double span = options.lean_azimuth_deg ? 2 * options.lean_azimuth_range_deg : 360;
    const int n = std::max(1, static_cast<int>(std::ceil(span / options.rotation_step_deg)));
    turns.clear();
    for (int k = 0; k <= n - (options.lean_azimuth_deg ? 0 : 1); ++k) {
      turns.push_back(from + span * k / n);
    }
  }
  const int azimuths = static_cast<int>(turns.size());
  const int rings =
      options.position_step > 0
          ? static_cast<int>(std::ceil(options.position_search / options.position_step))
          : 0;
  // Of the part on the floor only the circles facing up can be seen.
  std::size_t circles = 0;
  for (const auto& f : part.part.features) {
    circles += f.kind == sim::FeatureKind::circle && (lying.linear() * f.normal).z() > 0;
  }

  auto scan = options;
  scan.circle.search_margin_px = options.scan_margin_px;
  vision::ObjectPose best;
  best.status = vision::PoseStatus::too_few_features;
  best.reason = "no hypothesis tried";
  std::vector<detail::Measured> best_measured;
  std::size_t best_found = 0;  // features found in the left image by best_measured
  // Hypotheses: the part lying on the floor, turned about its z (within its symmetry) and, when
  // it leans, about the floor's normal, its outline's centre on a grid around the rough
  // position, nearest rings first.
  std::vector<std::pair<Eigen::Isometry3d, Eigen::Vector2d>> spins;  // lying, outline centre
  for (int a = 0; a < angles; ++a) {
    const Eigen::Isometry3d spun =
        lying * Eigen::AngleAxisd(a * range_deg / angles * kDeg, Eigen::Vector3d::UnitZ());
    spins.emplace_back(spun, outline_centre(part.mesh, spun));
  }
  for (int ring = 0; ring <= rings; ++ring) {
    for (int i = -ring; i <= ring; ++i) {
      for (int j = -ring; j <= ring; ++j) {
        if (std::max(std::abs(i), std::abs(j)) != ring) continue;
        const Eigen::Vector2d at = rough_on_floor + options.position_step * Eigen::Vector2d(i, j);
        for (int k = 0; k < azimuths * angles; ++k) {
          const auto& [spun, centre] = spins[static_cast<std::size_t>(k % angles)];
          const Eigen::Rotation2Dd turn(turns[static_cast<std::size_t>(k / angles)] * kDeg);
          const Eigen::Vector2d origin = at - turn * centre;
          const Eigen::Isometry3d part_in_base =
              floor_in_base * Eigen::Translation3d(origin.x(), origin.y(), 0) *
              Eigen::AngleAxisd(turn.angle(), Eigen::Vector3d::UnitZ()) * spun;
          auto measured = detail::measure_predicted(view, rig, part.part,
                                                    base_in_left * part_in_base, scan.circle);
          auto pose = detail::solve(measured, part_features, rig, view.flange_in_base,
                                    Eigen::Isometry3d::Identity(), options.frame);
          // Of hypotheses that all fail, the one that found most is the one to report.
          const auto found = static_cast<std::size_t>(
              std::count_if(measured.begin(), measured.end(),
                            [](const detail::Measured& m) { return m.result.found_left; }));
          const bool both_fail =
              pose.status != vision::PoseStatus::ok && best.status != vision::PoseStatus::ok;
          if (detail::better(pose, best) ||
              (both_fail && (found > best_found || best_measured.empty()))) {
            best_found = found;
            best = std::move(pose);
            best_measured = std::move(measured);
          }
        }
      }
    }
    if (best.status == vision::PoseStatus::ok && best.features_used.size() == circles) break;
  }
  if (best.status != vision::PoseStatus::ok) {
    out.features = detail::results(best_measured);
    out.reason = "no turn of the part on the floor near the rough position gives valid features: " +
                 best.reason;
    return out;
  }
  // The scan's wide searches may catch neighbouring edges; predicted from the found pose they
  // are narrow, and large holes get their perspective-corrected centres.
  refine(view, rig, part.part, part_features, options, 2, best, best_measured);

  static_cast<TrainedModel&>(out) =
      train(view.left, rig.left, part, best.in_camera, best_measured, model_file, options);
  out.reference_pose = best.in_base;
  out.reference_flange = view.flange_in_base;
  out.object = std::move(best);
  return out;
}

TrainedModel train_fine_model(const StereoView& view, const geometry::StereoRig& rig,
                              const sim::PartModel& part, const Eigen::Isometry3d& part_in_base,
                              const std::string& model_file, const RegistrationOptions& options) {
  TrainedModel out;
  out.registered.file = model_file;
  if (auto p = stereo_problem(view, rig)) {
    out.reason = *p;
    return out;
  }
  const auto part_features = detail::part_features(part.part);
  const Eigen::Isometry3d part_in_left =
      (view.flange_in_base * rig.left_in_flange).inverse() * part_in_base;
  auto measured = detail::measure_predicted(view, rig, part.part, part_in_left, options.circle);
  auto pose = detail::solve(measured, part_features, rig, view.flange_in_base,
                            Eigen::Isometry3d::Identity(), options.frame);
  if (pose.status != vision::PoseStatus::ok) {
    out.features = detail::results(measured);
    out.reason = "the part's features do not validate in this view: " + pose.reason;
    return out;
  }
  refine(view, rig, part.part, part_features, options, 1, pose, measured);
  return train(view.left, rig.left, part, pose.in_camera, measured, model_file, options);
}

std::vector<TrainedModel> tilted_fine_models(const TrainedModel& trained, const cv::Mat& image,
                                             double tilt_deg, const std::vector<double>& axes_deg,
                                             const RegistrationOptions& options) {
  std::vector<TrainedModel> out;
  if (!trained.ok || image.empty() || trained.mask.size() != image.size()) return out;
  const cv::Point2d origin(trained.region.x + trained.model.origin.x,
                           trained.region.y + trained.model.origin.y);
  const std::filesystem::path file(trained.registered.file);
  const double squeeze = std::cos(tilt_deg * kDeg);
  for (std::size_t i = 0; i < axes_deg.size(); ++i) {
    // Along the axis the face keeps its size; across it, it shrinks by cos(tilt).
    const cv::Vec2d u(std::cos(axes_deg[i] * kDeg), std::sin(axes_deg[i] * kDeg));
    const cv::Vec2d v(-u[1], u[0]);
    const cv::Matx22d a = u * u.t() + squeeze * v * v.t();
    const cv::Vec2d shift = cv::Vec2d(origin.x, origin.y) - a * cv::Vec2d(origin.x, origin.y);
    const cv::Matx23d warp(a(0, 0), a(0, 1), shift[0], a(1, 0), a(1, 1), shift[1]);
    TrainedModel t;
    t.registered.file = (file.parent_path() / (file.stem().string() + "_tilt" + std::to_string(i) +
                                               file.extension().string()))
                            .string();
    cv::Mat warped;
    cv::warpAffine(image, warped, warp, image.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    cv::warpAffine(trained.mask, t.mask, warp, image.size(), cv::INTER_NEAREST);
    t.region = cv::boundingRect(t.mask);
    auto model_options = options.model;
    model_options.name = trained.model.name;
    model_options.origin = cv::Point2f(static_cast<float>(origin.x - t.region.x),
                                       static_cast<float>(origin.y - t.region.y));
    try {
      t.model = vision::create_shape_model(warped, t.region, t.mask, model_options);
    } catch (const vision::VisionError& e) {
      t.reason = std::string("model training: ") + e.what();
      out.push_back(std::move(t));
      continue;
    }
    t.registered.distance = trained.registered.distance;
    for (const auto& f : trained.registered.features) {
      const cv::Vec2d o = a * cv::Vec2d(f.offset_px.x(), f.offset_px.y());
      t.registered.features.push_back({f.id, {o[0], o[1]}, f.radius_px});
    }
    t.features = trained.features;
    t.ok = true;
    out.push_back(std::move(t));
  }
  return out;
}

TrainedModel register_overview_model(const cv::Mat& overview_left, const geometry::StereoRig& rig,
                                     const Eigen::Isometry3d& flange_in_base,
                                     const sim::PartModel& part,
                                     const Eigen::Isometry3d& part_in_base,
                                     const std::string& model_file,
                                     const RegistrationOptions& options) {
  if (auto p = detail::image_problem(overview_left, rig.left, "overview")) {
    TrainedModel out;
    out.registered.file = model_file;
    out.reason = *p;
    return out;
  }
  const Eigen::Isometry3d part_in_left =
      (flange_in_base * rig.left_in_flange).inverse() * part_in_base;
  return train(overview_left, rig.left, part, part_in_left, {}, model_file, options);
}

}  // namespace binpick::pose
