// libFuzzer harness of the configuration loader (common/config) and of the richest typed
// schema built on it, part files (sim::parse_part: geometry checked key by key). Any text is
// loaded as a YAML file, walked through every generic accessor, then read as a part file. A
// ConfigError is the documented answer to bad input, and its message must be one line naming the
// file; any other exception escaping, a crash, a sanitizer finding, a leak or a hang is a bug.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <string>
#include <string_view>

#include "binpick/config/config.hpp"
#include "binpick/sim/part.hpp"
#include "promise.hpp"

namespace {

using binpick::config::ConfigError;
using binpick::config::Map;
using binpick::config::Value;
using binpick::fuzz::require;

constexpr std::string_view kFile = "fuzz.yaml";

// Keys the generic walk accepts in a map; the seeds (fuzz/corpus/config) use them.
constexpr std::initializer_list<std::string_view> kKeys = {"a", "b", "c", "name", "list", "map"};

// Nodes of one document the walk visits at most: aliases share nodes, so a small file can
// be a tree of exponential size.
constexpr int kMaxVisits = 200;
constexpr int kMaxDepth = 16;

// Runs one accessor; a ConfigError must be one line starting with the file name.
void attempt(const std::function<void()>& read) {
  try {
    read();
  } catch (const ConfigError& e) {
    const std::string message = e.what();
    require(message.find('\n') == std::string::npos && message.find('\r') == std::string::npos,
            "a ConfigError is one line", message);
    require(message.rfind(kFile, 0) == 0, "a ConfigError names the file", message);
  }
}

void walk(const Value& v, int depth, int& visits) {
  if (++visits > kMaxVisits || depth > kMaxDepth) return;
  (void)v.line();
  attempt([&] { (void)v.as_string(); });
  attempt([&] { (void)v.as_bool(); });
  attempt([&] { (void)v.as_double(); });
  attempt([&] { (void)v.as_double(0, 1); });
  attempt([&] { (void)v.as_int(); });
  attempt([&] { (void)v.as_int(-1, 1); });
  attempt([&] { (void)v.as_choice({"on", "off"}); });
  attempt([&] { (void)v.as_numbers(3, -1e3, 1e3); });
  attempt([&] {
    for (const Value& item : v.as_list()) walk(item, depth + 1, visits);
  });
  attempt([&] {
    const Map m = v.as_map(kKeys);
    for (const std::string& key : m.keys()) {
      (void)m.has(key);
      if (const auto child = m.optional(key)) walk(*child, depth + 1, visits);
    }
    for (const std::string_view key : kKeys) {
      attempt([&] { (void)m.required(key); });
      attempt([&] { (void)m.get(key, std::string("fallback")); });
      attempt([&] { (void)m.get(key, true); });
      attempt([&] { (void)m.get(key, 0.5, 0.0, 1.0); });
      attempt([&] { (void)m.get(key, std::int64_t{0}, std::int64_t{-1}, std::int64_t{1}); });
    }
  });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  attempt([&] {
    const Value document = binpick::config::load_string(text, std::string(kFile));
    int visits = 0;
    walk(document, 0, visits);
    attempt([&] { (void)binpick::sim::parse_part(document); });
  });
  return 0;
}
