// Domain structs <-> idlc's C types, expanded from the field lists in msg/fields.hpp.
// To C: strings and octet sequences point into the domain struct (dds_write copies while
// serialising); sequences of structs are allocated from an Arena that lives as long as
// the write. From C: everything is copied.
#pragma once

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "binpick.h"
#include "binpick/msg/fields.hpp"
#include "binpick/msg/types.hpp"
#include "convert_common.hpp"
#include "sim.h"

namespace binpick::bus::cyc {

using detail::Enum;
using detail::Scalar;

// Zeroed C arrays that live until the Arena is cleared.
class Arena {
 public:
  template <class C>
  C* alloc(std::size_t n) {
    blocks_.push_back(std::make_unique<std::byte[]>(n * sizeof(C)));  // value-initialised: zero
    return reinterpret_cast<C*>(blocks_.back().get());
  }
  void clear() { blocks_.clear(); }

 private:
  std::vector<std::unique_ptr<std::byte[]>> blocks_;
};

#define BINPICK_CYC_DECLARE_IN(DomainNs, CName, Name)         \
  void to_c(const DomainNs::Name& d, CName& c, Arena& arena); \
  void from_c(const CName& c, DomainNs::Name& d);
#define BINPICK_CYC_DECLARE(Name) BINPICK_CYC_DECLARE_IN(msg, binpick_##Name, Name)
BINPICK_NESTED_STRUCTS(BINPICK_CYC_DECLARE)
BINPICK_TOPIC_TYPES(BINPICK_CYC_DECLARE)
BINPICK_CYC_DECLARE_IN(msg::sim, binpick_sim_PartPose, PartPose)
BINPICK_CYC_DECLARE_IN(msg::sim, binpick_sim_World, World)
#undef BINPICK_CYC_DECLARE

template <Scalar T>
void to_c(T d, T& c, Arena&) {
  c = d;
}
template <Scalar T>
void from_c(T c, T& d) {
  d = c;
}
inline void to_c(const std::string& d, char*& c, Arena&) { c = const_cast<char*>(d.c_str()); }
inline void from_c(const char* c, std::string& d) { d = c != nullptr ? c : ""; }
template <Enum D, Enum C>
void to_c(D d, C& c, Arena&) {
  detail::convert_enum(d, c);
}
template <Enum C, Enum D>
void from_c(C c, D& d) {
  detail::convert_enum(c, d);
}

// idlc sequences: {_maximum, _length, _buffer, _release}.
template <class Seq>
concept CSequence = requires(Seq s) {
  s._maximum;
  s._length;
  s._buffer;
  s._release;
};

template <class D, CSequence Seq>
void to_c(const std::vector<D>& d, Seq& c, Arena& arena) {
  using Elem = std::remove_pointer_t<decltype(c._buffer)>;
  c._maximum = c._length = static_cast<uint32_t>(d.size());
  c._release = false;
  if constexpr (Scalar<D> && std::is_same_v<D, Elem>) {
    c._buffer = const_cast<Elem*>(d.data());
  } else {
    c._buffer = arena.alloc<Elem>(d.size());
    for (std::size_t i = 0; i < d.size(); ++i) to_c(d[i], c._buffer[i], arena);
  }
}

template <CSequence Seq, class D>
void from_c(const Seq& c, std::vector<D>& d) {
  using Elem = std::remove_pointer_t<decltype(c._buffer)>;
  if constexpr (Scalar<D> && std::is_same_v<D, Elem>) {
    d.assign(c._buffer, c._buffer + c._length);
  } else {
    d.resize(c._length);
    for (std::size_t i = 0; i < c._length; ++i) from_c(c._buffer[i], d[i]);
  }
}

}  // namespace binpick::bus::cyc
