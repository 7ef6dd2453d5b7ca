// binpick: the cell's tool. Verbs arrive with their issues; this build has:
//   binpick bench transport [--samples N] [--sizes B,B,...] [--domain D] [--qos FILE] [--json FILE]
#include <cstdlib>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_transport.hpp"
#include "binpick/bus/bus.hpp"
#include "binpick/config/config.hpp"
#include "binpick/log/log.hpp"

namespace {

constexpr const char* usage = R"(usage: binpick <verb> [options]

verbs:
  bench transport   round-trip latency of 1 KB, 614,400 B and 4,608,000 B StereoFrame
                    samples for every pairing of the built DDS flavours (fastdds, cyclonedds),
                    with the shipped QoS; the other flavour's binpick is found under build/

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

[[noreturn]] void usage_error(const std::string& problem) {
  std::cerr << "binpick: " << problem << "\n(see binpick --help)\n";
  std::exit(2);
}

long parse_number(const std::string& option, const std::string& text, long min, long max) {
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < min || v > max) {
    usage_error(option + ": expected an integer in [" + std::to_string(min) + ", " +
                std::to_string(max) + "], got '" + text + "'");
  }
  return v;
}

int bench_transport(const std::vector<std::string>& args) {
  binpick::cli::TransportBenchOptions o;
  std::string role;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const auto& a = args[i];
    auto value = [&]() -> const std::string& {
      if (i + 1 >= args.size()) usage_error(a + " needs a value");
      return args[++i];
    };
    if (a == "--samples") {
      o.samples = static_cast<int>(parse_number(a, value(), 1, 1000000));
    } else if (a == "--sizes") {
      o.sizes_bytes.clear();
      std::stringstream s(value());
      std::string item;
      while (std::getline(s, item, ',')) {
        o.sizes_bytes.push_back(static_cast<std::uint32_t>(parse_number(a, item, 2, 64 << 20)));
      }
    } else if (a == "--domain") {
      o.domain_id = static_cast<int>(parse_number(a, value(), 0, 232));
    } else if (a == "--qos") {
      o.qos_path = value();
    } else if (a == "--json") {
      o.json_path = value();
    } else if (a == "--log-level") {
      const auto level = binpick::log::parse_level(value());
      if (!level) usage_error("--log-level: expected debug, info, warn or error");
      binpick::log::set_level(*level);
    } else if (a == "--role") {
      role = value();
    } else {
      usage_error("bench transport: unknown option '" + a + "'");
    }
  }
  if (role == "echo") return binpick::cli::run_transport_echo(o);
  if (role == "ping") return binpick::cli::run_transport_ping(o);
  if (!role.empty()) usage_error("--role: expected echo or ping");
  return binpick::cli::run_transport_bench(o);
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
      return bench_transport({args.begin() + 2, args.end()});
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
