#include "binpick/cell/cell_config.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "binpick/geometry/pose.hpp"

namespace binpick::cell {
namespace {

using config::Map;
using config::Value;

constexpr double mm = 1e-3;
constexpr double deg = M_PI / 180;

Eigen::Vector3d vector3(const Value& v, double scale, double min = -1e9, double max = 1e9) {
  const auto n = v.as_numbers(3, min, max);
  return Eigen::Vector3d(n[0], n[1], n[2]) * scale;
}

Eigen::Isometry3d read_pose(const Value& v) {
  const Map m = v.as_map({"position_mm", "rpy_deg"});
  return geometry::pose_from_xyz_rpy(vector3(m.required("position_mm"), mm),
                                     vector3(m.required("rpy_deg"), deg, -360, 360));
}

sim::Bin read_bin(const Value& v) {
  const Map m = v.as_map(
      {"inner_size_mm", "wall_height_mm", "wall_thickness_mm", "floor_thickness_mm", "pose"});
  sim::Bin bin;
  const auto size = m.required("inner_size_mm").as_numbers(2, 1, 10000);
  bin.inner_size_x = size[0] * mm;
  bin.inner_size_y = size[1] * mm;
  bin.wall_height = m.required("wall_height_mm").as_double(1, 5000) * mm;
  bin.wall_thickness = m.get("wall_thickness_mm", 10.0, 1, 500) * mm;
  bin.floor_thickness = m.get("floor_thickness_mm", 10.0, 1, 500) * mm;
  bin.pose = read_pose(m.required("pose"));
  return bin;
}

geometry::StereoRig read_camera(const Value& v) {
  const Map m = v.as_map({"width_px", "height_px", "focal_length_mm", "pixel_pitch_um",
                          "distortion", "baseline_mm", "hand_eye"});
  geometry::CameraModel c;
  c.width = static_cast<int>(m.required("width_px").as_int(16, 8192));
  c.height = static_cast<int>(m.required("height_px").as_int(16, 8192));
  const double focal = m.required("focal_length_mm").as_double(1, 1000);
  const double pitch_mm = m.required("pixel_pitch_um").as_double(0.5, 100) * 1e-3;
  c.fx = c.fy = focal / pitch_mm;
  c.cx = (c.width - 1) / 2.0;
  c.cy = (c.height - 1) / 2.0;
  if (const auto d = m.optional("distortion")) {
    const auto k = d->as_numbers(5, -10, 10);
    std::copy(k.begin(), k.end(), c.distortion.begin());
  }
  geometry::StereoRig rig;
  rig.left = c;
  rig.right = c;
  rig.right_in_left.translation() =
      Eigen::Vector3d(m.required("baseline_mm").as_double(1, 5000) * mm, 0, 0);
  rig.left_in_flange = read_pose(m.required("hand_eye"));
  return rig;
}

ControllerLink read_controller(const Value& v) {
  ControllerLink c;
  if (!v.is_map()) {
    if (v.as_string() == "sim") return c;
    v.fail("expected sim, {host: H, port: P} or {serial: DEVICE, baud: B}");
  }
  const Map m = v.as_map({"host", "port", "serial", "baud"});
  c.sim = false;
  c.host = m.get("host", c.host);
  c.port = static_cast<int>(m.get("port", std::int64_t{c.port}, 1, 65535));
  c.serial = m.get("serial", c.serial);
  c.baud = static_cast<int>(m.get("baud", std::int64_t{c.baud}, 1200, 4000000));
  if (c.host.empty() && c.serial.empty()) v.fail("expected sim, a host or a serial device");
  return c;
}

SimErrorModel read_sim(const Value& v) {
  const Map m =
      v.as_map({"seed", "rig_perturbation", "image_noise_grey", "blur_sigma_px", "supersampling",
                "exposure", "robot_repeatability_mm", "robot_repeatability_deg"});
  SimErrorModel s;
  s.seed = static_cast<std::uint64_t>(m.get("seed", std::int64_t{1}, 0, INT64_MAX));
  if (const auto p = m.optional("rig_perturbation")) {
    const Map pm =
        p->as_map({"focal_px", "principal_px", "distortion_k1", "extrinsic_deg", "extrinsic_mm"});
    auto& r = s.rig_perturbation;
    r.focal_px = pm.get("focal_px", 3.0, 0, 100);
    r.principal_px = pm.get("principal_px", 2.0, 0, 100);
    r.distortion_k1 = pm.get("distortion_k1", 0.005, 0, 1);
    r.extrinsic_rad = pm.get("extrinsic_deg", 0.2, 0, 10) * deg;
    r.extrinsic_m = pm.get("extrinsic_mm", 1.0, 0, 50) * mm;
  }
  s.image_noise_grey = m.get("image_noise_grey", 2.0, 0, 50);
  s.blur_sigma_px = m.get("blur_sigma_px", 0.7, 0, 10);
  s.supersampling = static_cast<int>(m.get("supersampling", std::int64_t{4}, 1, 8));
  s.exposure = m.get("exposure", 1.0, 0.01, 100);
  s.robot_repeatability = m.get("robot_repeatability_mm", 0.05, 0, 10) * mm;
  s.robot_repeatability_rad = m.get("robot_repeatability_deg", 0.01, 0, 10) * deg;
  return s;
}

}  // namespace

CellConfig parse_cell_config(const Value& document) {
  const Map m =
      document.as_map({"cell_id", "data_folder", "controller", "bin", "camera", "poses", "sim"});
  CellConfig cell;
  cell.cell_id = m.required("cell_id").as_string();
  if (cell.cell_id.empty()) m.required("cell_id").fail("expected a non-empty cell id");
  if (const auto d = m.optional("data_folder")) {
    cell.data_folder = d->as_string();
    if (cell.data_folder.empty()) d->fail("expected a folder");
  }
  if (const auto c = m.optional("controller")) cell.controller = read_controller(*c);
  cell.bin = read_bin(m.required("bin"));
  cell.nominal_rig = read_camera(m.required("camera"));
  if (const auto p = m.optional("poses")) {
    const Map pm = p->as_map({"overview_height_mm", "fine_distance_mm"});
    cell.poses.overview_height = pm.get("overview_height_mm", 1400.0, 100, 10000) * mm;
    cell.poses.fine_distance = pm.get("fine_distance_mm", 500.0, 50, 5000) * mm;
  }
  if (const auto s = m.optional("sim")) cell.sim = read_sim(*s);
  return cell;
}

CellConfig load_cell_config(const std::string& path) {
  return parse_cell_config(config::load_file(path));
}

Eigen::Isometry3d overview_camera_pose(const CellConfig& cell) {
  // Looking down: camera z = -bin z, camera x = bin x, camera y = -bin y.
  Eigen::Isometry3d in_bin = Eigen::Isometry3d::Identity();
  in_bin.linear() << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  in_bin.translation() = Eigen::Vector3d(0, 0, cell.poses.overview_height);
  return cell.bin.pose * in_bin;
}

}  // namespace binpick::cell
