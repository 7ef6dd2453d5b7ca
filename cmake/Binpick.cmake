# Helpers shared by every CMakeLists of the project.

foreach(vendor IN LISTS BINPICK_VENDORS)
  if(NOT vendor MATCHES "^(fastdds|cyclonedds)$")
    message(FATAL_ERROR "BINPICK_VENDORS: unknown vendor '${vendor}' (expected fastdds, cyclonedds)")
  endif()
  # `cmake --build --preset <vendor>` builds this.
  add_custom_target(${vendor}_all)
endforeach()

function(binpick_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
      # Designated initializers leave members at their defaults on purpose.
      -Wno-missing-field-initializers>)
  if(BINPICK_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# binpick_add_library(name SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
# A vendor-neutral static library with include/ as its public headers.
function(binpick_add_library name)
  cmake_parse_arguments(A "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(${name} STATIC ${A_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${A_PUBLIC_LIBS} PRIVATE ${A_PRIVATE_LIBS})
  binpick_warnings(${name})
endfunction()

# binpick_add_executable(name SOURCES ... [LIBS ...] [DIR bin|tests])
# Compiles SOURCES once and links build/<vendor>/<DIR>/<name> for every vendor.
function(binpick_add_executable name)
  cmake_parse_arguments(A "" "DIR" "SOURCES;LIBS" ${ARGN})
  if(NOT A_DIR)
    set(A_DIR bin)
  endif()
  add_library(${name}_objects OBJECT ${A_SOURCES})
  target_link_libraries(${name}_objects PUBLIC ${A_LIBS} binpick_bus_api)
  binpick_warnings(${name}_objects)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    add_executable(${name}.${vendor} $<TARGET_OBJECTS:${name}_objects>)
    target_link_libraries(${name}.${vendor} PRIVATE ${A_LIBS} binpick_bus_${vendor})
    set_target_properties(${name}.${vendor} PROPERTIES
      OUTPUT_NAME ${name}
      RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/${vendor}/${A_DIR})
    add_dependencies(${vendor}_all ${name}.${vendor})
  endforeach()
endfunction()

# DDS domain ids for tests, handed out here so that ctest can run tests in parallel. 0-9 are
# left for real cells. Tests stay within 10-101: from 102 up a domain's well-known RTPS ports
# (7400 + 250 d) lie in Linux's ephemeral port range (32768-60999), where any process's
# outgoing socket may take one and join two domains (seen on CI: a Cyclone test read the sim
# of a Fast DDS test on another domain). Once 101 is reached, ids are handed out again from
# 10, and each test locks the ids it holds so that ctest never runs two tests on one id.
set(BINPICK_FIRST_TEST_DOMAIN 10)
set(BINPICK_LAST_TEST_DOMAIN 101)
set_property(GLOBAL PROPERTY BINPICK_NEXT_DOMAIN ${BINPICK_FIRST_TEST_DOMAIN})

# binpick_take_domains(test count): `count` consecutive domain ids for `test`, locked for it;
# sets `domain_base` in the caller.
function(binpick_take_domains test count)
  get_property(base GLOBAL PROPERTY BINPICK_NEXT_DOMAIN)
  math(EXPR last "${base} + ${count} - 1")
  if(last GREATER BINPICK_LAST_TEST_DOMAIN)
    set(base ${BINPICK_FIRST_TEST_DOMAIN})
    math(EXPR last "${base} + ${count} - 1")
  endif()
  math(EXPR next "${last} + 1")
  set_property(GLOBAL PROPERTY BINPICK_NEXT_DOMAIN ${next})
  foreach(id RANGE ${base} ${last})
    set_property(TEST ${test} APPEND PROPERTY RESOURCE_LOCK dds_domain_${id})
  endforeach()
  set(domain_base ${base} PARENT_SCOPE)
endfunction()

# binpick_add_test(name SOURCES ... [LIBS ...] LABELS unit|integration|fault
#                  [NEUTRAL] [CROSS] [DOMAINS n] [TIMEOUT s])
#   NEUTRAL: no DDS; one test (label `neutral`).
#   else:    one test per vendor (label = the vendor); with CROSS also one per vendor
#            whose peer processes are of the other vendor (label `cross`,
#            BINPICK_PEER_VENDOR set).
# Each DDS test gets DOMAINS consecutive domain ids: BINPICK_TEST_DOMAIN_BASE/COUNT.
function(binpick_add_test name)
  cmake_parse_arguments(A "NEUTRAL;CROSS" "DOMAINS;TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT A_DOMAINS)
    set(A_DOMAINS 1)
  endif()
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 300)
  endif()
  set(env
    BINPICK_SOURCE_DIR=${CMAKE_SOURCE_DIR}
    BINPICK_BUILD_DIR=${CMAKE_BINARY_DIR}
    BINPICK_QOS_FILE=${CMAKE_SOURCE_DIR}/config/qos.yaml
    BINPICK_INTERFACES=127.0.0.1
    BINPICK_PEERS=127.0.0.1)
  if(A_NEUTRAL)
    add_executable(${name} ${A_SOURCES})
    target_link_libraries(${name} PRIVATE ${A_LIBS} GTest::gtest_main)
    binpick_warnings(${name})
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES LABELS "neutral;${A_LABELS}" TIMEOUT ${A_TIMEOUT}
      ENVIRONMENT "${env}")
    return()
  endif()
  binpick_add_executable(${name} SOURCES ${A_SOURCES} LIBS ${A_LIBS} GTest::gtest_main DIR tests)
  foreach(vendor IN LISTS BINPICK_VENDORS)
    set(variants "${vendor}:${vendor}")
    if(A_CROSS)
      foreach(peer IN LISTS BINPICK_VENDORS)
        if(NOT peer STREQUAL vendor)
          list(APPEND variants "${vendor}:${peer}")
        endif()
      endforeach()
    endif()
    foreach(variant IN LISTS variants)
      string(REPLACE ":" ";" pair ${variant})
      list(GET pair 1 peer)
      if(peer STREQUAL vendor)
        set(test_name ${name}.${vendor})
        set(group ${vendor})
      else()
        set(test_name ${name}.${vendor}-to-${peer})
        set(group cross)
      endif()
      add_test(NAME ${test_name} COMMAND ${name}.${vendor})
      binpick_take_domains(${test_name} ${A_DOMAINS})
      set_tests_properties(${test_name} PROPERTIES
        LABELS "${group};${A_LABELS}" TIMEOUT ${A_TIMEOUT}
        ENVIRONMENT "${env};BINPICK_PEER_VENDOR=${peer};BINPICK_TEST_DOMAIN_BASE=${domain_base};BINPICK_TEST_DOMAIN_COUNT=${A_DOMAINS}")
    endforeach()
  endforeach()
endfunction()

# OpenCV by component. Debian's component packages (libopencv-core-dev, ...) ship headers
# and libraries but no CMake config: that comes only with the libopencv-dev meta-package,
# which drags in VTK, Qt and more. binpick_find_opencv(core imgproc ...) makes imported
# targets opencv::<component>.
function(binpick_find_opencv)
  find_path(BINPICK_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(component IN LISTS ARGN)
    if(TARGET opencv::${component})
      continue()
    endif()
    find_library(BINPICK_OPENCV_${component} opencv_${component} REQUIRED)
    add_library(opencv::${component} SHARED IMPORTED GLOBAL)
    set_target_properties(opencv::${component} PROPERTIES
      IMPORTED_LOCATION ${BINPICK_OPENCV_${component}}
      INTERFACE_INCLUDE_DIRECTORIES ${BINPICK_OPENCV_INCLUDE})
  endforeach()
endfunction()
