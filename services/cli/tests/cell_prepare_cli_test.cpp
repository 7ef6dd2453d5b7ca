// `binpick cell prepare` refuses what a user can get wrong before it starts anything: one
// line on stderr naming the option or file, exit code 2.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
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
  double seconds = 0;
};

Run prepare(const std::string& args) {
  const testkit::TempDir dir;
  const auto tool = testkit::binary_path(bus::Participant::vendor(), "bin", "binpick");
  const auto command =
      tool + " cell prepare " + args + " >" + dir.path() + "/out 2>" + dir.path() + "/err";
  const auto start = std::chrono::steady_clock::now();
  const int status = std::system(command.c_str());
  auto slurp = [&](const char* name) {
    std::ifstream in(dir.path() + "/" + name);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp("out"), slurp("err"),
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()};
}

void expect_one_line(const Run& r, const std::string& says) {
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(says), std::string::npos) << "expected '" << says << "' in: " << r.err;
  // Refused before any process or participant started.
  EXPECT_LT(r.seconds, 5) << r.err;
}

std::string cell_file() { return testkit::source_dir() + "/config/cell.yaml"; }

TEST(CellPrepareCli, ABadCellFileIsOneLineNamingFileLineAndKey) {
  const testkit::TempDir dir;
  const auto bad = dir.write("cell.yaml", "cell_id: c\ncolour: blue\n");
  expect_one_line(prepare("--config " + bad + " --data " + dir.path() + "/data"),
                  "cell.yaml:2: colour");
  expect_one_line(prepare("--config " + dir.path() + "/none.yaml"), "none.yaml");
}

// A site's settings for binpick-sim, the gateway and the camera sit beside the cell file:
// prepare starts them with those (a bad one stops binpick-sim, which names it).
TEST(CellPrepareCli, TheSettingsBesideTheCellFileReachTheSimulatedCell) {
  const testkit::TempDir dir;
  std::ifstream in(cell_file());
  std::stringstream cell;
  cell << in.rdbuf();
  const auto file = dir.write("cell.yaml", cell.str());
  dir.write("sim.yaml", "workspace: {min: [-1, -1, 0], max: [1, 1]}\n");
  const auto r = prepare("--config " + file + " --data " + dir.path() + "/data --domain " +
                         std::to_string(testkit::next_domain()));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find(dir.path() + "/sim.yaml:1: workspace.max"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("binpick-sim ended"), std::string::npos) << r.err;
}

TEST(CellPrepareCli, AnUnknownPartNamesItsFile) {
  const testkit::TempDir dir;
  expect_one_line(
      prepare("--config " + cell_file() + " --data " + dir.path() + " --parts wheel_hub,no_such"),
      "no_such.yaml");
}

TEST(CellPrepareCli, BadOptionsNameTheOption) {
  const testkit::TempDir dir;
  const auto base = "--config " + cell_file() + " --data " + dir.path() + "/data ";
  expect_one_line(prepare(base + "--stations 3"), "--stations");
  expect_one_line(prepare(base + "--board 6x6"), "--board");
  expect_one_line(prepare(base + "--board nine"), "--board");
  expect_one_line(prepare(base + "--parts ,"), "--parts");
  expect_one_line(prepare(base + "--domain 300"), "--domain");
  expect_one_line(prepare(base + "--time-scale 0"), "--time-scale");
  expect_one_line(prepare(base + "--colour blue"), "--colour");
  expect_one_line(prepare(base + "--json " + dir.path() + "/no/such/dir/p.json"), "--json");
}

TEST(CellPrepareCli, ADataFolderThatIsAFileOrHasNoCalibrationIsRefused) {
  const testkit::TempDir dir;
  const auto file = dir.write("plain", "not a folder\n");
  expect_one_line(prepare("--config " + cell_file() + " --data " + file), "is not a folder");
  // Registration alone needs the folder's calibration.
  expect_one_line(
      prepare("--config " + cell_file() + " --data " + dir.path() + " --no-calibration"),
      "stereo.yaml");
}

TEST(CellPrepareCli, HelpDescribesTheVerb) {
  const testkit::TempDir dir;
  const auto tool = testkit::binary_path(bus::Participant::vendor(), "bin", "binpick");
  const auto command = tool + " --help >" + dir.path() + "/out";
  ASSERT_EQ(std::system(command.c_str()), 0);
  std::ifstream in(dir.path() + "/out");
  std::stringstream s;
  s << in.rdbuf();
  for (const char* option : {"cell prepare", "--data DIR", "--no-calibration", "--stations N"}) {
    EXPECT_NE(s.str().find(option), std::string::npos) << option;
  }
}

}  // namespace
