// binpick: the cell's tool. Verbs arrive with their issues; this build has:
//   binpick bench transport [--samples N] [--sizes B,B,...] [--domain D] [--qos FILE] [--json FILE]
//   binpick sim render [--part NAME] [--parts N] [--seed S] [--pose overview] --out DIR ...
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_transport.hpp"
#include "binpick/bus/bus.hpp"
#include "binpick/config/args.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"
#include "sim_render.hpp"

namespace {

constexpr const char* usage = R"(usage: binpick <verb> [options]

verbs:
  bench transport   round-trip latency of 1 KB, 614,400 B and 4,608,000 B StereoFrame
                    samples for every pairing of the built DDS flavours (fastdds, cyclonedds),
                    with the shipped QoS; the other flavour's binpick is found under build/

  sim render        a seeded pile of parts in the cell's bin, rendered by the simulated
                    stereo camera: left.png, right.png, depth_left.png, ids_left.png and
                    truth.json (poses, cameras, feature visibility, timings) in --out DIR

options of sim render:
  --part NAME       a part of config/parts/ (default wheel_hub) or a .yaml file
  --parts N         parts in the pile (default 20)
  --seed S          pile seed (default 1)
  --pose overview   camera pose (only the overview pose yet)
  --out DIR         where the images and truth.json go (required)
  --size WxH        render at another size, intrinsics scaled (default: the cell camera's)
  --repeat R        render the pair R times, report the median time (default 1)
  --cell FILE       cell configuration (default config/cell.yaml of this installation)
  --json FILE       also write the timings as JSON

options of bench transport:
  --samples N       round trips per size and pairing (default 200)
  --sizes B,B,...   sample sizes in bytes (default 1024,614400,4608000)
  --domain D        DDS domain id (default 231)
  --qos FILE        QoS file (default: config/qos.yaml of this tree, or $BINPICK_QOS_FILE)
  --json FILE       also write the figures as JSON
  --log-level L     debug, info, warn or error (default warn)

common:
  --help            this text
  --version         the version
)";

using binpick::config::ArgReader;

[[noreturn]] void usage_error(const std::string& problem) {
  binpick::config::usage_error("binpick", problem);
}

void set_log_level(ArgReader& args) {
  const auto level = binpick::log::parse_level(args.value());
  if (!level) args.fail("--log-level: expected debug, info, warn or error");
  binpick::log::set_level(*level);
}

int bench_transport(ArgReader args) {
  binpick::cli::TransportBenchOptions o;
  std::string role;
  while (args.next()) {
    if (args.is("--samples")) {
      o.samples = static_cast<int>(args.integer(1, 1000000));
    } else if (args.is("--sizes")) {
      o.sizes_bytes.clear();
      std::stringstream s(args.value());
      std::string item;
      while (std::getline(s, item, ',')) {
        o.sizes_bytes.push_back(static_cast<std::uint32_t>(args.integer(item, 2, 64 << 20)));
      }
    } else if (args.is("--domain")) {
      o.domain_id = static_cast<int>(args.integer(0, 232));
    } else if (args.is("--qos")) {
      o.qos_path = args.value();
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--log-level")) {
      set_log_level(args);
    } else if (args.is("--role")) {
      role = args.value();
    } else {
      args.unknown();
    }
  }
  if (role == "echo") return binpick::cli::run_transport_echo(o);
  if (role == "ping") return binpick::cli::run_transport_ping(o);
  if (!role.empty()) usage_error("--role: expected echo or ping");
  return binpick::cli::run_transport_bench(o);
}

int sim_render(ArgReader args) {
  binpick::cli::SimRenderOptions o;
  while (args.next()) {
    if (args.is("--part")) {
      o.part = args.value();
    } else if (args.is("--parts")) {
      o.parts = static_cast<int>(args.integer(1, 500));
    } else if (args.is("--seed")) {
      o.seed = static_cast<std::uint64_t>(args.integer(0, std::int64_t{1} << 40));
    } else if (args.is("--pose")) {
      o.pose = args.value();
    } else if (args.is("--out")) {
      o.out_dir = args.value();
    } else if (args.is("--json")) {
      o.json_path = args.value();
    } else if (args.is("--cell")) {
      o.cell_path = args.value();
    } else if (args.is("--repeat")) {
      o.repeat = static_cast<int>(args.integer(1, 1000));
    } else if (args.is("--size")) {
      const auto& v = args.value();
      const auto x = v.find('x');
      if (x == std::string::npos) args.fail("--size: expected WxH, got '" + v + "'");
      o.width = static_cast<int>(args.integer(v.substr(0, x), 16, 8192));
      o.height = static_cast<int>(args.integer(v.substr(x + 1), 16, 8192));
    } else if (args.is("--log-level")) {
      set_log_level(args);
    } else {
      args.unknown();
    }
  }
  if (o.out_dir.empty()) usage_error("sim render: --out DIR is required");
  return binpick::cli::run_sim_render(o);
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    std::cout << usage;
    return args.empty() ? 2 : 0;
  }
  if (args[0] == "--version") {
    std::cout << "binpick " << BINPICK_VERSION << " (" << binpick::bus::Participant::vendor()
              << ")\n";
    return 0;
  }
  binpick::log::init("binpick", "", binpick::log::Level::warn);
  try {
    if (args.size() >= 2 && args[0] == "bench" && args[1] == "transport") {
      return bench_transport(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    if (args.size() >= 2 && args[0] == "sim" && args[1] == "render") {
      return sim_render(ArgReader("binpick", {args.begin() + 2, args.end()}));
    }
    usage_error("unknown verb '" + args[0] + (args.size() > 1 ? " " + args[1] : "") + "'");
  } catch (const binpick::config::ConfigError& e) {
    std::cerr << e.what() << "\n";
    return binpick::config::exit_config_error;
  } catch (const std::exception& e) {
    std::cerr << "binpick: " << e.what() << "\n";
    return 1;
  }
}
