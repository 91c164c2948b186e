#!/bin/sh
# Install the Debian packages of the AVR build and the simulator tests, when any is missing and
# apt-get can install them (root, or sudo without a password). Without apt-get the AVR tests skip.
set -eu
PACKAGES="gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev"
missing=""
for p in $PACKAGES; do
	dpkg-query -W -f '${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
	echo "firmware-deps: no apt-get here; missing:$missing (the AVR firmware tests will skip)"
	exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
	if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
		sudo="sudo"
	else
		echo "firmware-deps: not root and no password-less sudo; install:$missing (AVR tests will skip)"
		exit 0
	fi
fi
echo "firmware-deps: installing$missing"
$sudo apt-get update
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y $missing
