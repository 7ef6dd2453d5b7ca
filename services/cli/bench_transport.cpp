#include "bench_transport.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

#include "binpick/bus/bus.hpp"
#include "binpick/log/log.hpp"
#include "binpick/process/child.hpp"

namespace binpick::cli {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

constexpr bus::Topic<msg::StereoFrame> ping_topic{"binpick/bench/ping", "image"};
constexpr bus::Topic<msg::StereoFrame> pong_topic{"binpick/bench/pong", "image"};
constexpr auto connect_timeout = 20s;
constexpr auto reply_timeout = 2s;

bus::Participant make_participant(const TransportBenchOptions& o, const std::string& name) {
  const auto path = o.qos_path.empty() ? bus::default_qos_path() : o.qos_path;
  return bus::Participant(
      {.domain_id = o.domain_id, .name = name, .qos = bus::load_qos_config(path)});
}

// A stereo pair of `bytes` in all: two mono images of bytes/2 each.
msg::StereoFrame make_frame(std::uint32_t bytes) {
  msg::StereoFrame f;
  f.header.source = "bench";
  for (auto* image : {&f.left, &f.right}) {
    image->width = bytes / 2;
    image->height = 1;
    image->step = bytes / 2;
    image->data.assign(bytes / 2, 0x5a);
  }
  return f;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1;
  return v[std::min(i, v.size() - 1)];
}

double memcpy_median_us(std::uint32_t bytes, int runs) {
  std::vector<std::uint8_t> a(bytes, 1), b(bytes, 0);
  std::vector<double> us;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = Clock::now();
    std::memcpy(b.data(), a.data(), bytes);
    const auto t1 = Clock::now();
    // Keep the copy observable so that it is not optimised away.
    a[static_cast<std::size_t>(i) % bytes] = b[(static_cast<std::size_t>(i) * 7) % bytes];
    us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }
  return percentile(us, 0.5);
}

std::filesystem::path build_root() {
  // This executable is build/<vendor>/bin/binpick.
  return std::filesystem::read_symlink("/proc/self/exe").parent_path().parent_path().parent_path();
}

std::string join_sizes(const std::vector<std::uint32_t>& sizes) {
  std::string out;
  for (auto s : sizes) out += (out.empty() ? "" : ",") + std::to_string(s);
  return out;
}

std::vector<std::string> role_args(const TransportBenchOptions& o, const std::string& role) {
  std::vector<std::string> args{"bench",     "transport",
                                "--role",    role,
                                "--domain",  std::to_string(o.domain_id),
                                "--samples", std::to_string(o.samples),
                                "--sizes",   join_sizes(o.sizes_bytes)};
  if (!o.qos_path.empty()) {
    args.push_back("--qos");
    args.push_back(o.qos_path);
  }
  return args;
}

// Runs one pub/sub pairing: an echo of `sub`'s flavour, a ping of `pub`'s flavour.
std::vector<RoundTripResult> run_pair(const TransportBenchOptions& o, const std::string& pub,
                                      const std::string& sub) {
  const auto root = build_root();
  process::Child echo((root / sub / "bin" / "binpick").string(), role_args(o, "echo"));
  if (!echo.wait_for_line("ready", connect_timeout)) {
    throw std::runtime_error("bench transport: the " + sub + " echo did not start");
  }
  process::Child ping((root / pub / "bin" / "binpick").string(), role_args(o, "ping"));
  std::vector<RoundTripResult> results;
  const auto budget = connect_timeout + std::chrono::seconds(o.samples) * 3 * o.sizes_bytes.size();
  while (results.size() < o.sizes_bytes.size()) {
    const auto line = ping.read_line(std::chrono::duration_cast<std::chrono::milliseconds>(budget));
    if (!line) throw std::runtime_error("bench transport: the " + pub + " ping stopped early");
    std::istringstream in(*line);
    std::string tag;
    RoundTripResult r{pub, sub};
    if (in >> tag >> r.bytes >> r.median_us >> r.p99_us >> r.lost && tag == "result") {
      results.push_back(r);
    }
  }
  ping.wait_exit(10s);
  return results;
}

void write_json(const std::string& path, const std::vector<RoundTripResult>& results,
                const std::map<std::uint32_t, double>& memcpy_us) {
  std::ofstream out(path);
  out << std::fixed << std::setprecision(1) << "{\"results\":[";
  for (std::size_t i = 0; i < results.size(); ++i) {
    const auto& r = results[i];
    out << (i ? "," : "") << "{\"pub\":\"" << r.pub << "\",\"sub\":\"" << r.sub
        << "\",\"bytes\":" << r.bytes << ",\"median_us\":" << r.median_us
        << ",\"p99_us\":" << r.p99_us << ",\"lost\":" << r.lost << "}";
  }
  out << "],\"memcpy_us\":{";
  bool first = true;
  for (const auto& [bytes, us] : memcpy_us) {
    out << (first ? "" : ",") << "\"" << bytes << "\":" << std::setprecision(2) << us;
    first = false;
  }
  out << "}}\n";
  if (!out) throw std::runtime_error("bench transport: cannot write " + path);
}

}  // namespace

int run_transport_echo(const TransportBenchOptions& o) {
  auto participant = make_participant(o, "bench-echo");
  bus::Publisher<msg::StereoFrame> pong(participant, pong_topic);
  bus::Subscriber<msg::StereoFrame> ping(
      participant, ping_topic, {.on_data = [&](const msg::StereoFrame& f) { pong.write(f); }});
  std::cout << "ready" << std::endl;
  // Runs until the parent kills it.
  for (;;) std::this_thread::sleep_for(1h);
}

int run_transport_ping(const TransportBenchOptions& o) {
  auto participant = make_participant(o, "bench-ping");
  bus::Publisher<msg::StereoFrame> ping(participant, ping_topic);
  bus::Subscriber<msg::StereoFrame> pong(participant, pong_topic);

  std::uint64_t id = 0;
  msg::StereoFrame reply;  // reused: a warm buffer, as a service would keep
  // Sends `frame` and waits for its own echo; false on timeout.
  auto round_trip = [&](msg::StereoFrame& frame, std::chrono::nanoseconds timeout) {
    frame.header.request_id = ++id;
    if (!ping.write(frame)) return false;
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      if (!pong.wait_for_data(deadline - Clock::now())) break;
      while (pong.take_into(reply)) {
        if (reply.header.request_id == id) return true;
      }
    }
    return false;
  };

  for (const auto bytes : o.sizes_bytes) {
    auto frame = make_frame(bytes);
    // Connected once a frame has come back (a volatile sample written before the far
    // side matched is rightly dropped); a few more warm the caches and pools.
    const auto connect_deadline = Clock::now() + connect_timeout;
    bool connected = false;
    while (!connected && Clock::now() < connect_deadline) {
      connected = ping.matched() > 0 && pong.matched() > 0 && round_trip(frame, 500ms);
      if (!connected) std::this_thread::sleep_for(10ms);
    }
    if (!connected) {
      std::cerr << "bench transport: no echo within " << connect_timeout.count() << " s\n";
      return 1;
    }
    for (int i = 0; i < 10; ++i) round_trip(frame, reply_timeout);

    std::vector<double> us;
    int lost = 0;
    for (int i = 0; i < o.samples; ++i) {
      const auto t0 = Clock::now();
      if (round_trip(frame, reply_timeout)) {
        us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
      } else {
        ++lost;
      }
    }
    std::cout << "result " << bytes << " " << percentile(us, 0.5) << " " << percentile(us, 0.99)
              << " " << lost << std::endl;
  }
  return 0;
}

int run_transport_bench(const TransportBenchOptions& o) {
  // Bad QoS files are reported here, once, not by each child process.
  bus::load_qos_config(o.qos_path.empty() ? bus::default_qos_path() : o.qos_path);
  const auto root = build_root();
  std::vector<std::pair<std::string, std::string>> pairs;
  const std::vector<std::string> vendors{"fastdds", "cyclonedds"};
  for (const auto& pub : vendors) {
    for (const auto& sub : vendors) {
      if (std::filesystem::exists(root / pub / "bin" / "binpick") &&
          std::filesystem::exists(root / sub / "bin" / "binpick")) {
        pairs.emplace_back(pub, sub);
      } else {
        std::cerr << "bench transport: skipping " << pub << "->" << sub << " (" << root.string()
                  << "/" << (std::filesystem::exists(root / pub) ? sub : pub)
                  << "/bin/binpick is not built)\n";
      }
    }
  }
  // Same flavour first, then across.
  std::stable_partition(pairs.begin(), pairs.end(),
                        [](const auto& p) { return p.first == p.second; });

  std::vector<RoundTripResult> results;
  for (const auto& [pub, sub] : pairs) {
    std::cerr << "bench transport: " << pub << " -> " << sub << " (" << o.samples
              << " round trips per size)...\n";
    auto r = run_pair(o, pub, sub);
    results.insert(results.end(), r.begin(), r.end());
  }
  std::map<std::uint32_t, double> memcpy_us;
  for (const auto bytes : o.sizes_bytes) memcpy_us[bytes] = memcpy_median_us(bytes, o.samples);

  std::cout << "\nRound trip of one StereoFrame sample (shipped QoS profile 'image'), " << o.samples
            << " samples each\n\n"
            << std::left << std::setw(12) << "pub" << std::setw(12) << "sub" << std::right
            << std::setw(10) << "bytes" << std::setw(13) << "median_us" << std::setw(11) << "p99_us"
            << std::setw(7) << "lost"
            << "\n";
  std::cout << std::fixed << std::setprecision(1);
  for (const auto& r : results) {
    std::cout << std::left << std::setw(12) << r.pub << std::setw(12) << r.sub << std::right
              << std::setw(10) << r.bytes << std::setw(13) << r.median_us << std::setw(11)
              << r.p99_us << std::setw(7) << r.lost << "\n";
  }
  std::cout << std::left << std::setw(24) << "memcpy (floor)";
  for (const auto& [bytes, us] : memcpy_us) {
    std::cout << "  " << bytes << " B: " << std::setprecision(2) << us << " us";
  }
  std::cout << "\n";
  if (!o.json_path.empty()) {
    write_json(o.json_path, results, memcpy_us);
    std::cout << "wrote " << o.json_path << "\n";
  }
  const bool any_lost =
      std::any_of(results.begin(), results.end(), [](const auto& r) { return r.lost > 0; });
  return any_lost ? 1 : 0;
}

}  // namespace binpick::cli
