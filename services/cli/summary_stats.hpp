// The figures of the cell's run summaries (cell run, eval bins): medians and maxima of
// per-pick values, numbers printed with fixed decimals.
#pragma once

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

namespace binpick::cli {

// 0 for no values: a summary of a run without picks still has every key.
inline double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto n = v.size();
  return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

inline double max_of(const std::vector<double>& v) {
  return v.empty() ? 0 : *std::max_element(v.begin(), v.end());
}

inline std::string fixed(double v, int decimals) {
  char text[32];
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

}  // namespace binpick::cli
