#include "convert.hpp"

namespace binpick::bus::fast {

#define BINPICK_FAST_TO(f) to_fast(d.f, g.f());
#define BINPICK_FAST_FROM(f) from_fast(g.f(), d.f);
#define BINPICK_FAST_DEFINE_IN(DomainNs, IdlNs, Name)                                              \
  void to_fast(const DomainNs::Name& d, IdlNs::Name& g) { BINPICK_FIELDS_##Name(BINPICK_FAST_TO) } \
  void from_fast(IdlNs::Name& g, DomainNs::Name& d) { BINPICK_FIELDS_##Name(BINPICK_FAST_FROM) }
#define BINPICK_FAST_DEFINE(Name) BINPICK_FAST_DEFINE_IN(msg, ::binpick, Name)

BINPICK_NESTED_STRUCTS(BINPICK_FAST_DEFINE)
BINPICK_TOPIC_TYPES(BINPICK_FAST_DEFINE)
BINPICK_FAST_DEFINE_IN(msg::sim, ::binpick::sim, PartPose)
BINPICK_FAST_DEFINE_IN(msg::sim, ::binpick::sim, World)

}  // namespace binpick::bus::fast
