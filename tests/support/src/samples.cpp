#include "binpick/testing/samples.hpp"

namespace binpick::testkit {

#define BINPICK_FILL_FIELD(f) fill(m.f, seed);
#define BINPICK_FILL_DEFINE_IN(Ns, Name) \
  void fill(Ns::Name& m, std::uint64_t& seed) { BINPICK_FIELDS_##Name(BINPICK_FILL_FIELD) }
#define BINPICK_FILL_DEFINE(Name) BINPICK_FILL_DEFINE_IN(msg, Name)
BINPICK_NESTED_STRUCTS(BINPICK_FILL_DEFINE)
BINPICK_TOPIC_TYPES(BINPICK_FILL_DEFINE)
BINPICK_FILL_DEFINE_IN(msg::sim, PartPose)
BINPICK_FILL_DEFINE_IN(msg::sim, World)

}  // namespace binpick::testkit
