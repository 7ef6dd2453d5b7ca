// binpick-pose-estimator: parses its flags, loads its settings file, the cell folder's
// calibration and registrations, and runs the pose estimator node until SIGTERM.
#include <optional>
#include <string>

#include "binpick/config/config.hpp"
#include "binpick/pose/surface_settings.hpp"
#include "binpick/service/service.hpp"
#include "pose_estimator_node.hpp"

namespace {

using namespace binpick;

const service::Description description{.program = "binpick-pose-estimator",
                                       .service = "pose-estimator",
                                       .version = BINPICK_VERSION,
                                       .usage = R"(usage: binpick-pose-estimator [options]

The fine search (paper §4-§6). Answers every fine StereoFrame of its cell with a PoseEstimate:
the registered fine models matched in both images around the candidate hint, the part's circle
features refined by ellipse fitting, triangulated, validated against the part's feature
distances, and the pose in the base frame with its 6-DOF offset from the reference pose. A
frame that cannot be measured is REJECTED, a part that is not found FAILED, with the reason.

It reads the cell folder (--data, else cell.yaml's data_folder) at start-up:
calibration/stereo.yaml, calibration/hand_eye.yaml and parts/<part>/registration.yaml with
the models they name, as `binpick cell prepare` writes them; a missing or bad file exits 2.

Hot standby: start a second instance with the same options and its own name (--instance
pose-estimator-2). Both answer every frame; the sequencer and the grasp planner use the first
reply of a request id, so the death of either costs no request and no wait (DESIGN §6).

settings file (every key optional):
  search_radius_mm: 50       # the match is searched this far around the candidate hint
  max_tilt_deg: 30           # parts lying askew up to this much are followed
  min_score: 0.5             # of the fine model's match
  threads: 2                 # of the matcher
  surface:                   # what the frame shows, for the planner's collision checks
    measure: true            # false: PoseEstimate.surface stays empty
    image_scale: 0.5         # of the images block-matched (0.25..1)
    depth_mm: [300, 700]     # from the left camera, the range searched (default: 200 mm
                             # either side of the registered fine models' distances)
    cell_mm: 4               # one point per cell of this grid
    min_texture: 0           # grey/px of gradient a block needs (0: every block)
  remembered_replies: 16     # replies kept for repeated request ids

A measured frame's PoseEstimate (with a pose or FAILED) also carries the surface both images
show (semi-global block matching of the rectified pair): one point per cell in the base frame,
the part's own among them. The grasp planner keeps the gripper out of it wherever no part
model explains it.
)"};

pose_estimator::NodeSettings load_settings(const std::string& path) {
  pose_estimator::NodeSettings s;
  if (path.empty()) return s;
  const auto top = config::load_file(path).as_map({"search_radius_mm", "max_tilt_deg", "min_score",
                                                   "threads", "surface", "remembered_replies"});
  s.search.search_radius =
      top.get("search_radius_mm", s.search.search_radius * 1e3, 1.0, 500.0) * 1e-3;
  s.search.max_tilt_deg = top.get("max_tilt_deg", s.search.max_tilt_deg, 0.0, 60.0);
  s.search.min_score = top.get("min_score", s.search.min_score, 0.1, 1.0);
  s.search.threads =
      static_cast<int>(top.get("threads", static_cast<std::int64_t>(s.search.threads), 1, 64));
  if (const auto v = top.optional("surface"))
    s.surface = pose::parse_surface_settings(*v, *s.surface);
  s.remembered_replies = static_cast<std::size_t>(
      top.get("remembered_replies", static_cast<std::int64_t>(s.remembered_replies), 1, 1024));
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const auto options = service::parse_args(description, {argv + 1, argv + argc});
  const auto settings = service::load_or_exit([&] { return load_settings(options.config_path); });
  return service::run(description, options, [&](service::Runtime& runtime) {
    // A ConfigError here (calibration, registration, model file) is the one-line exit 2.
    // A part standing on its edge stands inside the cell's bin.
    auto in_bin = settings;
    in_bin.search.bin = runtime.cell().bin;
    auto models = pose_estimator::load_cell_models(runtime.data(), in_bin);
    return std::make_unique<pose_estimator::PoseEstimatorNode>(runtime, std::move(models), in_bin);
  });
}
