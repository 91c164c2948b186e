# Two commands do everything on a fresh machine: `make bench` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test bench lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

test: setup
	$(PY) -m pytest

bench: setup
	$(PY) -m benchmarks thesis

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy covplan trajopt localize hwio benchmarks

clean:
	rm -rf $(VENV) build *.egg-info
