#include "binpick/config/args.hpp"

#include <gtest/gtest.h>

using binpick::config::ArgReader;

namespace {

TEST(ArgReader, ReadsOptionsValuesAndFlagsInOrder) {
  ArgReader r("tool", {"--count", "12", "--fast", "--ratio", "0.5", "--list", "3,4"});
  ASSERT_TRUE(r.next());
  EXPECT_TRUE(r.is("--count"));
  EXPECT_EQ(r.integer(0, 100), 12);
  ASSERT_TRUE(r.next());
  EXPECT_TRUE(r.is("--fast"));
  ASSERT_TRUE(r.next());
  EXPECT_DOUBLE_EQ(r.number(0, 1), 0.5);
  ASSERT_TRUE(r.next());
  EXPECT_EQ(r.option(), "--list");
  EXPECT_EQ(r.value(), "3,4");
  EXPECT_EQ(r.option(), "--list") << "the option stays current after its value is read";
  EXPECT_EQ(r.integer("4", 0, 9), 4);
  EXPECT_FALSE(r.next());
}

TEST(ArgReaderDeathTest, BadOptionsExitWithCode2AndOneLineNamingThem) {
  EXPECT_EXIT(
      {
        ArgReader r("tool", {"--count", "many"});
        r.next();
        r.integer(0, 100);
      },
      ::testing::ExitedWithCode(2),
      "^tool: --count: expected an integer in \\[0, 100\\], got 'many'");
  EXPECT_EXIT(
      {
        ArgReader r("tool", {"--count"});
        r.next();
        r.value();
      },
      ::testing::ExitedWithCode(2), "--count needs a value");
  EXPECT_EXIT(
      {
        ArgReader r("tool", {"--colour"});
        r.next();
        r.unknown();
      },
      ::testing::ExitedWithCode(2), "unknown option '--colour'");
  EXPECT_EXIT(
      {
        ArgReader r("tool", {"--ratio", "nan"});
        r.next();
        r.number(0, 1);
      },
      ::testing::ExitedWithCode(2), "--ratio: expected a number");
}

}  // namespace
