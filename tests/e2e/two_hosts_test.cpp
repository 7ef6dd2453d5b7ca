// Two hosts (issue 9): a cell spread over two PCs on one network, DDS discovering across it.
// Two network namespaces joined by a veth pair stand for the hosts: "vision" runs the camera,
// the detector and the pose estimator, "robot" runs binpick-sim, the robot gateway, the grasp
// planner, the sequencer and `binpick cell run` itself (`--netns` places the vision services).
// Discovery is what a two-host site would configure (deploy/discovery.md): multicast on the
// link, or unicast peer lists naming both hosts (BINPICK_TWO_HOSTS_DISCOVERY). The cell then
// empties a 5-part bin from the cell_e2e_prepare fixture's data. Needs root (ip netns); skips
// with the reason where namespaces cannot be made.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "e2e_support.hpp"

namespace {

using e2e::env;

// Runs a shell command, its output appended to `log`; the exit code (-1: killed).
int sh(const std::string& command, const std::string& log) {
  const int status = std::system((command + " >>" + log + " 2>&1").c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A command's standard output (its errors discarded).
std::string output(const std::string& command) {
  std::string out;
  FILE* pipe = popen((command + " 2>/dev/null").c_str(), "r");
  if (!pipe) return out;
  std::array<char, 256> buffer{};
  while (const auto n = fread(buffer.data(), 1, buffer.size(), pipe)) out.append(buffer.data(), n);
  pclose(pipe);
  return out;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The two hosts: namespaces named after the test's domain (tests run in parallel), a veth
// pair with 10.89.<domain>.1 (vision) and .2 (robot), loopback up (the gateway reaches
// binpick-sim on 127.0.0.1) and a multicast route over the link.
class TwoHosts {
 public:
  TwoHosts(int domain, std::string log)
      : suffix_(std::to_string(domain)),
        vision_("binpick-vision-" + suffix_),
        robot_("binpick-robot-" + suffix_),
        log_(std::move(log)) {}
  ~TwoHosts() {
    // Deleting a namespace deletes its end of the veth pair, and so the pair.
    for (const auto& ns : {vision_, robot_}) output("ip netns del " + ns);
  }
  // False with `why` when this machine does not let us make namespaces.
  bool create(std::string& why) {
    if (geteuid() != 0) {
      why = "ip netns needs root";
      return false;
    }
    // Namespaces a killed earlier run left behind.
    for (const auto& ns : {vision_, robot_}) output("ip netns del " + ns);
    if (sh("ip netns add " + vision_, log_) != 0) {
      auto error = read_file(log_);
      while (!error.empty() && error.back() == '\n') error.pop_back();
      why = "ip netns add is not permitted here: " + error.substr(error.rfind('\n') + 1);
      return false;
    }
    const std::string subnet = "10.89." + suffix_ + ".";
    const std::string v = "bpv" + suffix_, r = "bpr" + suffix_;
    const bool ok = sh("ip netns add " + robot_, log_) == 0 &&
                    sh("ip link add " + v + " netns " + vision_ + " type veth peer name " + r +
                           " netns " + robot_,
                       log_) == 0 &&
                    up(vision_, v, subnet + "1") && up(robot_, r, subnet + "2");
    if (!ok) why = "cannot set up the veth pair between the namespaces (see " + log_ + ")";
    return ok;
  }
  const std::string& vision() const { return vision_; }
  const std::string& robot() const { return robot_; }
  std::string address(int host) const { return "10.89." + suffix_ + "." + std::to_string(host); }
  // Bytes the vision host sent over the link.
  long long vision_tx_bytes() const {
    const auto text = output("ip netns exec " + vision_ + " cat /sys/class/net/bpv" + suffix_ +
                             "/statistics/tx_bytes");
    return text.empty() ? -1 : std::stoll(text);
  }

 private:
  bool up(const std::string& ns, const std::string& link, const std::string& address) {
    const auto in = "ip -n " + ns + " ";
    return sh(in + "addr add " + address + "/24 dev " + link, log_) == 0 &&
           sh(in + "link set " + link + " up", log_) == 0 && sh(in + "link set lo up", log_) == 0 &&
           sh(in + "route add 224.0.0.0/4 dev " + link, log_) == 0;
  }

  std::string suffix_, vision_, robot_, log_;
};

TEST(TwoHosts, FivePartBinEmptiedAcrossTheLink) {
  const auto domain = env("BINPICK_E2E_DOMAIN");
  const auto discovery = env("BINPICK_TWO_HOSTS_DISCOVERY");
  ASSERT_TRUE(discovery == "multicast" || discovery == "unicast") << discovery;
  const auto base = env("BINPICK_E2E_DATA") + "-two-hosts-" + domain;
  const auto log = base + ".log", json = base + ".json";
  std::filesystem::remove(log);
  TwoHosts hosts(std::stoi(domain), log);
  std::string why;
  if (!hosts.create(why)) GTEST_SKIP() << why;

  // What a two-host site sets on both hosts: every interface (the link), and for networks
  // without multicast the peer list naming both hosts (each host's own processes find each
  // other through its own address too).
  unsetenv("BINPICK_INTERFACES");
  if (discovery == "unicast") {
    setenv("BINPICK_PEERS", (hosts.address(1) + "," + hosts.address(2)).c_str(), 1);
  } else {
    unsetenv("BINPICK_PEERS");
  }
  const auto vision = hosts.vision();
  const auto command =
      "ip netns exec " + hosts.robot() + " " + env("BINPICK_E2E_TOOL") + " cell run --config " +
      env("BINPICK_SOURCE_DIR") + "/config/cell.yaml --data " + env("BINPICK_E2E_DATA") +
      " --domain " + domain + " --parts 5 --seed 3 --time-scale 20 --timeout 600 --json " + json +
      " --netns camera=" + vision + ",detector=" + vision + ",pose-estimator=" + vision;
  std::filesystem::remove(json);
  const int code = sh(command, log);
  std::cout << read_file(log);
  ASSERT_EQ(code, 0) << "the cell did not finish the bin; services' logs: "
                     << env("BINPICK_E2E_DATA") << "/logs/";
  const auto s = nlohmann::json::parse(std::ifstream(json));
  EXPECT_EQ(s["collisions"], 0);
  const int picked = s["picked"], left = s["left_in_bin"];
  EXPECT_EQ(picked + left, 5) << s.dump(2);
  // Every pick needed the vision host's candidates and pose over the link.
  EXPECT_GE(picked, 1) << s.dump(2);
  const auto tx = hosts.vision_tx_bytes();
  std::cout << "vision host sent " << tx << " bytes over the link (" << discovery
            << " discovery)\n";
  EXPECT_GT(tx, 0);
}

}  // namespace
