# mgslam developer entry points. Every target bootstraps .venv when it is missing.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
NATIVE_SOURCES := $(shell find csrc -name '*.cc' -o -name '*.h' 2>/dev/null) CMakeLists.txt
# The editable install maps the package's files when it is made, so a new module needs a reinstall.
PACKAGE_FILES := $(shell find src/mgslam -name '*.py' 2>/dev/null)
# System packages the native build, open3d (libusb) and the viewer's headless-browser tests and
# screenshots (chromium) need (Debian names).
SYSTEM_PACKAGES := libeigen3-dev libusb-1.0-0 chromium

.PHONY: setup build demo test test-all bench lint sanitize clean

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
	$(PIP) install -q --no-build-isolation -e ".[dev,bags,viewer,rerun]"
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

# The native core built with ASan + UBSan in build/sanitize (the installed one is untouched), then the
# native-op twin tests against it: mgslam.ops.native loads it through MGSLAM_CORE_PATH; libasan is
# preloaded into Python with libstdc++ (ASan's __cxa_throw interceptor must find it at start-up); any
# finding aborts the run. Leak checks are off (CPython never frees everything).
SANITIZE_DIR := build/sanitize
SANITIZE_TESTS ?= tests/unit/ops tests/unit/render
sanitize: setup
	$(VENV)/bin/cmake -S . -B $(SANITIZE_DIR) -G Ninja -DCMAKE_MAKE_PROGRAM=$(abspath $(VENV)/bin/ninja) \
	  -DPython_EXECUTABLE=$(abspath $(PY)) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMGSLAM_SANITIZE=ON >/dev/null
	$(VENV)/bin/cmake --build $(SANITIZE_DIR)
	MGSLAM_CORE_PATH=$$(ls $(abspath $(SANITIZE_DIR))/_core*.so) \
	  LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libstdc++.so)" \
	  ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  $(PY) -m pytest -q -p no:cacheprovider $(SANITIZE_TESTS)

clean:
	rm -rf build $(VENV) .pytest_cache
