# Builds the motor-board sketch (../radscan_motor) for the Arduino Uno (ATmega328P, 16 MHz) with
# avr-gcc and the Debian Arduino AVR core, and the libsimavr harness (../simavr) that runs it.
#   make -C firmware/avr [BUILD=dir]   ->  $(BUILD)/radscan_motor.elf, .hex, sizes; radscan_sim
# avr-gcc is version 5 on Debian 12: C++11, no STL, no exceptions, no heap in our code.
BUILD ?= ../../build/avr
ARDUINO ?= /usr/share/arduino/hardware/arduino/avr
CORE := $(ARDUINO)/cores/arduino
VARIANT := $(ARDUINO)/variants/standard
SKETCH := ../radscan_motor
SIM := ../simavr

MCU := atmega328p
F_CPU := 16000000L
CC := avr-gcc
CXX := avr-g++
# the flags of the Arduino IDE's Uno build, minus LTO (not needed at this size)
CPPFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
	-I$(CORE) -I$(VARIANT) -I$(SKETCH)
COMMON := -Os -g -ffunction-sections -fdata-sections -MMD
CFLAGS := $(COMMON) -std=gnu11
CXXFLAGS := $(COMMON) -std=gnu++11 -fno-exceptions -fno-rtti -fno-threadsafe-statics
# our files must be warning-free; the Arduino core is compiled as shipped
OURFLAGS := -Wall -Wextra -Werror
LDFLAGS := -mmcu=$(MCU) -Os -Wl,--gc-sections

CORE_SRC := $(wildcard $(CORE)/*.c $(CORE)/*.cpp $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_SRC))
SKETCH_OBJ := $(BUILD)/sketch/radscan_motor.ino.o $(BUILD)/sketch/board.cpp.o \
	$(BUILD)/sketch/link.cpp.o
ELF := $(BUILD)/radscan_motor.elf

.PHONY: all sizes clean
all: $(ELF) $(BUILD)/radscan_motor.hex $(BUILD)/radscan_sim sizes

$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@
# WString.cpp of core 1.8.7 needs C++11's DECIMAL_DIG, which avr-gcc 5's <float.h> only defines for C
$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(@D)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) -DDECIMAL_DIG=__DECIMAL_DIG__ -c $< -o $@
$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) -x assembler-with-cpp -c $< -o $@
$(BUILD)/core.a: $(CORE_OBJ)
	rm -f $@
	avr-ar rcs $@ $^

# the .ino is C++ with Arduino.h included first, as the IDE compiles it
$(BUILD)/sketch/radscan_motor.ino.o: $(SKETCH)/radscan_motor.ino
	@mkdir -p $(@D)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) $(OURFLAGS) -x c++ -include Arduino.h -c $< -o $@
$(BUILD)/sketch/%.cpp.o: $(SKETCH)/%.cpp
	@mkdir -p $(@D)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) $(OURFLAGS) -c $< -o $@

$(ELF): $(SKETCH_OBJ) $(BUILD)/core.a
	$(CC) $(LDFLAGS) $(SKETCH_OBJ) $(BUILD)/core.a -lm -o $@
$(BUILD)/radscan_motor.hex: $(ELF)
	avr-objcopy -O ihex -R .eeprom $< $@

sizes: $(ELF)
	./size.sh $<

# the simulator harness is host code against libsimavr (Debian: simavr, libsimavr-dev, libelf-dev)
SIM_PKGS := simavr simavrparts
$(BUILD)/radscan_sim: $(SIM)/radscan_sim.c
	@mkdir -p $(@D)
	gcc -std=gnu11 -O2 -Wall -Wextra -Werror $$(pkg-config --cflags $(SIM_PKGS)) $< -o $@ \
		$$(pkg-config --libs $(SIM_PKGS)) -lelf -lpthread -lutil -lm

clean:
	rm -rf $(BUILD)

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
