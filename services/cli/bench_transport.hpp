// `binpick bench transport`: round-trip latency of StereoFrame samples between two
// processes, for every pairing of the DDS flavours that are built, with the shipped QoS.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace binpick::cli {

struct TransportBenchOptions {
  std::vector<std::uint32_t> sizes_bytes{1024, 614400, 4608000};
  int samples = 200;
  int domain_id = 231;  // away from cells, which use low ids
  std::string json_path;
  std::string qos_path;
};

struct RoundTripResult {
  std::string pub;
  std::string sub;
  std::uint32_t bytes = 0;
  double median_us = 0;
  double p99_us = 0;
  int lost = 0;
};

// Runs every pairing and prints the table; writes JSON when asked. Returns the exit code.
int run_transport_bench(const TransportBenchOptions& options);

// The two roles, run as child processes of the above (hidden `--role` option).
int run_transport_echo(const TransportBenchOptions& options);
int run_transport_ping(const TransportBenchOptions& options);

}  // namespace binpick::cli
