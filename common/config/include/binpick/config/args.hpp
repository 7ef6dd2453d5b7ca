// Command-line options of every executable: `--name value` pairs and flags, read in order.
// A wrong option is a usage error: one line naming the option and what it takes, on stderr,
// and exit code 2 (like a bad config file).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace binpick::config {

class ArgReader {
 public:
  ArgReader(std::string program, std::vector<std::string> args);

  // Moves to the next option; false when there is none left.
  bool next();
  const std::string& option() const { return option_; }
  bool is(const char* name) const { return option() == name; }

  // The current option's value (the next word); a usage error when it is missing.
  const std::string& value();
  std::int64_t integer(std::int64_t min, std::int64_t max);
  double number(double min, double max);
  // `text` (e.g. one item of a list value) checked as an integer for the current option.
  std::int64_t integer(const std::string& text, std::int64_t min, std::int64_t max) const;

  [[noreturn]] void fail(const std::string& problem) const;
  [[noreturn]] void unknown() const { fail("unknown option '" + option() + "'"); }

 private:
  std::string program_;
  std::vector<std::string> args_;
  std::size_t index_ = 0;
  bool started_ = false;
  std::string option_;
};

// Prints "<program>: <problem> (see <program> --help)" and exits with code 2.
[[noreturn]] void usage_error(const std::string& program, const std::string& problem);

}  // namespace binpick::config
