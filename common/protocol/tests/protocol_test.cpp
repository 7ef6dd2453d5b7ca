#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "binpick/protocol/codec.hpp"
#include "binpick/protocol/messages.hpp"

namespace binpick::protocol {
namespace {

// A pose with digits that a short printout would lose.
Pose awkward_pose() {
  Pose p{0.1, -0.2 / 3.0, 1.0 / 7.0, 0.1, 0.2, 0.3, 0.0};
  p.qw = std::sqrt(1.0 - p.qx * p.qx - p.qy * p.qy - p.qz * p.qz);
  return p;
}

std::vector<Message> one_of_each() {
  return {
      Hello{kVersion, 123456789},
      MoveLinear{7, awkward_pose(), 0.25, 1.5},
      MoveJoint{kMaxId, Pose{-1e-300, 2.5e10, 0, 0, 0, 0, 1}, 1.0 / 3.0, 2.0},
      GripperOpen{8, 0.085},
      GripperClose{9},
      GetState{},
      Stop{},
      Reset{},
      Heartbeat{},
      Ack{7},
      Done{7},
      Error{0, Code::bad_checksum, "checksum mismatch"},
      Error{42, Code::workspace, ""},
      State{awkward_pose(), true, GripperState::moving, 0.0123456789012345, true, Code::collision,
            41, "gripper hit bin wall +x"},
      Fault{Code::heartbeat_lost, "no frame from the gateway for 1.0 s"},
  };
}

std::string frame_of(const Message& m, std::uint32_t seq = 1) { return encode(Frame{seq, m}); }

// A frame with a correct checksum around any body, to reach the checks past the checksum.
std::string with_crc(std::string_view body) {
  char hex[5];
  std::snprintf(hex, sizeof hex, "%04X", crc16(body));
  return "$" + std::string(body) + "*" + hex + "\n";
}

const Frame* as_frame(const DecodeResult& r) { return std::get_if<Frame>(&r); }

Code error_code(const DecodeResult& r) {
  const auto* e = std::get_if<DecodeError>(&r);
  return e ? e->code : Code::none;
}

std::uint64_t bits(double v) {
  std::uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

TEST(Crc16, MatchesTheCcittFalseCheckValue) { EXPECT_EQ(crc16("123456789"), 0x29B1); }

TEST(Encode, WritesTheDocumentedFrame) {
  EXPECT_EQ(frame_of(Heartbeat{}, 3), with_crc("3,HEARTBEAT"));
  EXPECT_EQ(frame_of(GripperOpen{12, 0.08}, 5), with_crc("5,GRIPPER_OPEN,12,0.08"));
  EXPECT_EQ(frame_of(Ack{12}, 0), with_crc("0,ACK,12"));
}

TEST(Encode, MakesTextLegal) {
  const auto frame = frame_of(Fault{Code::collision, "a,b*c$d\n" + std::string(300, 'x')});
  const auto result = decode(frame);
  ASSERT_NE(as_frame(result), nullptr) << std::get<DecodeError>(result).text;
  const auto& text = std::get<Fault>(as_frame(result)->message).text;
  EXPECT_EQ(text.size(), kMaxTextBytes);
  EXPECT_EQ(text.substr(0, 9), "a_b_c_d_x");
}

TEST(RoundTrip, EveryMessageFieldForField) {
  std::uint32_t seq = kSeqModulus - 3;  // also crosses the wrap
  for (const auto& message : one_of_each()) {
    const auto text = frame_of(message, seq);
    EXPECT_LE(text.size(), kMaxFrameBytes);
    const auto result = decode(text);
    const auto* frame = as_frame(result);
    ASSERT_NE(frame, nullptr) << text << std::get<DecodeError>(result).text;
    EXPECT_EQ(frame->seq, seq);
    EXPECT_EQ(frame->message, message) << text;
    seq = next_seq(seq);
  }
}

TEST(RoundTrip, NumbersAreBitExact) {
  const double values[] = {0.1,
                           1.0 / 3.0,
                           -0.0,
                           std::numeric_limits<double>::max(),
                           std::numeric_limits<double>::min(),
                           -std::numeric_limits<double>::epsilon(),
                           123456789.123456789,
                           6.02214076e23};
  for (double v : values) {
    const auto result = decode(frame_of(GripperOpen{1, v}));
    ASSERT_NE(as_frame(result), nullptr) << v;
    EXPECT_EQ(bits(std::get<GripperOpen>(as_frame(result)->message).opening), bits(v)) << v;
  }
}

TEST(RoundTrip, LongestStateFitsAFrame) {
  const double longest = -2.2250738585072014e-308;
  const Pose p{longest, longest, longest, -0.70710678118654757, 0, 0, -0.70710678118654757};
  const State s{p,
                true,
                GripperState::closed,
                longest,
                true,
                Code::workspace_violation,
                kMaxId,
                std::string(kMaxTextBytes, 'w')};
  const auto text = frame_of(s, kMaxId);
  EXPECT_LE(text.size(), kMaxFrameBytes);
  const auto result = decode(text);
  ASSERT_NE(as_frame(result), nullptr) << std::get<DecodeError>(result).text;
  EXPECT_EQ(std::get<State>(as_frame(result)->message), s);
}

TEST(Decode, AcceptsCarriageReturnBeforeNewline) {
  auto text = frame_of(Ack{3});
  text.insert(text.size() - 1, "\r");
  EXPECT_NE(as_frame(decode(text)), nullptr) << text;
}

struct BadFrame {
  const char* what;
  std::string frame;
  Code code;
};

std::vector<BadFrame> bad_frames() {
  auto flipped = frame_of(GripperOpen{4, 0.05});
  flipped[flipped.find("0.05") + 3] = '6';  // body changed, checksum kept
  return {
      {"no '$'", "1,HEARTBEAT*0000\n", Code::bad_frame},
      {"no checksum", "$1,HEARTBEAT\n", Code::bad_frame},
      {"short checksum", "$1,HEARTBEAT*12\n", Code::bad_frame},
      {"non-hex checksum", "$1,HEARTBEAT*12G4\n", Code::bad_frame},
      {"lower-case checksum", "$1,HEARTBEAT*abcd\n", Code::bad_frame},
      {"control byte", with_crc("1,HEART\tBEAT"), Code::bad_frame},
      {"bad checksum", flipped, Code::bad_checksum},
      {"empty body", with_crc(""), Code::bad_fields},
      {"no type", with_crc("1"), Code::bad_fields},
      {"unknown type", with_crc("1,JUMP,3"), Code::unknown_type},
      {"lower-case type", with_crc("1,heartbeat"), Code::unknown_type},
      {"non-numeric seq", with_crc("x,HEARTBEAT"), Code::bad_number},
      {"seq too large", with_crc("2147483648,HEARTBEAT"), Code::bad_number},
      {"negative seq", with_crc("-1,HEARTBEAT"), Code::bad_number},
      {"missing field", with_crc("1,MOVE_LINEAR,5,0,0,0,0,0,0,1,0.1"), Code::bad_fields},
      {"extra field", with_crc("1,ACK,5,6"), Code::bad_fields},
      {"extra empty field", with_crc("1,HEARTBEAT,"), Code::bad_fields},
      {"empty number", with_crc("1,GRIPPER_OPEN,5,"), Code::bad_number},
      {"non-numeric", with_crc("1,GRIPPER_OPEN,5,wide"), Code::bad_number},
      {"trailing junk", with_crc("1,GRIPPER_OPEN,5,0.05m"), Code::bad_number},
      {"leading plus", with_crc("1,GRIPPER_OPEN,5,+0.05"), Code::bad_number},
      {"space", with_crc("1,GRIPPER_OPEN,5, 0.05"), Code::bad_number},
      {"nan", with_crc("1,GRIPPER_OPEN,5,nan"), Code::bad_number},
      {"inf", with_crc("1,GRIPPER_OPEN,5,-inf"), Code::bad_number},
      {"overflow", with_crc("1,GRIPPER_OPEN,5,1e999"), Code::bad_number},
      {"hex number", with_crc("1,GRIPPER_OPEN,5,0x10"), Code::bad_number},
      {"no leading digit", with_crc("1,GRIPPER_OPEN,5,.05"), Code::bad_number},
      {"no fraction digit", with_crc("1,GRIPPER_OPEN,5,5."), Code::bad_number},
      {"no exponent digit", with_crc("1,GRIPPER_OPEN,5,5e"), Code::bad_number},
      {"two signs", with_crc("1,GRIPPER_OPEN,5,--5"), Code::bad_number},
      {"id zero", with_crc("1,GRIPPER_CLOSE,0"), Code::bad_fields},
      {"id too large", with_crc("1,GRIPPER_CLOSE,2147483648"), Code::bad_number},
      {"fractional id", with_crc("1,GRIPPER_CLOSE,5.0"), Code::bad_number},
      {"non-unit quaternion", with_crc("1,MOVE_JOINT,5,0,0,0,0,0,0,1.001,0.1,1"),
       Code::bad_quaternion},
      {"zero quaternion", with_crc("1,MOVE_LINEAR,5,0,0,0,0,0,0,0,0.1,1"), Code::bad_quaternion},
      {"bad flag", with_crc("1,STATE,0,0,0,0,0,0,1,yes,OPEN,0.1,0,0,0,"), Code::bad_fields},
      {"bad gripper", with_crc("1,STATE,0,0,0,0,0,0,1,0,AJAR,0.1,0,0,0,"), Code::bad_fields},
      {"unknown code", with_crc("1,FAULT,123,what"), Code::bad_fields},
      {"oversized", "$1,HEARTBEAT," + std::string(kMaxFrameBytes, '0') + "*0000\n",
       Code::frame_too_long},
  };
}

TEST(Decode, RejectsEachKindOfBadFrameWithItsCode) {
  for (const auto& bad : bad_frames()) {
    const auto result = decode(bad.frame);
    ASSERT_EQ(as_frame(result), nullptr) << bad.what;
    const auto& error = std::get<DecodeError>(result);
    EXPECT_EQ(error.code, bad.code) << bad.what << ": " << error.text;
    EXPECT_FALSE(error.text.empty()) << bad.what;
  }
}

TEST(Decode, AcceptsEveryNumberForm) {
  for (const char* number : {"5", "-5", "0.05", "-0.05", "5e-2", "5E-2", "5e+2", "5.0e2", "007"}) {
    const auto result = decode(with_crc(std::string("1,GRIPPER_OPEN,5,") + number));
    ASSERT_NE(as_frame(result), nullptr) << number << ": " << std::get<DecodeError>(result).text;
    EXPECT_EQ(std::get<GripperOpen>(as_frame(result)->message).opening, std::stod(number));
  }
}

TEST(Decode, ErrorTextsSayWhatIsWrong) {
  const auto text = [](const std::string& f) { return std::get<DecodeError>(decode(f)).text; };
  EXPECT_NE(text(with_crc("1,GRIPPER_OPEN,5,nan")).find("opening"), std::string::npos);
  EXPECT_NE(text(with_crc("1,MOVE_LINEAR,5,0,0,0,0,0,0,1,0.1")).find("accel"), std::string::npos);
  EXPECT_NE(text(with_crc("1,JUMP")).find("JUMP"), std::string::npos);
}

TEST(Validate, CatchesWhatTheEncoderWouldWriteButThePeerRejects) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(validate(GripperOpen{1, nan})->code, Code::bad_number);
  EXPECT_EQ(validate(MoveLinear{1, Pose{0, 0, 0, 0, 0, 0, 2}, 0.1, 1})->code, Code::bad_quaternion);
  EXPECT_EQ(validate(Ack{0})->code, Code::bad_fields);
  EXPECT_EQ(validate(Fault{static_cast<Code>(7), "x"})->code, Code::bad_fields);
  EXPECT_EQ(validate(Error{1, Code::busy, "a,b"})->code, Code::bad_fields);
  for (const auto& m : one_of_each()) EXPECT_FALSE(validate(m)) << type_name(m);
  // What validate() rejects, decode() rejects too.
  EXPECT_EQ(error_code(decode(frame_of(GripperOpen{1, nan}))), Code::bad_number);
}

std::string all_frames() {
  std::string stream;
  std::uint32_t seq = 0;
  for (const auto& m : one_of_each()) {
    stream += frame_of(m, seq);
    seq = next_seq(seq);
  }
  return stream;
}

void expect_all_messages(const std::vector<DecodeResult>& results) {
  const auto messages = one_of_each();
  ASSERT_EQ(results.size(), messages.size());
  for (std::size_t i = 0; i < results.size(); ++i) {
    const auto* frame = as_frame(results[i]);
    ASSERT_NE(frame, nullptr) << std::get<DecodeError>(results[i]).text;
    EXPECT_EQ(frame->seq, i);
    EXPECT_EQ(frame->message, messages[i]);
  }
}

TEST(FrameDecoder, ByteAtATime) {
  FrameDecoder decoder;
  std::vector<DecodeResult> results;
  for (char c : all_frames()) {
    for (auto& r : decoder.feed(std::string_view(&c, 1))) results.push_back(std::move(r));
  }
  expect_all_messages(results);
  EXPECT_EQ(decoder.buffered(), 0u);
}

TEST(FrameDecoder, ManyFramesInOneChunk) {
  FrameDecoder decoder;
  expect_all_messages(decoder.feed(all_frames()));
}

TEST(FrameDecoder, AnyChunking) {
  const auto stream = all_frames();
  std::mt19937 rng(7);
  for (int run = 0; run < 50; ++run) {
    FrameDecoder decoder;
    std::vector<DecodeResult> results;
    for (std::size_t at = 0; at < stream.size();) {
      const std::size_t n = std::min<std::size_t>(rng() % 40, stream.size() - at);
      for (auto& r : decoder.feed(std::string_view(stream).substr(at, n))) {
        results.push_back(std::move(r));
      }
      at += n;
    }
    expect_all_messages(results);
  }
}

TEST(FrameDecoder, BlankLinesBetweenFramesAreIgnored) {
  FrameDecoder decoder;
  const auto results = decoder.feed("\r\n\n" + frame_of(Ack{1}) + "\n\r\n" + frame_of(Done{1}));
  ASSERT_EQ(results.size(), 2u);
  EXPECT_NE(as_frame(results[0]), nullptr);
  EXPECT_NE(as_frame(results[1]), nullptr);
}

TEST(FrameDecoder, RecoversAfterEachKindOfBadFrame) {
  const auto good = frame_of(Done{77});
  for (const auto& bad : bad_frames()) {
    if (bad.frame.front() != '$') continue;  // garbage without a frame start: next test
    FrameDecoder decoder;
    const auto results = decoder.feed(bad.frame + good);
    ASSERT_EQ(results.size(), 2u) << bad.what;
    EXPECT_EQ(error_code(results[0]), bad.code) << bad.what;
    ASSERT_NE(as_frame(results[1]), nullptr) << bad.what;
    EXPECT_EQ(std::get<Done>(as_frame(results[1])->message).id, 77u);
  }
}

TEST(FrameDecoder, ReportsGarbageOutsideFrames) {
  FrameDecoder decoder;
  const auto results = decoder.feed("noise" + frame_of(Ack{1}) + "more noise\n" + frame_of(Ack{2}));
  ASSERT_EQ(results.size(), 4u);
  EXPECT_EQ(error_code(results[0]), Code::bad_frame);
  EXPECT_NE(std::get<DecodeError>(results[0]).text.find("5 byte"), std::string::npos);
  EXPECT_NE(as_frame(results[1]), nullptr);
  EXPECT_EQ(error_code(results[2]), Code::bad_frame);
  EXPECT_NE(as_frame(results[3]), nullptr);
}

TEST(FrameDecoder, FrameCutShortByANewStartIsReportedAndTheNextKept) {
  FrameDecoder decoder;
  auto good = frame_of(Ack{5});
  const auto results = decoder.feed(good.substr(0, 6) + good);  // a serial line lost bytes
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(error_code(results[0]), Code::bad_frame);
  EXPECT_NE(as_frame(results[1]), nullptr);
}

TEST(FrameDecoder, LongestLegalFrameIsAccepted) {
  // Pad a number with leading zeros to hit the limit exactly.
  std::string body = "1,GRIPPER_OPEN,5,";
  const std::size_t overhead = body.size() + 8;  // '$', "*XXXX", "\n", and the digit "5"
  body += std::string(kMaxFrameBytes - overhead, '0') + "5";
  const auto frame = with_crc(body);
  ASSERT_EQ(frame.size(), kMaxFrameBytes);
  FrameDecoder decoder;
  const auto results = decoder.feed(frame);
  ASSERT_EQ(results.size(), 1u);
  ASSERT_NE(as_frame(results[0]), nullptr) << std::get<DecodeError>(results[0]).text;
  EXPECT_EQ(std::get<GripperOpen>(as_frame(results[0])->message).opening, 5.0);
  // One byte more is too long.
  body.insert(body.size() - 1, "0");
  const auto too_long = decoder.feed(with_crc(body));
  ASSERT_EQ(too_long.size(), 1u);
  EXPECT_EQ(error_code(too_long[0]), Code::frame_too_long);
}

TEST(FrameDecoder, OversizedGarbageKeepsMemoryBounded) {
  FrameDecoder decoder;
  std::size_t errors = 0;
  const std::string chunk(4096, 'A');
  // A frame start followed by 4 MB without a newline, then plain garbage, then a good frame.
  errors += decoder.feed("$").size();
  for (int i = 0; i < 1024; ++i) {
    errors += decoder.feed(chunk).size();
    ASSERT_LT(decoder.buffered(), kMaxFrameBytes);
  }
  EXPECT_EQ(errors, 1u);  // one FRAME_TOO_LONG, not one per byte
  errors = 0;
  for (int i = 0; i < 1024; ++i) {
    errors += decoder.feed("\n" + chunk).size();
    ASSERT_LT(decoder.buffered(), kMaxFrameBytes);
  }
  EXPECT_LE(errors, 1024u * (chunk.size() / kMaxFrameBytes + 1));
  const auto results = decoder.feed(frame_of(Heartbeat{}));
  ASSERT_FALSE(results.empty());
  EXPECT_NE(as_frame(results.back()), nullptr);
}

// An independent, table-driven CRC-16/CCITT-FALSE, so the fuzz test does not trust crc16().
std::uint16_t reference_crc(std::string_view bytes) {
  static const auto table = [] {
    std::array<std::uint16_t, 256> t{};
    for (int i = 0; i < 256; ++i) {
      std::uint16_t c = static_cast<std::uint16_t>(i << 8);
      for (int b = 0; b < 8; ++b)
        c = static_cast<std::uint16_t>((c & 0x8000) ? (c << 1) ^ 0x1021 : c << 1);
      t[i] = c;
    }
    return t;
  }();
  std::uint16_t crc = 0xFFFF;
  for (unsigned char c : bytes)
    crc = static_cast<std::uint16_t>((crc << 8) ^ table[(crc >> 8) ^ c]);
  return crc;
}

// How many '$'...'\n' spans in `bytes` carry a correct checksum: the most frames a decoder may
// yield from them.
std::size_t frames_with_good_checksum(std::string_view bytes) {
  std::size_t count = 0;
  for (auto start = bytes.find('$'); start != std::string_view::npos;
       start = bytes.find('$', start + 1)) {
    const auto end = bytes.find_first_of("$\n", start + 1);
    if (end == std::string_view::npos || bytes[end] != '\n') continue;
    auto line = bytes.substr(start + 1, end - start - 1);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.size() < 5 || line[line.size() - 5] != '*') continue;
    char hex[5];
    std::snprintf(hex, sizeof hex, "%04X", reference_crc(line.substr(0, line.size() - 5)));
    if (line.substr(line.size() - 4) == hex) ++count;
  }
  return count;
}

TEST(FrameDecoder, RandomBytesNeverCrashAndNeverPassABadChecksum) {
  std::mt19937 rng(20261213);
  const auto good = all_frames();
  std::size_t decoded = 0;
  for (int run = 0; run < 2000; ++run) {
    // Random bytes biased towards the frame alphabet, with good frames spliced in and mutated.
    std::string bytes;
    const int n = static_cast<int>(rng() % 600);
    for (int i = 0; i < n; ++i) {
      switch (rng() % 8) {
        case 0:
          bytes += "$*,\n"[rng() % 4];
          break;
        case 1:
          bytes += good.substr(rng() % good.size(), rng() % 80);
          break;
        default:
          bytes += static_cast<char>(rng() % 256);
      }
    }
    FrameDecoder decoder;
    std::size_t decoded_here = 0;
    for (std::size_t at = 0; at < bytes.size();) {
      const std::size_t len = std::min<std::size_t>(1 + rng() % 64, bytes.size() - at);
      for (const auto& r : decoder.feed(std::string_view(bytes).substr(at, len))) {
        const auto* frame = as_frame(r);
        if (!frame) continue;
        ++decoded_here;
        // Whatever came through is valid and re-encodes to a frame that decodes the same.
        EXPECT_FALSE(validate(frame->message));
        const auto again = decode(encode(*frame));
        ASSERT_NE(as_frame(again), nullptr);
        EXPECT_EQ(*as_frame(again), *frame);
      }
      ASSERT_LT(decoder.buffered(), kMaxFrameBytes);
      at += len;
    }
    EXPECT_LE(decoded_here, frames_with_good_checksum(bytes)) << "run " << run;
    decoded += decoded_here;
  }
  // Splices of good frames must get through now and then, or the loop tests nothing.
  EXPECT_GT(decoded, 0u);
  RecordProperty("decoded", static_cast<int>(decoded));
}

TEST(FrameDecoder, FlippedBitsAreCaught) {
  // Every single-bit error in a frame must be rejected (a CRC-16 catches all of them).
  const auto good = frame_of(MoveLinear{11, awkward_pose(), 0.5, 2.0}, 99);
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (int bit = 0; bit < 8; ++bit) {
      auto bad = good;
      bad[i] = static_cast<char>(bad[i] ^ (1 << bit));
      FrameDecoder decoder;
      for (const auto& r : decoder.feed(bad + "\n")) {
        EXPECT_EQ(as_frame(r), nullptr) << "byte " << i << " bit " << bit;
      }
    }
  }
}

Frame seq_frame(std::uint32_t seq, Message m = Heartbeat{}) { return Frame{seq, std::move(m)}; }

TEST(SequenceChecker, AcceptsConsecutiveAndWraps) {
  SequenceChecker checker;
  for (std::uint32_t seq : {kSeqModulus - 2, kSeqModulus - 1, 0u, 1u, 2u}) {
    EXPECT_FALSE(checker.check(seq_frame(seq))) << seq;
  }
  EXPECT_EQ(checker.lost_frames(), 0u);
}

TEST(SequenceChecker, RejectsDuplicateAndOlder) {
  SequenceChecker checker;
  EXPECT_FALSE(checker.check(seq_frame(10)));
  const auto duplicate = checker.check(seq_frame(10));
  ASSERT_TRUE(duplicate);
  EXPECT_EQ(duplicate->code, Code::bad_sequence);
  EXPECT_NE(duplicate->text.find("duplicate"), std::string::npos);
  const auto older = checker.check(seq_frame(9));
  ASSERT_TRUE(older);
  EXPECT_NE(older->text.find("older"), std::string::npos);
  // A rejected frame does not move the count: 11 is still next.
  EXPECT_FALSE(checker.check(seq_frame(11)));
  EXPECT_EQ(checker.lost_frames(), 0u);
}

TEST(SequenceChecker, CountsGapsAsLostFrames) {
  SequenceChecker checker;
  EXPECT_FALSE(checker.check(seq_frame(1)));
  EXPECT_FALSE(checker.check(seq_frame(5)));
  EXPECT_EQ(checker.lost_frames(), 3u);
  EXPECT_TRUE(checker.check(seq_frame(4)));
}

TEST(SequenceChecker, HelloAndResetStartAfresh) {
  SequenceChecker checker;
  EXPECT_FALSE(checker.check(seq_frame(500)));
  EXPECT_FALSE(checker.check(seq_frame(0, Hello{kVersion, 2})));  // peer restarted
  EXPECT_FALSE(checker.check(seq_frame(1)));
  checker.reset();
  EXPECT_FALSE(checker.check(seq_frame(0)));
  EXPECT_TRUE(checker.check(seq_frame(kSeqModulus)));
}

TEST(Codes, NamesAndNumbers) {
  EXPECT_EQ(code_name(Code::collision), "COLLISION");
  EXPECT_EQ(code_name(static_cast<Code>(7)), "UNKNOWN");
  EXPECT_EQ(code_from_number(303), Code::heartbeat_lost);
  EXPECT_FALSE(code_from_number(7));
  EXPECT_EQ(type_name(GripperClose{1}), "GRIPPER_CLOSE");
}

}  // namespace
}  // namespace binpick::protocol
