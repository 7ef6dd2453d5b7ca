// The one log line format, level parsing and level filtering.
#include "binpick/log/log.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <regex>
#include <string>

namespace binpick::log {
namespace {

// The logger is process-global; each test starts from a known identity and level and
// leaves the default level behind for the next one.
class Log : public ::testing::Test {
 protected:
  void SetUp() override { init("detector-1", "cell-a", Level::info); }
  void TearDown() override { init("binpick", "", Level::info); }
};

TEST_F(Log, LineHasTimestampLevelServiceCellRequestAndMessage) {
  const auto line = format_line(Level::info, 42, "picked part 7");
  EXPECT_TRUE(std::regex_match(
      line, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z )"
                       R"(INFO  detector-1 cell=cell-a req=42 \| picked part 7\n)")))
      << line;
}

TEST_F(Log, LineEndsWithExactlyOneNewline) {
  const auto line = format_line(Level::warn, 0, "slow frame");
  ASSERT_FALSE(line.empty());
  EXPECT_EQ(line.back(), '\n');
  EXPECT_EQ(std::count(line.begin(), line.end(), '\n'), 1) << line;
}

TEST_F(Log, RequestIdIsLeftOutWhenZero) {
  const auto line = format_line(Level::info, 0, "idle");
  EXPECT_EQ(line.find("req="), std::string::npos) << line;
  EXPECT_NE(line.find(" detector-1 cell=cell-a | idle\n"), std::string::npos) << line;
}

TEST_F(Log, CellIsLeftOutWhenNotSet) {
  init("planner-2", "", Level::info);
  const auto line = format_line(Level::info, 7, "plan");
  EXPECT_EQ(line.find("cell="), std::string::npos) << line;
  EXPECT_NE(line.find(" planner-2 req=7 | plan\n"), std::string::npos) << line;
}

TEST_F(Log, LevelNamesArePaddedToOneWidth) {
  // Fixed-width names keep the service column aligned when reading a log.
  EXPECT_NE(format_line(Level::debug, 0, "m").find(" DEBUG detector-1 "), std::string::npos);
  EXPECT_NE(format_line(Level::info, 0, "m").find(" INFO  detector-1 "), std::string::npos);
  EXPECT_NE(format_line(Level::warn, 0, "m").find(" WARN  detector-1 "), std::string::npos);
  EXPECT_NE(format_line(Level::error, 0, "m").find(" ERROR detector-1 "), std::string::npos);
}

TEST(ParseLevel, AcceptsTheFourLevelNames) {
  EXPECT_EQ(parse_level("debug"), Level::debug);
  EXPECT_EQ(parse_level("info"), Level::info);
  EXPECT_EQ(parse_level("warn"), Level::warn);
  EXPECT_EQ(parse_level("error"), Level::error);
}

TEST(ParseLevel, RejectsAnythingElse) {
  for (const char* text : {"", "INFO", "Debug", "warning", "fatal", "trace", " info", "info "}) {
    EXPECT_EQ(parse_level(text), std::nullopt) << "'" << text << "'";
  }
}

TEST_F(Log, EnabledFollowsSetLevel) {
  set_level(Level::warn);
  EXPECT_EQ(level(), Level::warn);
  EXPECT_FALSE(enabled(Level::debug));
  EXPECT_FALSE(enabled(Level::info));
  EXPECT_TRUE(enabled(Level::warn));
  EXPECT_TRUE(enabled(Level::error));

  set_level(Level::debug);
  EXPECT_EQ(level(), Level::debug);
  EXPECT_TRUE(enabled(Level::debug));
  EXPECT_TRUE(enabled(Level::info));

  set_level(Level::error);
  EXPECT_FALSE(enabled(Level::warn));
  EXPECT_TRUE(enabled(Level::error));
}

TEST_F(Log, InitSetsTheLevel) {
  init("detector-1", "cell-a", Level::error);
  EXPECT_EQ(level(), Level::error);
  EXPECT_FALSE(enabled(Level::warn));
}

TEST_F(Log, DisabledStatementDoesNotEvaluateItsArguments) {
  set_level(Level::error);
  int evaluated = 0;
  const auto costly = [&] { return ++evaluated; };
  LOG_INFO << costly();
  BINPICK_LOG(warn, 42) << costly();
  EXPECT_EQ(evaluated, 0);
}

}  // namespace
}  // namespace binpick::log
