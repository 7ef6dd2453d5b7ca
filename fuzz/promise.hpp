// What the harnesses check beyond crashes: a broken promise of the code under test aborts,
// which libFuzzer reports as a crash and saves the input of.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>

namespace binpick::fuzz {

inline void require(bool ok, const char* promise, const std::string& detail = {}) {
  if (ok) return;
  std::fprintf(stderr, "broken promise: %s%s%s\n", promise, detail.empty() ? "" : ": ",
               detail.c_str());
  std::abort();
}

}  // namespace binpick::fuzz
