// binpick-sim: the simulated robot controller. Parses its flags, loads the optional settings
// file, the cell and the part, builds the pile, and serves the robot protocol on 127.0.0.1 (or on
// a pseudo-terminal) and sim/World on the bus until SIGINT or SIGTERM.
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <numbers>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "binpick/cell/cell_config.hpp"
#include "binpick/config/args.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"
#include "collision.hpp"
#include "controller.hpp"
#include "server.hpp"
#include "world.hpp"
#include "world_publisher.hpp"

namespace {

constexpr const char* usage = R"(usage: binpick-sim [options]

Simulated robot controller: serves the robot protocol (common/protocol/PROTOCOL.md) on
127.0.0.1 TCP, or with --pty on a pseudo-terminal as a serial controller would, to one robot
gateway at a time, moves the flange on straight lines with trapezoidal speed profiles, and
runs the gripper. Owns a Bullet pile of parts in the cell's bin: closing
the gripper with its tool centre point (TCP) in a part attaches that part, opening it outside
the bin places the part (it leaves the pile, the rest settles). While the robot moves, boxes
around the gripper and the forearm are checked against the bin and the parts (FCL): a new
contact raises the COLLISION fault and stops the robot. Publishes sim/World (parts,
flange, gripper, held part) at every change, and at 50 Hz while the flange moves. Prints
"listening on 127.0.0.1:<port>" (with --pty: "serial on <terminal>") once ready.

options (each overrides the settings file):
  --config FILE       settings file (YAML, every key optional; see below)
  --cell FILE         cell configuration: bin and cell id (default config/cell.yaml)
  --scene S           what lies in the bin (default pile):
                        pile         --parts parts of --part dropped and settled (Bullet)
                        calibration  a chessboard target on the floor, no parts: the target
                                     is face up, within 20 mm of the floor's centre and
                                     turned by up to 10 deg (seeded by --seed)
                        reference    one --part lying flat on its bottom face within 30 mm
                                     of the floor's centre, at a seeded angle
                        reference-upside-down  the same part turned over, lying on its top
                        reference-tipped  turned over and tipped onto its rim, as parts lean
                                     on a wall or a neighbour (sim::tipped_over: a hub 49 deg
                                     from upside down, on its flange's rim and its hub's end)
                        reference-on-edge  stood on its edge, as flat parts stand in a pile
                                     (sim::on_edge: a rod on a boss and its small eye)
  --lean-deg D        reference-tipped: leaning D degrees (0..90) instead, propped on its
                      rim's lowest point (sim::propped_on_rim), as parts lean steeper on a
                      neighbour; what holds it there is not modelled
                      still scenes (calibration, reference*) have no physics: a released
                      part leaves the world
  --target COLSxROWS  the calibration target's inner corners (default 11x8; COLS != ROWS)
  --target-square MM  its square size in millimetres (default 12: with its white frame the
                      board is 168 x 132 mm, whole in both cameras of the reference cell's rig
                      from 0.6 m up with its long side along the images' y)
  --part NAME         part of the pile, config/parts/NAME.yaml (default wheel_hub)
  --parts N           parts in the pile, 1 <= N <= 200 (default 20)
  --domain D          DDS domain of sim/World, 0 <= D <= 232 (default 0)
  --port N            TCP port (default 30700; 0: any free port)
  --pty               serve on a new pseudo-terminal instead of TCP (the serial variant: the
                      gateway opens the printed terminal, 8N1 raw; the link starts with its
                      HELLO and ends at the link timeout)
  --time-scale X      run motions and the gripper X times faster, 0 < X <= 1000 (default 1)
  --seed N            seed of the pile and of the robot error model (default 1)
  --no-error-model    report poses exactly at their targets (default: repeatability
                      ~0.05 mm and ~0.01 deg)
  --log-level L       debug, info, warn or error (default info)
  --help              this text
  --version           the version

settings file (SI units unless the key says otherwise):
  scene: pile                          # pile, calibration, reference, reference-upside-down,
                                       # reference-tipped, reference-on-edge
  target: {inner_corners: [11, 8], square_mm: 12}         # the calibration scene's board
  port: 30700
  time_scale: 1
  seed: 1
  error_model: {enabled: true, repeatability_mm: 0.05, repeatability_deg: 0.01}
  workspace: {min: [-1, -1, 0], max: [1, 1, 1.5]}         # flange origin, robot base frame
  limits: {speed: 1, accel: 5, angular_speed: 3, angular_accel: 15}
  home: [0.5, 0, 0.9, 1, 0, 0, 0]                          # x y z qx qy qz qw
  gripper: {max_opening: 0.085, stroke_time: 0.3}
  link_timeout: 1
  # TCP along flange z; a part is grasped with one of its taught grasps within the tolerance
  # of the TCP, else with the TCP inside one of its collision boxes grown by the tolerance,
  # else the part whose origin or a taught grasp of it is nearest the TCP within the radius.
  world: {tool_offset_mm: 200, grasp_tolerance_mm: 5, grasp_radius_mm: 20}

Start-up errors exit with status 2 and one line on stderr.
)";

enum class Scene {
  pile,
  calibration,
  reference,
  reference_upside_down,
  reference_tipped,
  reference_on_edge
};

struct Settings {
  Scene scene = Scene::pile;
  int target_cols = 11;
  int target_rows = 8;
  double target_square = 0.012;  // m
  std::optional<double> lean;    // rad, reference-tipped propped
  binpick::sim::ControllerConfig controller;
  binpick::sim::ServerConfig server;
  binpick::sim::WorldConfig world;
  std::string cell_file = binpick::config::default_config_path("cell.yaml");
  std::string part = "wheel_hub";
  int parts = 20;
  int domain = 0;
};

[[noreturn]] void usage_error(const std::string& problem) {
  binpick::config::usage_error("binpick-sim", problem);
}

Eigen::Vector3d vector3(const binpick::config::Value& value) {
  const auto v = value.as_numbers(3);
  return {v[0], v[1], v[2]};
}

// The settings file; anything it does not set keeps the defaults of ControllerConfig and
// ServerConfig. The controller checks the values as a whole (check()).
void load_settings(const std::string& path, Settings& s) {
  const auto file = binpick::config::load_file(path);
  const auto top = file.as_map({"scene", "target", "port", "time_scale", "seed", "error_model",
                                "workspace", "limits", "home", "gripper", "link_timeout", "world"});
  if (const auto v = top.optional("scene")) {
    s.scene = static_cast<Scene>(
        v->as_choice({"pile", "calibration", "reference", "reference-upside-down",
                      "reference-tipped", "reference-on-edge"}));
  }
  if (const auto v = top.optional("target")) {
    const auto m = v->as_map({"inner_corners", "square_mm"});
    if (const auto corners = m.optional("inner_corners")) {
      const auto n = corners->as_numbers(2, 2, 100);
      if (n[0] != std::floor(n[0]) || n[1] != std::floor(n[1]) || n[0] == n[1]) {
        corners->fail("expected two different whole numbers of inner corners");
      }
      s.target_cols = static_cast<int>(n[0]);
      s.target_rows = static_cast<int>(n[1]);
    }
    s.target_square = m.get("square_mm", s.target_square * 1e3, 1, 200) * 1e-3;
  }
  auto& c = s.controller;
  s.server.port = static_cast<std::uint16_t>(top.get("port", std::int64_t{30700}, 0, 65535));
  c.time_scale = top.get("time_scale", c.time_scale, 1e-9, 1000);
  c.seed = static_cast<std::uint64_t>(
      top.get("seed", static_cast<std::int64_t>(c.seed), 0, std::int64_t{1} << 62));
  c.link_timeout = top.get("link_timeout", c.link_timeout, 1e-3, 60);
  if (const auto v = top.optional("error_model")) {
    const auto m = v->as_map({"enabled", "repeatability_mm", "repeatability_deg"});
    c.error_model = m.get("enabled", c.error_model);
    c.repeatability = m.get("repeatability_mm", c.repeatability * 1e3, 0, 10) * 1e-3;
    c.repeatability_angle =
        m.get("repeatability_deg", c.repeatability_angle * 180 / std::numbers::pi, 0, 10) *
        std::numbers::pi / 180;
  }
  if (const auto v = top.optional("workspace")) {
    const auto m = v->as_map({"min", "max"});
    c.workspace_min = vector3(m.required("min"));
    c.workspace_max = vector3(m.required("max"));
  }
  if (const auto v = top.optional("limits")) {
    const auto m = v->as_map({"speed", "accel", "angular_speed", "angular_accel"});
    c.max_speed = m.get("speed", c.max_speed, 1e-6, 10);
    c.max_accel = m.get("accel", c.max_accel, 1e-6, 100);
    c.max_angular_speed = m.get("angular_speed", c.max_angular_speed, 1e-6, 100);
    c.max_angular_accel = m.get("angular_accel", c.max_angular_accel, 1e-6, 1000);
  }
  if (const auto v = top.optional("home")) {
    const auto h = v->as_numbers(7);  // x, y, z, qx, qy, qz, qw
    c.home = {h[0], h[1], h[2], h[3], h[4], h[5], h[6]};
  }
  if (const auto v = top.optional("gripper")) {
    const auto m = v->as_map({"max_opening", "stroke_time"});
    c.gripper_max_opening = m.get("max_opening", c.gripper_max_opening, 1e-4, 1);
    c.gripper_stroke_time = m.get("stroke_time", c.gripper_stroke_time, 1e-3, 10);
  }
  if (const auto v = top.optional("world")) {
    auto& w = s.world;
    const auto m = v->as_map({"tool_offset_mm", "grasp_tolerance_mm", "grasp_radius_mm"});
    const double offset = m.get("tool_offset_mm", w.tool_offset.translation().z() * 1e3, 0, 2000);
    w.tool_offset = Eigen::Translation3d(0, 0, offset * 1e-3) * Eigen::Isometry3d::Identity();
    w.grasp_tolerance = m.get("grasp_tolerance_mm", w.grasp_tolerance * 1e3, 0, 100) * 1e-3;
    w.grasp_radius = m.get("grasp_radius_mm", w.grasp_radius * 1e3, 0, 500) * 1e-3;
  }
}

Settings parse(const std::vector<std::string>& args) {
  Settings s;
  // The file first, wherever --config stands, so that every flag overrides it.
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config") {
      if (i + 1 >= args.size()) usage_error("--config needs a value");
      load_settings(args[i + 1], s);
    }
  }
  auto level = binpick::log::Level::info;
  binpick::config::ArgReader reader("binpick-sim", args);
  while (reader.next()) {
    if (reader.is("--config")) {
      reader.value();  // read above
    } else if (reader.is("--cell")) {
      s.cell_file = reader.value();
    } else if (reader.is("--scene")) {
      const auto& v = reader.value();
      if (v == "pile") {
        s.scene = Scene::pile;
      } else if (v == "calibration") {
        s.scene = Scene::calibration;
      } else if (v == "reference") {
        s.scene = Scene::reference;
      } else if (v == "reference-upside-down") {
        s.scene = Scene::reference_upside_down;
      } else if (v == "reference-tipped") {
        s.scene = Scene::reference_tipped;
      } else if (v == "reference-on-edge") {
        s.scene = Scene::reference_on_edge;
      } else {
        reader.fail(
            "--scene: expected pile, calibration, reference, reference-upside-down, "
            "reference-tipped or reference-on-edge");
      }
    } else if (reader.is("--target")) {
      const auto& v = reader.value();
      const auto x = v.find('x');
      if (x == std::string::npos) reader.fail("--target: expected COLSxROWS, got '" + v + "'");
      s.target_cols = static_cast<int>(reader.integer(v.substr(0, x), 2, 100));
      s.target_rows = static_cast<int>(reader.integer(v.substr(x + 1), 2, 100));
      if (s.target_cols == s.target_rows) {
        reader.fail("--target: " + v + ": a board with as many rows as columns has no unique " +
                    "orientation");
      }
    } else if (reader.is("--lean-deg")) {
      s.lean = reader.number(0, 90) * std::numbers::pi / 180;
    } else if (reader.is("--target-square")) {
      s.target_square = reader.number(1, 200) * 1e-3;
    } else if (reader.is("--part")) {
      s.part = reader.value();
    } else if (reader.is("--parts")) {
      s.parts = static_cast<int>(reader.integer(1, 200));
    } else if (reader.is("--domain")) {
      s.domain = static_cast<int>(reader.integer(0, 232));
    } else if (reader.is("--port")) {
      s.server.port = static_cast<std::uint16_t>(reader.integer(0, 65535));
    } else if (reader.is("--pty")) {
      s.server.pty = true;
    } else if (reader.is("--time-scale")) {
      s.controller.time_scale = reader.number(-1e9, 1e9);  // check() states the range
    } else if (reader.is("--seed")) {
      s.controller.seed = static_cast<std::uint64_t>(reader.integer(0, std::int64_t{1} << 62));
    } else if (reader.is("--no-error-model")) {
      s.controller.error_model = false;
    } else if (reader.is("--log-level")) {
      const auto l = binpick::log::parse_level(reader.value());
      if (!l) reader.fail("--log-level: expected debug, info, warn or error");
      level = *l;
    } else {
      reader.unknown();
    }
  }
  binpick::log::set_level(level);
  if (const auto problem = binpick::sim::check(s.controller)) usage_error(*problem);
  if (s.lean && s.scene != Scene::reference_tipped) {
    usage_error("--lean-deg: only with --scene reference-tipped");
  }
  return s;
}

binpick::sim::Server* running_server = nullptr;

void on_signal(int) {
  if (running_server) running_server->stop();
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") {
      std::cout << usage;
      return 0;
    }
    if (a == "--version") {
      std::cout << "binpick-sim " << BINPICK_VERSION << "\n";
      return 0;
    }
  }
  binpick::log::init("binpick-sim", "", binpick::log::Level::info);
  Settings settings;
  try {
    settings = parse(args);
  } catch (const binpick::config::ConfigError& e) {
    std::cerr << e.what() << "\n";
    return binpick::config::exit_config_error;
  }
  // A new boot id at every start tells the gateway that the id memory is gone.
  settings.controller.boot_id = std::random_device{}() & binpick::protocol::kMaxId;

  std::optional<binpick::sim::SimWorld> world;
  binpick::bus::QosConfig qos;
  try {
    qos = binpick::bus::load_qos_config(binpick::bus::default_qos_path());
    const auto cell = binpick::cell::load_cell_config(settings.cell_file);
    settings.world.cell_id = cell.cell_id;
    auto model = binpick::sim::make_part_model(binpick::sim::load_part(
        binpick::config::default_config_path("parts/" + settings.part + ".yaml")));
    const auto seed = settings.controller.seed;
    switch (settings.scene) {
      case Scene::pile: {
        binpick::sim::PileOptions pile;
        pile.part_count = settings.parts;
        pile.seed = seed;
        world.emplace(std::move(model), cell.bin, pile, settings.world);
        break;
      }
      case Scene::calibration:
        world.emplace(
            std::move(model), cell.bin, std::vector<Eigen::Isometry3d>{},
            binpick::sim::place_calibration_target(
                cell.bin, settings.target_cols, settings.target_rows, settings.target_square, seed),
            settings.world);
        break;
      case Scene::reference:
      case Scene::reference_upside_down:
      case Scene::reference_tipped:
      case Scene::reference_on_edge: {
        const Eigen::Isometry3d lying =
            settings.scene == Scene::reference               ? Eigen::Isometry3d::Identity()
            : settings.scene == Scene::reference_upside_down ? binpick::sim::upside_down(model.mesh)
            : settings.scene == Scene::reference_on_edge     ? binpick::sim::on_edge(model.mesh)
            : settings.lean ? binpick::sim::propped_on_rim(model.mesh, *settings.lean)
                            : binpick::sim::tipped_over(model.mesh);
        world.emplace(std::move(model), cell.bin,
                      std::vector{binpick::sim::place_reference_part(cell.bin, seed, lying)},
                      std::nullopt, settings.world);
        break;
      }
    }
  } catch (const binpick::config::ConfigError& e) {
    std::cerr << e.what() << "\n";
    return binpick::config::exit_config_error;
  } catch (const std::invalid_argument& e) {
    std::cerr << "binpick-sim: " << e.what() << "\n";
    return binpick::config::exit_config_error;
  }
  if (const auto& t = world->target()) {
    LOG_INFO << "calibration target " << t->inner_cols << "x" << t->inner_rows << " of "
             << t->square * 1e3 << " mm in the bin";
  } else {
    LOG_INFO << world->parts().size() << " " << settings.part << " parts in the bin"
             << (world->at_rest() ? "" : " (not at rest)");
  }

  binpick::bus::Participant participant(
      {.domain_id = settings.domain, .name = "binpick-sim", .qos = qos});
  binpick::sim::WorldPublisher publisher(participant, *world);
  binpick::sim::Controller controller(settings.controller);
  controller.set_grip_check([&](const binpick::protocol::State& s) { return world->grip(s); });
  const binpick::sim::CollisionMonitor monitor(*world);
  controller.set_contact_check([&](const binpick::protocol::State& s) {
    world->follow(s);
    return monitor.contact();
  });
  try {
    binpick::sim::Server server(controller, settings.server);
    server.set_on_step([&](double now) {
      world->follow(controller.state());
      publisher.tick(now);
    });
    running_server = &server;
    struct sigaction action {};
    action.sa_handler = on_signal;
    sigaction(SIGINT, &action, nullptr);
    sigaction(SIGTERM, &action, nullptr);
    const std::string where = settings.server.pty
                                  ? "serial on " + server.pty_path()
                                  : "listening on 127.0.0.1:" + std::to_string(server.port());
    std::cout << where << std::endl;
    LOG_INFO << where << " boot id " << controller.boot_id() << " time scale "
             << settings.controller.time_scale;
    server.run();
    running_server = nullptr;
  } catch (const std::system_error& e) {
    std::cerr << "binpick-sim: " << e.what() << "\n";
    return running_server ? 1 : 2;
  }
  return 0;
}
