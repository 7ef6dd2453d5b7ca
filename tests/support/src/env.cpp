#include "binpick/testing/env.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <stdexcept>

#include "binpick/bus/bus.hpp"

namespace binpick::testkit {
namespace {

std::string env_or_throw(const char* name) {
  const char* v = std::getenv(name);
  if (v == nullptr) throw std::runtime_error(std::string(name) + " is not set (run under ctest)");
  return v;
}

}  // namespace

int next_domain() {
  static int used = 0;
  const int base = std::stoi(env_or_throw("BINPICK_TEST_DOMAIN_BASE"));
  const int count = std::stoi(env_or_throw("BINPICK_TEST_DOMAIN_COUNT"));
  if (used >= count) {
    throw std::runtime_error("test used more than its " + std::to_string(count) +
                             " DDS domains: raise DOMAINS in its binpick_add_test");
  }
  return base + used++;
}

std::string build_dir() { return env_or_throw("BINPICK_BUILD_DIR"); }
std::string source_dir() { return env_or_throw("BINPICK_SOURCE_DIR"); }

std::string binary_path(const std::string& vendor, const std::string& dir,
                        const std::string& name) {
  return build_dir() + "/" + vendor + "/" + dir + "/" + name;
}

std::string peer_vendor() {
  const char* v = std::getenv("BINPICK_PEER_VENDOR");
  return v != nullptr ? v : bus::Participant::vendor();
}

bus::QosConfig qos_config() { return bus::load_qos_config(env_or_throw("BINPICK_QOS_FILE")); }

}  // namespace binpick::testkit
