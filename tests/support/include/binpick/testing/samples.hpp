// Samples of every topic type with every field set to a distinct, non-default value,
// derived from a seed, so that a round trip that drops or swaps a field is caught.
#pragma once

#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "binpick/msg/fields.hpp"
#include "binpick/msg/types.hpp"

namespace binpick::testkit {

#define BINPICK_FILL_DECLARE(Name) void fill(msg::Name& m, std::uint64_t& seed);
BINPICK_NESTED_STRUCTS(BINPICK_FILL_DECLARE)
BINPICK_TOPIC_TYPES(BINPICK_FILL_DECLARE)
#undef BINPICK_FILL_DECLARE
void fill(msg::sim::PartPose& m, std::uint64_t& seed);
void fill(msg::sim::World& m, std::uint64_t& seed);

template <class T>
requires std::is_arithmetic_v<T>
void fill(T& v, std::uint64_t& seed) {
  ++seed;
  if constexpr (std::is_same_v<T, bool>) {
    v = true;
  } else if constexpr (std::is_floating_point_v<T>) {
    v = static_cast<T>(seed) * 0.125 + 0.5;
  } else {
    v = static_cast<T>(seed % 100 + 7);
  }
}
template <class T>
requires std::is_enum_v<T>
void fill(T& v, std::uint64_t& seed) {
  v = static_cast<T>(++seed % 2 + 1);  // every enum has at least three values
}
inline void fill(std::string& v, std::uint64_t& seed) { v = "s" + std::to_string(++seed); }
template <class T>
void fill(std::vector<T>& v, std::uint64_t& seed) {
  v.resize(2 + seed % 3);
  for (auto& item : v) fill(item, seed);
}

template <class T>
T make_sample(std::uint64_t seed) {
  T sample;
  fill(sample, seed);
  return sample;
}

}  // namespace binpick::testkit
