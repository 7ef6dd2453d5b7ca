// Reading and validating part files. Geometry errors name the key whose value is wrong and
// say what it conflicts with, in the file's units (mm).
#include "binpick/sim/part.hpp"

#include <cmath>
#include <numbers>
#include <set>
#include <sstream>

#include "shape.hpp"

namespace binpick::sim {
namespace {

using config::Map;
using config::Value;

constexpr double mm = 1e-3;
constexpr double deg = std::numbers::pi / 180;

std::string mm_text(double metres) {
  std::ostringstream s;
  s << metres / mm << " mm";
  return s.str();
}

// No part a cell picks is longer: a larger length is a typo. Without this bound a boss of
// 1e20 mm was accepted, after seconds of outlining it with millions of sides.
constexpr double max_length = 2000 * mm;

double at_most_max_length(const Value& v, double metres) {
  if (metres > max_length) {
    v.fail("must be at most " + mm_text(max_length) + ", got " + mm_text(metres));
  }
  return metres;
}

// A strictly positive length in mm, returned in metres.
double positive_mm(const Value& v) {
  const double value = v.as_double();
  if (value <= 0) v.fail("must be positive, got " + mm_text(value * mm));
  return at_most_max_length(v, value * mm);
}

double non_negative_mm(const Value& v) {
  const double value = v.as_double();
  if (value < 0) v.fail("must not be negative, got " + mm_text(value * mm));
  return at_most_max_length(v, value * mm);
}

Eigen::VectorXd numbers(const Value& v, int count) {
  const auto n = v.as_numbers(static_cast<std::size_t>(count));
  return Eigen::Map<const Eigen::VectorXd>(n.data(), count);
}

SteppedDisc parse_stepped_disc(const Value& v) {
  const Map m = v.as_map({"bore_diameter_mm", "steps", "hole_circle"});
  SteppedDisc disc;
  const Value bore = m.required("bore_diameter_mm");
  disc.bore_diameter = positive_mm(bore);
  const Value steps = m.required("steps");
  const auto items = steps.as_list();
  if (items.empty()) steps.fail("needs at least one step");
  for (std::size_t i = 0; i < items.size(); ++i) {
    const Map s = items[i].as_map({"diameter_mm", "height_mm"});
    const Value diameter = s.required("diameter_mm");
    Step step{positive_mm(diameter), positive_mm(s.required("height_mm"))};
    if (step.diameter <= disc.bore_diameter + 2 * shape::min_wall) {
      diameter.fail("Ø " + mm_text(step.diameter) + " does not enclose the bore (Ø " +
                    mm_text(disc.bore_diameter) + "): the ring would self-intersect");
    }
    if (i > 0 && step.diameter >= disc.steps.back().diameter - 2 * shape::min_wall) {
      diameter.fail("steps must narrow upwards: Ø " + mm_text(step.diameter) +
                    " is not less than the Ø " + mm_text(disc.steps.back().diameter) +
                    " of the step below");
    }
    disc.steps.push_back(step);
  }
  if (const auto hc_value = m.optional("hole_circle")) {
    const Map h = hc_value->as_map({"diameter_mm", "count", "hole_diameter_mm", "phase_deg"});
    HoleCircle hc;
    hc.diameter = positive_mm(h.required("diameter_mm"));
    hc.count = static_cast<int>(h.required("count").as_int(1, 1000));
    hc.hole_diameter = positive_mm(h.required("hole_diameter_mm"));
    hc.phase = h.get("phase_deg", 0.0, -360.0, 360.0) * deg;
    const double rho = hc.diameter / 2, r = hc.hole_diameter / 2;
    if (rho + r > disc.steps.front().diameter / 2 - shape::min_wall) {
      hc_value->fail("holes reach outside the disc: their outer edge is at radius " +
                     mm_text(rho + r) + ", the disc's radius is " +
                     mm_text(disc.steps.front().diameter / 2));
    }
    if (rho - r < disc.bore_diameter / 2 + shape::min_wall) {
      hc_value->fail("holes overlap the bore: their inner edge is at radius " + mm_text(rho - r) +
                     ", the bore's radius is " + mm_text(disc.bore_diameter / 2));
    }
    if (hc.count > 1 && 2 * rho * std::sin(std::numbers::pi / hc.count) < 2 * r + shape::min_wall) {
      hc_value->fail("the " + std::to_string(hc.count) + " holes of Ø " + mm_text(2 * r) +
                     " overlap each other on a circle of Ø " + mm_text(2 * rho));
    }
    disc.hole_circle = hc;
    if (!shape::hole_step(disc)) {
      hc_value->fail("the hole circle does not fit: holes from radius " + mm_text(rho - r) +
                     " to " + mm_text(rho + r) +
                     " cross the edge of a step; they must lie within one step's ring");
    }
  }
  return disc;
}

Eye parse_eye(const Value& v) {
  const Map m = v.as_map({"diameter_mm", "bore_diameter_mm"});
  Eye eye{positive_mm(m.required("diameter_mm")), positive_mm(m.required("bore_diameter_mm"))};
  if (eye.bore_diameter >= eye.diameter - 2 * shape::min_wall) {
    m.required("bore_diameter_mm")
        .fail("bore Ø " + mm_text(eye.bore_diameter) + " does not fit in the eye (Ø " +
              mm_text(eye.diameter) + "): the ring would self-intersect");
  }
  return eye;
}

Rod parse_rod(const Value& v) {
  const Map m = v.as_map({"length_mm", "thickness_mm", "big_eye", "small_eye", "shank", "bosses"});
  Rod rod;
  rod.length = positive_mm(m.required("length_mm"));
  rod.thickness = positive_mm(m.required("thickness_mm"));
  rod.big_eye = parse_eye(m.required("big_eye"));
  rod.small_eye = parse_eye(m.required("small_eye"));
  const Value length = m.required("length_mm");
  if (rod.length <= (rod.big_eye.diameter + rod.small_eye.diameter) / 2) {
    length.fail("the eyes (Ø " + mm_text(rod.big_eye.diameter) + " and Ø " +
                mm_text(rod.small_eye.diameter) + ") overlap at this centre distance");
  }
  const Value shank_value = m.required("shank");
  const Map s = shank_value.as_map(
      {"width_at_big_eye_mm", "width_at_small_eye_mm", "flange_width_mm", "pocket_depth_mm"});
  Shank& shank = rod.shank;
  shank.width_at_big_eye = positive_mm(s.required("width_at_big_eye_mm"));
  shank.width_at_small_eye = positive_mm(s.required("width_at_small_eye_mm"));
  if (shank.width_at_big_eye >= rod.big_eye.diameter) {
    s.required("width_at_big_eye_mm").fail("the shank is wider than the big eye");
  }
  if (shank.width_at_small_eye >= rod.small_eye.diameter) {
    s.required("width_at_small_eye_mm").fail("the shank is wider than the small eye");
  }
  if (const auto depth = s.optional("pocket_depth_mm")) {
    shank.pocket_depth = non_negative_mm(*depth);
    if (2 * shank.pocket_depth > rod.thickness - 2 * shape::min_wall) {
      depth->fail("pockets of " + mm_text(shank.pocket_depth) + " on both faces leave no web in " +
                  mm_text(rod.thickness) + " of thickness");
    }
  }
  if (shank.pocket_depth > 0) {
    const Value flange = s.required("flange_width_mm");
    shank.flange_width = positive_mm(flange);
    const auto pocket = shape::rod_pocket(rod);
    if (pocket[1].x() - pocket[0].x() < 2 * shape::min_wall || pocket[2].y() < shape::min_wall ||
        pocket[3].y() < shape::min_wall) {
      flange.fail("no room for the I-section's pocket between the eyes and flanges");
    }
  } else if (s.has("flange_width_mm")) {
    shank.flange_width = positive_mm(s.required("flange_width_mm"));
  }
  if (const auto bosses = m.optional("bosses")) {
    for (const Value& b : bosses->as_list()) {
      const Map bm = b.as_map({"position_mm", "diameter_mm", "hole_diameter_mm"});
      Boss boss{numbers(bm.required("position_mm"), 2) * mm,
                positive_mm(bm.required("diameter_mm")),
                positive_mm(bm.required("hole_diameter_mm"))};
      const double r = boss.hole_diameter / 2;
      if (boss.hole_diameter >= boss.diameter - 2 * shape::min_wall) {
        bm.required("hole_diameter_mm").fail("the hole does not fit in the boss");
      }
      const std::pair<Eigen::Vector2d, double> bores[] = {
          {Eigen::Vector2d::Zero(), rod.big_eye.bore_diameter / 2},
          {Eigen::Vector2d(rod.length, 0), rod.small_eye.bore_diameter / 2}};
      for (const auto& [centre, bore_radius] : bores) {
        if ((boss.centre - centre).norm() < bore_radius + r + shape::min_wall) {
          b.fail("the boss's hole overlaps an eye's bore");
        }
      }
      for (const Boss& other : rod.bosses) {
        if ((boss.centre - other.centre).norm() < r + other.hole_diameter / 2 + shape::min_wall) {
          b.fail("the boss's hole overlaps another boss's hole");
        }
      }
      if (shank.pocket_depth > 0 &&
          shape::distance_to_convex(boss.centre, shape::rod_pocket(rod)) < r + shape::min_wall) {
        b.fail("the boss's hole overlaps the shank's pocket");
      }
      rod.bosses.push_back(boss);
      // A coarse outline suffices to see whether it is one piece.
      if (shape::rod_outline_loops(rod, 0.1 * mm).size() != 1) {
        b.fail("the boss is not joined to the rod's outline (or leaves a gap enclosed)");
      }
    }
  }
  return rod;
}

Feature derived_feature(const Map& m, const Part& part) {
  const Value from = m.required("from");
  const auto index_of = [&](std::size_t count) {
    const Value index = m.required("index");
    return static_cast<int>(index.as_int(0, static_cast<std::int64_t>(count) - 1));
  };
  for (const char* key : {"position_mm", "normal", "radius_mm"}) {
    if (m.has(key)) m.required(key).fail("is derived from `from`; give one or the other");
  }
  // Every derived circle is a through hole: its rim opens into the top face it is cut from
  // and into the bottom face (z = 0), which a part lying upside down shows.
  const bool bottom = m.has("face") && m.required("face").as_choice({"top", "bottom"}) == 1;
  Feature f;
  if (bottom) f.normal = -Eigen::Vector3d::UnitZ();
  const auto at = [&](double x, double y, double top) {
    return Eigen::Vector3d(x, y, bottom ? 0.0 : top);
  };
  if (const auto* disc = std::get_if<SteppedDisc>(&part.shape)) {
    const double top = shape::step_top(*disc, disc->steps.size() - 1);
    if (from.as_choice({"bore", "hole"}) == 0) {
      if (m.has("index")) m.required("index").fail("only for from: hole");
      f.position = at(0, 0, top);
      f.radius = disc->bore_diameter / 2;
      return f;
    }
    if (!disc->hole_circle) from.fail("the part has no hole_circle");
    const HoleCircle& hc = *disc->hole_circle;
    const Eigen::Vector2d c = shape::hole_centre(hc, index_of(hc.count));
    f.position = at(c.x(), c.y(), shape::step_top(*disc, *shape::hole_step(*disc)));
    f.radius = hc.hole_diameter / 2;
    return f;
  }
  const Rod& rod = std::get<Rod>(part.shape);
  const std::size_t which = from.as_choice({"big_eye", "small_eye", "boss"});
  if (which < 2 && m.has("index")) m.required("index").fail("only for from: boss");
  if (which == 0) {
    f.position = at(0, 0, rod.thickness);
    f.radius = rod.big_eye.bore_diameter / 2;
  } else if (which == 1) {
    f.position = at(rod.length, 0, rod.thickness);
    f.radius = rod.small_eye.bore_diameter / 2;
  } else {
    if (rod.bosses.empty()) from.fail("the part has no bosses");
    const Boss& boss = rod.bosses[index_of(rod.bosses.size())];
    f.position = at(boss.centre.x(), boss.centre.y(), rod.thickness);
    f.radius = boss.hole_diameter / 2;
  }
  return f;
}

std::vector<Feature> parse_features(const Value& v, const Part& part) {
  std::vector<Feature> features;
  std::set<std::string> ids;
  for (const Value& item : v.as_list()) {
    const Map m =
        item.as_map({"id", "kind", "from", "index", "face", "position_mm", "normal", "radius_mm"});
    const Value id = m.required("id");
    const Value kind_value = m.required("kind");
    const auto kind = static_cast<FeatureKind>(kind_value.as_choice({"circle", "pattern"}));
    Feature f;
    if (m.has("from")) {
      if (kind != FeatureKind::circle) kind_value.fail("features derived with `from` are circles");
      f = derived_feature(m, part);
    } else {
      if (m.has("index")) m.required("index").fail("only with `from`");
      if (m.has("face")) m.required("face").fail("only with `from`; give the normal instead");
      f.position = numbers(m.required("position_mm"), 3) * mm;
      const Value normal = m.required("normal");
      f.normal = numbers(normal, 3);
      if (f.normal.norm() < 1e-9) normal.fail("must not be zero");
      f.normal.normalize();
      if (kind == FeatureKind::circle) {
        f.radius = positive_mm(m.required("radius_mm"));
      } else if (m.has("radius_mm")) {
        m.required("radius_mm").fail("only for circles");
      }
    }
    f.id = id.as_string();
    f.kind = kind;
    if (!ids.insert(f.id).second) id.fail("duplicate feature id \"" + f.id + "\"");
    features.push_back(f);
  }
  if (features.empty()) v.fail("needs at least 3 non-collinear features, got none");
  const double offset = max_feature_offset_from_line(features);
  if (offset < 1 * mm) {
    v.fail("needs at least 3 non-collinear features; these " + std::to_string(features.size()) +
           " are all within 1 mm of one line, and the pose estimator builds its frame from 3");
  }
  return features;
}

bool is_none(const Value& v) {
  try {
    return v.as_string() == "none";
  } catch (const config::ConfigError&) {
    return false;  // not a scalar: read as a map, whose errors then say what is wrong
  }
}

std::vector<Grasp> parse_grasps(const Value& v) {
  std::vector<Grasp> grasps;
  std::set<std::string> ids;
  for (const Value& item : v.as_list()) {
    const Map m = item.as_map({"id", "position_mm", "rpy_deg", "opening_mm", "symmetry"});
    Grasp g;
    const Value id = m.required("id");
    g.id = id.as_string();
    if (!ids.insert(g.id).second) id.fail("duplicate grasp id \"" + g.id + "\"");
    g.pose.translation() = numbers(m.required("position_mm"), 3) * mm;
    const Eigen::Vector3d rpy = numbers(m.required("rpy_deg"), 3) * deg;
    // Fixed axes x, y, z (roll, pitch, yaw), as robot controllers teach them.
    g.pose.linear() = (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
                       Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
                       Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
                          .toRotationMatrix();
    g.opening = positive_mm(m.required("opening_mm"));
    // `none`, or `{rotational: n}` about the part's z axis.
    const Value symmetry = m.required("symmetry");
    if (!is_none(symmetry)) {
      const Map sm = symmetry.as_map({"rotational"});
      g.rotational_symmetry = static_cast<int>(sm.required("rotational").as_int(1, 360));
    }
    grasps.push_back(g);
  }
  if (grasps.empty()) v.fail("needs at least one taught grasp");
  return grasps;
}

}  // namespace

Part parse_part(const Value& root) {
  const Map m = root.as_map({"name", "kind", "density_kg_m3", "mass_kg", "look", "mesh",
                             "collision", "stepped_disc", "rod", "features", "grasps"});
  Part part;
  part.file = root.file();
  part.name = m.required("name").as_string();
  const Value kind = m.required("kind");
  const std::size_t kind_index = kind.as_choice({"stepped_disc", "rod"});
  const char* shape_key = kind_index == 0 ? "stepped_disc" : "rod";
  const char* other_key = kind_index == 0 ? "rod" : "stepped_disc";
  if (m.has(other_key)) {
    m.required(other_key).fail(std::string("only for kind ") + other_key + ", this is " +
                               shape_key);
  }
  const Value shape_value = m.required(shape_key);
  if (kind_index == 0) {
    part.shape = parse_stepped_disc(shape_value);
  } else {
    part.shape = parse_rod(shape_value);
  }
  if (m.has("density_kg_m3") == m.has("mass_kg")) {
    m.fail("give exactly one of density_kg_m3 and mass_kg");
  }
  if (const auto density = m.optional("density_kg_m3")) {
    part.density = density->as_double(1, 1e5);
  }
  if (const auto mass = m.optional("mass_kg")) part.mass = mass->as_double(1e-6, 1e4);
  if (const auto look = m.optional("look")) {
    const Map l = look->as_map({"albedo", "specular", "shininess"});
    part.look.albedo = l.get("albedo", part.look.albedo, 0.0, 1.0);
    part.look.specular = l.get("specular", part.look.specular, 0.0, 1.0);
    part.look.shininess = l.get("shininess", part.look.shininess, 1.0, 1e4);
  }
  if (const auto mesh = m.optional("mesh")) {
    const Map mm_map = mesh->as_map({"max_chord_error_mm"});
    part.max_chord_error =
        mm_map.get("max_chord_error_mm", part.max_chord_error / mm, 1e-3, 5.0) * mm;
  }
  if (const auto collision = m.optional("collision")) {
    const Map c = collision->as_map({"ring_segments"});
    part.collision_ring_segments =
        static_cast<int>(c.get("ring_segments", std::int64_t{16}, std::int64_t{4}, 256));
    if (part.collision_ring_segments % 4 != 0) {
      c.required("ring_segments").fail("must be a multiple of 4 (boxes then reach the extremes)");
    }
  }
  part.features = parse_features(m.required("features"), part);
  part.grasps = parse_grasps(m.required("grasps"));
  return part;
}

Part load_part(const std::string& path) { return parse_part(config::load_file(path)); }

}  // namespace binpick::sim
