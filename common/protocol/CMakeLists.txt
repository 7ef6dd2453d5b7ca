binpick_add_library(binpick_protocol
  SOURCES src/messages.cpp src/codec.cpp src/frame_decoder.cpp src/sequence.cpp)
if(BINPICK_TESTS)
  binpick_add_test(protocol_test SOURCES tests/protocol_test.cpp LIBS binpick_protocol
    LABELS unit NEUTRAL)
endif()
