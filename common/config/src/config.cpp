#include "binpick/config/config.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace binpick::config {
namespace {

std::string describe(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined:
      return "nothing";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Scalar:
      return "\"" + node.Scalar() + "\"";
  }
  return "an unknown node";
}

std::string join(std::initializer_list<std::string_view> items) {
  std::string out;
  for (auto item : items) {
    if (!out.empty()) out += ", ";
    out += item;
  }
  return out;
}

// Messages are promised to be one line, but scalars and keys from the file may hold line
// breaks (block scalars, quoted "\n").
std::string one_line(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else {
      out += c;
    }
  }
  return out;
}

template <class T>
std::string range_text(T min, T max) {
  std::ostringstream s;
  const bool has_min =
      min != std::numeric_limits<T>::lowest() && min != std::numeric_limits<T>::min();
  const bool has_max = max != std::numeric_limits<T>::max();
  if (has_min && has_max) {
    s << " in [" << min << ", " << max << "]";
  } else if (has_min) {
    s << " >= " << min;
  } else if (has_max) {
    s << " <= " << max;
  }
  return s.str();
}

}  // namespace

ConfigError::ConfigError(std::string file, int line, std::string key_path, std::string problem)
    : std::runtime_error(one_line(file + (line > 0 ? ":" + std::to_string(line) : std::string()) +
                                  ": " + (key_path.empty() ? std::string("(document)") : key_path) +
                                  ": " + problem)),
      file_(std::move(file)),
      line_(line),
      key_path_(std::move(key_path)),
      problem_(std::move(problem)) {}

Value::Value(const YAML::Node& node, std::string file, std::string key_path)
    : node_(node), file_(std::move(file)), key_path_(std::move(key_path)) {}

int Value::line() const {
  const auto mark = node_.Mark();
  return mark.line >= 0 ? mark.line + 1 : 0;
}

void Value::fail(const std::string& problem) const {
  throw ConfigError(file_, line(), key_path_, problem);
}

std::string Value::as_string() const {
  if (!node_.IsScalar()) fail("expected a string, got " + describe(node_));
  return node_.Scalar();
}

bool Value::as_bool() const {
  bool value = false;
  if (!node_.IsScalar() || !YAML::convert<bool>::decode(node_, value)) {
    fail("expected true or false, got " + describe(node_));
  }
  return value;
}

double Value::as_double(double min, double max) const {
  double value = 0;
  if (!node_.IsScalar() || !YAML::convert<double>::decode(node_, value) || std::isnan(value)) {
    fail("expected a number" + range_text(min, max) + ", got " + describe(node_));
  }
  if (value < min || value > max) {
    fail("expected a number" + range_text(min, max) + ", got " + node_.Scalar());
  }
  return value;
}

std::int64_t Value::as_int(std::int64_t min, std::int64_t max) const {
  std::int64_t value = 0;
  if (!node_.IsScalar() || !YAML::convert<std::int64_t>::decode(node_, value)) {
    fail("expected an integer" + range_text(min, max) + ", got " + describe(node_));
  }
  if (value < min || value > max) {
    fail("expected an integer" + range_text(min, max) + ", got " + node_.Scalar());
  }
  return value;
}

std::size_t Value::as_choice(std::initializer_list<std::string_view> choices) const {
  if (node_.IsScalar()) {
    const auto it = std::find(choices.begin(), choices.end(), node_.Scalar());
    if (it != choices.end()) return static_cast<std::size_t>(it - choices.begin());
  }
  fail("expected one of " + join(choices) + ", got " + describe(node_));
}

std::vector<Value> Value::as_list() const {
  if (!node_.IsSequence()) fail("expected a list, got " + describe(node_));
  std::vector<Value> out;
  out.reserve(node_.size());
  for (std::size_t i = 0; i < node_.size(); ++i) {
    out.emplace_back(node_[i], file_, key_path_ + "[" + std::to_string(i) + "]");
  }
  return out;
}

std::vector<double> Value::as_numbers(std::size_t count, double min, double max) const {
  const auto items = as_list();
  if (items.size() != count) {
    fail("expected a list of " + std::to_string(count) + " numbers, got " +
         std::to_string(items.size()));
  }
  std::vector<double> out;
  out.reserve(count);
  for (const auto& item : items) out.push_back(item.as_double(min, max));
  return out;
}

Map Value::as_map(std::initializer_list<std::string_view> allowed) const {
  if (!node_.IsMap()) fail("expected a map, got " + describe(node_));
  std::vector<std::string> seen;
  for (const auto& item : node_) {
    // as<std::string>() would throw a YAML exception, not a ConfigError, on such a key.
    if (item.first.IsSequence() || item.first.IsMap()) {
      throw ConfigError(file_, item.first.Mark().line + 1, key_path_,
                        "expected plain keys, got " + describe(item.first) + " as a key");
    }
    const auto key = item.first.as<std::string>();
    // yaml-cpp keeps one of two equal keys without a word: a silently ignored setting.
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) {
      throw ConfigError(file_, item.first.Mark().line + 1,
                        key_path_.empty() ? key : key_path_ + "." + key, "duplicate key");
    }
    seen.push_back(key);
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
      const auto mark = item.first.Mark();
      throw ConfigError(file_, mark.line + 1, key_path_.empty() ? key : key_path_ + "." + key,
                        "unknown key (expected one of " + join(allowed) + ")");
    }
  }
  return Map(node_, file_, key_path_);
}

Map::Map(const YAML::Node& node, std::string file, std::string key_path)
    : node_(node), file_(std::move(file)), key_path_(std::move(key_path)) {}

std::string Map::child_path(std::string_view key) const {
  return key_path_.empty() ? std::string(key) : key_path_ + "." + std::string(key);
}

void Map::fail(const std::string& problem) const {
  const auto mark = node_.Mark();
  throw ConfigError(file_, mark.line >= 0 ? mark.line + 1 : 0, key_path_, problem);
}

bool Map::has(std::string_view key) const { return static_cast<bool>(node_[std::string(key)]); }

std::vector<std::string> Map::keys() const {
  std::vector<std::string> out;
  for (const auto& item : node_) out.push_back(item.first.as<std::string>());
  return out;
}

Value Map::required(std::string_view key) const {
  auto child = node_[std::string(key)];
  if (!child || child.IsNull()) {
    const auto mark = node_.Mark();
    throw ConfigError(file_, mark.line >= 0 ? mark.line + 1 : 0, child_path(key),
                      "required key is missing");
  }
  return Value(child, file_, child_path(key));
}

std::optional<Value> Map::optional(std::string_view key) const {
  auto child = node_[std::string(key)];
  if (!child) return std::nullopt;
  return Value(child, file_, child_path(key));
}

std::string Map::get(std::string_view key, const std::string& fallback) const {
  const auto v = optional(key);
  return v ? v->as_string() : fallback;
}

bool Map::get(std::string_view key, bool fallback) const {
  const auto v = optional(key);
  return v ? v->as_bool() : fallback;
}

double Map::get(std::string_view key, double fallback, double min, double max) const {
  const auto v = optional(key);
  return v ? v->as_double(min, max) : fallback;
}

std::int64_t Map::get(std::string_view key, std::int64_t fallback, std::int64_t min,
                      std::int64_t max) const {
  const auto v = optional(key);
  return v ? v->as_int(min, max) : fallback;
}

Value load_string(const std::string& text, const std::string& name) {
  try {
    return Value(YAML::Load(text), name, "");
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, e.mark.line >= 0 ? e.mark.line + 1 : 0, "",
                      "YAML syntax error: " + e.msg);
  }
}

Value load_file(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw ConfigError(path, 0, "", "cannot read file (missing or not a regular file)");
  }
  std::ifstream in(path);
  if (!in) throw ConfigError(path, 0, "", "cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  return load_string(text.str(), path);
}

std::string default_config_path(const std::string& relative) {
  std::error_code ec;
  if (const char* dir = std::getenv("BINPICK_CONFIG_DIR")) {
    const auto candidate = std::filesystem::path(dir) / relative;
    if (std::filesystem::is_regular_file(candidate, ec)) return candidate.string();
  }
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    for (auto dir = exe.parent_path(); !dir.empty() && dir != dir.root_path();
         dir = dir.parent_path()) {
      const auto candidate = dir / "config" / relative;
      if (std::filesystem::is_regular_file(candidate, ec)) return candidate.string();
    }
  }
  return (std::filesystem::path("/etc/binpick") / relative).string();
}

}  // namespace binpick::config
