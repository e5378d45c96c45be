# mgslam developer entry points. Every target bootstraps .venv when it is missing.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
NATIVE_SOURCES := $(shell find csrc -name '*.cc' -o -name '*.h' 2>/dev/null) CMakeLists.txt
# The editable install maps the package's files when it is made, so a new module needs a reinstall.
PACKAGE_FILES := $(shell find src/mgslam -name '*.py' 2>/dev/null)
# System packages the native build and open3d (libusb) need (Debian names).
SYSTEM_PACKAGES := libeigen3-dev libusb-1.0-0

.PHONY: setup build demo test test-all bench lint clean

setup: $(VENV)/.setup-stamp $(VENV)/.native-stamp

$(VENV)/.setup-stamp: pyproject.toml
	@missing=""; for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "mgslam setup: installing system packages:$$missing"; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi; \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq $$missing; \
	else echo "mgslam setup: system packages present ($(SYSTEM_PACKAGES))"; fi
	@[ -x $(PY) ] || { echo "mgslam setup: creating $(VENV)"; $(PYTHON) -m venv $(VENV); }
	@echo "mgslam setup: installing torch==2.13.0 (CPU) and the build tools into $(VENV)"
	$(PIP) install -q --upgrade pip
	$(PIP) install -q "torch==2.13.0" "scikit-build-core>=0.10,<2" "nanobind>=2.4,<4" ninja "cmake>=3.26"
	@echo "mgslam setup: installing mgslam and its dependencies (editable)"
	$(PIP) install -q --no-build-isolation -e ".[dev,bags]"
	@touch $@ $(VENV)/.native-stamp

# Rebuilds the native core when a C++ source changes, and re-maps the package when a module is added.
$(VENV)/.native-stamp: $(NATIVE_SOURCES) $(PACKAGE_FILES) | $(VENV)/.setup-stamp
	@echo "mgslam setup: building the native core mgslam._core and installing the package (editable)"
	$(PIP) install -q --no-build-isolation --no-deps -e .
	@touch $@

build: setup

demo: setup
	$(VENV)/bin/mgslam demo

test: setup
	$(PY) -m pytest -q

test-all: setup
	$(PY) -m pytest -q -m ""

bench: setup
	@for script in benchmarks/[!_]*.py; do echo "== $$script"; $(PY) $$script || exit 1; done

lint: setup
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/lint-imports

clean:
	rm -rf build $(VENV) .pytest_cache
