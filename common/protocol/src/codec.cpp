#include "binpick/protocol/codec.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <span>
#include <system_error>
#include <type_traits>

namespace binpick::protocol {
namespace {

// Printable ASCII except the frame delimiters; ',' is also excluded from text fields.
bool is_body_byte(char c) { return c >= 0x20 && c <= 0x7e && c != '$' && c != '*'; }
bool is_text_byte(char c) { return is_body_byte(c) && c != ','; }

// -?D+(.D+)?([eE][+-]?D+)? with D a decimal digit (PROTOCOL.md, "Body and fields").
bool is_decimal(std::string_view s) {
  std::size_t i = 0;
  const auto digits = [&] {
    const std::size_t start = i;
    while (i < s.size() && s[i] >= '0' && s[i] <= '9') ++i;
    return i > start;
  };
  if (i < s.size() && s[i] == '-') ++i;
  if (!digits()) return false;
  if (i < s.size() && s[i] == '.') {
    ++i;
    if (!digits()) return false;
  }
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    ++i;
    if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
    if (!digits()) return false;
  }
  return i == s.size();
}

DecodeError fail(Code code, std::string text) { return DecodeError{code, std::move(text)}; }

// ---- encoding ------------------------------------------------------------------------------

void put_number(std::string& out, double value) {
  // Shortest form that reads back bit for bit; 32 bytes hold any double.
  std::array<char, 32> buffer{};
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  out += ',';
  out.append(buffer.data(), result.ptr);
}

void put_integer(std::string& out, std::uint32_t value) {
  out += ',';
  out += std::to_string(value);
}

void put_flag(std::string& out, bool value) { out += value ? ",1" : ",0"; }

void put_text(std::string& out, std::string_view text) {
  out += ',';
  for (char c : text.substr(0, kMaxTextBytes)) out += is_text_byte(c) ? c : '_';
}

void put_pose(std::string& out, const Pose& p) {
  for (double v : {p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw}) put_number(out, v);
}

std::string_view gripper_name(GripperState state) {
  switch (state) {
    case GripperState::open:
      return "OPEN";
    case GripperState::closed:
      return "CLOSED";
    case GripperState::moving:
      return "MOVING";
  }
  return "?";
}

void put_fields(std::string& out, const Hello& m) {
  put_integer(out, m.version);
  put_integer(out, m.boot);
}
void put_fields(std::string& out, const MoveLinear& m) {
  put_integer(out, m.id);
  put_pose(out, m.target);
  put_number(out, m.speed);
  put_number(out, m.accel);
}
void put_fields(std::string& out, const MoveJoint& m) {
  put_integer(out, m.id);
  put_pose(out, m.target);
  put_number(out, m.speed);
  put_number(out, m.accel);
}
void put_fields(std::string& out, const GripperOpen& m) {
  put_integer(out, m.id);
  put_number(out, m.opening);
}
void put_fields(std::string& out, const GripperClose& m) { put_integer(out, m.id); }
void put_fields(std::string&, const GetState&) {}
void put_fields(std::string&, const Stop&) {}
void put_fields(std::string&, const Reset&) {}
void put_fields(std::string&, const Heartbeat&) {}
void put_fields(std::string& out, const Ack& m) { put_integer(out, m.id); }
void put_fields(std::string& out, const Done& m) { put_integer(out, m.id); }
void put_fields(std::string& out, const Error& m) {
  put_integer(out, m.id);
  put_integer(out, static_cast<std::uint32_t>(m.code));
  put_text(out, m.text);
}
void put_fields(std::string& out, const State& m) {
  put_pose(out, m.flange);
  put_flag(out, m.moving);
  out += ',';
  out += gripper_name(m.gripper);
  put_number(out, m.opening);
  put_flag(out, m.holding);
  put_integer(out, static_cast<std::uint32_t>(m.fault));
  put_integer(out, m.last_id);
  put_text(out, m.fault_text);
}
void put_fields(std::string& out, const Fault& m) {
  put_integer(out, static_cast<std::uint32_t>(m.code));
  put_text(out, m.text);
}

// ---- decoding ------------------------------------------------------------------------------

// Reads the fields after the type keyword in order. The first problem sticks: later reads
// return defaults, so a parser is a straight list of reads followed by finish().
class FieldReader {
 public:
  FieldReader(std::string_view type, std::span<const std::string_view> fields)
      : type_(type), fields_(fields) {}

  double number(std::string_view name) {
    const auto field = next(name);
    if (!field) return 0;
    // from_chars alone would also take "inf", "nan", ".5" and "5.": check the grammar first.
    if (!is_decimal(*field)) return number_error(name, *field);
    double value = 0;
    const auto end = field->data() + field->size();
    const auto [ptr, ec] = std::from_chars(field->data(), end, value);
    if (ec != std::errc() || ptr != end || !std::isfinite(value)) {
      return number_error(name, *field);
    }
    return value;
  }

  std::uint32_t integer(std::string_view name, std::uint32_t max) {
    const auto field = next(name);
    if (!field) return 0;
    std::uint64_t value = 0;
    const auto end = field->data() + field->size();
    const bool digits_only = !field->empty() && field->size() <= 10 &&
                             field->find_first_not_of("0123456789") == std::string_view::npos;
    const auto [ptr, ec] = std::from_chars(field->data(), end, value);
    if (!digits_only || ec != std::errc() || ptr != end || value > max) {
      set_error(Code::bad_number, std::string(type_) + " field " + std::string(name) + ": \"" +
                                      std::string(*field) + "\" is not an integer in [0, " +
                                      std::to_string(max) + "]");
      return 0;
    }
    return static_cast<std::uint32_t>(value);
  }

  bool flag(std::string_view name) {
    const auto field = next(name);
    if (!field) return false;
    if (*field != "0" && *field != "1") {
      set_error(Code::bad_fields, std::string(type_) + " field " + std::string(name) + ": \"" +
                                      std::string(*field) + "\" is not 0 or 1");
    }
    return *field == "1";
  }

  Code code(std::string_view name) {
    const auto number = integer(name, 999);
    if (error) return Code::internal;
    const auto code = code_from_number(number);
    if (!code) {
      set_error(Code::bad_fields, std::string(type_) + " field " + std::string(name) + ": " +
                                      std::to_string(number) + " is not in the code table");
      return Code::internal;
    }
    return *code;
  }

  GripperState gripper(std::string_view name) {
    const auto field = next(name);
    if (!field) return GripperState::open;
    for (auto state : {GripperState::open, GripperState::closed, GripperState::moving}) {
      if (*field == gripper_name(state)) return state;
    }
    set_error(Code::bad_fields, std::string(type_) + " field " + std::string(name) + ": \"" +
                                    std::string(*field) + "\" is not OPEN, CLOSED or MOVING");
    return GripperState::open;
  }

  std::string text(std::string_view name) {
    const auto field = next(name);
    return field ? std::string(*field) : std::string();
  }

  Pose pose() {
    Pose p;
    p.x = number("x");
    p.y = number("y");
    p.z = number("z");
    p.qx = number("qx");
    p.qy = number("qy");
    p.qz = number("qz");
    p.qw = number("qw");
    return p;
  }

  // Fails if fields are left over.
  void finish() {
    if (!error && next_ < fields_.size()) {
      set_error(Code::bad_fields,
                std::string(type_) + ": " + std::to_string(fields_.size() - next_) +
                    " extra field(s) after the last one, expected " + std::to_string(next_));
    }
  }

  std::optional<DecodeError> error;

 private:
  std::optional<std::string_view> next(std::string_view name) {
    if (error) return std::nullopt;
    if (next_ >= fields_.size()) {
      set_error(Code::bad_fields, std::string(type_) + ": field " + std::string(name) +
                                      " (number " + std::to_string(next_ + 1) + ") is missing");
      return std::nullopt;
    }
    return fields_[next_++];
  }

  double number_error(std::string_view name, std::string_view field) {
    set_error(Code::bad_number, std::string(type_) + " field " + std::string(name) + ": \"" +
                                    std::string(field) + "\" is not a finite decimal number");
    return 0;
  }

  void set_error(Code code, std::string text) {
    if (!error) error = fail(code, std::move(text));
  }

  std::string_view type_;
  std::span<const std::string_view> fields_;
  std::size_t next_ = 0;
};

// Fields in wire order; braced initialisers evaluate left to right.
std::optional<Message> read_message(std::string_view type, FieldReader& r) {
  if (type == "HELLO") return Hello{r.integer("version", kMaxId), r.integer("boot", kMaxId)};
  if (type == "MOVE_LINEAR") {
    return MoveLinear{r.integer("id", kMaxId), r.pose(), r.number("speed"), r.number("accel")};
  }
  if (type == "MOVE_JOINT") {
    return MoveJoint{r.integer("id", kMaxId), r.pose(), r.number("speed"), r.number("accel")};
  }
  if (type == "GRIPPER_OPEN") return GripperOpen{r.integer("id", kMaxId), r.number("opening")};
  if (type == "GRIPPER_CLOSE") return GripperClose{r.integer("id", kMaxId)};
  if (type == "GET_STATE") return GetState{};
  if (type == "STOP") return Stop{};
  if (type == "RESET") return Reset{};
  if (type == "HEARTBEAT") return Heartbeat{};
  if (type == "ACK") return Ack{r.integer("id", kMaxId)};
  if (type == "DONE") return Done{r.integer("id", kMaxId)};
  if (type == "ERROR") return Error{r.integer("id", kMaxId), r.code("code"), r.text("text")};
  if (type == "STATE") {
    return State{
        r.pose(),          r.flag("moving"), r.gripper("gripper"),         r.number("opening"),
        r.flag("holding"), r.code("fault"),  r.integer("last_id", kMaxId), r.text("fault_text")};
  }
  if (type == "FAULT") return Fault{r.code("code"), r.text("text")};
  return std::nullopt;
}

// Commands need an id >= 1; replies and STATE use 0 for "no command".
std::optional<DecodeError> check_id(std::string_view type, std::uint32_t id,
                                    std::uint32_t min = 1) {
  if (id >= min && id <= kMaxId) return std::nullopt;
  return fail(Code::bad_fields, std::string(type) + ": command id " + std::to_string(id) +
                                    " is outside [" + std::to_string(min) + ", " +
                                    std::to_string(kMaxId) + "]");
}

std::optional<DecodeError> check_finite(std::string_view type, std::string_view name, double v) {
  if (std::isfinite(v)) return std::nullopt;
  return fail(Code::bad_number, std::string(type) + ": " + std::string(name) + " is not finite");
}

std::optional<DecodeError> check_pose(std::string_view type, const Pose& p) {
  for (double v : {p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw}) {
    if (auto e = check_finite(type, "pose", v)) return e;
  }
  const double norm = std::sqrt(p.qx * p.qx + p.qy * p.qy + p.qz * p.qz + p.qw * p.qw);
  if (std::abs(norm - 1.0) <= kQuaternionTolerance) return std::nullopt;
  return fail(Code::bad_quaternion, std::string(type) + ": quaternion norm " +
                                        std::to_string(norm) + " is not 1 (tolerance " +
                                        std::to_string(kQuaternionTolerance) + ")");
}

std::optional<DecodeError> check_text(std::string_view type, std::string_view text) {
  if (text.size() > kMaxTextBytes) {
    return fail(Code::bad_fields, std::string(type) + ": text longer than " +
                                      std::to_string(kMaxTextBytes) + " bytes");
  }
  for (char c : text) {
    if (!is_text_byte(c)) {
      return fail(Code::bad_fields,
                  std::string(type) + ": text holds a byte outside printable ASCII or a ','");
    }
  }
  return std::nullopt;
}

std::optional<DecodeError> check_code(std::string_view type, Code code) {
  if (code_from_number(static_cast<std::uint32_t>(code))) return std::nullopt;
  return fail(Code::bad_fields, std::string(type) + ": code " +
                                    std::to_string(static_cast<std::uint32_t>(code)) +
                                    " is not in the code table");
}

template <class Move>
std::optional<DecodeError> check_move(std::string_view type, const Move& m) {
  if (auto e = check_id(type, m.id)) return e;
  if (auto e = check_pose(type, m.target)) return e;
  if (auto e = check_finite(type, "speed", m.speed)) return e;
  return check_finite(type, "accel", m.accel);
}

std::optional<DecodeError> check_message(std::string_view type, const Message& message) {
  return std::visit(
      [type](const auto& m) -> std::optional<DecodeError> {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, MoveLinear> || std::is_same_v<T, MoveJoint>) {
          return check_move(type, m);
        } else if constexpr (std::is_same_v<T, GripperOpen>) {
          if (auto e = check_id(type, m.id)) return e;
          return check_finite(type, "opening", m.opening);
        } else if constexpr (std::is_same_v<T, GripperClose> || std::is_same_v<T, Ack> ||
                             std::is_same_v<T, Done>) {
          return check_id(type, m.id);
        } else if constexpr (std::is_same_v<T, Hello>) {
          if (m.version <= kMaxId && m.boot <= kMaxId) return std::nullopt;
          return fail(Code::bad_fields, std::string(type) + ": version or boot out of range");
        } else if constexpr (std::is_same_v<T, Error>) {
          if (auto e = check_id(type, m.id, 0)) return e;
          if (auto e = check_code(type, m.code)) return e;
          return check_text(type, m.text);
        } else if constexpr (std::is_same_v<T, State>) {
          if (auto e = check_pose(type, m.flange)) return e;
          if (auto e = check_finite(type, "opening", m.opening)) return e;
          if (auto e = check_code(type, m.fault)) return e;
          if (auto e = check_id(type, m.last_id, 0)) return e;
          return check_text(type, m.fault_text);
        } else if constexpr (std::is_same_v<T, Fault>) {
          if (auto e = check_code(type, m.code)) return e;
          return check_text(type, m.text);
        } else {
          return std::nullopt;
        }
      },
      message);
}

// Upper case only: then every single-bit error in a frame, the checksum included, is caught.
int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::optional<std::uint16_t> parse_hex4(std::string_view text) {
  std::uint16_t value = 0;
  for (char c : text) {
    const int digit = hex_value(c);
    if (digit < 0) return std::nullopt;
    value = static_cast<std::uint16_t>(value * 16 + digit);
  }
  return value;
}

}  // namespace

std::uint16_t crc16(std::string_view bytes) {
  std::uint16_t crc = 0xFFFF;
  for (char c : bytes) {
    crc ^= static_cast<std::uint16_t>(static_cast<unsigned char>(c) << 8);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021)
                           : static_cast<std::uint16_t>(crc << 1);
    }
  }
  return crc;
}

std::optional<DecodeError> validate(const Message& message) {
  return check_message(type_name(message), message);
}

std::string encode(const Frame& frame) {
  std::string body = std::to_string(frame.seq);
  body += ',';
  body += type_name(frame.message);
  std::visit([&body](const auto& m) { put_fields(body, m); }, frame.message);

  static constexpr char kHex[] = "0123456789ABCDEF";
  const std::uint16_t crc = crc16(body);
  std::string out;
  out.reserve(body.size() + 7);
  out += '$';
  out += body;
  out += '*';
  for (int shift = 12; shift >= 0; shift -= 4) out += kHex[(crc >> shift) & 0xF];
  out += '\n';
  return out;
}

DecodeResult decode(std::string_view frame) {
  if (frame.size() > kMaxFrameBytes) {
    return fail(Code::frame_too_long, "frame of " + std::to_string(frame.size()) +
                                          " bytes is longer than " +
                                          std::to_string(kMaxFrameBytes));
  }
  if (frame.empty() || frame.front() != '$' || frame.back() != '\n') {
    return fail(Code::bad_frame, "a frame starts with '$' and ends with a newline");
  }
  frame.remove_suffix(1);
  if (!frame.empty() && frame.back() == '\r') frame.remove_suffix(1);
  const auto star = frame.find('*');
  if (star == std::string_view::npos || star + 5 != frame.size()) {
    return fail(Code::bad_frame, "a frame ends with '*' and 4 hex digits of checksum");
  }
  const std::string_view body = frame.substr(1, star - 1);
  for (char c : body) {
    if (!is_body_byte(c)) {
      return fail(Code::bad_frame, "frame body holds a byte outside printable ASCII");
    }
  }
  const auto sent = parse_hex4(frame.substr(star + 1));
  if (!sent) return fail(Code::bad_frame, "checksum is not 4 upper-case hex digits");
  const std::uint16_t computed = crc16(body);
  if (*sent != computed) {
    static constexpr char kHex[] = "0123456789ABCDEF";
    std::string text = "checksum mismatch: frame says ";
    text += frame.substr(star + 1);
    text += ", body gives ";
    for (int shift = 12; shift >= 0; shift -= 4) text += kHex[(computed >> shift) & 0xF];
    return fail(Code::bad_checksum, std::move(text));
  }

  std::vector<std::string_view> fields;
  for (std::size_t start = 0;;) {
    const auto comma = body.find(',', start);
    fields.push_back(body.substr(start, comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (fields.size() < 2) return fail(Code::bad_fields, "a frame body is <seq>,<TYPE>[,fields]");

  const std::string_view type = fields[1];
  FieldReader header("frame", std::span(fields).first(1));
  const std::uint32_t seq = header.integer("seq", kSeqModulus - 1);
  if (header.error) return *header.error;

  FieldReader reader(type, std::span(fields).subspan(2));
  auto message = read_message(type, reader);
  if (!message) {
    return fail(Code::unknown_type, "unknown message type \"" + std::string(type) + "\"");
  }
  reader.finish();
  if (reader.error) return *reader.error;
  if (auto e = validate(*message)) return *e;
  return Frame{seq, std::move(*message)};
}

std::uint32_t next_seq(std::uint32_t seq) { return (seq + 1) % kSeqModulus; }

}  // namespace binpick::protocol
