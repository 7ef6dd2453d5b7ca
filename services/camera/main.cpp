// binpick-camera: parses its flags, loads its settings file, opens the backend and runs the
// camera node until SIGTERM.
#include <algorithm>
#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "binpick/cell/cell_data.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"
#include "binpick/service/service.hpp"
#include "camera_node.hpp"
#include "files_backend.hpp"
#include "sim_backend.hpp"
#include "v4l2_backend.hpp"

namespace {

using namespace binpick;

const service::Description description{.program = "binpick-camera",
                                       .service = "camera",
                                       .version = BINPICK_VERSION,
                                       .usage = R"(usage: binpick-camera [options]

The stereo camera on the robot flange. Answers every CaptureRequest with a StereoFrame (the left
image only for an overview), stamped with the flange pose of the robot gateway's latest
RobotState at the capture instant; a frame that cannot be taken (no RobotState, robot moving,
no image) comes back with status FAILED and the reason.

Backends:
  sim     renders binpick-sim's sim/World (common/render) from the RobotState flange pose, with
          the cell's true rig: config/cell.yaml's nominal rig perturbed by sim.seed
  files   replays a folder of recorded pairs (*left*.png with *right*.png), in name order
  v4l2    USB cameras through OpenCV: two devices, or one delivering side-by-side pairs

Exposure: the cell folder's calibration/camera.yaml (--data, else cell.yaml's data_folder), which
binpick cell prepare writes, sets it as a multiple of the camera's base exposure (sim: the cell
file's sim.exposure; v4l2: the device's when opened; files: as recorded); without it, the base.
A CaptureRequest may ask for another multiple.

options (each overrides the settings file):
  --backend sim|files|v4l2   (default sim)
  --folder DIR               files: the folder of pairs
  --device DEV               v4l2: the left (or side-by-side) device (default /dev/video0)
  --right-device DEV         v4l2: the right device (default: side by side)

settings file (every key optional):
  backend: sim
  files: {folder: recordings/}
  v4l2: {left: /dev/video0, right: /dev/video1, width: 640, height: 480}
  max_state_age_ms: 500      # an older RobotState is not the robot's pose now
  state_wait_ms: 500         # how long a capture waits for a RobotState that allows it
  first_state_wait_ms: 3000  # the same for the first RobotState after a (re)start
  stream: {rate_hz: 0, stereo: false}  # > 0: free-running frames for monitoring on
                             # binpick/camera_stream (purpose MONITOR), with the latest
                             # RobotState's pose, between the requests' captures (sim, v4l2)
)"};

struct Settings {
  int backend = 0;  // index into kBackends
  std::string folder;
  std::optional<config::Value> folder_value;  // where the folder came from, for errors
  std::vector<camera::StereoFiles> pairs;
  std::optional<config::Value> stream_value;  // for errors
  camera::V4l2Settings v4l2;
  camera::NodeSettings node;
};

constexpr std::array<std::string_view, 3> kBackends = {"sim", "files", "v4l2"};

Settings load_settings(const std::string& path) {
  Settings s;
  if (path.empty()) return s;
  const auto top =
      config::load_file(path).as_map({"backend", "files", "v4l2", "max_state_age_ms",
                                      "state_wait_ms", "first_state_wait_ms", "stream"});
  if (const auto v = top.optional("backend"))
    s.backend = static_cast<int>(v->as_choice({kBackends[0], kBackends[1], kBackends[2]}));
  if (const auto v = top.optional("files")) {
    const auto m = v->as_map({"folder"});
    s.folder_value = m.required("folder");
    s.folder = s.folder_value->as_string();
  }
  if (const auto v = top.optional("v4l2")) {
    const auto m = v->as_map({"left", "right", "width", "height"});
    s.v4l2.left = m.get("left", s.v4l2.left);
    s.v4l2.right = m.get("right", s.v4l2.right);
    s.v4l2.width = static_cast<int>(m.get("width", std::int64_t{640}, 16, 8192));
    s.v4l2.height = static_cast<int>(m.get("height", std::int64_t{480}, 16, 8192));
  }
  s.node.max_state_age = std::chrono::milliseconds(
      top.get("max_state_age_ms", std::int64_t{s.node.max_state_age.count()}, 1, 60000));
  s.node.state_wait = std::chrono::milliseconds(
      top.get("state_wait_ms", std::int64_t{s.node.state_wait.count()}, 0, 10000));
  s.node.first_state_wait = std::chrono::milliseconds(
      top.get("first_state_wait_ms", std::int64_t{s.node.first_state_wait.count()}, 0, 60000));
  if (const auto v = top.optional("stream")) {
    const auto m = v->as_map({"rate_hz", "stereo"});
    s.node.stream_hz = m.get("rate_hz", 0.0, 0.0, 30.0);
    s.node.stream_stereo = m.get("stereo", false);
    s.stream_value = m.optional("rate_hz");
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  std::optional<int> backend;
  std::optional<std::string> folder, device, right_device;
  const auto options =
      service::parse_args(description, {argv + 1, argv + argc}, [&](config::ArgReader& r) {
        if (r.is("--backend")) {
          const auto& v = r.value();
          const auto it = std::find(kBackends.begin(), kBackends.end(), v);
          if (it == kBackends.end()) r.fail("--backend: expected sim, files or v4l2");
          backend = static_cast<int>(it - kBackends.begin());
        } else if (r.is("--folder")) {
          folder = r.value();
        } else if (r.is("--device")) {
          device = r.value();
        } else if (r.is("--right-device")) {
          right_device = r.value();
        } else {
          return false;
        }
        return true;
      });
  auto s = service::load_or_exit([&] {
    auto loaded = load_settings(options.config_path);
    if (backend) loaded.backend = *backend;
    if (folder) {
      loaded.folder = *folder;
      loaded.folder_value.reset();
    }
    // The folder is checked before anything starts, named where it came from: the settings
    // file's key or the flag (exit 2 either way).
    if (loaded.backend == 1) {
      if (loaded.node.stream_hz > 0) {
        loaded.stream_value->fail(
            "the files backend replays recorded pairs: a stream would take them from the "
            "requests (stream with sim or v4l2)");
      }
      try {
        if (loaded.folder.empty()) throw std::invalid_argument("the files backend needs a folder");
        loaded.pairs = camera::find_stereo_pairs(loaded.folder);
      } catch (const std::invalid_argument& e) {
        if (loaded.folder_value) loaded.folder_value->fail(e.what());
        throw config::ConfigError(description.program, 0, "--folder", e.what());
      }
    }
    return loaded;
  });
  if (device) s.v4l2.left = *device;
  if (right_device) s.v4l2.right = *right_device;
  return service::run(description, options, [&](service::Runtime& runtime) {
    std::unique_ptr<camera::Backend> source;
    switch (s.backend) {
      case 0:
        source = std::make_unique<camera::SimBackend>(runtime.participant(), runtime.cell());
        break;
      case 1:
        source = std::make_unique<camera::FilesBackend>(s.pairs);
        break;
      default:
        source = std::make_unique<camera::V4l2Backend>(s.v4l2);
    }
    auto node = s.node;
    node.exposure = cell::read_camera_settings(runtime.data()).exposure;
    LOG_INFO << "exposure " << node.exposure << " x the camera's base ("
             << (std::filesystem::exists(runtime.data().camera_file())
                     ? runtime.data().camera_file().string()
                     : std::string("not prepared: the base"))
             << ")";
    return std::make_unique<camera::CameraNode>(runtime, std::move(source), node);
  });
}
