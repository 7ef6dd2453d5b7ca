// The other process of the bus tests, built for each vendor:
//   binpick-bus-peer echo DOMAIN       echo every topic type (see echo_topics.hpp)
//   binpick-bus-peer state DOMAIN      publish keyed RobotState samples, then idle
//   binpick-bus-peer heartbeat DOMAIN  publish heartbeats until killed
//   binpick-bus-peer standby DOMAIN STRENGTH
//                                      publish PoseEstimate samples on the standby topic with
//                                      exclusive ownership of this strength, header.source
//                                      "strength-STRENGTH", stamped, every 20 ms until killed
// Prints "ready" (and for state "published") on stdout when it has done so.
#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "binpick/bus/bus.hpp"
#include "echo_topics.hpp"

using namespace binpick;

namespace {

struct EchoBase {
  virtual ~EchoBase() = default;
};

template <class T>
struct Echo final : EchoBase {
  Echo(bus::Participant& p, const std::string& name)
      : pong(p, testkit::echo_topic<T>(name, false), testkit::echo_qos()),
        ping(p, testkit::echo_topic<T>(name, true),
             {.on_data = [this](const T& sample) { pong.write(sample); }}, testkit::echo_qos()) {}
  bus::Publisher<T> pong;
  bus::Subscriber<T> ping;
};

void idle_forever() {
  for (;;) std::this_thread::sleep_for(std::chrono::hours(1));
}

int run(const std::string& mode, int domain, int strength) {
  bus::Participant participant({.domain_id = domain,
                                .name = "bus-peer-" + mode,
                                .qos = bus::load_qos_config(bus::default_qos_path())});
  if (mode == "echo") {
    std::vector<std::unique_ptr<EchoBase>> echoes;
#define BINPICK_MAKE_ECHO(Type, Name) \
  echoes.push_back(std::make_unique<Echo<Type>>(participant, #Name));
    BINPICK_ECHO_TYPES(BINPICK_MAKE_ECHO)
#undef BINPICK_MAKE_ECHO
    std::cout << "ready" << std::endl;
    idle_forever();
  }
  if (mode == "state") {
    bus::Publisher<msg::RobotState> state(participant, bus::topics::robot_state);
    std::cout << "ready" << std::endl;
    // Three samples of instance A, two of B: keep_last 1 per instance leaves A#3 and B#2.
    for (const auto& [instance, count] : {std::pair{"gateway-a", 3}, std::pair{"gateway-b", 2}}) {
      for (int i = 1; i <= count; ++i) {
        msg::RobotState s;
        s.cell_id = "cell-test";
        s.instance = instance;
        s.header.request_id = static_cast<std::uint64_t>(i);
        s.last_command_id = static_cast<std::uint64_t>(i);
        state.write(s);
      }
    }
    std::cout << "published" << std::endl;
    idle_forever();
  }
  if (mode == "heartbeat") {
    bus::Publisher<msg::Heartbeat> heartbeat(participant, bus::topics::heartbeat);
    std::cout << "ready" << std::endl;
    msg::Heartbeat hb;
    hb.cell_id = "cell-test";
    hb.instance = "peer";
    hb.service = "bus-peer";
    for (;;) {
      ++hb.count;
      heartbeat.write(hb);
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  if (mode == "standby") {
    bus::Publisher<msg::PoseEstimate> out(participant, testkit::standby_topic,
                                          testkit::standby_qos(participant.qos(), strength));
    std::cout << "ready" << std::endl;
    msg::PoseEstimate e;
    e.header.source = "strength-" + std::to_string(strength);
    for (;;) {
      ++e.header.request_id;
      e.header.stamp_ns = testkit::wall_clock_ns();
      out.write(e);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  std::cerr << "binpick-bus-peer: unknown mode '" << mode << "'\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  const bool standby = argc == 4 && std::string(argv[1]) == "standby";
  if (argc != 3 && !standby) {
    std::cerr << "usage: binpick-bus-peer echo|state|heartbeat DOMAIN | standby DOMAIN STRENGTH\n";
    return 2;
  }
  try {
    return run(argv[1], std::stoi(argv[2]), standby ? std::stoi(argv[3]) : 0);
  } catch (const std::exception& e) {
    std::cerr << "binpick-bus-peer: " << e.what() << "\n";
    return 1;
  }
}
