#include "convert.hpp"

namespace binpick::bus::cyc {

#define BINPICK_CYC_TO(f) to_c(d.f, c.f, arena);
#define BINPICK_CYC_FROM(f) from_c(c.f, d.f);
#define BINPICK_CYC_DEFINE_IN(DomainNs, CName, Name)           \
  void to_c(const DomainNs::Name& d, CName& c, Arena& arena) { \
    BINPICK_FIELDS_##Name(BINPICK_CYC_TO)                      \
  }                                                            \
  void from_c(const CName& c, DomainNs::Name& d) { BINPICK_FIELDS_##Name(BINPICK_CYC_FROM) }
#define BINPICK_CYC_DEFINE(Name) BINPICK_CYC_DEFINE_IN(msg, binpick_##Name, Name)

BINPICK_NESTED_STRUCTS(BINPICK_CYC_DEFINE)
BINPICK_TOPIC_TYPES(BINPICK_CYC_DEFINE)
BINPICK_CYC_DEFINE_IN(msg::sim, binpick_sim_PartPose, PartPose)
BINPICK_CYC_DEFINE_IN(msg::sim, binpick_sim_World, World)

}  // namespace binpick::bus::cyc
