// Framing of the motor-board serial link: COBS, length, sequence number, CRC-16/CCITT-FALSE.
//
// Raw frame: len:u8 seq:u8 type:u8 payload[len] crc:u16 (little-endian), crc over len..payload;
// on the wire COBS(raw) followed by one 0x00. Mirrors hwio/framing.py byte for byte.
// Plain C++11 without the standard library, exceptions or heap, so the same file builds with the
// host's g++ (tests) and with avr-gcc for the ATmega328P.
#ifndef RADSCAN_LINK_H
#define RADSCAN_LINK_H

#include <stddef.h>
#include <stdint.h>

namespace radscan {

const uint8_t kMaxPayload = 32;
const uint8_t kHeaderSize = 3;
const uint8_t kCrcSize = 2;
const uint8_t kMaxRaw = kHeaderSize + kMaxPayload + kCrcSize;
const uint8_t kMaxEncoded = kMaxRaw + 1;  // COBS adds one byte per 254
const uint8_t kMaxWire = kMaxEncoded + 1;  // plus the 0x00 delimiter

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.
uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc = 0xFFFF);

// Encode n bytes into out (room for n + 1 + n / 254 bytes); returns the encoded length.
size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out);

// Decode n bytes (no delimiter) into out (room for n bytes); returns the decoded length, or -1 on
// malformed input.
int cobs_decode(const uint8_t* in, size_t n, uint8_t* out);

// Wire bytes of one frame, delimiter included, into out (room for kMaxWire bytes); returns their
// count, or 0 when len > kMaxPayload.
size_t encode_frame(uint8_t seq, uint8_t type, const uint8_t* payload, uint8_t len, uint8_t* out);

struct Frame {
  uint8_t seq;
  uint8_t type;
  uint8_t len;
  uint8_t payload[kMaxPayload];
};

enum FeedResult { kFeedNone = 0, kFeedFrame = 1, kFeedError = 2 };

// Incremental decoder: feed one byte at a time; a bad or over-long frame is dropped and decoding
// resumes after the next 0x00.
class FrameDecoder {
 public:
  FrameDecoder();
  FeedResult feed(uint8_t byte, Frame* out);
  uint16_t errors() const { return errors_; }

 private:
  FeedResult finish(Frame* out);
  uint8_t buf_[kMaxEncoded];
  uint8_t n_;
  bool overflow_;
  uint16_t errors_;
};

}  // namespace radscan

#endif  // RADSCAN_LINK_H
