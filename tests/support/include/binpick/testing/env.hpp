// What ctest hands every test (cmake/Binpick.cmake): its own DDS domain ids, the build
// and source trees, the QoS file.
#pragma once

#include <string>

#include "binpick/bus/qos.hpp"

namespace binpick::testkit {

// The next unused domain id of this test's block; fails the test when the block is used up.
int next_domain();
std::string build_dir();
std::string source_dir();
// build/<vendor>/<dir>/<name>
std::string binary_path(const std::string& vendor, const std::string& dir, const std::string& name);
// The vendor the peer processes of this test use: BINPICK_PEER_VENDOR, or this
// executable's own vendor.
std::string peer_vendor();
bus::QosConfig qos_config();

}  // namespace binpick::testkit
