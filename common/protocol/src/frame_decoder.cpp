#include "binpick/protocol/codec.hpp"

namespace binpick::protocol {

FrameDecoder::FrameDecoder() { frame_.reserve(kMaxFrameBytes); }

std::vector<DecodeResult> FrameDecoder::feed(std::string_view bytes) {
  std::vector<DecodeResult> out;
  for (char byte : bytes) on_byte(byte, out);
  return out;
}

void FrameDecoder::report_garbage(std::vector<DecodeResult>& out) {
  if (garbage_ == 0) return;
  out.push_back(DecodeError{Code::bad_frame,
                            std::to_string(garbage_) + " byte(s) outside a frame discarded"});
  garbage_ = 0;
}

void FrameDecoder::on_byte(char byte, std::vector<DecodeResult>& out) {
  // A '$' always starts a new frame, whatever came before: resynchronises after line noise, a
  // lost newline or an oversized frame without waiting for the end of the line.
  if (byte == '$') {
    report_garbage(out);
    if (mode_ == Mode::in_frame) {
      out.push_back(DecodeError{Code::bad_frame, "frame cut short by a new '$' after " +
                                                     std::to_string(frame_.size()) + " byte(s)"});
    }
    frame_.assign(1, '$');
    mode_ = Mode::in_frame;
    return;
  }
  switch (mode_) {
    case Mode::hunting:
      // Blank lines between frames are harmless (a terminal, a controller's WriteLn).
      if (byte == '\n' || byte == '\r') {
        report_garbage(out);
      } else if (++garbage_ == kMaxFrameBytes) {
        report_garbage(out);  // bounded reports, not one per byte, for an endless stream
      }
      return;
    case Mode::in_frame:
      frame_ += byte;
      if (byte == '\n') {
        out.push_back(decode(frame_));
        frame_.clear();
        mode_ = Mode::hunting;
      } else if (frame_.size() >= kMaxFrameBytes) {
        // Not even the newline fits any more.
        out.push_back(DecodeError{Code::frame_too_long,
                                  "frame longer than " + std::to_string(kMaxFrameBytes) +
                                      " bytes discarded up to the next '$' or newline"});
        frame_.clear();
        mode_ = Mode::discarding;
      }
      return;
    case Mode::discarding:
      if (byte == '\n') mode_ = Mode::hunting;
      return;
  }
}

}  // namespace binpick::protocol
