// libFuzzer harness of the robot controller protocol's receive path (common/protocol): any
// byte stream through FrameDecoder, decode and SequenceChecker, checking what PROTOCOL.md
// promises ("Codec"): any chunking gives the same results, the decoder never holds more than
// kMaxFrameBytes, an accepted frame passes validate() and re-encodes to a frame that decodes
// to itself. A broken promise aborts, which libFuzzer reports as a crash.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "binpick/protocol/codec.hpp"
#include "promise.hpp"

namespace {

using binpick::fuzz::require;
using binpick::protocol::DecodeResult;
using binpick::protocol::Frame;

std::vector<DecodeResult> feed_bytewise(std::string_view stream) {
  binpick::protocol::FrameDecoder decoder;
  std::vector<DecodeResult> out;
  for (const char byte : stream) {
    for (auto& result : decoder.feed(std::string_view(&byte, 1))) out.push_back(std::move(result));
    require(decoder.buffered() <= binpick::protocol::kMaxFrameBytes, "bounded buffer");
  }
  return out;
}

void check_stream(std::string_view stream) {
  binpick::protocol::FrameDecoder decoder;
  const auto results = decoder.feed(stream);
  require(results == feed_bytewise(stream), "any chunking gives the same results");

  binpick::protocol::SequenceChecker sequence;
  for (const auto& result : results) {
    const auto* frame = std::get_if<Frame>(&result);
    if (!frame) continue;
    require(!binpick::protocol::validate(frame->message), "an accepted frame passes validate()");
    const std::string again = binpick::protocol::encode(*frame);
    require(again.size() <= binpick::protocol::kMaxFrameBytes, "a re-encoded frame fits");
    const auto decoded = binpick::protocol::decode(again);
    const auto* same = std::get_if<Frame>(&decoded);
    require(same && *same == *frame, "an accepted frame re-encodes to itself");
    (void)sequence.check(*frame);
  }
}

// The input with each line's checksum made right: "$", the line without a leading '$' and
// without its last '*' and what follows, "*", its CRC, "\n". Mutated bodies then reach the
// field parsers instead of stopping at the checksum.
std::string with_valid_checksums(std::string_view input) {
  std::string out;
  while (!input.empty()) {
    const auto end = input.find('\n');
    std::string_view body = input.substr(0, end);
    input = end == std::string_view::npos ? std::string_view() : input.substr(end + 1);
    if (!body.empty() && body.front() == '$') body.remove_prefix(1);
    if (const auto star = body.rfind('*'); star != std::string_view::npos) {
      body = body.substr(0, star);
    }
    char crc[5];
    std::snprintf(crc, sizeof crc, "%04X", binpick::protocol::crc16(body));
    out += '$';
    out += body;
    out += '*';
    out += crc;
    out += '\n';
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  (void)binpick::protocol::decode(input);
  check_stream(input);
  check_stream(with_valid_checksums(input));
  return 0;
}
