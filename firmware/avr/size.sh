#!/bin/sh
# Print the flash and RAM use of an ATmega328P ELF and fail when it does not fit an Arduino Uno:
# 32256 bytes of flash (32 KiB less the 512-byte Optiboot bootloader, boards.txt
# uno.upload.maximum_size) and 2048 bytes of SRAM, of which static data must leave room for the
# stack (at least 512 bytes here: the ISR, loop()'s frame buffers and the core's nesting).
set -eu
elf=$1
test -f "$elf" || { echo "size.sh: no such ELF: $elf" >&2; exit 1; }
avr-size -A "$elf" | awk -v flash_max=32256 -v ram_max=2048 -v stack_min=512 '
	$1 == ".text" || $1 == ".data" { flash += $2 }
	$1 == ".data" || $1 == ".bss" || $1 == ".noinit" { ram += $2 }
	END {
		printf "firmware size: flash %d / %d bytes (%.1f%%), RAM %d / %d bytes (%.1f%%) static, %d left for the stack\n", flash, flash_max, 100 * flash / flash_max, ram, ram_max, 100 * ram / ram_max, ram_max - ram
		if (flash > flash_max) { print "error: flash over the Uno limit"; exit 1 }
		if (ram_max - ram < stack_min) { print "error: under " stack_min " bytes left for the stack"; exit 1 }
	}'
