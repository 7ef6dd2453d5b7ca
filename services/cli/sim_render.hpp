// `binpick sim render`: a pile of parts in the cell's bin, seen by the simulated stereo
// camera, with ground truth; how a user checks a new part before a cell exists.
#pragma once

#include <string>

namespace binpick::cli {

struct SimRenderOptions {
  std::string part = "wheel_hub";  // a name under config/parts/ or a .yaml path
  int parts = 20;
  std::uint64_t seed = 1;
  std::string pose = "overview";  // or the left camera's pose as JSON, inline or a file
  std::string out_dir;
  std::string json_path;
  std::string cell_path;      // default: config/cell.yaml of this installation
  int width = 0, height = 0;  // 0: the cell camera's size; else intrinsics scaled
  int repeat = 1;             // render the pair this many times; timings are medians
  int supersampling = 0;      // k x k samples a pixel; 0: the cell's (sim.supersampling)
};

int run_sim_render(const SimRenderOptions& options);

}  // namespace binpick::cli
