// The binpick tool as a user meets it: help, version, and clear errors with exit code 2.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;

namespace {

struct Run {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs this flavour's binpick with `args` (shell words), capturing both streams.
Run run_binpick(const std::string& args) {
  const testkit::TempDir dir;
  const auto tool = testkit::binary_path(bus::Participant::vendor(), "bin", "binpick");
  const auto command = tool + " " + args + " >" + dir.path() + "/out 2>" + dir.path() + "/err";
  const int status = std::system(command.c_str());
  auto slurp = [&](const char* name) {
    std::ifstream in(dir.path() + "/" + name);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp("out"), slurp("err")};
}

TEST(Cli, HelpListsTheVerbsAndExitsZero) {
  const auto r = run_binpick("--help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("bench transport"), std::string::npos);
  EXPECT_NE(r.out.find("--json FILE"), std::string::npos);
}

TEST(Cli, VersionNamesTheVendor) {
  const auto r = run_binpick("--version");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find(bus::Participant::vendor()), std::string::npos) << r.out;
}

TEST(Cli, UnknownVerbOrOptionIsAUsageErrorWithExitCode2) {
  EXPECT_EQ(run_binpick("frobnicate").exit_code, 2);
  const auto r = run_binpick("bench transport --samples many");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--samples: expected an integer"), std::string::npos) << r.err;
}

TEST(Cli, BadQosFileIsOneLineNamingFileKeyAndLineWithExitCode2) {
  const testkit::TempDir dir;
  std::ifstream shipped(testkit::source_dir() + "/config/qos.yaml");
  std::stringstream text;
  text << shipped.rdbuf();
  auto yaml = text.str();
  const auto at = yaml.find("    depth: 2");
  ASSERT_NE(at, std::string::npos);
  yaml.replace(at, 12, "    depth: two");
  const auto path = dir.write("qos.yaml", yaml);
  const auto r = run_binpick("bench transport --qos " + path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(path + ":"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("profiles.image.depth: expected an integer"), std::string::npos) << r.err;
}

}  // namespace
