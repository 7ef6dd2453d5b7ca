find_package(fastcdr REQUIRED)
find_package(fastrtps REQUIRED)
find_program(FASTDDSGEN fastddsgen REQUIRED)

# Types from the IDL at build time. -replace: stale files must not survive; no
# -typeobject: its TYPE_INFORMATION makes Cyclone drop the endpoints (DESIGN §5).
set(gen ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(gen_files)
foreach(idl binpick sim)
  list(APPEND gen_files ${gen}/${idl}.cxx ${gen}/${idl}.h ${gen}/${idl}PubSubTypes.cxx
    ${gen}/${idl}PubSubTypes.h)
endforeach()
add_custom_command(
  OUTPUT ${gen_files}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${gen}
  COMMAND ${FASTDDSGEN} -replace -cs -I ${BINPICK_IDL_DIR} -d ${gen}
          ${BINPICK_IDL_DIR}/binpick.idl ${BINPICK_IDL_DIR}/sim.idl
  DEPENDS ${BINPICK_IDL_DIR}/binpick.idl ${BINPICK_IDL_DIR}/sim.idl
  COMMENT "fastddsgen idl/binpick.idl idl/sim.idl"
  VERBATIM)
add_library(binpick_idl_fastdds STATIC ${gen_files})
target_include_directories(binpick_idl_fastdds SYSTEM PUBLIC ${gen})
target_link_libraries(binpick_idl_fastdds PUBLIC fastrtps fastcdr)

add_library(binpick_bus_fastdds STATIC backend.cpp convert.cpp)
target_include_directories(binpick_bus_fastdds PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../src)
target_link_libraries(binpick_bus_fastdds PUBLIC binpick_bus_core PRIVATE binpick_idl_fastdds)
binpick_warnings(binpick_bus_fastdds)
