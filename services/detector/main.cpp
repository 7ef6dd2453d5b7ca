// binpick-detector: parses its flags, loads its settings file, loads the calibrated left camera
// and every registered overview pattern from the cell data folder, and runs the detector node
// until SIGTERM.
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"
#include "binpick/pose/part_pose.hpp"
#include "binpick/pose/surface_settings.hpp"
#include "binpick/service/service.hpp"
#include "detector.hpp"
#include "detector_node.hpp"

namespace {

using namespace binpick;

const service::Description description{.program = "binpick-detector",
                                       .service = "detector",
                                       .version = BINPICK_VERSION,
                                       .usage = R"(usage: binpick-detector [options]

The candidate detector. Answers every overview StereoFrame of its cell with Candidates, echoing
the frame's request id: geometric pattern matching (GPM) of every registered overview pattern
inside the bin's image region, ranked by score, each with the winning pattern, image position,
angle, scale and a rough 3D position in the base frame (the match origin back-projected through
the calibrated camera to the depth the match's scale gives, kept inside the bin). No match is
status OK with no candidates: the bin is empty. A failed frame or an image that cannot be
searched is answered FAILED with the reason.

At start-up it reads from the cell data folder (--data, or cell.yaml's data_folder):
  calibration/stereo.yaml, calibration/hand_eye.yaml   the left camera and its flange pose
  parts/<part>/registration.yaml and its overview model files
(written by `binpick cell prepare`); a missing or bad file exits with status 2.

Hot standby: start a second instance with the same options and its own name (--instance
detector-2). Both answer every frame; the sequencer uses the first reply of a request id and
drops the other, so the death of either costs no request and no wait (DESIGN §6).

options (each overrides the settings file):
  --parts P[,P...]    search these registered parts only (default: every registered part)

settings file (every key optional):
  parts: [wheel_hub]          # default: every registered part
  search:
    min_score: 0.5            # mean gradient-direction agreement a match must reach (0..1]
    max_overlap: 0.5          # share of edges a weaker match may share with a better one
    scale: [0.97, 1.25]       # of the registration on the bin floor; parts high in a pile
                              # are nearer the camera and look up to ~1.21x larger
    polarity: use             # or ignore (contrast inversion still matches)
    max_tilt_deg: 0           # > 0: also fit parts seen askew (slower)
    greediness: 0.9           # 0..1: how early a hopeless pose is dropped
    num_matches: 40           # at most this many candidates (0: all above min_score)
    threads: 2
  surface:                    # the bin's surface from the overview pair, for the planner
    measure: true             # false: Candidates.surface stays empty
    image_scale: 0.5          # of the images block-matched (0.25..1)
    depth_mm: [900, 1500]     # from the left camera, the range searched (default: 0.3 m
                              # above the bin's walls to 0.1 m below its floor, as seen from
                              # the cell's overview; these for config/cell.yaml)
    cell_mm: 5                # one point per cell of this grid
    min_texture: 4            # grey/px of gradient a block needs: SGBM fills plain faces
                              # with a neighbour's depth (0: every block)
  remembered_replies: 8       # replies kept for repeated request ids

An overview frame with a right image also gets the surface the pair shows (semi-global block
matching of the rectified pair, one point per cell in the base frame) in Candidates.surface:
the grasp planner keeps the gripper out of it beyond the fine views' narrow overlap.
)"};

struct Settings {
  std::vector<std::string> parts;
  vision::SearchOptions search = detector::default_search();
  std::optional<vision::SurfaceOptions> surface = detector::overview_surface_options();
  detector::NodeSettings node;
};

std::vector<std::string> part_list(const config::Value& value) {
  std::vector<std::string> parts;
  for (const auto& v : value.as_list()) {
    parts.push_back(v.as_string());
    if (parts.back().empty()) v.fail("expected a part name");
  }
  return parts;
}

Settings load_settings(const std::string& path) {
  Settings s;
  if (path.empty()) return s;
  const auto top =
      config::load_file(path).as_map({"parts", "search", "surface", "remembered_replies"});
  if (const auto v = top.optional("parts")) s.parts = part_list(*v);
  if (const auto v = top.optional("search")) {
    const auto m = v->as_map({"min_score", "max_overlap", "scale", "polarity", "max_tilt_deg",
                              "greediness", "num_matches", "threads"});
    auto& o = s.search;
    o.min_score = m.get("min_score", o.min_score, 0.01, 1);
    o.max_overlap = m.get("max_overlap", o.max_overlap, 0, 1);
    if (const auto scale = m.optional("scale")) {
      const auto range = scale->as_numbers(2, 0.1, 10);
      if (range[0] > range[1]) scale->fail("expected [min, max] with min <= max");
      o.scale_min = range[0];
      o.scale_max = range[1];
    }
    if (const auto polarity = m.optional("polarity")) {
      o.polarity = polarity->as_choice({"use", "ignore"}) == 0 ? vision::Polarity::use
                                                               : vision::Polarity::ignore;
    }
    o.max_tilt_deg = m.get("max_tilt_deg", o.max_tilt_deg, 0, 60);
    o.greediness = m.get("greediness", o.greediness, 0, 1);
    o.num_matches = static_cast<int>(m.get("num_matches", std::int64_t{o.num_matches}, 0, 100000));
    o.threads = static_cast<int>(m.get("threads", std::int64_t{o.threads}, 1, 64));
  }
  if (const auto v = top.optional("surface")) {
    s.surface = pose::parse_surface_settings(*v, detector::overview_surface_options());
  }
  s.node.remembered_replies = static_cast<std::size_t>(
      top.get("remembered_replies", static_cast<std::int64_t>(s.node.remembered_replies), 1, 1000));
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::optional<std::vector<std::string>> parts;
  const auto options =
      service::parse_args(description, {argv + 1, argv + argc}, [&](config::ArgReader& r) {
        if (!r.is("--parts")) return false;
        std::vector<std::string> list;
        std::stringstream text(r.value());
        for (std::string part; std::getline(text, part, ',');) {
          if (part.empty()) r.fail("--parts: expected P[,P...], got an empty name");
          list.push_back(part);
        }
        if (list.empty()) r.fail("--parts: expected P[,P...]");
        parts = std::move(list);
        return true;
      });
  auto s = service::load_or_exit([&] { return load_settings(options.config_path); });
  if (parts) s.parts = *parts;
  return service::run(description, options, [&](service::Runtime& runtime) {
    // ConfigError here (a missing calibration, registration or model file) exits 2.
    const auto data = runtime.data();
    auto camera = detector::load_left_camera(data);
    auto models = detector::load_overview_models(data, s.parts);
    LOG_INFO << models.size() << " overview patterns of " << (s.parts.empty() ? "every" : "the")
             << " registered part" << (s.parts.size() == 1 ? "" : "s") << " from "
             << data.root().string() << "; scale " << s.search.scale_min << "-"
             << s.search.scale_max << ", min score " << s.search.min_score;
    std::optional<detector::OverviewSurface> surface;
    if (s.surface) {
      const auto rig = pose::load_rig(data);
      try {
        surface.emplace(vision::SurfaceMeasurer(
                            rig, detector::with_cell_depth_range(*s.surface, runtime.cell())),
                        rig.left_in_flange);
      } catch (const std::invalid_argument& e) {
        throw config::ConfigError(data.stereo_file().string(), 0, "", e.what());
      }
    }
    return std::make_unique<detector::DetectorNode>(
        runtime,
        detector::CandidateDetector(std::move(models), std::move(camera), runtime.cell().bin,
                                    s.search),
        s.node, std::move(surface));
  });
}
