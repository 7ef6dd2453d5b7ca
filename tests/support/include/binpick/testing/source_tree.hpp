// Files of the source tree a test reads (config/, and ../shared/ beside the checkout): ctest
// names the tree in BINPICK_SOURCE_DIR (cmake/Binpick.cmake), so the build tree may be
// anywhere. Header-only, for tests that link nothing of the support library.
#pragma once

#include <cstdlib>
#include <stdexcept>
#include <string>

namespace binpick::testkit {

inline std::string source_path(const std::string& relative) {
  const char* root = std::getenv("BINPICK_SOURCE_DIR");
  if (root == nullptr) throw std::runtime_error("BINPICK_SOURCE_DIR is not set (run under ctest)");
  return std::string(root) + "/" + relative;
}

}  // namespace binpick::testkit
