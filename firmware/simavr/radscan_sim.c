// radscan_sim: runs the motor-board firmware ELF on a simulated ATmega328P at 16 MHz (libsimavr),
// bridges UART0 to a pty (simavr's uart_pty part) and watches the stepper pins, so the host's
// MotorBoard can talk to the real firmware image while a test counts the steps it makes.
//
//   radscan_sim FIRMWARE.elf [--speed X] [--report-ms N] [--geiger-hz N] [--a0-mv N] [--a1-mv N]
//               [--rate-stdin] [--seed N] [--dead-time-us N]
//
// --speed caps simulated time at X times wall time (default 1: the board runs as fast as a real one,
// so the host's wall-clock timeouts mean what they mean on the robot; 0: as fast as possible).
// --geiger-hz drives falling-edge pulses into the Geiger input (D9); --a0-mv and --a1-mv hold the
// battery-divider (A0) and current-sensor (A1) inputs at those voltages (AVcc = AREF = 5 V).
// --rate-stdin reads lines "G <counts per s>" from stdin: from the simulated instant a line is read,
// the tube's pulses at D9 are a Poisson process of that rate (a rate piecewise constant in time, so
// each change redraws the next arrival: exact by the memorylessness of the exponential), drawn from
// --seed and thinned by a non-paralysable dead time of --dead-time-us (at least one pulse's width,
// kPulseUs: the input must be high again before the next falling edge). A real tube's pulse.
//
// Stdout, one event per line (other lines come from simavr itself and are to be ignored):
//   PTY <path>                         the pty to open as the board's serial port
//   S <cycle> <left> <right> <enabled> <geiger> <left last step> <right last step>
//                                      every --report-ms of simulated time (cycles of the steps)
//   E <cycle> <enabled>                the drivers' enable changed (EN is active low)
//   R <cycle>                          a 0x00 frame delimiter reached the board's UART
//   X <state>                          the simulated CPU stopped (crash or sleep forever)
// <left>/<right> are step pulses counted on the STEP pins, +1 with DIR high, -1 with DIR low (raw
// pin direction: the firmware mirrors the right motor). A cycle is 1/16 us of simulated time.
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_time.h"
#include "uart_pty.h"

enum { kFrequency = 16000000 };
enum { kPulseUs = 20 };  // how long a Poisson pulse holds the Geiger input low

// Pins of the CNC shield V3 as the firmware uses them (see firmware/radscan_motor/radscan_motor.ino).
typedef struct {
  char port;
  int bit;
} pin_t;
static const pin_t kStep[2] = {{'D', 2}, {'D', 3}};  // X.STEP, Y.STEP
static const pin_t kDir[2] = {{'D', 5}, {'D', 6}};   // X.DIR, Y.DIR
static const pin_t kEnable = {'B', 0};               // D8, EN
static const pin_t kGeiger = {'B', 1};               // D9, X end-stop header

typedef struct {
  int index;
  int level;
  long count;
  avr_cycle_count_t last_step;
} wheel_t;

static avr_t* avr;
static wheel_t wheels[2] = {{0, 0, 0, 0}, {1, 0, 0, 0}};
static int dir_level[2];
static int enable_level = 1;  // pulled high by the shield until the firmware drives it
static long geiger_pulses;
static avr_cycle_count_t report_cycles;
static avr_cycle_count_t geiger_half_period;
static avr_irq_t* geiger_irq;
static double poisson_rate;              // counts per second, 0: no pulses
static avr_cycle_count_t dead_cycles;    // a counted pulse's dead time
static avr_cycle_count_t live_from;      // the end of the last counted pulse's dead time
static uint64_t rng_state = 0x9E3779B97F4A7C15u;

static avr_irq_t* pin_irq(pin_t pin) {
  return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(pin.port), pin.bit);
}

static void on_step(avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  wheel_t* w = (wheel_t*)param;
  int level = value != 0;
  if (level && !w->level) {
    w->count += dir_level[w->index] ? 1 : -1;
    w->last_step = avr->cycle;
  }
  w->level = level;
}

static void on_dir(avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  dir_level[(intptr_t)param] = value != 0;
}

static void on_enable(avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  (void)param;
  int level = value != 0;
  if (level != enable_level) printf("E %llu %d\n", (unsigned long long)avr->cycle, !level);
  enable_level = level;
}

static void on_rx_byte(avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  (void)param;
  if ((value & 0xFF) == 0) printf("R %llu\n", (unsigned long long)avr->cycle);
}

static avr_cycle_count_t report(avr_t* a, avr_cycle_count_t when, void* param) {
  (void)a;
  (void)param;
  printf("S %llu %ld %ld %d %ld %llu %llu\n", (unsigned long long)when, wheels[0].count,
         wheels[1].count, !enable_level, geiger_pulses, (unsigned long long)wheels[0].last_step,
         (unsigned long long)wheels[1].last_step);
  return when + report_cycles;
}

// A Geiger tube's pulse: the input held low for half a period, then released.
static avr_cycle_count_t geiger_edge(avr_t* a, avr_cycle_count_t when, void* param) {
  (void)a;
  (void)param;
  static int low;
  low = !low;
  if (low) ++geiger_pulses;
  avr_raise_irq(geiger_irq, low ? 0 : 1);
  return when + geiger_half_period;
}

// splitmix64, then an Exp(1) draw from its top 53 bits (never log(0))
static double exponential(void) {
  uint64_t z = (rng_state += 0x9E3779B97F4A7C15u);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9u;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBu;
  z ^= z >> 31;
  return -log(((double)(z >> 11) + 1.0) / 9007199254740992.0);
}

static avr_cycle_count_t poisson_arrival(avr_t* a, avr_cycle_count_t when, void* param);

// cycles from now to the next arrival at the current rate (0: none, the rate is 0)
static avr_cycle_count_t next_arrival(void) {
  if (poisson_rate <= 0) return 0;
  double cycles = exponential() / poisson_rate * kFrequency;
  return cycles < 1 ? 1 : cycles > 1e15 ? (avr_cycle_count_t)1e15 : (avr_cycle_count_t)cycles;
}

static avr_cycle_count_t pulse_release(avr_t* a, avr_cycle_count_t when, void* param) {
  (void)a;
  (void)when;
  (void)param;
  avr_raise_irq(geiger_irq, 1);
  return 0;
}

static avr_cycle_count_t poisson_arrival(avr_t* a, avr_cycle_count_t when, void* param) {
  (void)param;
  if (when >= live_from) {
    ++geiger_pulses;
    live_from = when + dead_cycles;
    avr_raise_irq(geiger_irq, 0);
    avr_cycle_timer_register_usec(a, kPulseUs, pulse_release, NULL);
  }
  avr_cycle_count_t delta = next_arrival();
  return delta ? when + delta : 0;
}

static void set_rate(double rate) {
  poisson_rate = rate;
  avr_cycle_timer_cancel(avr, poisson_arrival, NULL);
  avr_cycle_count_t delta = next_arrival();
  if (delta) avr_cycle_timer_register(avr, delta, poisson_arrival, NULL);
}

// the rate lines waiting on stdin, read without blocking the simulation
static void read_rates(void) {
  static char line[64];
  static size_t used;
  struct pollfd fd = {0, POLLIN, 0};
  char c;
  while (poll(&fd, 1, 0) > 0 && (fd.revents & POLLIN) && read(0, &c, 1) == 1) {
    if (c != '\n') {
      if (used < sizeof line - 1) line[used++] = c;
      continue;
    }
    line[used] = 0;
    used = 0;
    char* end;
    double rate = line[0] == 'G' ? strtod(line + 1, &end) : -1;
    if (rate >= 0 && isfinite(rate) && !*end) {
      set_rate(rate);
    } else {
      fprintf(stderr, "radscan_sim: ignored control line \"%s\"\n", line);
    }
  }
}

static double wall_seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

// Sleep while simulated time runs ahead of speed x wall time.
static void pace(double speed, double wall_start) {
  double ahead = (double)avr->cycle / kFrequency / speed - (wall_seconds() - wall_start);
  if (ahead <= 0) return;
  struct timespec ts = {(time_t)ahead, (long)((ahead - (time_t)ahead) * 1e9)};
  nanosleep(&ts, NULL);
}

static void usage(void) {
  fprintf(stderr,
          "usage: radscan_sim FIRMWARE.elf [--speed X] [--report-ms N] [--geiger-hz N] "
          "[--a0-mv N] [--a1-mv N] [--rate-stdin] [--seed N] [--dead-time-us N]\n");
  exit(2);
}

static double number_arg(int argc, char** argv, int i) {
  if (i >= argc) usage();
  char* end;
  double v = strtod(argv[i], &end);
  if (*end || v < 0) usage();
  return v;
}

static void watch(pin_t pin, avr_irq_notify_t hook, void* param) {
  avr_irq_register_notify(pin_irq(pin), hook, param);
}

int main(int argc, char** argv) {
  if (argc < 2) usage();
  double speed = 1.0, report_ms = 10.0, geiger_hz = 0.0, a0_mv = 0.0, a1_mv = 0.0;
  double dead_time_us = 0.0;
  int rate_stdin = 0;
  for (int i = 2; i < argc; i += 2) {
    if (!strcmp(argv[i], "--rate-stdin")) {
      rate_stdin = 1;
      --i;  // a flag: no value follows
    } else if (!strcmp(argv[i], "--seed")) {
      rng_state = (uint64_t)number_arg(argc, argv, i + 1);
    } else if (!strcmp(argv[i], "--dead-time-us")) {
      dead_time_us = number_arg(argc, argv, i + 1);
    } else if (!strcmp(argv[i], "--speed")) {
      speed = number_arg(argc, argv, i + 1);
    } else if (!strcmp(argv[i], "--report-ms")) {
      report_ms = number_arg(argc, argv, i + 1);
    } else if (!strcmp(argv[i], "--geiger-hz")) {
      geiger_hz = number_arg(argc, argv, i + 1);
    } else if (!strcmp(argv[i], "--a0-mv")) {
      a0_mv = number_arg(argc, argv, i + 1);
    } else if (!strcmp(argv[i], "--a1-mv")) {
      a1_mv = number_arg(argc, argv, i + 1);
    } else {
      usage();
    }
  }
  if (report_ms <= 0 || (rate_stdin && geiger_hz > 0)) usage();
  setvbuf(stdout, NULL, _IOLBF, 0);

  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(argv[1], &fw) != 0) {
    fprintf(stderr, "radscan_sim: cannot read %s: %s\n", argv[1], strerror(errno));
    return 1;
  }
  strcpy(fw.mmcu, "atmega328p");
  fw.frequency = kFrequency;
  avr = avr_make_mcu_by_name(fw.mmcu);
  if (!avr) {
    fprintf(stderr, "radscan_sim: libsimavr has no atmega328p\n");
    return 1;
  }
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  avr->vcc = avr->avcc = avr->aref = 5000;
  // D2 and D3 are INT0 and INT1, never enabled; in simavr's default strict mode a low level there
  // (a STEP pin between pulses, most of the time) polls the pin every cycle, which ran the
  // simulation at 0.4x real time on a 2-core VM. Non-strict, the ATmega's behaviour for a masked
  // interrupt is the same.
  for (uint8_t i = 0; i < 2; ++i) avr_extint_set_strict_lvl_trig(avr, i, 0);
  avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0), (uint32_t)a0_mv);
  avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC1), (uint32_t)a1_mv);

  static uart_pty_t pty;
  uart_pty_init(avr, &pty);
  uart_pty_connect(&pty, '0');
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                          on_rx_byte, NULL);
  for (intptr_t i = 0; i < 2; ++i) {
    watch(kStep[i], on_step, &wheels[i]);
    watch(kDir[i], on_dir, (void*)i);
  }
  watch(kEnable, on_enable, NULL);

  report_cycles = avr_usec_to_cycles(avr, (uint32_t)(report_ms * 1000));
  avr_cycle_timer_register(avr, report_cycles, report, NULL);
  geiger_irq = pin_irq(kGeiger);
  avr_raise_irq(geiger_irq, 1);  // an idle tube output is high (open collector, pulled up)
  if (geiger_hz > 0) {
    geiger_half_period = (avr_cycle_count_t)(kFrequency / geiger_hz / 2);
    if (geiger_half_period == 0) usage();
    avr_cycle_timer_register(avr, geiger_half_period, geiger_edge, NULL);
  }
  dead_cycles = avr_usec_to_cycles(avr, (uint32_t)fmax(dead_time_us, 2 * kPulseUs));
  printf("PTY %s\n", pty.pty.slavename);

  double wall_start = wall_seconds();
  avr_cycle_count_t next_pace = 0;
  int state = cpu_Running;
  while (state != cpu_Done && state != cpu_Crashed) {
    state = avr_run(avr);
    if (avr->cycle >= next_pace) {  // once per simulated ms: the clock, the control lines
      if (speed > 0) pace(speed, wall_start);
      if (rate_stdin) read_rates();
      next_pace = avr->cycle + kFrequency / 1000;
    }
  }
  printf("X %d\n", state);
  uart_pty_stop(&pty);
  return state == cpu_Done ? 0 : 1;
}
