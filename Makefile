# Spread-and-Pick station: `make demo` and `make test` set everything up and run.
# Each room adds its own build and native tests through a fragment (*/<room>.mk)
# that appends to BUILD_TARGETS and NATIVE_TEST_TARGETS.
SHELL := /bin/bash
.DEFAULT_GOAL := help
VENV ?= .venv
PY := $(VENV)/bin/python
BUILD ?= build
PYTHON_BASE ?= $(shell command -v python3.11 || command -v python3)
APT_PKGS := build-essential cmake pkg-config python3-venv python3-dev \
	gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libelf-dev \
	googletest libgtest-dev clang libclang-rt-14-dev
BUILD_TARGETS :=
NATIVE_TEST_TARGETS :=

include $(wildcard protocol/*.mk firmware/*.mk sim/emulator/*.mk)

.PHONY: help deps venv setup build native-test pytest lint test demo experiments clean

help:
	@echo "make demo         set up, then run a simulated station picking target masses"
	@echo "make test         set up, then run every test (C, firmware, emulator, Python)"
	@echo "make experiments  the paper's full experiments in simulation (long)"

# Debian packages: installed when missing if we are root, otherwise the exact apt line.
deps:
	@missing=""; for p in $(APT_PKGS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  else \
	    echo "missing Debian packages; run as root:"; \
	    echo "  sudo apt-get install -y$$missing"; exit 1; \
	  fi; \
	fi

venv: $(VENV)/.stamp
$(VENV)/.stamp: pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON_BASE) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	@touch $@

setup: deps venv

# Make caches what it finds in a directory the first time it looks, so Arduino core sources
# that `deps` installs during this run stay "missing" to it (a fresh machine failed with
# "No rule to make target .../core/wiring.o"). Everything that builds therefore runs in a
# second make, started after setup.
ifndef SNP_SETUP_DONE
build native-test pytest test demo experiments: setup
	@$(MAKE) --no-print-directory SNP_SETUP_DONE=1 $@
else
build: $(BUILD_TARGETS)

native-test: build $(NATIVE_TEST_TARGETS)

pytest: build
	$(PY) -m pytest -q --durations=15   # the slowest tests, to keep the suite inside its budget

test: native-test pytest lint

demo: build
	$(VENV)/bin/snp demo

experiments: build
	$(PY) -m pytest -q -m slow
endif

lint: venv
	$(VENV)/bin/ruff check host sim protocol tests

clean:
	rm -rf $(BUILD)
