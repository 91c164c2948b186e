// Message types and payload layouts of the motor-board link (little-endian), as in
// hwio/motorboard.py.
#ifndef RADSCAN_MESSAGES_H
#define RADSCAN_MESSAGES_H

#include <stdint.h>

namespace radscan {

enum MsgType {
  kSetSpeed = 0x01,        // host -> board: int16 left, int16 right (steps/s)
  kHeartbeat = 0x02,       // host -> board: empty
  kVersionRequest = 0x03,  // host -> board: empty; answered with an ACK, then kVersion
  kAck = 0x80,             // board -> host: uint8 seq, uint8 status
  kOdometry = 0x81,        // board -> host: uint32 t_ms, int32 left, int32 right (steps)
  kBattery = 0x82,         // board -> host: uint32 t_ms, uint16 mV, int16 mA
  kStatus = 0x83,          // board -> host: uint32 t_ms, uint8 flags, uint8 rx errors
  kGeiger = 0x84,          // board -> host: uint32 t_ms, uint32 counts
  kVersion = 0x85,         // board -> host: uint8 protocol, uint8 major, uint8 minor, uint8 patch
};

enum AckStatus { kAckOk = 0, kAckBadLength = 1, kAckUnknownType = 2, kAckOutOfRange = 3 };

// What VERSION reports, as hwio.fakes.FakeMotorBoard's defaults. Bump the firmware version with
// every released change; 1.0.0 was the firmware before VERSION existed (it answers
// VERSION_REQUEST with kAckUnknownType). The protocol version changes only with the link's layouts.
const uint8_t kProtocolVersion = 1;
const uint8_t kFirmwareMajor = 1;
const uint8_t kFirmwareMinor = 1;
const uint8_t kFirmwarePatch = 0;

const uint8_t kFlagWatchdogStop = 0x01;
// The wheels must stand within 0.5 s of the last valid command's arrival; counting starts when
// the loop parses the frame, and the stop takes effect on a later loop pass (measured under
// simavr: up to 1.5 ms after a 500 ms count), so the count is 497 ms.
const uint16_t kWatchdogMs = 497;
const int16_t kMaxStepsPerS = 4000;
const uint16_t kOdometryPeriodMs = 50;
const uint16_t kSlowPeriodMs = 1000;  // battery, status, Geiger

}  // namespace radscan

#endif  // RADSCAN_MESSAGES_H
