#include "board.h"

#include <string.h>

#include "messages.h"

namespace radscan {

namespace {

void put_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
}

void put_u32(uint8_t* p, uint32_t v) {
  put_u16(p, static_cast<uint16_t>(v));
  put_u16(p + 2, static_cast<uint16_t>(v >> 16));
}

// the high byte is widened to uint16_t before the shift: on AVR an int is 16 bits and 0xFF << 8
// would overflow it
int16_t get_i16(const uint8_t* p) {
  return static_cast<int16_t>(static_cast<uint16_t>(p[0] | (static_cast<uint16_t>(p[1]) << 8)));
}

}  // namespace

Board::Board()
    : left_sps_(0),
      right_sps_(0),
      stopped_(true),
      last_command_ms_(0),
      last_odometry_ms_(0),
      last_slow_ms_(0),
      left_steps_(0),
      right_steps_(0),
      millivolts_(0),
      milliamps_(0),
      geiger_(0),
      tx_seq_(0),
      tx_len_(0) {}

void Board::receive(uint8_t byte, uint32_t now_ms) {
  Frame frame;
  if (decoder_.feed(byte, &frame) == kFeedFrame) handle(frame, now_ms);
}

void Board::handle(const Frame& frame, uint32_t now_ms) {
  if (frame.type == kHeartbeat || frame.type == kVersionRequest) {
    uint8_t status = frame.len == 0 ? kAckOk : kAckBadLength;
    send_ack(frame.seq, status);
    if (frame.type == kVersionRequest && status == kAckOk) send_version();
    return;
  }
  if (frame.type != kSetSpeed) {
    send_ack(frame.seq, kAckUnknownType);
    return;
  }
  if (frame.len != 4) {
    send_ack(frame.seq, kAckBadLength);
    return;
  }
  int16_t left = get_i16(frame.payload);
  int16_t right = get_i16(frame.payload + 2);
  if (left < -kMaxStepsPerS || left > kMaxStepsPerS || right < -kMaxStepsPerS ||
      right > kMaxStepsPerS) {
    send_ack(frame.seq, kAckOutOfRange);
    return;
  }
  left_sps_ = left;
  right_sps_ = right;
  stopped_ = false;
  last_command_ms_ = now_ms;
  send_ack(frame.seq, kAckOk);
}

void Board::tick(uint32_t now_ms) {
  // unsigned subtraction keeps working across the 49-day wrap of millis()
  if (!stopped_ && now_ms - last_command_ms_ >= kWatchdogMs) {
    left_sps_ = 0;
    right_sps_ = 0;
    stopped_ = true;
  }
  bool slow = now_ms - last_slow_ms_ >= kSlowPeriodMs;
  if (slow || now_ms - last_odometry_ms_ >= kOdometryPeriodMs) send_reports(now_ms, slow);
}

void Board::send_reports(uint32_t now_ms, bool slow) {
  uint8_t p[12];
  put_u32(p, now_ms);
  put_u32(p + 4, static_cast<uint32_t>(left_steps_));
  put_u32(p + 8, static_cast<uint32_t>(right_steps_));
  send(kOdometry, p, 12);
  last_odometry_ms_ = now_ms;
  if (!slow) return;
  last_slow_ms_ = now_ms;
  put_u16(p + 4, millivolts_);
  put_u16(p + 6, static_cast<uint16_t>(milliamps_));
  send(kBattery, p, 8);
  uint16_t errors = decoder_.errors();
  p[4] = stopped_ ? kFlagWatchdogStop : 0;
  p[5] = errors > 0xFF ? 0xFF : static_cast<uint8_t>(errors);
  send(kStatus, p, 6);
  put_u32(p + 4, geiger_);
  send(kGeiger, p, 8);
}

void Board::set_steps(int32_t left, int32_t right) {
  left_steps_ = left;
  right_steps_ = right;
}

void Board::set_battery(uint16_t millivolts, int16_t milliamps) {
  millivolts_ = millivolts;
  milliamps_ = milliamps;
}

void Board::set_geiger(uint32_t counts) { geiger_ = counts; }

void Board::send_ack(uint8_t seq, uint8_t status) {
  uint8_t p[2] = {seq, status};
  send(kAck, p, 2);
}

// byte by byte: avr-gcc keeps the initializer of a local array in RAM (.data)
void Board::send_version() {
  uint8_t p[4];
  p[0] = kProtocolVersion;
  p[1] = kFirmwareMajor;
  p[2] = kFirmwareMinor;
  p[3] = kFirmwarePatch;
  send(kVersion, p, 4);
}

void Board::send(uint8_t type, const uint8_t* payload, uint8_t len) {
  uint8_t wire[kMaxWire];
  size_t n = encode_frame(tx_seq_, type, payload, len, wire);
  tx_seq_ = static_cast<uint8_t>(tx_seq_ + 1);
  // a frame that does not fit is dropped whole: the host sees the gap in the sequence numbers
  if (n == 0 || tx_len_ + n > kTxSize) return;
  memcpy(tx_ + tx_len_, wire, n);
  tx_len_ = static_cast<uint8_t>(tx_len_ + n);
}

size_t Board::take_output(uint8_t* out, size_t cap) {
  size_t n = tx_len_ < cap ? tx_len_ : cap;
  memcpy(out, tx_, n);
  memmove(tx_, tx_ + n, tx_len_ - n);
  tx_len_ = static_cast<uint8_t>(tx_len_ - n);
  return n;
}

}  // namespace radscan
