#!/bin/sh
# Install the Debian packages given after LABEL when any is missing and apt-get can install them
# (root, or sudo without a password). Otherwise say what is missing and exit 0: the tests that
# need them skip. Usage: sh scripts/apt-deps.sh LABEL PACKAGE...
set -eu
label=$1
shift
missing=""
for p in "$@"; do
	dpkg-query -W -f '${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
	echo "$label: no apt-get here; missing:$missing (the tests that need them will skip)"
	exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
	if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
		sudo="sudo"
	else
		echo "$label: not root and no password-less sudo; install:$missing (their tests will skip)"
		exit 0
	fi
fi
echo "$label: installing$missing"
$sudo apt-get update
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y $missing
