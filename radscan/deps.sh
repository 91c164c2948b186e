#!/bin/sh
# Install Debian's chromium (the report's headless-browser test renders report.html in it), when
# missing and apt-get can install it (root, or sudo without a password); else that test skips.
set -eu
command -v chromium >/dev/null 2>&1 && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
	echo "browser-deps: no apt-get here; chromium missing (the report screenshot test will skip)"
	exit 0
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
	if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
		sudo="sudo"
	else
		echo "browser-deps: not root and no password-less sudo; install chromium (test will skip)"
		exit 0
	fi
fi
echo "browser-deps: installing chromium"
$sudo apt-get update
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y chromium
