// What the end-to-end tests share: the settings ctest passes (BINPICK_E2E_*), and running the
// binpick tool of the flavour under test with its output kept in a log file.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace e2e {

inline std::string env(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) throw std::runtime_error(std::string(name) + " is not set (run under ctest)");
  return v;
}

struct Result {
  int exit_code = -1;
  std::string output;
};

// Runs `binpick <args>` of the flavour BINPICK_E2E_TOOL, its output kept in `log`.
inline Result binpick(const std::string& args, const std::string& log) {
  const auto command = env("BINPICK_E2E_TOOL") + " " + args + " >" + log + " 2>&1";
  const int status = std::system(command.c_str());
  Result r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  r.output = text.str();
  return r;
}

// The prepared cell of the cell_e2e_prepare fixture, on this test's DDS domain.
inline std::string common_args() {
  return "--config " + env("BINPICK_SOURCE_DIR") + "/config/cell.yaml --data " +
         env("BINPICK_E2E_DATA") + " --domain " + env("BINPICK_E2E_DOMAIN");
}

}  // namespace e2e
