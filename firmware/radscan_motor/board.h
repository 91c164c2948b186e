// Board-side logic of the motor board, free of Arduino calls so the host can test it: decodes
// commands, answers them (VERSION_REQUEST with an ACK, then VERSION), runs the 0.5 s watchdog and
// queues the periodic reports. The sketch feeds it bytes and the time, and drives the steppers
// with the speeds it returns.
#ifndef RADSCAN_BOARD_H
#define RADSCAN_BOARD_H

#include <stddef.h>
#include <stdint.h>

#include "link.h"

namespace radscan {

class Board {
 public:
  Board();
  // One received byte at board time now_ms.
  void receive(uint8_t byte, uint32_t now_ms);
  // Run the watchdog and queue due reports; call every loop.
  void tick(uint32_t now_ms);
  int16_t left_sps() const { return left_sps_; }
  int16_t right_sps() const { return right_sps_; }
  bool watchdog_stopped() const { return stopped_; }
  // Sensor values the sketch measured; sent with the next reports.
  void set_steps(int32_t left, int32_t right);
  void set_battery(uint16_t millivolts, int16_t milliamps);
  void set_geiger(uint32_t counts);
  // Move up to cap queued bytes for the serial port into out; returns how many.
  size_t take_output(uint8_t* out, size_t cap);

 private:
  void handle(const Frame& frame, uint32_t now_ms);
  void send(uint8_t type, const uint8_t* payload, uint8_t len);
  void send_ack(uint8_t seq, uint8_t status);
  void send_version();
  void send_reports(uint32_t now_ms, bool slow);

  FrameDecoder decoder_;
  int16_t left_sps_;
  int16_t right_sps_;
  bool stopped_;
  uint32_t last_command_ms_;
  uint32_t last_odometry_ms_;
  uint32_t last_slow_ms_;
  int32_t left_steps_;
  int32_t right_steps_;
  uint16_t millivolts_;
  int16_t milliamps_;
  uint32_t geiger_;
  uint8_t tx_seq_;
  static const uint8_t kTxSize = 160;  // four frames of the largest kind fit
  uint8_t tx_[kTxSize];
  uint8_t tx_len_;
};

}  // namespace radscan

#endif  // RADSCAN_BOARD_H
