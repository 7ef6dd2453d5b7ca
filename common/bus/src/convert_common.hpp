// Shared by both backends: the generic parts of converting domain structs to and from
// generated types. Each backend supplies the struct-level overloads from msg/fields.hpp.
#pragma once

#include <type_traits>

namespace binpick::bus::detail {

template <class T>
concept Scalar = std::is_arithmetic_v<T>;

template <class T>
concept Enum = std::is_enum_v<T>;

template <Enum D, Enum G>
void convert_enum(D d, G& g) {
  g = static_cast<G>(static_cast<std::underlying_type_t<D>>(d));
}

}  // namespace binpick::bus::detail
