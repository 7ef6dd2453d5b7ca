// The surface a stereo pair sees, as points on a grid: what the grasp planner keeps the gripper
// out of where no part model explains it (a neighbour the detector missed, a part on edge).
// Semi-global block matching (OpenCV's StereoSGBM) on rectified images at a reduced size, the
// disparities reprojected, then one point per cell of a square grid in the left camera's
// xy-plane: the median depth of the cell's pixels where they agree, in patches of some size.
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "binpick/geometry/camera.hpp"

namespace binpick::vision {

struct SurfaceOptions {
  double image_scale = 0.5;         // of the images matched (0.25..1): disparities shrink with it
  double presmooth_sigma_px = 1.5;  // Gaussian blur of the full images before reducing them
  double min_depth = 0.3;           // m from the left camera: what is nearer is not searched
  double max_depth = 0.7;           // m: nor what is farther
  int block_size = 5;               // SGBM's matched block (odd, 3..11), at the reduced size
  int uniqueness_percent = 10;
  // Mean gradient magnitude over the block [grey/px] below which a disparity is not used: on
  // a plain face SGBM's smoothness term fills in, often with a neighbour's depth. 0: all used.
  double min_texture = 0;
  double cell_size = 0.004;       // m, of the output grid
  int min_cell_pixels = 3;        // valid disparities a cell needs
  double max_cell_spread = 0.01;  // m: a cell whose depths spread more (interquartile) is out
  // Cells join a patch with a neighbour within neighbour_depth; smaller patches are out.
  int min_patch_cells = 25;
  double neighbour_depth = 0.008;  // m
};

// Rectification maps for one calibrated rig, built once; measure() is then per frame.
class SurfaceMeasurer {
 public:
  // std::invalid_argument naming the option or rig field that is wrong (a right camera not
  // beside the left one, a depth range that is empty, an image scale outside 0.25..1).
  SurfaceMeasurer(const geometry::StereoRig& rig, const SurfaceOptions& options = {});
  ~SurfaceMeasurer();
  SurfaceMeasurer(SurfaceMeasurer&&) noexcept;
  SurfaceMeasurer& operator=(SurfaceMeasurer&&) noexcept;

  // Points in the left camera's frame (m), one per grid cell seen in both images, in the
  // grid's row order. `left` and `right` are CV_8UC1 of the rig's sizes;
  // std::invalid_argument otherwise.
  std::vector<Eigen::Vector3f> measure(const cv::Mat& left, const cv::Mat& right) const;

  const SurfaceOptions& options() const;

 private:
  struct Maps;
  std::unique_ptr<Maps> maps_;
};

}  // namespace binpick::vision
