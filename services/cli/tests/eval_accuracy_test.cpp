// `binpick eval accuracy` on the cell data folder the end-to-end fixture prepared
// (BINPICK_EVAL_DATA): a short run of two runs (one per table) at the quick stations; the
// full tables are a benchmark, not a test.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>

#include "binpick/bus/bus.hpp"
#include "binpick/testing/env.hpp"
#include "binpick/testing/temp_dir.hpp"

using namespace binpick;

namespace {

struct Run {
  int status = -1;
  std::string printed;
};

Run eval(const std::string& options, const std::string& dir) {
  const auto tool = testkit::binary_path(bus::Participant::vendor(), "bin", "binpick");
  const auto command = tool + " eval accuracy " + options + " >" + dir + "/out 2>&1";
  Run run;
  run.status = std::system(command.c_str());
  std::ifstream out(dir + "/out");
  std::stringstream printed;
  printed << out.rdbuf();
  run.printed = printed.str();
  return run;
}

TEST(EvalAccuracy, ShortRunGivesBothTablesWithinGenerousBounds) {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
  const char* data = std::getenv("BINPICK_EVAL_DATA");
  ASSERT_NE(data, nullptr) << "BINPICK_EVAL_DATA: the prepared cell data folder";
  const testkit::TempDir dir;
  const auto run = eval(std::string("--data ") + data + " --stations X,RY --quick --json " +
                            dir.path() + "/eval.json --plot " + dir.path() + "/eval.png",
                        dir.path());
  std::cout << run.printed;
  ASSERT_TRUE(WIFEXITED(run.status) && WEXITSTATUS(run.status) == 0) << run.printed;
  // The paper's figures are printed beside ours.
  EXPECT_NE(run.printed.find("Table 1"), std::string::npos);
  EXPECT_NE(run.printed.find("0.4958"), std::string::npos);
  EXPECT_NE(run.printed.find("robot repeatability"), std::string::npos);

  std::ifstream file(dir.path() + "/eval.json");
  const auto report = nlohmann::json::parse(file);
  EXPECT_EQ(report["method"], "best");
  for (const auto* table : {"table1", "table2"}) {
    const auto& t = report[table];
    ASSERT_TRUE(t.is_object()) << table;
    EXPECT_EQ(t["stations"], 4) << table;
    // Near the runs' ends the hub leaves the fine view; within their halves one may.
    EXPECT_LE(t["failed"], 1) << table;
    for (const auto* axis : {"X", "Y", "Z"}) {
      for (const auto* stat : {"mean", "std", "max"}) {
        ASSERT_TRUE(t[axis][stat].is_number()) << table << " " << axis << " " << stat;
        const double v = t[axis][stat];
        EXPECT_TRUE(std::isfinite(v) && v >= 0 && v < 3.0) << table << " " << axis << " " << v;
      }
    }
    for (const auto* axis : {"RX", "RY", "RZ"}) {
      for (const auto* stat : {"mean", "std", "max"}) {
        ASSERT_TRUE(t[axis][stat].is_number()) << table << " " << axis << " " << stat;
        const double v = t[axis][stat];
        EXPECT_TRUE(std::isfinite(v) && v >= 0 && v < 1.0) << table << " " << axis << " " << v;
      }
    }
  }
  EXPECT_EQ(report["stations"].size(), 8u);
  const cv::Mat plot = cv::imread(dir.path() + "/eval.png");
  EXPECT_FALSE(plot.empty());
}

TEST(EvalAccuracy, AnUnpreparedDataFolderNamesTheCommandToRun) {
  setenv("BINPICK_CONFIG_DIR", (testkit::source_dir() + "/config").c_str(), 1);
  const testkit::TempDir dir;
  const auto run = eval("--data " + dir.path() + "/empty", dir.path());
  EXPECT_TRUE(WIFEXITED(run.status) && WEXITSTATUS(run.status) == 2) << run.printed;
  EXPECT_NE(run.printed.find("stereo.yaml"), std::string::npos) << run.printed;
  EXPECT_NE(run.printed.find("binpick cell prepare --data " + dir.path() + "/empty"),
            std::string::npos)
      << run.printed;
}

}  // namespace
