// Validated YAML configuration. Every accessor checks type, range and presence and
// throws ConfigError whose message is one line: "<file>:<line>: <key.path>: <problem>".
// Maps are read through Map, which rejects keys it was not told about, so a typo in a
// config file is an error, never a silently ignored setting.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <initializer_list>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace binpick::config {

// Start-up errors in configuration exit with this code (see run_main).
inline constexpr int exit_config_error = 2;

class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string file, int line, std::string key_path, std::string problem);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  const std::string& key_path() const { return key_path_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string file_;
  int line_;
  std::string key_path_;
  std::string problem_;
};

class Map;

// A node of a loaded document, with the file and key path it came from.
class Value {
 public:
  Value(const YAML::Node& node, std::string file, std::string key_path);

  // Checked conversions; `what` in errors is the expected kind ("a number", ...).
  std::string as_string() const;
  bool as_bool() const;
  double as_double(double min = -std::numeric_limits<double>::max(),
                   double max = std::numeric_limits<double>::max()) const;
  std::int64_t as_int(std::int64_t min = std::numeric_limits<std::int64_t>::min(),
                      std::int64_t max = std::numeric_limits<std::int64_t>::max()) const;
  // One of `choices`; returns its index.
  std::size_t as_choice(std::initializer_list<std::string_view> choices) const;
  std::vector<Value> as_list() const;
  // A list of exactly `count` numbers, each in [min, max].
  std::vector<double> as_numbers(std::size_t count,
                                 double min = -std::numeric_limits<double>::max(),
                                 double max = std::numeric_limits<double>::max()) const;
  // A map whose keys must all be in `allowed`.
  Map as_map(std::initializer_list<std::string_view> allowed) const;

  // For keys that take either a word or a map.
  bool is_map() const { return node_.IsMap(); }

  [[noreturn]] void fail(const std::string& problem) const;
  const std::string& key_path() const { return key_path_; }
  const std::string& file() const { return file_; }
  int line() const;

 private:
  YAML::Node node_;
  std::string file_;
  std::string key_path_;
};

class Map {
 public:
  Map(const YAML::Node& node, std::string file, std::string key_path);

  Value required(std::string_view key) const;
  std::optional<Value> optional(std::string_view key) const;
  bool has(std::string_view key) const;
  std::vector<std::string> keys() const;

  // Shorthands for optional scalars with a default.
  std::string get(std::string_view key, const std::string& fallback) const;
  bool get(std::string_view key, bool fallback) const;
  double get(std::string_view key, double fallback, double min, double max) const;
  std::int64_t get(std::string_view key, std::int64_t fallback, std::int64_t min,
                   std::int64_t max) const;

  [[noreturn]] void fail(const std::string& problem) const;
  const std::string& key_path() const { return key_path_; }

 private:
  std::string child_path(std::string_view key) const;
  YAML::Node node_;
  std::string file_;
  std::string key_path_;
};

// Loads and parses a file; a missing file or a YAML syntax error is a ConfigError.
Value load_file(const std::string& path);
// Parses text as if it were the file `name` (tests, inline overrides).
Value load_string(const std::string& text, const std::string& name);

// Where a shipped config file (e.g. "cell.yaml", "parts/wheel_hub.yaml") is looked for:
// $BINPICK_CONFIG_DIR/<relative>, then config/<relative> in the nearest folder above the
// executable that has it (a build tree: build/<vendor>/bin/ -> <source>/config/), then
// /etc/binpick/<relative>. Returns the first that exists, else the last.
std::string default_config_path(const std::string& relative);

}  // namespace binpick::config
