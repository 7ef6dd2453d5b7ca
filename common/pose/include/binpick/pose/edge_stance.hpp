// A flat part standing on its edge (sim::on_edge: a connecting rod on a cap bolt boss and its
// small eye) shows no face to a camera above it: its features lie in vertical planes. What
// the fine pair sees of it is its top, a strip along its outline, whose borders are sharp
// edges in both images. Its pose comes from those edges: the stance's top (from the part's
// mesh, no image needed) is found in the left image by the shape matcher (a model drawn from
// the stance's outline as the view sees it, any turn), then its position along the floor,
// turn and height are refined so that the outline's projections lie on the edges of both
// images (the mean agreement of the image gradients with the outline's normals, as the
// matcher scores). The stereo pair fixes the height: what stands on its edge stands on the
// floor, and a fit more than max_height_offset above or below it is not taken.
//
// Usage (the pose estimator, a candidate an on-edge overview model found):
//   const pose::EdgeStance stance(part);  // once per part
//   const auto fit = pose::fit_edge_stance(view, rig, stance, cell.bin.pose, hint_in_base);
//   if (fit.ok) use(fit.part_in_base);
//
// Metres and radians, the base frame as in geometry/pose.hpp.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "binpick/geometry/camera.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/sim/part.hpp"

namespace binpick::pose {

// The ways a part stands on its edge: sim::on_edge, and on its other side unless
// sim::turned_over_symmetry maps the part onto itself (a rod). Each stance is centred (its
// footprint's bounding box about the stance frame's origin; z up, the floor at z = 0).
class EdgeStance {
 public:
  // A point of the top's outline: in the stance frame, its outward normal along the floor,
  // and its share of the score (each way the outline faces weighs alike; they sum to 1).
  struct Edge {
    Eigen::Vector3d point;
    Eigen::Vector3d normal;
    double weight = 0;
  };
  struct Stance {
    Eigen::Isometry3d part_in_stance = Eigen::Isometry3d::Identity();
    std::vector<Edge> outline;
    // The top seen from above: cell centres with the height of the highest point over them.
    std::vector<Eigen::Vector3d> top;
    std::vector<double> shade;  // per cell of the top: its normal's z (lit from above)
    double mean_height = 0;     // of the top [m]
  };

  // `cell` [m]: of the grid the top is found on. Throws std::invalid_argument for a part
  // without a mesh or a cell outside 0.5..5 mm.
  explicit EdgeStance(const sim::PartModel& part, double cell = 0.001);

  const std::vector<Stance>& stances() const { return stances_; }
  double cell() const { return cell_; }

 private:
  std::vector<Stance> stances_;
  double cell_;
};

struct EdgeStanceFitOptions {
  // The stance's centre is sought within this distance of the hint along the floor.
  double search_radius = 0.05;  // [m]
  // Mean agreement of the outline with the edges of the left and the right image, 0..1 (a
  // rod partly out of the fine view's image scores from 0.53 up; one lying flat or none is
  // not found by the matcher at 0.4).
  double min_score = 0.5;
  double right_min_score = 0.45;
  double min_contrast = 8;           // [grey/px] an edge weaker counts as none
  double max_height_offset = 0.012;  // [m] of the stance from the floor
  int coarse_matches = 3;            // the matcher's best followed (each also turned 180°)
  double slide_range = 0.03;         // [m] each is slid along its length, either way
  // > 0: the floor's half sizes along its x and y (a bin's inner floor, its frame at the
  // centre). A stance whose top reaches beyond them is not taken: a wall's top, seen from
  // above, is a long strip like a rod's edge.
  Eigen::Vector2d floor_half_size = Eigen::Vector2d::Zero();  // [m]
};

struct EdgeStanceFit {
  bool ok = false;
  std::string reason;  // why not: "no part standing on its edge ...", with the figures
  Eigen::Isometry3d part_in_base = Eigen::Isometry3d::Identity();
  double score = 0;  // left image
  double right_score = 0;
  double height_offset = 0;  // [m] of the stance above the floor
};

// The stance of `stance` whose outline `view`'s edges fit best near `hint_in_base` on the
// floor `floor_in_base` (z up at the floor). Bad images are a reason, not an exception.
EdgeStanceFit fit_edge_stance(const StereoView& view, const geometry::StereoRig& rig,
                              const EdgeStance& stance, const Eigen::Isometry3d& floor_in_base,
                              const Eigen::Vector3d& hint_in_base,
                              const EdgeStanceFitOptions& options = {});

}  // namespace binpick::pose
