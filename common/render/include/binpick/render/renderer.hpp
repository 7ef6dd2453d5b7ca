// Offscreen rendering of the simulation twin (OSMesa, GL 3.3 core on llvmpipe): grey images
// of metal parts and calibration targets as a real camera with lens distortion would see
// them, plus exact metric depth and per-pixel instance ids for ground truth.
//
// Cameras are geometry::CameraModel, in OpenCV's conventions.
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "binpick/geometry/camera.hpp"
#include "binpick/sim/mesh.hpp"

namespace binpick::render {

struct RenderOptions {
  // k x k samples a pixel (k = 1, 2, 4, 6 or 8), placed as N-rooks (every sample on its own
  // row and column of a k^2 grid): a regular k x k grid would quantise straight edges to
  // 1/k pixel. Rendered as k^2 / 4 passes of 4x multisampling.
  int supersampling = 4;
  double exposure = 1.0;     // grey = exposure * radiance, radiance 1 for white at 0.5 m
  double ambient = 0.08;     // fraction of the light that reaches every surface
  double specular = 0.6;     // metal highlight strength
  double shininess = 30;     // Blinn-Phong exponent
  double blur_sigma_px = 0;  // Gaussian blur of the final image (lens, focus)
  double noise_sigma = 0;    // Gaussian noise in grey levels
  std::uint64_t noise_seed = 0;
  // Depth and ids too; without them (a camera's images only) a supersampled frame skips the
  // pass of its own they take (~1/6 of its time at k = 4).
  bool truth = true;
};

// A mesh placed in the world (robot base) frame.
struct MeshInstance {
  const sim::Mesh* mesh = nullptr;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // mesh frame in world
  std::uint16_t id = 1;                                    // 0 is background
  double albedo = 0.55;
};

// A chessboard target: squares of `square_m`, `inner_cols` x `inner_rows` inner corners.
// Its frame: origin at the first inner corner, x along a row, y down the columns, z into
// the board (OpenCV's calibration convention); the board lies in z = 0.
struct Chessboard {
  int inner_cols = 9;
  int inner_rows = 6;
  double square_m = 0.02;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // board frame in world
  std::uint16_t id = 65535;
};

// Inner corners of `board` in its own frame, row by row (cv::findChessboardCorners order).
std::vector<Eigen::Vector3d> chessboard_corners(const Chessboard& board);

struct RenderedView {
  cv::Mat grey;  // CV_8UC1
  // Empty without RenderOptions::truth:
  cv::Mat depth_m;  // CV_32FC1, camera z of the nearest surface; 0 where nothing is hit
  cv::Mat ids;      // CV_16UC1, instance id of the nearest surface; 0 where nothing is hit
};

class Renderer {
 public:
  Renderer();
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // `camera_pose`: camera frame in world. Throws std::invalid_argument naming the bad
  // argument (empty mesh, vertex index out of range, non-positive size or focal length,
  // supersampling not 1, 2, 4, 6 or 8).
  //
  // Meshes stay on the GPU between calls, keyed by address and checked by a content hash
  // every call: a mesh edited in place (or freed and replaced at the same address) is
  // uploaded again, and one unused for 64 calls is dropped. Rendering many instances of one
  // mesh costs one upload.
  RenderedView render(const geometry::CameraModel& camera, const Eigen::Isometry3d& camera_pose,
                      const std::vector<MeshInstance>& meshes,
                      const std::vector<Chessboard>& boards, const RenderOptions& options);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace binpick::render
