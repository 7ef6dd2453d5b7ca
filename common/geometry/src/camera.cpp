#include "binpick/geometry/camera.hpp"

#include <cmath>

#include "binpick/geometry/pose.hpp"

namespace binpick::geometry {
namespace {

// splitmix64: a seeded stream that is the same with every standard library (std::
// distributions are not), so a seed names the same rig everywhere.
class Stream {
 public:
  explicit Stream(std::uint64_t seed) : state_(seed) {}
  double uniform() {  // [0, 1)
    std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
  double normal() {  // Box-Muller
    const double u1 = 1.0 - uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
  }

 private:
  std::uint64_t state_;
};

void perturb_camera(CameraModel& c, const RigPerturbation& a, Stream& s) {
  c.fx += a.focal_px * s.normal();
  c.fy += a.focal_px * s.normal();
  c.cx += a.principal_px * s.normal();
  c.cy += a.principal_px * s.normal();
  c.distortion[0] += a.distortion_k1 * s.normal();
}

void perturb_pose(Eigen::Isometry3d& pose, const RigPerturbation& a, Stream& s) {
  const Eigen::Vector3d drpy(a.extrinsic_rad * s.normal(), a.extrinsic_rad * s.normal(),
                             a.extrinsic_rad * s.normal());
  const Eigen::Vector3d dt(a.extrinsic_m * s.normal(), a.extrinsic_m * s.normal(),
                           a.extrinsic_m * s.normal());
  pose = pose * pose_from_xyz_rpy(dt, drpy);
}

}  // namespace

StereoRig perturbed_rig(const StereoRig& nominal, const RigPerturbation& amount,
                        std::uint64_t seed) {
  Stream s(seed);
  StereoRig rig = nominal;
  perturb_camera(rig.left, amount, s);
  perturb_camera(rig.right, amount, s);
  perturb_pose(rig.right_in_left, amount, s);
  perturb_pose(rig.left_in_flange, amount, s);
  return rig;
}

Eigen::Vector2d project(const CameraModel& c, const Eigen::Vector3d& p) {
  const double x = p.x() / p.z(), y = p.y() / p.z();
  const double r2 = x * x + y * y;
  const auto& d = c.distortion;
  const double radial = 1 + d[0] * r2 + d[1] * r2 * r2 + d[4] * r2 * r2 * r2;
  const double xd = x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x);
  const double yd = y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y;
  return {c.fx * xd + c.cx, c.fy * yd + c.cy};
}

}  // namespace binpick::geometry
