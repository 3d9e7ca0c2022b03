# coopws: `make help` lists the targets. Everything installs itself into .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
SCALE ?= default

.PHONY: help install test test-fast bench site view chromium clean

help:  ## this list
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

install: $(STAMP)  ## create .venv and install coopws with its test tools

test: $(STAMP) chromium  ## the whole suite (what CI runs)
	$(BIN)/python -m pytest -q -ra

test-fast: $(STAMP)  ## the quick loop: everything not marked slow or browser
	$(BIN)/python -m pytest -q -ra -m "not slow and not browser"

bench: $(STAMP)  ## benchmark figures (µs per path, samples/s, study times, peak memory)
	$(BIN)/python -m benchmarks.run

chromium:  ## install Debian's chromium for the browser tests when it is missing
	@command -v chromium >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

clean:  ## remove the virtual environment and build output
	rm -rf $(VENV) public build *.egg-info
