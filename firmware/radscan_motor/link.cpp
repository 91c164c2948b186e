#include "link.h"

#include <string.h>

namespace radscan {

uint16_t crc16_ccitt_false(const uint8_t* data, size_t n, uint16_t crc) {
  // bitwise rather than a 512-byte table: the Uno has 2 KiB of RAM and frames are short
  for (size_t i = 0; i < n; ++i) {
    crc ^= static_cast<uint16_t>(data[i]) << 8;
    for (uint8_t bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021)
                           : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t code_at = 0;
  size_t o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
      continue;
    }
    out[o++] = in[i];
    if (++code == 0xFF) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    }
  }
  out[code_at] = code;
  return o;
}

int cobs_decode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t i = 0;
  size_t o = 0;
  while (i < n) {
    uint8_t code = in[i];
    if (code == 0 || i + code > n) return -1;
    for (uint8_t k = 1; k < code; ++k) {
      if (in[i + k] == 0) return -1;
      out[o++] = in[i + k];
    }
    i += code;
    if (code != 0xFF && i < n) out[o++] = 0;
  }
  return static_cast<int>(o);
}

size_t encode_frame(uint8_t seq, uint8_t type, const uint8_t* payload, uint8_t len, uint8_t* out) {
  if (len > kMaxPayload) return 0;
  uint8_t raw[kMaxRaw];
  raw[0] = len;
  raw[1] = seq;
  raw[2] = type;
  if (len > 0) memcpy(raw + kHeaderSize, payload, len);
  uint16_t crc = crc16_ccitt_false(raw, kHeaderSize + len);
  raw[kHeaderSize + len] = static_cast<uint8_t>(crc & 0xFF);
  raw[kHeaderSize + len + 1] = static_cast<uint8_t>(crc >> 8);
  size_t n = cobs_encode(raw, kHeaderSize + len + kCrcSize, out);
  out[n] = 0;
  return n + 1;
}

FrameDecoder::FrameDecoder() : n_(0), overflow_(false), errors_(0) {}

FeedResult FrameDecoder::feed(uint8_t byte, Frame* out) {
  if (byte == 0) return finish(out);
  if (n_ < kMaxEncoded) {
    buf_[n_++] = byte;
  } else {
    overflow_ = true;
  }
  return kFeedNone;
}

FeedResult FrameDecoder::finish(Frame* out) {
  uint8_t n = n_;
  bool overflow = overflow_;
  n_ = 0;
  overflow_ = false;
  if (n == 0 && !overflow) return kFeedNone;  // idle fill between frames
  uint8_t raw[kMaxEncoded];
  int m = overflow ? -1 : cobs_decode(buf_, n, raw);
  bool ok = m >= kHeaderSize + kCrcSize && raw[0] == m - kHeaderSize - kCrcSize;
  if (ok) {
    // widen before shifting: a 16-bit AVR int cannot hold 0xFF << 8
    uint16_t crc = static_cast<uint16_t>(raw[m - 2] | (static_cast<uint16_t>(raw[m - 1]) << 8));
    ok = crc == crc16_ccitt_false(raw, static_cast<size_t>(m - kCrcSize));
  }
  if (!ok) {
    if (errors_ != 0xFFFF) ++errors_;
    return kFeedError;
  }
  out->len = raw[0];
  out->seq = raw[1];
  out->type = raw[2];
  memcpy(out->payload, raw + kHeaderSize, out->len);
  return kFeedFrame;
}

}  // namespace radscan
