// Encoding and decoding of protocol frames: `$<body>*<CRC-16 hex>\n` (PROTOCOL.md, "Framing").
// Nothing here throws for bad input: every problem is a DecodeError value.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "binpick/protocol/messages.hpp"

namespace binpick::protocol {

struct DecodeError {
  Code code = Code::bad_frame;
  std::string text;
  bool operator==(const DecodeError&) const = default;
};

using DecodeResult = std::variant<Frame, DecodeError>;

// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor).
std::uint16_t crc16(std::string_view bytes);

// The rules a decoded message must meet beyond syntax: finite numbers, unit quaternions, ids in
// range, text within its character set and length.
std::optional<DecodeError> validate(const Message& message);

// One whole frame. Numbers are written with the shortest digits that read back to the same
// double, so values round-trip exactly. Text is made legal (forbidden bytes become '_', cut to
// kMaxTextBytes); other fields are written as given, so a message that fails validate() gives a
// frame the peer rejects.
std::string encode(const Frame& frame);

// One whole frame from '$' to '\n' (a '\r' before the '\n' is allowed).
DecodeResult decode(std::string_view frame);

// The sequence number after `seq`, wrapping at kSeqModulus.
std::uint32_t next_seq(std::uint32_t seq);

// Cuts a byte stream of any chunking into frames. Bytes outside frames and frames cut short by a
// new '$' are reported and dropped; a frame longer than kMaxFrameBytes is reported and dropped
// up to the next '$' or newline, so the decoder never holds more than kMaxFrameBytes.
class FrameDecoder {
 public:
  FrameDecoder();
  std::vector<DecodeResult> feed(std::string_view bytes);
  // Bytes held of a frame not yet complete (bounded by kMaxFrameBytes).
  std::size_t buffered() const { return frame_.size(); }

 private:
  enum class Mode { hunting, in_frame, discarding };
  void on_byte(char byte, std::vector<DecodeResult>& out);
  void report_garbage(std::vector<DecodeResult>& out);

  Mode mode_ = Mode::hunting;
  std::string frame_;
  std::size_t garbage_ = 0;  // bytes seen outside a frame since the last report
};

// Checks one direction's sequence numbers: each frame must be the previous one's next_seq().
// A gap (frames lost to checksum errors on a serial line) is accepted and counted; a repeated or
// older number is rejected. The first frame, and every HELLO, sets the count afresh.
class SequenceChecker {
 public:
  std::optional<DecodeError> check(const Frame& frame);
  // Call when the link is (re)established.
  void reset();
  std::uint64_t lost_frames() const { return lost_; }

 private:
  std::optional<std::uint32_t> last_;
  std::uint64_t lost_ = 0;
};

}  // namespace binpick::protocol
