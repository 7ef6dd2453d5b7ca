#include "binpick/grasp/planner.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>

#include "binpick/geometry/pose.hpp"

namespace binpick::grasp {

namespace {

constexpr double pi = std::numbers::pi;
constexpr int target_id = -1;  // the part to grasp, among the obstacles
// How far from 1 a wire quaternion's norm may be: the estimator writes normalised doubles, so
// anything beyond rounding is a bug upstream that normalising here would hide.
constexpr double unit_tolerance = 1e-6;
// Where the score stops rewarding distance: beyond these the grasps are equally good.
constexpr double wall_distance_full = 0.10;
constexpr double clearance_full = 0.02;

std::string format(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, d);
  return buf;
}

double deg(double rad) { return rad * 180 / pi; }

Eigen::Isometry3d checked_pose(const msg::Pose& p, const std::string& what) {
  const auto& t = p.position;
  const auto& q = p.orientation;
  for (double v : {t.x, t.y, t.z, q.x, q.y, q.z, q.w}) {
    if (!std::isfinite(v)) throw std::invalid_argument(what + ": a coordinate is not finite");
  }
  const double norm = std::sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  if (std::abs(norm - 1) > unit_tolerance) {
    throw std::invalid_argument(what + format(": quaternion (%g, %g, %g, %g)", q.x, q.y, q.z, q.w) +
                                format(" has norm %.9g, not 1", norm));
  }
  return geometry::from_msg(p);
}

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

// The order in which checks fail: a refusal from a later stage says more about the part.
int stage(Refusal r) {
  switch (r) {
    case Refusal::none:
      return 5;
    case Refusal::no_grasp:
      return 0;
    case Refusal::flipped:
    case Refusal::too_steep:
      return 1;
    case Refusal::on_edge:
      return 2;
    case Refusal::out_of_reach:
      return 3;
    case Refusal::collision_bin:
    case Refusal::collision_part:
    case Refusal::collision_surface:
      return 4;
  }
  return 0;
}

constexpr double kUnseenCell = 0.005;  // m, of presumed_unseen's grid

// The eight corners of a box, in the frame its pose maps to.
std::array<Eigen::Vector3d, 8> corners_of(const sim::Box& b) {
  std::array<Eigen::Vector3d, 8> out;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d sign(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
    out[static_cast<std::size_t>(i)] = b.pose * b.half_extents.cwiseProduct(sign);
  }
  return out;
}

// An axis-aligned box in the part frame.
struct Bound {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
};

// The bounds of the part's steps: its collision boxes grouped by the height range they span
// (part frame; a hub: flange and boss; a rod: one), each group's corners bounded.
std::vector<Bound> step_bounds(const std::vector<sim::Box>& boxes) {
  std::vector<Bound> steps;
  std::vector<std::pair<double, double>> ranges;
  for (const sim::Box& b : boxes) {
    Bound box;
    for (const Eigen::Vector3d& corner : corners_of(b)) {
      box.lo = box.lo.cwiseMin(corner);
      box.hi = box.hi.cwiseMax(corner);
    }
    constexpr double kSameHeight = 1e-6;  // m
    std::size_t k = 0;
    while (k < ranges.size() && (std::abs(ranges[k].first - box.lo.z()) > kSameHeight ||
                                 std::abs(ranges[k].second - box.hi.z()) > kSameHeight)) {
      ++k;
    }
    if (k == ranges.size()) {
      ranges.emplace_back(box.lo.z(), box.hi.z());
      steps.emplace_back();
    }
    steps[k].lo = steps[k].lo.cwiseMin(box.lo);
    steps[k].hi = steps[k].hi.cwiseMax(box.hi);
  }
  return steps;
}

// The measured points that are not the part to grasp's: outside the bound of each of its
// steps (step_bounds), grown by `margin`, and not within `above` over a step. A step's
// bound, not its boxes: a block-matched cell across the part's rim or bore mixes its depth
// with what lies below, and within one step's outline and height nothing else can lie. Not
// the whole part's bound: a neighbour can reach in over a lower step (a hub standing beside a
// flat one leans its boss over the flange), and the gripper must see it there.
struct SplitSurface {
  std::vector<Eigen::Vector3d> others;
  std::vector<Eigen::Vector3d> own;
};
SplitSurface surface_of_others(const std::vector<Eigen::Vector3d>& surface,
                               const std::vector<Bound>& steps,
                               const Eigen::Isometry3d& target_pose, double margin, double above,
                               const Eigen::Vector3d& up) {
  const Eigen::Isometry3d to_part = target_pose.inverse();
  const Eigen::Vector3d up_in_part = to_part.linear() * up;
  SplitSurface out;
  out.others.reserve(surface.size());
  for (const Eigen::Vector3d& p : surface) {
    bool own = false;
    // Not finite: an obstacle, which Obstacles::set_surface refuses with its index.
    for (std::size_t k = 0; k < steps.size() && !own && p.allFinite(); ++k) {
      // Lowered by up to `above`, a point just over the step's face falls inside its bound:
      // the segment from it down by `above` meets the grown bound through its face (slabs, in
      // the part frame, entering across z). A leaning face is under such points anywhere along
      // it, not only at its top; what lies over the step's rim is not its own.
      const Eigen::Vector3d q = to_part * p;
      const Eigen::Vector3d d = -above * up_in_part;
      double t0 = 0, t1 = 1;
      int entered = -1;  // the slab crossed last on the way in; -1: inside from the start
      for (int i = 0; i < 3 && t0 <= t1; ++i) {
        const double lo = steps[k].lo[i] - margin, hi = steps[k].hi[i] + margin;
        if (std::abs(d[i]) < 1e-12) {
          if (q[i] < lo || q[i] > hi) t1 = -1;
          continue;
        }
        const double a = (lo - q[i]) / d[i], b = (hi - q[i]) / d[i];
        if (std::min(a, b) > t0) {
          t0 = std::min(a, b);
          entered = i;
        }
        t1 = std::min(t1, std::max(a, b));
      }
      own = t0 <= t1 && (entered == -1 || entered == 2);
    }
    (own ? out.own : out.others).push_back(p);
  }
  return out;
}

// Where the cameras saw nothing (no point, the part's own or another's, in a cell of `cell`
// over the bin floor), next to a measured point of something else within `radius`: presumed
// occupied up to the highest of those, one point per cell. A plain face seen edge-on, such
// as the rim of a hub standing in the pile, gives the block matcher nothing to match, while
// the faces beside it are measured.
std::vector<Eigen::Vector3d> presumed_unseen(const SplitSurface& surface, const sim::Bin& bin,
                                             double cell, double radius) {
  std::vector<Eigen::Vector3d> out;
  if (radius <= 0) return out;
  const int nx = static_cast<int>(std::ceil(bin.inner_size_x / cell));
  const int ny = static_cast<int>(std::ceil(bin.inner_size_y / cell));
  constexpr double none = -std::numeric_limits<double>::infinity();
  const auto cell_of = [nx](int i, int j) {
    return static_cast<std::size_t>(j) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(i);
  };
  std::vector<double> height(cell_of(0, ny), none);
  std::vector<char> seen(height.size(), 0);
  const Eigen::Isometry3d to_bin = bin.pose.inverse();
  const auto index = [&](const Eigen::Vector3d& p) -> std::optional<std::size_t> {
    const Eigen::Vector3d q = to_bin * p;
    const int i = static_cast<int>(std::floor((q.x() + bin.inner_size_x / 2) / cell));
    const int j = static_cast<int>(std::floor((q.y() + bin.inner_size_y / 2) / cell));
    if (i < 0 || j < 0 || i >= nx || j >= ny) return std::nullopt;
    return cell_of(i, j);
  };
  for (const auto& p : surface.own) {
    if (const auto k = index(p)) seen[*k] = 1;
  }
  for (const auto& p : surface.others) {
    if (const auto k = index(p)) {
      seen[*k] = 1;
      height[*k] = std::max(height[*k], (to_bin * p).z());
    }
  }
  const int r = static_cast<int>(std::ceil(radius / cell));
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      if (seen[cell_of(i, j)]) continue;
      double h = none;
      for (int b = std::max(0, j - r); b <= std::min(ny - 1, j + r); ++b) {
        for (int a = std::max(0, i - r); a <= std::min(nx - 1, i + r); ++a) {
          if ((a - i) * (a - i) + (b - j) * (b - j) <= r * r) {
            h = std::max(h, height[cell_of(a, b)]);
          }
        }
      }
      if (h == none) continue;
      out.push_back(bin.pose * Eigen::Vector3d((i + 0.5) * cell - bin.inner_size_x / 2,
                                               (j + 0.5) * cell - bin.inner_size_y / 2, h));
    }
  }
  return out;
}

// One grasp in one symmetry rotation and one approach, before and after its checks.
struct Candidate {
  Attempt attempt;
  Eigen::Isometry3d tool;
  double bound = 0;  // the best score its checks can leave it (clearance not yet known)
  int stage_rank = 0;
  bool border = false;
  std::vector<Waypoint> waypoints;
};

double score(const Criteria& c, const PlannerConfig& config) {
  return 0.30 * (1 - std::min(1.0, c.tilt / config.max_tilt)) +
         0.30 * (1 - std::min(1.0, c.deviation / config.max_vertical_tilt)) +
         0.20 * std::clamp(c.wall_distance / wall_distance_full, 0.0, 1.0) +
         0.15 * std::clamp(c.clearance / clearance_full, 0.0, 1.0) +
         0.05 * (1 - c.wrist_turn / (pi / 2));
}

Eigen::Isometry3d interpolate(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double s) {
  // As binpick-sim's controller moves: the flange origin on a straight line, its orientation
  // slerped.
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.translation() = a.translation() + s * (b.translation() - a.translation());
  out.linear() =
      Eigen::Quaterniond(a.linear()).slerp(s, Eigen::Quaterniond(b.linear())).toRotationMatrix();
  return out;
}

}  // namespace

const char* to_string(Refusal refusal) {
  switch (refusal) {
    case Refusal::none:
      return "none";
    case Refusal::no_grasp:
      return "no_grasp";
    case Refusal::flipped:
      return "flipped";
    case Refusal::too_steep:
      return "too_steep";
    case Refusal::on_edge:
      return "on_edge";
    case Refusal::out_of_reach:
      return "out_of_reach";
    case Refusal::collision_bin:
      return "collision_bin";
    case Refusal::collision_part:
      return "collision_part";
    case Refusal::collision_surface:
      return "collision_surface";
  }
  return "unknown";
}

struct Planner::Model {
  std::shared_ptr<const sim::PartModel> part;
  std::shared_ptr<const collision::PartShape> shape;
  std::vector<Eigen::Vector3d> corners;  // of the collision boxes, part frame
  std::vector<Bound> steps;              // step_bounds of the collision boxes
  double radius = 0;                     // of the corners about the part's origin
};

Planner::Planner(const sim::Bin& bin, std::vector<std::shared_ptr<const sim::PartModel>> models,
                 const PlannerConfig& config)
    : bin_(bin), config_(config) {
  const auto positive = [](double v, const char* name) {
    if (!(v > 0) || !std::isfinite(v)) {
      throw std::invalid_argument(std::string("grasp planner: ") + name +
                                  " must be positive, not " + std::to_string(v));
    }
  };
  positive(config.clearance, "clearance");
  positive(config.approach_distance, "approach_distance");
  positive(config.lift_clearance, "lift_clearance");
  positive(config.max_tilt, "max_tilt");
  positive(config.steep_tilt, "steep_tilt");
  positive(config.max_vertical_tilt, "max_vertical_tilt");
  positive(config.approach_speed, "approach_speed");
  positive(config.lift_speed, "lift_speed");
  positive(config.transit_speed, "transit_speed");
  positive(config.surface_target_margin, "surface_target_margin");
  if (!(config.surface_target_above >= 0) || !std::isfinite(config.surface_target_above)) {
    throw std::invalid_argument("grasp planner: surface_target_above must be finite and >= 0");
  }
  positive(config.limits.max_reach, "limits.max_reach");
  positive(config.gripper.max_opening, "gripper.max_opening");
  if (config.max_tilt > pi / 2) {
    throw std::invalid_argument("grasp planner: max_tilt must be at most 90 degrees");
  }
  if (!(config.limits.workspace_min.array() < config.limits.workspace_max.array()).all()) {
    throw std::invalid_argument("grasp planner: limits.workspace_min must be below workspace_max");
  }
  if (models.empty()) throw std::invalid_argument("grasp planner: no part models");
  std::set<std::string> names;
  for (auto& m : models) {
    if (!m) throw std::invalid_argument("grasp planner: a part model is null");
    if (!names.insert(m->part.name).second) {
      throw std::invalid_argument("grasp planner: two part models named \"" + m->part.name + "\"");
    }
    auto model = std::make_unique<Model>();
    model->shape = std::make_shared<collision::PartShape>(m->collision_boxes);
    model->steps = step_bounds(m->collision_boxes);
    for (const sim::Box& b : m->collision_boxes) {
      for (const Eigen::Vector3d& corner : corners_of(b)) {
        model->corners.push_back(corner);
        model->radius = std::max(model->radius, corner.norm());
      }
    }
    model->part = std::move(m);
    models_.push_back(std::move(model));
  }
  if (config.place) {
    place_ = *config.place;
  } else {
    Eigen::Isometry3d place = Eigen::Isometry3d::Identity();
    place.translation() =
        Eigen::Vector3d(0, -(bin.inner_size_y / 2 + 0.25), bin.wall_height + 0.10);
    place.linear() = Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitX()).toRotationMatrix();
    place_ = bin.pose * place;
  }
}

Planner::~Planner() = default;

Plan Planner::plan(const Request& request) const {
  const auto find = [this](const std::string& name, const std::string& what) -> const Model& {
    for (const auto& m : models_) {
      if (m->part->part.name == name) return *m;
    }
    std::string known;
    for (const auto& m : models_) known += (known.empty() ? "" : ", ") + m->part->part.name;
    throw std::invalid_argument(what + ": unknown part \"" + name + "\" (known: " + known + ")");
  };
  const Model& model = find(request.part, "part");
  const Eigen::Isometry3d part_pose = checked_pose(request.pose, "part pose");
  const PoseUncertainty& u = request.uncertainty;
  if (!(u.position >= 0) || !(u.angle >= 0) || !std::isfinite(u.position) ||
      !std::isfinite(u.angle)) {
    throw std::invalid_argument(
        format("uncertainty (%g m, %g rad) must be finite and >= 0", u.position, u.angle));
  }
  std::vector<collision::PlacedPart> placed{{target_id, model.shape, part_pose}};
  for (std::size_t i = 0; i < request.others.size(); ++i) {
    const KnownPart& k = request.others[i];
    const std::string what = "others[" + std::to_string(i) + "]";
    if (k.id < 0) throw std::invalid_argument(what + ": part id " + std::to_string(k.id) + " < 0");
    if (!(k.margin >= 0) || !std::isfinite(k.margin)) {
      throw std::invalid_argument(what + format(": margin %g m must be finite and >= 0", k.margin));
    }
    placed.push_back(
        {k.id, find(k.part, what).shape, checked_pose(k.pose, what + " pose"), k.margin});
  }
  std::optional<Eigen::Isometry3d> start;
  if (request.start) start = checked_pose(*request.start, "start pose");

  const PlannerConfig& c = config_;
  const collision::GripperModel& gripper = c.gripper;
  collision::Obstacles obstacles(bin_);
  obstacles.set_parts(placed);
  auto surface =
      surface_of_others(request.surface, model.steps, part_pose, config_.surface_target_margin,
                        config_.surface_target_above, bin_.pose.linear().col(2));
  const auto unseen = presumed_unseen(surface, bin_, kUnseenCell, config_.unseen_radius);
  surface.others.insert(surface.others.end(), unseen.begin(), unseen.end());
  obstacles.set_surface(surface.others);

  const std::vector<collision::Proxy> monitor = collision::monitor_proxies(gripper);
  // Farthest proxy point from the flange origin: bounds how far any point moves for a turn.
  double reach = 0;
  for (const auto& p : collision::jaw_proxies(gripper, gripper.max_opening)) {
    reach = std::max(reach, p.box.pose.translation().norm() + p.box.half_extents.norm());
  }
  for (const auto& p : monitor) {
    reach = std::max(reach, p.box.pose.translation().norm() + p.box.half_extents.norm());
  }
  // The part's pose error shifts the whole gripper against the obstacles: by the position error
  // plus the angle error over the lever from the part's origin to the farthest proxy point.
  const double margin =
      c.clearance + 3 * (u.position + u.angle * (model.radius +
                                                 gripper.tool_offset.translation().norm() + reach));

  const Eigen::Isometry3d bin_inverse = bin_.pose.inverse();
  const Eigen::Vector3d up = bin_.pose.linear().col(2);
  const Eigen::Vector3d down = -up;
  const Eigen::Isometry3d tcp_inverse = gripper.tool_offset.inverse();
  // The wrist turn is measured from here: where the robot is, or the bin's x.
  const Eigen::Vector3d reference_x =
      start ? Eigen::Vector3d((*start * gripper.tool_offset).linear().col(0))
            : Eigen::Vector3d(bin_.pose.linear().col(0));
  const sim::Part& part = model.part->part;

  std::vector<Candidate> refused;  // before any check: opening, tilt, border rule
  std::vector<Candidate> candidates;
  const auto refuse = [&](int grasp, int rotation, Refusal r, std::string detail) {
    Candidate k;
    k.attempt.grasp = grasp;
    k.attempt.rotation = rotation;
    k.attempt.refusal = r;
    k.attempt.detail = std::move(detail);
    k.stage_rank = stage(r);
    refused.push_back(std::move(k));
  };

  for (std::size_t gi = 0; gi < part.grasps.size(); ++gi) {
    const sim::Grasp& g = part.grasps[gi];
    const int grasp = static_cast<int>(gi);
    if (g.opening > gripper.max_opening) {
      refuse(grasp, 0, Refusal::no_grasp,
             g.id + format(": opening %.1f mm exceeds the gripper's %.1f mm", g.opening * 1e3,
                           gripper.max_opening * 1e3));
      continue;
    }
    const double reach_xy = std::max({g.opening / 2 + gripper.jaw_thickness,
                                      gripper.gripper_size.x() / 2, gripper.gripper_size.y() / 2});
    const double border_width = c.border_width > 0 ? c.border_width : reach_xy + model.radius;
    const int n = std::max(1, g.rotational_symmetry);
    for (int k = 0; k < n; ++k) {
      const double turn = 2 * pi * k / n;
      Eigen::Isometry3d taught =
          part_pose * Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()) * g.pose;
      const Eigen::Vector3d approach = taught.linear().col(2);
      const double tilt = angle_between(approach, down);
      const Eigen::Vector3d tcp = bin_inverse * taught.translation();
      const double wall_distance = std::min(bin_.inner_size_x / 2 - std::abs(tcp.x()),
                                            bin_.inner_size_y / 2 - std::abs(tcp.y()));
      const bool border = wall_distance < border_width;
      const bool steep = tilt > c.steep_tilt;
      // The rule is for a gripper that leans over a near wall (the paper's Fig. 13): tilted
      // away from every near wall, the taught approach is only checked like any other.
      const Eigen::Vector3d back = bin_inverse.linear() * -approach;  // up the gripper
      const auto leans_over = [&](double half_size, double at, double lean) {
        return half_size - std::abs(at) < border_width && lean * at > 0;
      };
      const bool rule = steep && (leans_over(bin_.inner_size_x / 2, tcp.x(), back.x()) ||
                                  leans_over(bin_.inner_size_y / 2, tcp.y(), back.y()));
      const std::string name = g.id + " rotation " + std::to_string(k) + "/" + std::to_string(n);
      if (tilt > pi / 2) {
        refuse(grasp, k, Refusal::flipped,
               name + format(": the approach would come from below (%.0f deg from straight down)",
                             deg(tilt)));
        continue;
      }
      if (rule && tilt > c.max_vertical_tilt) {
        refuse(grasp, k, Refusal::on_edge,
               name + format(": tilted %.0f deg with the grasp point %.0f mm from a wall (border "
                             "%.0f mm), leaning over it; a vertical approach holds up to %.0f deg",
                             deg(tilt), wall_distance * 1e3, border_width * 1e3,
                             deg(c.max_vertical_tilt)));
        continue;
      }
      if (!rule && tilt > c.max_tilt) {
        refuse(grasp, k, Refusal::too_steep,
               name + format(": the approach is tilted %.0f deg, beyond %.0f deg", deg(tilt),
                             deg(c.max_tilt)));
        continue;
      }
      std::vector<std::pair<bool, Eigen::Isometry3d>> variants;
      // The paper's border rule replaces the taught approach near a wall; elsewhere the
      // vertical one is only a fallback for a steep part (its deviation scores it lower).
      if (!rule) variants.emplace_back(false, taught);
      if (steep && tilt <= c.max_vertical_tilt) {
        Eigen::Isometry3d vertical = taught;
        // Same grasp point; the jaws keep closing as near the taught direction as they can.
        Eigen::Vector3d y = taught.linear().col(1) - taught.linear().col(1).dot(down) * down;
        if (y.norm() < 1e-6) y = down.cross(taught.linear().col(0));
        y.normalize();
        vertical.linear().col(0) = y.cross(down);
        vertical.linear().col(1) = y;
        vertical.linear().col(2) = down;
        variants.emplace_back(true, vertical);
      }
      for (auto& [is_vertical, tool] : variants) {
        // Parallel jaws grip the same way turned half a turn about the approach: take the
        // half that turns the wrist less. The proxies are symmetric under it too.
        const auto wrist = [&](const Eigen::Isometry3d& t) {
          const Eigen::Vector3d z = t.linear().col(2);
          const Eigen::Vector3d r = reference_x - reference_x.dot(z) * z;
          return r.norm() < 1e-9 ? 0.0 : angle_between(t.linear().col(0), r);
        };
        double turn_of_wrist = wrist(tool);
        if (turn_of_wrist > pi / 2) {
          tool = tool * Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitZ());
          turn_of_wrist = pi - turn_of_wrist;
        }
        Candidate cand;
        cand.tool = tool;
        cand.border = border;
        cand.attempt.grasp = grasp;
        cand.attempt.rotation = k;
        cand.attempt.vertical = is_vertical;
        Criteria& cr = cand.attempt.criteria;
        cr.tilt = angle_between(tool.linear().col(2), down);
        cr.deviation = rotation_angle(taught.linear(), tool.linear());
        // Half a turn about the approach is the same grasp (see above), not a deviation.
        cr.deviation = std::min(
            cr.deviation,
            rotation_angle((taught * Eigen::AngleAxisd(pi, Eigen::Vector3d::UnitZ())).linear(),
                           tool.linear()));
        cr.wall_distance = wall_distance;
        cr.wrist_turn = turn_of_wrist;
        cr.clearance = clearance_full;
        cand.bound = score(cr, c);
        cand.attempt.detail = name + (is_vertical ? ", vertical approach" : "");
        candidates.push_back(std::move(cand));
      }
    }
  }

  // Checks, best bound first; a candidate whose bound cannot beat the best plan found is
  // not checked.
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.bound > b.bound; });
  const std::vector<collision::Proxy> no_proxies;
  std::optional<std::size_t> best;
  for (std::size_t ci = 0; ci < candidates.size(); ++ci) {
    Candidate& cand = candidates[ci];
    if (best && cand.bound <= candidates[*best].attempt.criteria.score) {
      cand.attempt.detail += ": not checked, it cannot beat the best";
      cand.stage_rank = -1;
      continue;
    }
    const sim::Grasp& g = part.grasps[static_cast<std::size_t>(cand.attempt.grasp)];
    const Eigen::Isometry3d& tool = cand.tool;
    const auto fail = [&](Refusal r, const std::string& detail) {
      cand.attempt.refusal = r;
      cand.attempt.detail += ": " + detail;
      cand.stage_rank = stage(r);
    };

    // The waypoints, as tool poses.
    const Eigen::Isometry3d pre =
        Eigen::Translation3d(-c.approach_distance * tool.linear().col(2)) * tool;
    double lowest = std::numeric_limits<double>::infinity();  // of the held part, bin frame
    for (const auto& corner : model.corners) {
      lowest = std::min(lowest, (bin_inverse * (part_pose * corner)).z());
    }
    const double tcp_height = (bin_inverse * tool.translation()).z();
    const double lift_height = bin_.wall_height + c.lift_clearance + (tcp_height - lowest);
    const Eigen::Isometry3d lift =
        Eigen::Translation3d(std::max(lift_height - tcp_height, 0.0) * up) * tool;
    Eigen::Isometry3d via = place_;
    via.translation() += std::max(0.0, (lift.translation() - place_.translation()).dot(up)) * up;
    const Eigen::Isometry3d tools[] = {pre, tool, lift, via, place_};
    const msg::WaypointKind kinds[] = {msg::WaypointKind::pre_grasp, msg::WaypointKind::grasp,
                                       msg::WaypointKind::lift, msg::WaypointKind::via,
                                       msg::WaypointKind::place};
    const char* names[] = {"pre-grasp", "grasp", "lift", "via", "place"};
    const msg::GripperAction actions[] = {msg::GripperAction::open, msg::GripperAction::close,
                                          msg::GripperAction::none, msg::GripperAction::none,
                                          msg::GripperAction::open};
    const double speeds[] = {c.transit_speed, c.approach_speed, c.lift_speed, c.transit_speed,
                             c.lift_speed};
    Eigen::Isometry3d flanges[5];
    std::optional<std::string> unreachable;
    for (int i = 0; i < 5 && !unreachable; ++i) {
      flanges[i] = tools[i] * tcp_inverse;
      const Eigen::Vector3d p = flanges[i].translation();
      if (!(p.array() >= c.limits.workspace_min.array()).all() ||
          !(p.array() <= c.limits.workspace_max.array()).all()) {
        unreachable =
            std::string(names[i]) +
            format(" flange at (%.3f, %.3f, %.3f) m is outside the workspace", p.x(), p.y(), p.z());
      } else if (p.norm() > c.limits.max_reach) {
        unreachable = std::string(names[i]) +
                      format(" flange is %.3f m from the base, beyond the reach of %.3f m",
                             p.norm(), c.limits.max_reach);
      }
    }
    if (unreachable) {
      fail(Refusal::out_of_reach, *unreachable);
      continue;
    }

    // Collisions: the monitor's proxies meet the part to grasp until the gripper closes; the
    // jaws never do (they are taught around it); after closing the part is held.
    const std::vector<collision::Proxy> jaws = collision::jaw_proxies(gripper, g.opening);
    collision::Obstacles::Query all, except_target;
    all.margin = except_target.margin = margin;
    except_target.except = target_id;
    struct Check {
      const char* where;
      Eigen::Isometry3d from, to;
      const collision::Obstacles::Query* monitor_query;
      const collision::Obstacles::Query* jaw_query;
    };
    std::vector<Check> checks;
    // The grasp itself first: most candidates that fail, fail there.
    checks.push_back({"at the grasp", flanges[1], flanges[1], &all, &except_target});
    if (start) checks.push_back({"on the way to the pre-grasp", *start, flanges[0], &all, &all});
    checks.push_back({"on the approach", flanges[0], flanges[1], &all, &except_target});
    checks.push_back({"on the lift", flanges[1], flanges[2], &except_target, &except_target});
    checks.push_back(
        {"on the way to the place", flanges[2], flanges[3], &except_target, &except_target});
    checks.push_back(
        {"on the way down to the place", flanges[3], flanges[4], &except_target, &except_target});
    std::optional<std::pair<collision::Contact, std::string>> hit;
    for (const Check& check : checks) {
      const double travel = (check.to.translation() - check.from.translation()).norm() +
                            rotation_angle(check.from.linear(), check.to.linear()) * reach;
      const int steps = std::max(1, static_cast<int>(std::ceil(travel / c.clearance)));
      for (int s = 0; s <= steps && !hit; ++s) {
        const Eigen::Isometry3d flange =
            interpolate(check.from, check.to, static_cast<double>(s) / steps);
        for (const auto* set : {&monitor, &jaws}) {
          const auto* query = set == &monitor ? check.monitor_query : check.jaw_query;
          for (const auto& proxy : *set) {
            if (auto contact = obstacles.contact(collision::at(proxy, flange), *query)) {
              hit.emplace(*contact, contact->text(proxy.name) + " " + check.where);
              break;
            }
          }
          if (hit) break;
        }
      }
      if (hit) break;
    }
    if (hit) {
      const collision::Contact& contact = hit->first;
      if (contact.kind == collision::Contact::Kind::part) {
        fail(Refusal::collision_part, hit->second);
      } else if (contact.kind == collision::Contact::Kind::surface) {
        fail(Refusal::collision_surface, hit->second);
      } else if (contact.kind == collision::Contact::Kind::wall && cand.border) {
        fail(Refusal::on_edge, hit->second);
      } else {
        fail(Refusal::collision_bin, hit->second);
      }
      continue;
    }

    // Passed: its clearance at the grasp to walls and other parts (the floor is always near).
    collision::Obstacles::Query near = except_target;
    near.margin = 0;
    near.floor = false;
    double clearance = clearance_full;
    for (const auto* set : {&monitor, &jaws}) {
      for (const auto& proxy : *set) {
        clearance = std::min(clearance,
                             obstacles.distance(collision::at(proxy, flanges[1]), near, clearance));
      }
    }
    Criteria& cr = cand.attempt.criteria;
    cr.clearance = clearance;
    cr.score = score(cr, c);
    cand.stage_rank = stage(Refusal::none);
    for (int i = 0; i < 5; ++i) {
      Waypoint w;
      w.kind = kinds[i];
      w.flange = flanges[i];
      w.gripper = actions[i];
      w.gripper_opening = actions[i] == msg::GripperAction::open ? g.opening : 0;
      w.speed = speeds[i];
      cand.waypoints.push_back(w);
    }
    if (!best || cr.score > candidates[*best].attempt.criteria.score) best = ci;
  }

  Plan out;
  if (best) {
    const Candidate& b = candidates[*best];
    const sim::Grasp& g = part.grasps[static_cast<std::size_t>(b.attempt.grasp)];
    out.grasp = b.attempt.grasp;
    out.grasp_name = g.id;
    out.rotation = b.attempt.rotation;
    out.rotation_angle = 2 * pi * b.attempt.rotation / std::max(1, g.rotational_symmetry);
    out.vertical_approach = b.attempt.vertical;
    out.tool = b.tool;
    out.waypoints = b.waypoints;
    out.criteria = b.attempt.criteria;
    out.reason = b.attempt.detail;
  }
  // Every attempt, best first: plans by score, then refusals by how far they got.
  std::vector<Candidate*> ranked;
  for (auto& k : candidates) ranked.push_back(&k);
  for (auto& k : refused) ranked.push_back(&k);
  std::stable_sort(ranked.begin(), ranked.end(), [](const Candidate* a, const Candidate* b) {
    if (a->stage_rank != b->stage_rank) return a->stage_rank > b->stage_rank;
    return a->attempt.criteria.score > b->attempt.criteria.score;
  });
  for (const Candidate* k : ranked) out.attempts.push_back(k->attempt);
  if (!best) {
    if (ranked.empty()) {
      out.refusal = Refusal::no_grasp;
      out.reason = "no_grasp: part \"" + part.name + "\" has no taught grasp";
    } else {
      out.refusal = ranked.front()->attempt.refusal;
      out.reason = std::string(to_string(out.refusal)) + ": " + ranked.front()->attempt.detail;
    }
  }
  return out;
}

msg::GraspPlan to_message(const Plan& plan) {
  msg::GraspPlan m;
  m.status = plan.ok() ? msg::Status::ok : msg::Status::failed;
  m.reason = plan.reason;
  m.grasp_id = plan.ok() ? static_cast<std::uint32_t>(plan.grasp) : 0;
  m.vertical_approach = plan.vertical_approach;
  for (const Waypoint& w : plan.waypoints) {
    msg::Waypoint out;
    out.kind = w.kind;
    out.flange_pose = geometry::to_msg(w.flange);
    out.gripper = w.gripper;
    out.gripper_opening = w.gripper_opening;
    out.speed = w.speed;
    m.waypoints.push_back(out);
  }
  return m;
}

}  // namespace binpick::grasp
