// Domain structs <-> fastddsgen types, expanded from the field lists in msg/fields.hpp.
#pragma once

#include <string>
#include <vector>

#include "binpick.h"
#include "binpick/msg/fields.hpp"
#include "binpick/msg/types.hpp"
#include "convert_common.hpp"
#include "sim.h"

namespace binpick::bus::fast {

using detail::Enum;
using detail::Scalar;

// Declared first so that the sequence templates below find every struct overload.
#define BINPICK_FAST_DECLARE(Name)                      \
  void to_fast(const msg::Name& d, ::binpick::Name& g); \
  void from_fast(::binpick::Name& g, msg::Name& d);
BINPICK_NESTED_STRUCTS(BINPICK_FAST_DECLARE)
BINPICK_TOPIC_TYPES(BINPICK_FAST_DECLARE)
#undef BINPICK_FAST_DECLARE
void to_fast(const msg::sim::PartPose& d, ::binpick::sim::PartPose& g);
void from_fast(::binpick::sim::PartPose& g, msg::sim::PartPose& d);
void to_fast(const msg::sim::World& d, ::binpick::sim::World& g);
void from_fast(::binpick::sim::World& g, msg::sim::World& d);

template <Scalar T>
void to_fast(T d, T& g) {
  g = d;
}
template <Scalar T>
void from_fast(T g, T& d) {
  d = g;
}
inline void to_fast(const std::string& d, std::string& g) { g = d; }
// Reading takes the vendor sample apart: strings and sequences are swapped, not copied
// (the reader's scratch sample then holds the caller's old buffer, warm for the next take).
inline void from_fast(std::string& g, std::string& d) { d.swap(g); }
template <Enum D, Enum G>
void to_fast(D d, G& g) {
  detail::convert_enum(d, g);
}
template <Enum G, Enum D>
void from_fast(G g, D& d) {
  detail::convert_enum(g, d);
}
template <Scalar T>
void to_fast(const std::vector<T>& d, std::vector<T>& g) {
  g.assign(d.begin(), d.end());
}
template <Scalar T>
void from_fast(std::vector<T>& g, std::vector<T>& d) {
  d.swap(g);
}
template <class D, class G>
void to_fast(const std::vector<D>& d, std::vector<G>& g) {
  g.resize(d.size());
  for (std::size_t i = 0; i < d.size(); ++i) to_fast(d[i], g[i]);
}
template <class G, class D>
void from_fast(std::vector<G>& g, std::vector<D>& d) {
  d.resize(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) from_fast(g[i], d[i]);
}

}  // namespace binpick::bus::fast
