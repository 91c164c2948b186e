# On a fresh machine: `make scan` (the main job), `make test` and `make bench`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup scan test bench lint clean firmware firmware-deps browser-deps postgres-deps docs

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# the main job: scan the shipped default scenario (the thesis room with a simulated F-18 spill)
# and print the verdict and the report's path
scan: setup
	$(VENV)/bin/radscan scan

# Hypothesis's ci profile (derandomized, tests/conftest.py) unless CI says otherwise: the same
# examples on every run; `pytest` alone explores at random (the dev profile)
test: setup firmware-deps browser-deps postgres-deps lint
	CI=$${CI:-true} $(PY) -m pytest

bench: setup
	$(PY) -m benchmarks thesis

# the documentation site in build/docs/index.html, warnings as errors; tests/test_docs.py builds
# it too (so `make test` does) and checks that no internal link is broken
docs: setup
	$(VENV)/bin/sphinx-build -E -W --keep-going -j auto -q -b html docs build/docs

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
	@sh scripts/apt-deps.sh firmware-deps gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev

# Debian's chromium for the browser tests (report.html, report.pdf, the operator page) and
# poppler-utils (pdftotext, pdftoppm) to read the PDF back, only when missing
browser-deps:
	@sh scripts/apt-deps.sh browser-deps chromium poppler-utils

# Debian's PostgreSQL server: the records tests start their own (initdb, pg_ctl), only when missing
postgres-deps:
	@sh scripts/apt-deps.sh postgres-deps postgresql

clean:
	rm -rf $(VENV) build *.egg-info
