// binpick-sim's server over real loopback TCP: a test client plays the robot gateway against a
// Server running in a thread. Every wait is bounded.
#include "server.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "binpick/protocol/codec.hpp"
#include "controller.hpp"

namespace binpick::sim {
namespace {

using namespace std::chrono_literals;
using protocol::Code;
using protocol::Message;
using Clock = std::chrono::steady_clock;

constexpr auto kWait = 3s;  // for anything that should take milliseconds

// Home is (0.5, 0, 0.9), tool pointing down (180 degrees about x).
const protocol::Pose kTarget{0.6, 0.05, 0.8, 1, 0, 0, 0};

// The gateway's side: frames out with its own sequence numbers, frames in through a decoder.
class Gateway {
 public:
  explicit Gateway(std::uint16_t port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = htons(port);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
    const int on = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  }
  ~Gateway() { close(fd_); }
  Gateway(const Gateway&) = delete;
  Gateway& operator=(const Gateway&) = delete;

  bool connected() const { return connected_; }

  void send(const Message& message) {
    if (std::holds_alternative<protocol::Hello>(message)) seq_ = 0;
    send_raw(protocol::encode({seq_, message}));
    seq_ = protocol::next_seq(seq_);
    last_sent_ = Clock::now();
  }

  void send_raw(const std::string& bytes) {
    ASSERT_EQ(::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(bytes.size()));
  }

  // The next message that `want` accepts, or nullopt after `timeout` or when the peer closed.
  // Heartbeats go out meanwhile, as a gateway sends them while it waits.
  std::optional<Message> wait_for(const std::function<bool(const Message&)>& want,
                                  Clock::duration timeout = kWait) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      while (!received_.empty()) {
        const auto m = received_.front();
        received_.erase(received_.begin());
        if (want(m)) return m;
      }
      if (Clock::now() - last_sent_ > 200ms) send(protocol::Heartbeat{});
      if (!receive(50ms)) return std::nullopt;
    }
    return std::nullopt;
  }

  template <class T>
  std::optional<T> wait_for_type(Clock::duration timeout = kWait) {
    const auto m = wait_for([](const Message& x) { return std::holds_alternative<T>(x); }, timeout);
    return m ? std::optional<T>(std::get<T>(*m)) : std::nullopt;
  }

  // True once the peer closed the connection, within `timeout`.
  bool closed_by_peer(Clock::duration timeout = kWait) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline) {
      if (!receive(50ms)) return true;
    }
    return false;
  }

  // Counts frames of each kind seen, also those wait_for skipped.
  int states_seen = 0;
  int errors_seen = 0;

 private:
  // false when the peer closed the connection.
  bool receive(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return true;
    char buffer[4096];
    const ssize_t n = recv(fd_, buffer, sizeof buffer, 0);
    if (n <= 0) return false;
    for (auto& r : decoder_.feed({buffer, static_cast<std::size_t>(n)})) {
      const auto* frame = std::get_if<protocol::Frame>(&r);
      EXPECT_NE(frame, nullptr) << "the simulator sent a bad frame: "
                                << std::get<protocol::DecodeError>(r).text;
      if (!frame) continue;
      EXPECT_FALSE(sequence_.check(*frame).has_value()) << "out-of-order frame";
      states_seen += std::holds_alternative<protocol::State>(frame->message);
      errors_seen += std::holds_alternative<protocol::Error>(frame->message);
      received_.push_back(frame->message);
    }
    return true;
  }

  int fd_ = -1;
  bool connected_ = false;
  std::uint32_t seq_ = 0;
  Clock::time_point last_sent_ = Clock::now();
  protocol::FrameDecoder decoder_;
  protocol::SequenceChecker sequence_;
  std::vector<Message> received_;
};

bool is_state_with(const Message& m, const std::function<bool(const protocol::State&)>& pred) {
  const auto* s = std::get_if<protocol::State>(&m);
  return s && pred(*s);
}

double distance_mm(const protocol::Pose& a, const protocol::Pose& b) {
  return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z) * 1e3;
}

class ServerTest : public ::testing::Test {
 public:
  ServerTest() : controller_(config()), server_(controller_, ServerConfig{.port = 0}) {
    thread_ = std::thread([this] { server_.run(); });
  }
  ~ServerTest() override {
    server_.stop();
    thread_.join();
  }
  ServerTest(const ServerTest&) = delete;
  ServerTest& operator=(const ServerTest&) = delete;

 protected:
  static ControllerConfig config() {
    ControllerConfig c;
    c.time_scale = 10;  // a 0.3 m move at 0.1 m/s takes 0.31 s
    c.boot_id = 4711;
    return c;
  }

  // A connected gateway after the HELLO exchange.
  std::unique_ptr<Gateway> greeted_gateway() {
    auto g = std::make_unique<Gateway>(server_.port());
    EXPECT_TRUE(g->connected());
    g->send(protocol::Hello{protocol::kVersion, 17});
    const auto hello = g->wait_for_type<protocol::Hello>();
    EXPECT_TRUE(hello.has_value());
    if (hello) {
      EXPECT_EQ(hello->boot, 4711u);
    }
    return g;
  }

  Controller controller_;
  Server server_;
  std::thread thread_;
};

TEST_F(ServerTest, HelloMoveAckDoneAndTheFinalStateAtTheTarget) {
  auto g = greeted_gateway();
  g->send(protocol::MoveLinear{1, kTarget, 0.5, 1});
  const auto ack = g->wait_for([](const Message& m) {
    return std::holds_alternative<protocol::Ack>(m) || std::holds_alternative<protocol::Error>(m);
  });
  ASSERT_TRUE(ack.has_value());
  EXPECT_EQ(*ack, Message{protocol::Ack{1}});
  const auto moving = g->wait_for(
      [](const Message& m) { return is_state_with(m, [](const auto& s) { return s.moving; }); });
  EXPECT_TRUE(moving.has_value());
  const auto done = g->wait_for_type<protocol::Done>();
  ASSERT_TRUE(done.has_value());
  EXPECT_EQ(done->id, 1u);
  const auto final_state = g->wait_for_type<protocol::State>();
  ASSERT_TRUE(final_state.has_value());
  EXPECT_FALSE(final_state->moving);
  EXPECT_EQ(final_state->last_id, 1u);
  EXPECT_LE(distance_mm(final_state->flange, kTarget), 0.05 + 1e-9);
  EXPECT_EQ(final_state->fault, Code::none);
}

TEST_F(ServerTest, StateStreamsAtLeastAt50Hz) {
  Gateway g(server_.port());
  // Nothing is streamed and no command runs before the gateway's HELLO.
  g.send(protocol::MoveLinear{1, kTarget, 0.5, 1});
  const auto refused = g.wait_for_type<protocol::Error>();
  ASSERT_TRUE(refused.has_value());
  EXPECT_EQ(refused->code, Code::not_ready);
  EXPECT_EQ(g.states_seen, 0);

  g.send(protocol::Hello{protocol::kVersion, 1});
  ASSERT_TRUE(g.wait_for_type<protocol::Hello>().has_value());
  const int before = g.states_seen;
  const auto start = Clock::now();
  g.wait_for([](const Message&) { return false; }, 1s);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_GE((g.states_seen - before) / seconds, 50.0);
}

TEST_F(ServerTest, BadFramesGetAnErrorAndTheLinkStaysUsable) {
  auto g = greeted_gateway();
  g->send_raw("$1,HEARTBEAT*0000\n");
  const auto checksum = g->wait_for_type<protocol::Error>();
  ASSERT_TRUE(checksum.has_value());
  EXPECT_EQ(checksum->id, 0u);
  EXPECT_EQ(checksum->code, Code::bad_checksum);
  g->send_raw("garbage\n");
  const auto garbage = g->wait_for_type<protocol::Error>();
  ASSERT_TRUE(garbage.has_value());
  EXPECT_EQ(garbage->code, Code::bad_frame);
  g->send_raw("$" + std::string(600, 'x') + "\n");
  const auto long_frame = g->wait_for_type<protocol::Error>();
  ASSERT_TRUE(long_frame.has_value());
  EXPECT_EQ(long_frame->code, Code::frame_too_long);
  // Still the same link: a command runs.
  g->send(protocol::GripperOpen{2, 0.05});
  EXPECT_EQ(g->wait_for_type<protocol::Ack>(), protocol::Ack{2});
  EXPECT_EQ(g->wait_for_type<protocol::Done>(), protocol::Done{2});
}

TEST_F(ServerTest, ASecondGatewayReplacesTheFirst) {
  auto first = greeted_gateway();
  auto second = greeted_gateway();
  EXPECT_TRUE(first->closed_by_peer());
  second->send(protocol::GetState{});
  EXPECT_TRUE(second->wait_for_type<protocol::State>().has_value());
}

TEST_F(ServerTest, ResentIdAfterAReconnectMidMoveGetsTheFirstResultAndNoSecondMotion) {
  const protocol::MoveLinear far{7, {0.8, 0, 0.9, 1, 0, 0, 0}, 0.1, 1};
  auto first = greeted_gateway();
  first->send(far);
  ASSERT_EQ(first->wait_for_type<protocol::Ack>(), protocol::Ack{7});
  ASSERT_TRUE(first->wait_for(
      [](const Message& m) { return is_state_with(m, [](const auto& s) { return s.moving; }); }));
  first.reset();  // the gateway dies mid-move

  auto second = greeted_gateway();
  second->send(far);
  // ACK again if the robot is still braking; then, or at once, the first result.
  const auto result = second->wait_for_type<protocol::Error>();
  ASSERT_TRUE(result.has_value());
  EXPECT_EQ(result->id, 7u);
  EXPECT_EQ(result->code, Code::heartbeat_lost);
  const auto stopped = second->wait_for_type<protocol::State>();
  ASSERT_TRUE(stopped.has_value());
  EXPECT_FALSE(stopped->moving);
  EXPECT_EQ(stopped->fault, Code::heartbeat_lost);
  EXPECT_GT(distance_mm(stopped->flange, far.target), 1.0);
  // And it stays where it stopped.
  second->wait_for([](const Message&) { return false; }, 300ms);
  second->send(protocol::GetState{});
  const auto later = second->wait_for_type<protocol::State>();
  ASSERT_TRUE(later.has_value());
  EXPECT_EQ(later->flange, stopped->flange);
  EXPECT_FALSE(later->moving);

  second->send(protocol::Reset{});
  EXPECT_TRUE(second->wait_for([](const Message& m) {
    return is_state_with(m, [](const auto& s) { return s.fault == Code::none; });
  }));
}

}  // namespace
}  // namespace binpick::sim
