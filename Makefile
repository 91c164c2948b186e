# Two commands do everything on a fresh machine: `make bench` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test bench lint clean firmware firmware-deps

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: setup firmware-deps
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

clean:
	rm -rf $(VENV) build *.egg-info
