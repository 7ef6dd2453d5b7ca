#include "binpick/calib/calib_io.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace binpick::calib {
namespace {

using config::ConfigError;
using config::Map;
using config::Value;

constexpr std::string_view kinds[] = {"camera", "stereo", "hand_eye"};
constexpr const char* header =
    "# binpick calibration, OpenCV conventions: pixel (0, 0) is the centre of the top-left\n"
    "# pixel; distortion k1, k2, p1, p2, k3; poses are {t_m, rvec_rad} (rotation vector) and\n"
    "# map child to parent coordinates.\n";

// Scalars with all the digits a double needs to read back the same.
YAML::Emitter& begin(YAML::Emitter& out) {
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  return out;
}

void emit_vector(YAML::Emitter& out, const char* key, const double* v, int n) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < n; ++i) out << v[i];
  out << YAML::EndSeq;
}

void emit_camera(YAML::Emitter& out, const char* key, const geometry::CameraModel& c) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "width_px" << YAML::Value << c.width;
  out << YAML::Key << "height_px" << YAML::Value << c.height;
  out << YAML::Key << "fx_px" << YAML::Value << c.fx;
  out << YAML::Key << "fy_px" << YAML::Value << c.fy;
  out << YAML::Key << "cx_px" << YAML::Value << c.cx;
  out << YAML::Key << "cy_px" << YAML::Value << c.cy;
  emit_vector(out, "distortion", c.distortion.data(), 5);
  out << YAML::EndMap;
}

void save(const std::string& path, YAML::Emitter& out) {
  out << YAML::EndMap;
  std::ofstream file(path);
  file << header << out.c_str() << "\n";
  if (!file) throw std::runtime_error(path + ": cannot write the calibration file");
}

void emit_kind(YAML::Emitter& out, const char* kind) {
  out << YAML::Key << "version" << YAML::Value << 1;
  out << YAML::Key << "kind" << YAML::Value << kind;
}

// `kind` and `version`, checked against what the reader expects; returns the kind.
std::string_view check_kind(const Map& m, std::initializer_list<std::string_view> expected) {
  const Value version = m.required("version");
  if (version.as_int() != 1) version.fail("expected version 1, got " + version.as_string());
  const Value kind = m.required("kind");
  const std::string_view k = kinds[kind.as_choice({kinds[0], kinds[1], kinds[2]})];
  if (std::find(expected.begin(), expected.end(), k) == expected.end()) {
    std::string want;
    for (const auto e : expected) want += (want.empty() ? "" : " or ") + std::string(e);
    kind.fail("this is a " + std::string(k) + " file; expected a " + want + " file");
  }
  return k;
}

geometry::CameraModel parse_camera(const Value& v) {
  const Map m =
      v.as_map({"width_px", "height_px", "fx_px", "fy_px", "cx_px", "cy_px", "distortion"});
  geometry::CameraModel c;
  c.width = static_cast<int>(m.required("width_px").as_int(16, 8192));
  c.height = static_cast<int>(m.required("height_px").as_int(16, 8192));
  c.fx = m.required("fx_px").as_double(1, 1e6);
  c.fy = m.required("fy_px").as_double(1, 1e6);
  // The principal point lies in the image for any lens a calibration can handle.
  c.cx = m.required("cx_px").as_double(0, c.width);
  c.cy = m.required("cy_px").as_double(0, c.height);
  const auto d = m.required("distortion").as_numbers(5, -100, 100);
  std::copy(d.begin(), d.end(), c.distortion.begin());
  return c;
}

// `calibration:` holds how the file was made; its keys are checked, its values not used.
void check_summary(const Map& m, std::initializer_list<std::string_view> keys) {
  if (const auto s = m.optional("calibration")) {
    const Map summary = s->as_map(keys);
    for (const auto key : keys) {
      if (key != "method" && summary.has(key)) summary.required(key).as_double(0);
    }
    if (summary.has("method")) {
      const Value method = summary.required("method");
      if (!parse_method(method.as_string())) {
        method.fail("expected park, horaud, tsai, andreff or daniilidis");
      }
    }
  }
}

// --- ViSP's camera XML: a few flat elements, read without an XML library. ---

struct Xml {
  std::string file;
  std::string text;  // comments blanked out, offsets kept (line numbers in errors)

  int line(std::size_t at) const {
    return 1 +
           static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  }
  [[noreturn]] void fail(std::size_t at, const std::string& key, const std::string& what) const {
    throw ConfigError(file, line(at), key, what);
  }
  // The content [begin, end) of the first <tag> in [from, to), or nullopt.
  std::optional<std::pair<std::size_t, std::size_t>> element(const std::string& tag,
                                                             std::size_t from,
                                                             std::size_t to) const {
    const auto open = text.find("<" + tag + ">", from);
    if (open == std::string::npos || open >= to) return std::nullopt;
    const auto begin = open + tag.size() + 2;
    const auto close = text.find("</" + tag + ">", begin);
    if (close == std::string::npos || close > to) fail(open, tag, "no closing </" + tag + ">");
    return std::make_pair(begin, close);
  }
  std::string content(std::pair<std::size_t, std::size_t> e) const {
    auto s = text.substr(e.first, e.second - e.first);
    const auto b = s.find_first_not_of(" \t\r\n");
    const auto l = s.find_last_not_of(" \t\r\n");
    return b == std::string::npos ? std::string() : s.substr(b, l - b + 1);
  }
  double number(const std::string& tag, std::pair<std::size_t, std::size_t> within,
                const std::string& path) const {
    const auto e = element(tag, within.first, within.second);
    if (!e) fail(within.first, path + "." + tag, "missing");
    const std::string s = content(*e);
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (s.empty() || *end != '\0' || !std::isfinite(v)) {
      fail(e->first, path + "." + tag, "expected a number, got \"" + s + "\"");
    }
    return v;
  }
};

}  // namespace

void emit_pose(YAML::Emitter& out, const char* key, const Eigen::Isometry3d& pose) {
  const Eigen::Vector3d t = pose.translation();
  const Eigen::Vector3d r = rotation_vector(pose.linear());
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  emit_vector(out, "t_m", t.data(), 3);
  emit_vector(out, "rvec_rad", r.data(), 3);
  out << YAML::EndMap;
}

Eigen::Isometry3d parse_pose(const Value& v) {
  const Map m = v.as_map({"t_m", "rvec_rad"});
  const auto t = m.required("t_m").as_numbers(3, -100, 100);
  const Value rv = m.required("rvec_rad");
  const auto r = rv.as_numbers(3, -2 * M_PI, 2 * M_PI);
  const Eigen::Vector3d rvec(r[0], r[1], r[2]);
  if (rvec.norm() > M_PI + 1e-6) {
    rv.fail("a rotation vector longer than pi (" + std::to_string(rvec.norm()) + " rad)");
  }
  return pose_from_rotation_vector({t[0], t[1], t[2]}, rvec);
}

void write_camera_file(const std::string& path, const geometry::CameraModel& camera,
                       const CalibrationSummary& summary) {
  YAML::Emitter out;
  begin(out);
  emit_kind(out, "camera");
  emit_camera(out, "camera", camera);
  out << YAML::Key << "calibration" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "rms_px" << YAML::Value << summary.rms_px;
  out << YAML::Key << "views_used" << YAML::Value << summary.views_used;
  out << YAML::EndMap;
  save(path, out);
}

void write_stereo_file(const std::string& path, const StereoCalibration& stereo) {
  YAML::Emitter out;
  begin(out);
  emit_kind(out, "stereo");
  emit_camera(out, "left", stereo.rig.left);
  emit_camera(out, "right", stereo.rig.right);
  emit_pose(out, "right_in_left", stereo.rig.right_in_left);
  out << YAML::Key << "baseline_mm" << YAML::Value
      << stereo.rig.right_in_left.translation().norm() * 1e3;
  out << YAML::Key << "calibration" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "rms_px" << YAML::Value << stereo.rms_px;
  out << YAML::Key << "pairs_used" << YAML::Value << stereo.pairs.size();
  out << YAML::EndMap;
  save(path, out);
}

void write_hand_eye_file(const std::string& path, const HandEyeCalibration& h,
                         HandEyeMethod method) {
  YAML::Emitter out;
  begin(out);
  emit_kind(out, "hand_eye");
  emit_pose(out, "camera_in_flange", h.camera_in_flange);
  emit_pose(out, "target_in_base", h.target_in_base);
  out << YAML::Key << "calibration" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "method" << YAML::Value << std::string(method_name(method));
  out << YAML::Key << "residual_mm" << YAML::Value << h.residual_mm;
  out << YAML::Key << "residual_deg" << YAML::Value << h.residual_deg;
  out << YAML::Key << "reprojection_rms_px" << YAML::Value << h.reprojection_rms_px;
  out << YAML::Key << "stations_used" << YAML::Value << h.stations_used;
  out << YAML::EndMap;
  save(path, out);
}

geometry::CameraModel parse_camera_file(const Value& document) {
  const Map m = document.as_map({"version", "kind", "camera", "calibration"});
  check_kind(m, {"camera"});
  check_summary(m, {"rms_px", "views_used"});
  return parse_camera(m.required("camera"));
}

geometry::StereoRig parse_stereo_file(const Value& document) {
  const Map m = document.as_map(
      {"version", "kind", "left", "right", "right_in_left", "baseline_mm", "calibration"});
  check_kind(m, {"stereo"});
  check_summary(m, {"rms_px", "pairs_used"});
  geometry::StereoRig rig;
  rig.left = parse_camera(m.required("left"));
  rig.right = parse_camera(m.required("right"));
  rig.right_in_left = parse_pose(m.required("right_in_left"));
  // baseline_mm is there for the reader of the file; one edited without the other is wrong.
  const Value baseline = m.required("baseline_mm");
  const double from_t = rig.right_in_left.translation().norm() * 1e3;
  if (std::abs(baseline.as_double(0) - from_t) > 1e-3) {
    baseline.fail("disagrees with |right_in_left.t_m| = " + std::to_string(from_t) + " mm");
  }
  return rig;
}

Eigen::Isometry3d parse_hand_eye_file(const Value& document) {
  const Map m =
      document.as_map({"version", "kind", "camera_in_flange", "target_in_base", "calibration"});
  check_kind(m, {"hand_eye"});
  check_summary(m,
                {"method", "residual_mm", "residual_deg", "reprojection_rms_px", "stations_used"});
  // Checked like the rest of the file, though consumers need only eHc.
  if (m.has("target_in_base")) parse_pose(m.required("target_in_base"));
  return parse_pose(m.required("camera_in_flange"));
}

geometry::CameraModel read_camera_file(const std::string& path) {
  return parse_camera_file(config::load_file(path));
}

geometry::StereoRig read_stereo_file(const std::string& path) {
  return parse_stereo_file(config::load_file(path));
}

Eigen::Isometry3d read_hand_eye_file(const std::string& path) {
  return parse_hand_eye_file(config::load_file(path));
}

geometry::CameraModel read_intrinsics(const std::string& path) {
  if (path.size() >= 4 && path.compare(path.size() - 4, 4, ".xml") == 0) {
    return read_visp_camera(path);
  }
  const Value document = config::load_file(path);
  const Map m = document.as_map({"version", "kind", "camera", "left", "right", "right_in_left",
                                 "baseline_mm", "calibration"});
  if (check_kind(m, {"camera", "stereo"}) == "stereo") return parse_stereo_file(document).left;
  return parse_camera_file(document);
}

geometry::CameraModel read_visp_camera(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot read the file");
  std::stringstream s;
  s << in.rdbuf();
  Xml xml{path, s.str()};
  for (auto c = xml.text.find("<!--"); c != std::string::npos; c = xml.text.find("<!--", c)) {
    const auto e = xml.text.find("-->", c);
    if (e == std::string::npos) xml.fail(c, "", "unterminated comment");
    std::replace_if(
        xml.text.begin() + static_cast<long>(c), xml.text.begin() + static_cast<long>(e + 3),
        [](char ch) { return ch != '\n'; }, ' ');
  }
  const auto camera = xml.element("camera", 0, xml.text.size());
  if (!camera) xml.fail(0, "camera", "no <camera> element: not a ViSP camera file");
  if (xml.element("camera", camera->second, xml.text.size())) {
    xml.fail(camera->second, "camera", "the file has several cameras; binpick reads one");
  }
  geometry::CameraModel c;
  const double width = xml.number("image_width", *camera, "camera");
  const double height = xml.number("image_height", *camera, "camera");
  if (width < 16 || width > 8192 || height < 16 || height > 8192 || width != std::floor(width) ||
      height != std::floor(height)) {
    xml.fail(camera->first, "camera.image_width",
             "expected a size in [16, 8192] pixels, got " + std::to_string(width) + "x" +
                 std::to_string(height));
  }
  c.width = static_cast<int>(width);
  c.height = static_cast<int>(height);
  std::optional<std::pair<std::size_t, std::size_t>> chosen;
  bool with_distortion = false;
  for (auto model = xml.element("model", camera->first, camera->second); model;
       model = xml.element("model", model->second, camera->second)) {
    const auto type = xml.element("type", model->first, model->second);
    if (!type) xml.fail(model->first, "camera.model.type", "missing");
    const std::string t = xml.content(*type);
    if (t == "perspectiveProjWithDistortion") {
      chosen = model;
      with_distortion = true;
    } else if (t == "perspectiveProjWithoutDistortion") {
      if (!with_distortion) chosen = model;
    } else {
      xml.fail(type->first, "camera.model.type",
               "expected perspectiveProjWithDistortion or perspectiveProjWithoutDistortion, got "
               "\"" +
                   t + "\"");
    }
  }
  if (!chosen) xml.fail(camera->first, "camera.model", "missing");
  c.fx = xml.number("px", *chosen, "camera.model");
  c.fy = xml.number("py", *chosen, "camera.model");
  c.cx = xml.number("u0", *chosen, "camera.model");
  c.cy = xml.number("v0", *chosen, "camera.model");
  if (!(c.fx > 0 && c.fy > 0)) xml.fail(chosen->first, "camera.model.px", "expected px, py > 0");
  c.distortion = {};
  // ViSP maps undistorted to distorted pixels with u = u0 + px x (1 + kud r^2): OpenCV's k1.
  if (with_distortion) c.distortion[0] = xml.number("kud", *chosen, "camera.model");
  return c;
}

Eigen::Isometry3d parse_visp_pose(const Value& document) {
  const Map m = document.as_map({"rows", "cols", "data"});
  const Value rows = m.required("rows");
  const Value cols = m.required("cols");
  if (rows.as_int() != 6) rows.fail("expected 6 (tx, ty, tz, tux, tuy, tuz)");
  if (cols.as_int() != 1) cols.fail("expected 1");
  const auto data = m.required("data").as_list();
  if (data.size() != 6)
    m.required("data").fail("expected 6 rows, got " + std::to_string(data.size()));
  double v[6];
  for (int i = 0; i < 6; ++i) v[i] = data[static_cast<std::size_t>(i)].as_numbers(1, -100, 100)[0];
  const Eigen::Vector3d tu(v[3], v[4], v[5]);
  if (tu.norm() > M_PI + 1e-6) m.required("data").fail("theta-u longer than pi");
  return pose_from_rotation_vector({v[0], v[1], v[2]}, tu);
}

Eigen::Isometry3d read_visp_pose(const std::string& path) {
  return parse_visp_pose(config::load_file(path));
}

}  // namespace binpick::calib
