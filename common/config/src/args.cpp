#include "binpick/config/args.hpp"

#include <cmath>
#include <cstdlib>
#include <iostream>

namespace binpick::config {

void usage_error(const std::string& program, const std::string& problem) {
  std::cerr << program << ": " << problem << " (see " << program << " --help)\n";
  std::exit(2);
}

ArgReader::ArgReader(std::string program, std::vector<std::string> args)
    : program_(std::move(program)), args_(std::move(args)) {}

bool ArgReader::next() {
  if (started_) ++index_;
  started_ = true;
  if (index_ >= args_.size()) return false;
  option_ = args_[index_];
  return true;
}

const std::string& ArgReader::value() {
  if (index_ + 1 >= args_.size()) fail(option() + " needs a value");
  return args_[++index_];
}

std::int64_t ArgReader::integer(std::int64_t min, std::int64_t max) {
  return integer(value(), min, max);
}

std::int64_t ArgReader::integer(const std::string& text, std::int64_t min, std::int64_t max) const {
  char* end = nullptr;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < min || v > max) {
    fail(option_ + ": expected an integer in [" + std::to_string(min) + ", " + std::to_string(max) +
         "], got '" + text + "'");
  }
  return v;
}

double ArgReader::number(double min, double max) {
  const auto& text = value();
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v) || v < min || v > max) {
    fail(option_ + ": expected a number in [" + std::to_string(min) + ", " + std::to_string(max) +
         "], got '" + text + "'");
  }
  return v;
}

void ArgReader::fail(const std::string& problem) const { usage_error(program_, problem); }

}  // namespace binpick::config
