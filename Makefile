# Two commands do everything on a fresh machine: `make bench` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test bench lint clean firmware firmware-deps browser-deps

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: setup firmware-deps browser-deps lint
	$(PY) -m pytest

bench: setup
	$(PY) -m benchmarks thesis

# every package of the project that exists (radmap and radscan join when they do)
PACKAGES := $(wildcard covplan trajopt localize hwio radmap radscan benchmarks)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy $(PACKAGES)

# the motor-board firmware for the Arduino Uno and its simulator harness (firmware/avr/Makefile)
firmware: firmware-deps
	$(MAKE) -C firmware/avr

# Debian packages of the AVR build and the simavr tests, installed only when missing
firmware-deps:
	@sh firmware/avr/deps.sh

# Debian's Chromium for the web app's browser tests (Playwright drives it; no browser is
# downloaded), installed only when missing and apt-get can (root, or sudo without a password)
browser-deps:
	@command -v chromium >/dev/null 2>&1 || { \
	  s=""; [ "$$(id -u)" -eq 0 ] || s="sudo -n"; \
	  command -v apt-get >/dev/null 2>&1 && $$s true 2>/dev/null && \
	  $$s apt-get update && DEBIAN_FRONTEND=noninteractive $$s apt-get install -y chromium; \
	} || echo "browser-deps: no chromium (apt-get install chromium); the browser tests will skip"

clean:
	rm -rf $(VENV) build *.egg-info
