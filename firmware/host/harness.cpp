// Host test harness for the firmware's protocol code (link.cpp, board.cpp), built with g++ by
// tests/hwio/test_firmware.py. Reads commands, one per line, on stdin and answers on stdout:
//   E <seq> <type> <payload hex|->   ->  F <wire hex>          encode a frame
//   C <data hex|->                   ->  C <crc as 4 hex>      CRC-16/CCITT-FALSE
//   D <wire hex>                     ->  R <seq> <type> <payload hex|-> per frame, X per bad frame
//   B <now_ms> <wire hex>            ->  board receives bytes, then as T
//   T <now_ms>                       ->  board ticks; S <left> <right> <stopped>, O <output hex|->
//   P <left> <right> <mV> <mA> <geiger>  set the board's sensor values (no output)
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "board.h"
#include "link.h"

using radscan::Board;
using radscan::Frame;
using radscan::FrameDecoder;

namespace {

const size_t kLineMax = 8192;

size_t parse_hex(const char* s, uint8_t* out, size_t cap) {
  size_t n = 0;
  if (strcmp(s, "-") == 0) return 0;
  while (s[0] && s[1] && n < cap) {
    unsigned v;
    if (sscanf(s, "%2x", &v) != 1) break;
    out[n++] = static_cast<uint8_t>(v);
    s += 2;
  }
  return n;
}

void print_hex(const uint8_t* data, size_t n) {
  if (n == 0) fputs("-", stdout);
  for (size_t i = 0; i < n; ++i) printf("%02x", data[i]);
}

void tick_and_report(Board* board, unsigned long now) {
  board->tick(static_cast<uint32_t>(now));
  printf("S %d %d %d\nO ", board->left_sps(), board->right_sps(), board->watchdog_stopped() ? 1 : 0);
  uint8_t out[256];
  size_t n = board->take_output(out, sizeof out);
  print_hex(out, n);
  putchar('\n');
}

}  // namespace

int main() {
  static char line[kLineMax];
  static char hex[kLineMax];
  static uint8_t bytes[kLineMax / 2];
  Board board;
  FrameDecoder decoder;
  while (fgets(line, sizeof line, stdin)) {
    unsigned seq, type;
    unsigned long now;
    long l, r, mv, ma, geiger;
    hex[0] = 0;
    if (sscanf(line, "E %u %u %s", &seq, &type, hex) == 3) {
      uint8_t wire[radscan::kMaxWire];
      size_t len = parse_hex(hex, bytes, sizeof bytes);
      size_t n = len > 255 ? 0 : radscan::encode_frame(static_cast<uint8_t>(seq), static_cast<uint8_t>(type), bytes, static_cast<uint8_t>(len), wire);
      fputs("F ", stdout);
      print_hex(wire, n);
      putchar('\n');
    } else if (sscanf(line, "C %s", hex) == 1) {
      size_t n = parse_hex(hex, bytes, sizeof bytes);
      printf("C %04x\n", radscan::crc16_ccitt_false(bytes, n));
    } else if (sscanf(line, "D %s", hex) == 1) {
      size_t n = parse_hex(hex, bytes, sizeof bytes);
      for (size_t i = 0; i < n; ++i) {
        Frame f;
        radscan::FeedResult res = decoder.feed(bytes[i], &f);
        if (res == radscan::kFeedFrame) {
          printf("R %u %u ", f.seq, f.type);
          print_hex(f.payload, f.len);
          putchar('\n');
        } else if (res == radscan::kFeedError) {
          puts("X");
        }
      }
      puts(".");
    } else if (sscanf(line, "B %lu %s", &now, hex) == 2) {
      size_t n = parse_hex(hex, bytes, sizeof bytes);
      for (size_t i = 0; i < n; ++i) board.receive(bytes[i], static_cast<uint32_t>(now));
      tick_and_report(&board, now);
    } else if (sscanf(line, "T %lu", &now) == 1) {
      tick_and_report(&board, now);
    } else if (sscanf(line, "P %ld %ld %ld %ld %ld", &l, &r, &mv, &ma, &geiger) == 5) {
      board.set_steps(static_cast<int32_t>(l), static_cast<int32_t>(r));
      board.set_battery(static_cast<uint16_t>(mv), static_cast<int16_t>(ma));
      board.set_geiger(static_cast<uint32_t>(geiger));
    } else {
      fprintf(stderr, "harness: cannot parse line: %s", line);
      return 2;
    }
    fflush(stdout);
  }
  return 0;
}
