// radscan motor board: Arduino Uno (ATmega328P, 16 MHz) driving two step/dir stepper drivers
// (NEMA 17, 200 steps per turn), counting steps for odometry, measuring battery voltage and
// current, and counting Geiger-Muller pulses. Talks to the Raspberry Pi over USB serial with the
// framed protocol of link.h / messages.h (host side: hwio/motorboard.py). The protocol logic lives
// in board.cpp so the host's g++ can test it; this file only touches the hardware.
//
// Safety: Board stops both wheels within 0.5 s of the last valid SET_SPEED (watchdog); the stepper
// drivers are disabled while stopped.
#include "board.h"
#include "link.h"

namespace {

// Pins of the CNC shield V3 the thesis robot uses: left motor in the X slot, right in the Y slot.
const uint8_t kLeftStepPin = 2;    // X.STEP
const uint8_t kLeftDirPin = 5;     // X.DIR
const uint8_t kRightStepPin = 3;   // Y.STEP
const uint8_t kRightDirPin = 6;    // Y.DIR
const uint8_t kEnablePin = 8;      // EN, low enables the drivers (A4988 / A4989)
const uint8_t kGeigerPin = 9;      // X end-stop header; pin-change interrupt, falling edge per count
const uint8_t kBatteryPin = A0;    // through a 1:3 divider
const uint8_t kCurrentPin = A1;    // ACS712-05B, 185 mV/A around Vcc/2
const bool kRightMirrored = true;  // the right motor is mounted mirrored: forward = reverse spin
const uint32_t kTickHz = 10000;    // Timer1 rate of the step generator

radscan::Board board;

// Step generator state, shared with the Timer1 interrupt.
volatile int16_t isr_left_sps = 0;
volatile int16_t isr_right_sps = 0;
volatile int32_t isr_left_steps = 0;
volatile int32_t isr_right_steps = 0;
volatile uint32_t isr_geiger = 0;

// Phase accumulator: adds |speed| each tick and steps when it passes kTickHz, so any rate up to
// kTickHz steps/s comes out evenly spaced.
inline void step_wheel(int16_t sps, uint32_t* acc, uint8_t pin, volatile int32_t* count) {
  if (sps == 0) return;
  *acc += static_cast<uint16_t>(sps < 0 ? -sps : sps);
  if (*acc < kTickHz) return;
  *acc -= kTickHz;
  digitalWrite(pin, HIGH);  // drivers need >= 1 us high; digitalWrite takes about 4 us
  digitalWrite(pin, LOW);
  *count += sps > 0 ? 1 : -1;
}

void set_directions(int16_t left, int16_t right) {
  digitalWrite(kLeftDirPin, left >= 0 ? HIGH : LOW);
  bool right_fwd = right >= 0;
  digitalWrite(kRightDirPin, (right_fwd != kRightMirrored) ? HIGH : LOW);
}

void setup_timer1() {
  noInterrupts();
  TCCR1A = 0;
  TCCR1B = _BV(WGM12) | _BV(CS11);           // CTC mode, prescaler 8: 2 MHz
  OCR1A = static_cast<uint16_t>(F_CPU / 8 / kTickHz - 1);
  TIMSK1 = _BV(OCIE1A);
  interrupts();
}

uint16_t read_millivolts() {
  return static_cast<uint16_t>(analogRead(kBatteryPin) * (5000UL * 3UL) / 1023UL);
}

int16_t read_milliamps() {
  long mv = analogRead(kCurrentPin) * 5000L / 1023L - 2500L;
  return static_cast<int16_t>(mv * 1000L / 185L);
}

}  // namespace

// D2 and D3 (INT0, INT1) carry the shield's step signals, so the Geiger input uses a pin-change
// interrupt, which fires on both edges: count the falling ones.
ISR(PCINT0_vect) {
  if (digitalRead(kGeigerPin) == LOW) ++isr_geiger;
}

ISR(TIMER1_COMPA_vect) {
  static uint32_t left_acc = 0;
  static uint32_t right_acc = 0;
  step_wheel(isr_left_sps, &left_acc, kLeftStepPin, &isr_left_steps);
  step_wheel(isr_right_sps, &right_acc, kRightStepPin, &isr_right_steps);
}

void setup() {
  pinMode(kLeftStepPin, OUTPUT);
  pinMode(kLeftDirPin, OUTPUT);
  pinMode(kRightStepPin, OUTPUT);
  pinMode(kRightDirPin, OUTPUT);
  digitalWrite(kEnablePin, HIGH);  // high before it becomes an output: no enable glitch at boot
  pinMode(kEnablePin, OUTPUT);
  pinMode(kGeigerPin, INPUT_PULLUP);
  *digitalPinToPCMSK(kGeigerPin) |= _BV(digitalPinToPCMSKbit(kGeigerPin));
  *digitalPinToPCICR(kGeigerPin) |= _BV(digitalPinToPCICRbit(kGeigerPin));
  Serial.begin(115200);
  setup_timer1();
}

void loop() {
  uint32_t now = millis();
  while (Serial.available() > 0) board.receive(static_cast<uint8_t>(Serial.read()), now);

  noInterrupts();
  int32_t left_steps = isr_left_steps;
  int32_t right_steps = isr_right_steps;
  uint32_t geiger = isr_geiger;
  interrupts();
  board.set_steps(left_steps, right_steps);
  board.set_geiger(geiger);
  board.set_battery(read_millivolts(), read_milliamps());
  board.tick(now);

  int16_t left = board.left_sps();
  int16_t right = board.right_sps();
  // direction and speed change together: a step between the two would go out with the new
  // direction but be counted with the old one
  noInterrupts();
  set_directions(left, right);
  isr_left_sps = left;
  isr_right_sps = right;
  interrupts();
  digitalWrite(kEnablePin, board.watchdog_stopped() ? HIGH : LOW);

  // write only what the serial buffer takes now, so loop() never blocks on the port
  uint8_t out[radscan::kMaxWire];
  for (;;) {
    int room = Serial.availableForWrite();
    if (room <= 0) break;
    size_t cap = static_cast<size_t>(room) < sizeof out ? static_cast<size_t>(room) : sizeof out;
    size_t n = board.take_output(out, cap);
    if (n == 0) break;
    Serial.write(out, n);
  }
}
