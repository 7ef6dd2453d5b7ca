// binpick-sim's server over real loopback TCP and over a real pseudo-terminal (the serial
// variant): a test client plays the robot gateway against a Server running in a thread. Every
// wait is bounded.
#include "server.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <variant>

#include "binpick/protocol/codec.hpp"
#include "controller.hpp"
#include "gateway.hpp"

namespace binpick::sim {
namespace {

using namespace std::chrono_literals;
using protocol::Code;
using protocol::Message;
using testing_gateway::Clock;
using testing_gateway::Gateway;

// Home is (0.5, 0, 0.9), tool pointing down (180 degrees about x).
const protocol::Pose kTarget{0.6, 0.05, 0.8, 1, 0, 0, 0};

bool is_state_with(const Message& m, const std::function<bool(const protocol::State&)>& pred) {
  const auto* s = std::get_if<protocol::State>(&m);
  return s && pred(*s);
}

double distance_mm(const protocol::Pose& a, const protocol::Pose& b) {
  return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z) * 1e3;
}

class ServerTest : public ::testing::Test {
 public:
  ServerTest() : ServerTest(ServerConfig{.port = 0}) {}
  explicit ServerTest(const ServerConfig& server)
      : controller_(config()), server_(controller_, server) {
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

  // A gateway on the server's TCP port or terminal.
  std::unique_ptr<Gateway> gateway() {
    return server_.pty_path().empty() ? std::make_unique<Gateway>(server_.port())
                                      : std::make_unique<Gateway>(server_.pty_path());
  }

  // A connected gateway after the HELLO exchange.
  std::unique_ptr<Gateway> greeted_gateway() {
    auto g = gateway();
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

class PtyServerTest : public ServerTest {
 public:
  PtyServerTest() : ServerTest(ServerConfig{.pty = true}) {}
};

TEST_F(PtyServerTest, HelloMoveAckDoneOnTheSerialVariant) {
  ASSERT_EQ(server_.pty_path().rfind("/dev/pts/", 0), 0u) << server_.pty_path();
  auto g = greeted_gateway();
  g->send(protocol::MoveLinear{1, kTarget, 0.5, 1});
  EXPECT_EQ(g->wait_for_type<protocol::Ack>(), protocol::Ack{1});
  ASSERT_EQ(g->wait_for_type<protocol::Done>(), protocol::Done{1});
  const auto final_state = g->wait_for_type<protocol::State>();
  ASSERT_TRUE(final_state.has_value());
  EXPECT_FALSE(final_state->moving);
  EXPECT_LE(distance_mm(final_state->flange, kTarget), 0.05 + 1e-9);
  const auto start = Clock::now();
  const int before = g->states_seen;
  g->wait_for([](const Message&) { return false; }, 500ms);
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  EXPECT_GE((g->states_seen - before) / seconds, 50.0);
}

TEST_F(PtyServerTest, TheLinkStartsWithHelloAndEndsAtTheLinkTimeout) {
  auto g = gateway();
  ASSERT_TRUE(g->connected());
  // No link before HELLO: a command gets no answer, not even an error.
  g->send(protocol::GripperOpen{1, 0.05});
  EXPECT_FALSE(g->wait_for([](const Message&) { return true; }, 300ms).has_value());
  g.reset();

  auto first = greeted_gateway();
  first->send(protocol::GripperOpen{2, 0.05});
  EXPECT_EQ(first->wait_for_type<protocol::Ack>(), protocol::Ack{2});
  first.reset();  // the gateway goes silent: the terminal stays, the link times out (1 s)
  std::this_thread::sleep_for(1500ms);

  // A new gateway on the same terminal starts a new link, and sees none of the old one's
  // frames first: its first frame is the simulator's HELLO.
  auto second = gateway();
  ASSERT_TRUE(second->connected());
  second->send(protocol::Hello{protocol::kVersion, 18});
  const auto first_frame = second->wait_for([](const Message&) { return true; });
  ASSERT_TRUE(first_frame.has_value());
  EXPECT_TRUE(std::holds_alternative<protocol::Hello>(*first_frame));
  // The id memory outlives the link: the repeated id gets the first result, not a new stroke.
  second->send(protocol::GripperOpen{2, 0.05});
  EXPECT_EQ(second->wait_for_type<protocol::Done>(), protocol::Done{2});
}

}  // namespace
}  // namespace binpick::sim
