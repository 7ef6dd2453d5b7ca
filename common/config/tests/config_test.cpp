// The generic reader: every kind of bad input becomes a ConfigError whose one-line message
// points at the file, the line and the key path of the offending value.
#include "binpick/config/config.hpp"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <system_error>

#include "binpick/testing/temp_dir.hpp"

namespace binpick::config {
namespace {

// Runs `read`, which is expected to throw ConfigError, and returns the message so that tests
// compare it whole: file, line, key path and problem, and nothing more (no line break).
template <class F>
std::string message_of(F&& read) {
  try {
    read();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<no ConfigError thrown>";
}

Map load_map(const std::string& text, std::initializer_list<std::string_view> allowed) {
  return load_string(text, "cell.yaml").as_map(allowed);
}

TEST(ConfigError, MessageIsFileLineKeyPathProblem) {
  const ConfigError e("cell.yaml", 7, "robot.speed", "expected a number, got \"fast\"");
  EXPECT_STREQ(e.what(), "cell.yaml:7: robot.speed: expected a number, got \"fast\"");
  EXPECT_EQ(e.file(), "cell.yaml");
  EXPECT_EQ(e.line(), 7);
  EXPECT_EQ(e.key_path(), "robot.speed");
  EXPECT_EQ(e.problem(), "expected a number, got \"fast\"");
}

TEST(ConfigError, UnknownLineAndEmptyKeyPathAreLeftOutReadably) {
  EXPECT_STREQ(ConfigError("cell.yaml", 0, "", "cannot open file").what(),
               "cell.yaml: (document): cannot open file");
}

TEST(ConfigRead, AcceptsWellFormedValues) {
  const auto m =
      load_map("name: arm-1\nspeed: 0.5\ndepth: 3\nenabled: true\nmode: fast\npeers: [a, b]\n",
               {"name", "speed", "depth", "enabled", "mode", "peers", "unset"});
  EXPECT_EQ(m.required("name").as_string(), "arm-1");
  EXPECT_DOUBLE_EQ(m.required("speed").as_double(0.0, 1.0), 0.5);
  EXPECT_EQ(m.required("depth").as_int(1, 10), 3);
  EXPECT_TRUE(m.required("enabled").as_bool());
  EXPECT_EQ(m.required("mode").as_choice({"slow", "fast"}), 1u);
  const auto peers = m.required("peers").as_list();
  ASSERT_EQ(peers.size(), 2u);
  EXPECT_EQ(peers[1].as_string(), "b");
  EXPECT_EQ(peers[1].key_path(), "peers[1]");
  EXPECT_FALSE(m.has("unset"));
  EXPECT_EQ(m.get("unset", std::int64_t{42}, 0, 100), 42);
}

TEST(ConfigRead, StringWhereNumberIsExpected) {
  const auto m = load_map("speed: fast\ndepth: two\n", {"speed", "depth"});
  EXPECT_EQ(message_of([&] { m.required("speed").as_double(); }),
            "cell.yaml:1: speed: expected a number, got \"fast\"");
  EXPECT_EQ(message_of([&] { m.required("depth").as_int(1, 10); }),
            "cell.yaml:2: depth: expected an integer in [1, 10], got \"two\"");
}

TEST(ConfigRead, FractionWhereIntegerIsExpected) {
  const auto m = load_map("depth: 1.5\n", {"depth"});
  EXPECT_EQ(message_of([&] { m.required("depth").as_int(); }),
            "cell.yaml:1: depth: expected an integer, got \"1.5\"");
}

TEST(ConfigRead, NonBooleanWhereBooleanIsExpected) {
  const auto m = load_map("enabled: maybe\n", {"enabled"});
  EXPECT_EQ(message_of([&] { m.get("enabled", false); }),
            "cell.yaml:1: enabled: expected true or false, got \"maybe\"");
}

TEST(ConfigRead, UnknownKeyNamesItsPathAndTheAllowedKeys) {
  EXPECT_EQ(message_of([] {
              load_map("speed: 1\nsped: 2\n", {"speed", "accel"});
            }),
            "cell.yaml:2: sped: unknown key (expected one of speed, accel)");
  const auto doc = load_map("robot:\n  speed: 1\n  acel: 2\n", {"robot"});
  EXPECT_EQ(message_of([&] {
              doc.required("robot").as_map({"speed", "accel"});
            }),
            "cell.yaml:3: robot.acel: unknown key (expected one of speed, accel)");
}

TEST(ConfigRead, DuplicateKeyIsAnErrorNotASilentChoice) {
  EXPECT_EQ(message_of([] {
              load_map("speed: 1\naccel: 3\nspeed: 2\n", {"speed", "accel"});
            }),
            "cell.yaml:3: speed: duplicate key");
}

TEST(ConfigRead, MissingRequiredKey) {
  const auto doc = load_map("robot:\n  accel: 2\n", {"robot"});
  const auto robot = doc.required("robot").as_map({"speed", "accel"});
  EXPECT_EQ(message_of([&] { robot.required("speed"); }),
            "cell.yaml:2: robot.speed: required key is missing");
}

TEST(ConfigRead, KeyWithoutValueCountsAsMissing) {
  const auto m = load_map("speed:\n", {"speed"});
  EXPECT_EQ(message_of([&] { m.required("speed"); }),
            "cell.yaml:1: speed: required key is missing");
}

TEST(ConfigRead, OutOfRangeNamesTheRange) {
  const auto m =
      load_map("depth: 0\nspeed: 1.5\ncount: -1\nratio: 3\n", {"depth", "speed", "count", "ratio"});
  EXPECT_EQ(message_of([&] { m.required("depth").as_int(1, 100); }),
            "cell.yaml:1: depth: expected an integer in [1, 100], got 0");
  EXPECT_EQ(message_of([&] { m.required("speed").as_double(0.0, 1.0); }),
            "cell.yaml:2: speed: expected a number in [0, 1], got 1.5");
  EXPECT_EQ(message_of([&] { m.get("count", std::int64_t{0}, 0, 1 << 20); }),
            "cell.yaml:3: count: expected an integer in [0, 1048576], got -1");
  // A bound left at its default is not mentioned.
  EXPECT_EQ(message_of([&] { m.required("ratio").as_int(10); }),
            "cell.yaml:4: ratio: expected an integer >= 10, got 3");
  EXPECT_EQ(
      message_of([&] { m.required("ratio").as_double(-std::numeric_limits<double>::max(), 2.5); }),
      "cell.yaml:4: ratio: expected a number <= 2.5, got 3");
}

TEST(ConfigRead, ValueNotAmongTheChoices) {
  const auto m =
      load_map("reliability: sometimes\nhistory: [keep_last]\n", {"reliability", "history"});
  EXPECT_EQ(message_of([&] {
              m.required("reliability").as_choice({"reliable", "best_effort"});
            }),
            "cell.yaml:1: reliability: expected one of reliable, best_effort, got \"sometimes\"");
  EXPECT_EQ(message_of([&] {
              m.required("history").as_choice({"keep_last", "keep_all"});
            }),
            "cell.yaml:2: history: expected one of keep_last, keep_all, got a list");
}

TEST(ConfigRead, MapOrListWhereScalarIsExpected) {
  const auto doc = load_map("robot:\n  speed: {value: 3}\n  name: [a]\n", {"robot"});
  const auto robot = doc.required("robot").as_map({"speed", "name"});
  EXPECT_EQ(message_of([&] { robot.required("speed").as_double(); }),
            "cell.yaml:2: robot.speed: expected a number, got a map");
  EXPECT_EQ(message_of([&] { robot.required("name").as_string(); }),
            "cell.yaml:3: robot.name: expected a string, got a list");
}

TEST(ConfigRead, ScalarWhereMapOrListIsExpected) {
  const auto m = load_map("robot: arm\npeers: 127.0.0.22\n", {"robot", "peers"});
  EXPECT_EQ(message_of([&] { m.required("robot").as_map({"speed"}); }),
            "cell.yaml:1: robot: expected a map, got \"arm\"");
  EXPECT_EQ(message_of([&] { m.required("peers").as_list(); }),
            "cell.yaml:2: peers: expected a list, got \"127.0.0.22\"");
}

TEST(ConfigRead, EmptyDocumentIsNotAMap) {
  EXPECT_EQ(message_of([] { load_map("# nothing here\n", {"robot"}); }),
            "cell.yaml: (document): expected a map, got nothing");
}

TEST(ConfigRead, NestedKeyPathsNameListIndices) {
  const auto doc = load_map("a:\n  b:\n    - c: 1\n    - c: x\n    - d: 2\n", {"a"});
  const auto b = doc.required("a").as_map({"b"}).required("b").as_list();
  ASSERT_EQ(b.size(), 3u);
  EXPECT_EQ(b[0].as_map({"c"}).required("c").as_int(), 1);
  EXPECT_EQ(message_of([&] { b[1].as_map({"c"}).required("c").as_int(); }),
            "cell.yaml:4: a.b[1].c: expected an integer, got \"x\"");
  EXPECT_EQ(message_of([&] { b[2].as_map({"c"}); }),
            "cell.yaml:5: a.b[2].d: unknown key (expected one of c)");
}

TEST(ConfigRead, LineNumberCountsCommentsAndBlankLines) {
  const auto doc = load_map(
      "# cell configuration\n"
      "\n"
      "robot:\n"
      "  # tuned on site\n"
      "  speed: 1\n"
      "\n"
      "  accel: fast   # typo for a number\n",
      {"robot"});
  const auto robot = doc.required("robot").as_map({"speed", "accel"});
  EXPECT_EQ(message_of([&] { robot.required("accel").as_double(); }),
            "cell.yaml:7: robot.accel: expected a number, got \"fast\"");
}

TEST(ConfigRead, ValueFailReportsItsOwnLine) {
  const auto m = load_map("min: 5\nmax: 3\n", {"min", "max"});
  EXPECT_EQ(message_of([&] { m.required("max").fail("must not be below min"); }),
            "cell.yaml:2: max: must not be below min");
}

TEST(ConfigRead, YamlSyntaxErrorGivesTheLine) {
  EXPECT_EQ(message_of([] { load_string("a: 1\nb: 2\n  c: 3\n", "cell.yaml"); }),
            "cell.yaml:3: (document): YAML syntax error: illegal map value");
  EXPECT_EQ(message_of([] { load_string("a: 1\n\tb: 2\n", "cell.yaml"); }),
            "cell.yaml:2: (document): YAML syntax error: illegal tab when looking for "
            "indentation");
}

TEST(ConfigRead, LineBreaksFromTheFileDoNotSplitTheMessage) {
  // A block scalar keeps its line breaks and a quoted key may hold one; the message must
  // still be one line, so that it stays one log line.
  const auto m = load_map("speed: |\n  fast\n  slow\n", {"speed"});
  EXPECT_EQ(message_of([&] { m.required("speed").as_double(); }),
            "cell.yaml:1: speed: expected a number, got \"fast\\nslow\\n\"");
  EXPECT_EQ(message_of([] { load_map("\"sp\\need\": 1\n", {"speed"}); }),
            "cell.yaml:1: sp\\need: unknown key (expected one of speed)");
}

TEST(ConfigRead, NonScalarKeyIsAConfigError) {
  EXPECT_EQ(message_of([] { load_map("speed: 1\n[a, b]: 2\n", {"speed"}); }),
            "cell.yaml:2: (document): expected plain keys, got a list as a key");
}

using binpick::testkit::TempDir;

TEST(ConfigLoadFile, MissingFileNamesThePath) {
  const TempDir dir;
  const auto path = dir.path() + "/missing.yaml";
  EXPECT_EQ(message_of([&] { load_file(path); }),
            path + ": (document): cannot read file (missing or not a regular file)");
  EXPECT_EQ(message_of([&] { load_file(dir.path()); }),
            dir.path() + ": (document): cannot read file (missing or not a regular file)");
}

TEST(ConfigLoadFile, ErrorsNameTheFilePath) {
  const TempDir dir;
  const auto path = dir.path() + "/cell.yaml";
  std::ofstream(path) << "robot:\n  speed: fast\n";
  const auto robot = load_file(path).as_map({"robot"}).required("robot").as_map({"speed"});
  EXPECT_EQ(message_of([&] { robot.required("speed").as_double(); }),
            path + ":2: robot.speed: expected a number, got \"fast\"");
}

}  // namespace
}  // namespace binpick::config
