find_package(CycloneDDS REQUIRED)

# Types from the IDL at build time, in this folder's own binary dir (both generators
# write binpick.h). Every type final: Cyclone then speaks XCDR1 like Fast DDS.
idlc_generate(TARGET binpick_idl_cyclonedds_gen
  FILES ${BINPICK_IDL_DIR}/binpick.idl ${BINPICK_IDL_DIR}/sim.idl
  INCLUDES ${BINPICK_IDL_DIR}
  DEFAULT_EXTENSIBILITY final)
add_library(binpick_idl_cyclonedds STATIC)
target_link_libraries(binpick_idl_cyclonedds PUBLIC binpick_idl_cyclonedds_gen CycloneDDS::ddsc)
# Generated code is not ours to warn about.
target_include_directories(binpick_idl_cyclonedds SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})

add_library(binpick_bus_cyclonedds STATIC backend.cpp convert.cpp)
target_include_directories(binpick_bus_cyclonedds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../src)
target_link_libraries(binpick_bus_cyclonedds PUBLIC binpick_bus_core PRIVATE binpick_idl_cyclonedds)
binpick_warnings(binpick_bus_cyclonedds)
