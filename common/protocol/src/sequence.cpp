#include "binpick/protocol/codec.hpp"

namespace binpick::protocol {

std::optional<DecodeError> SequenceChecker::check(const Frame& frame) {
  if (frame.seq >= kSeqModulus) {
    return DecodeError{Code::bad_sequence,
                       "sequence number " + std::to_string(frame.seq) + " is out of range"};
  }
  if (!last_ || std::holds_alternative<Hello>(frame.message)) {
    last_ = frame.seq;
    return std::nullopt;
  }
  // Serial-number arithmetic (RFC 1982): half the number space ahead counts as newer.
  const std::uint32_t ahead = (frame.seq + kSeqModulus - *last_) % kSeqModulus;
  if (ahead == 0) {
    return DecodeError{Code::bad_sequence,
                       "duplicate sequence number " + std::to_string(frame.seq)};
  }
  if (ahead >= kSeqModulus / 2) {
    return DecodeError{Code::bad_sequence, "sequence number " + std::to_string(frame.seq) +
                                               " is older than " + std::to_string(*last_)};
  }
  lost_ += ahead - 1;
  last_ = frame.seq;
  return std::nullopt;
}

void SequenceChecker::reset() {
  last_.reset();
  lost_ = 0;
}

}  // namespace binpick::protocol
