# Street Asset Geotagger: set-up, tests, demo, plugin installation.
# `make demo` and `make test` do their own set-up (apt packages and pinned pip packages)
# when needed; a second run finds everything in place and goes straight to work.

SHELL := /bin/bash
PYTHON ?= /usr/bin/python3
PLUGIN := street_asset_geotagger
PYTAG := $(shell $(PYTHON) -c 'import sys; print("python%d.%d" % sys.version_info[:2])' 2>/dev/null || echo python3)
DEPS_DIR := .deps/$(PYTAG)
# what only the tests use (requirements-test.txt); test/conftest.py puts it on GEOTAGGER_DEPS
TEST_DEPS_DIR := .deps/test-$(PYTAG)
# The pins for this Python, as dependencies.requirements_file picks them: requirements-pyXY.txt
# where there is one (3.13: Debian 13, numpy 2), else requirements.txt (3.11: Debian 12, numpy 1.24).
PYXY := $(subst .,,$(subst python,py,$(PYTAG)))
REQUIREMENTS := $(firstword $(wildcard requirements-$(PYXY).txt) requirements.txt)
TEST_REQUIREMENTS := $(firstword $(wildcard requirements-test-$(PYXY).txt) requirements-test.txt)
BUILD := .build
# Debian 12's /usr/bin/qgis_process wrapper passes --noversioncheck, which 3.22 rejects: use the binary.
QGIS_PROCESS ?= $(shell command -v qgis_process.bin 2>/dev/null || command -v qgis_process 2>/dev/null || echo qgis_process.bin)
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
APT_PACKAGES := qgis python3-qgis qgis-providers python3-pip python3-numpy python3-scipy \
	python3-pyproj python3-shapely python3-pytest python3-matplotlib python3-pil xvfb git chromium
QGIS_PROFILE_DIR ?= $(HOME)/.local/share/QGIS/QGIS3/profiles/default
PYTEST_ARGS ?=

export QT_QPA_PLATFORM ?= offscreen

.PHONY: all system deps test-deps lint test test-lts lts-rootfs demo bench mutation dask-worker package install-plugin uninstall-plugin clean

all: test

# System packages: QGIS and the scientific Python it is built with (never pip's numpy).
system: $(BUILD)/system-$(PYTAG).stamp
$(BUILD)/system-$(PYTAG).stamp:
	@mkdir -p $(BUILD)
	@if $(PYTHON) -c 'import qgis.core, numpy, scipy, pyproj, shapely, pytest, pip, PIL' 2>/dev/null \
	    && command -v $(QGIS_PROCESS) >/dev/null && command -v chromium >/dev/null && command -v git >/dev/null; then \
	  echo "QGIS and its Python packages are installed."; \
	else \
	  echo "Installing QGIS and Python packages with apt-get…"; \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $(APT_PACKAGES); \
	fi
	@touch $@

# Pinned pip packages, hash-checked and without dependencies, into the checkout's .deps, unless
# the folders named by GEOTAGGER_DEPS already hold them (a second clone, CI caches).
deps: $(DEPS_DIR)/.installed
$(DEPS_DIR)/.installed: $(REQUIREMENTS) $(BUILD)/system-$(PYTAG).stamp
	@mkdir -p $(DEPS_DIR)
	@if [ -n "$$GEOTAGGER_DEPS" ] && $(PYTHON) -c 'import dependencies, sys; sys.exit(bool(dependencies.missing()))' 2>/dev/null; then \
	  echo "The pinned packages are in GEOTAGGER_DEPS=$$GEOTAGGER_DEPS."; \
	else \
	  $(PYTHON) -m pip install --quiet --disable-pip-version-check --no-deps --upgrade --require-hashes \
	    --target $(DEPS_DIR) -r $(REQUIREMENTS); \
	fi
	@touch $@

# Optional packages the tests need (onnxruntime for detectobjects, onnx to build a test model).
test-deps: $(TEST_DEPS_DIR)/.installed
$(TEST_DEPS_DIR)/.installed: $(TEST_REQUIREMENTS) $(BUILD)/system-$(PYTAG).stamp
	$(PYTHON) -m pip install --quiet --disable-pip-version-check --no-deps --upgrade --require-hashes \
	  --target $(TEST_DEPS_DIR) -r $(TEST_REQUIREMENTS)
	@touch $@

# The lint rules of ruff.toml, with ruff pinned and hash-checked (requirements-lint.txt) in .build/lint.
LINT_DIR := $(BUILD)/lint
lint: $(LINT_DIR)/.installed
	PYTHONPATH=$(LINT_DIR) $(PYTHON) -m ruff check .
$(LINT_DIR)/.installed: requirements-lint.txt $(BUILD)/system-$(PYTAG).stamp
	$(PYTHON) -m pip install --quiet --disable-pip-version-check --no-deps --upgrade --require-hashes \
	  --target $(LINT_DIR) -r requirements-lint.txt
	@touch $@

# pytest exits 5 when it ran no test: that fails here as any other failure does.
test: system deps test-deps
	$(PYTHON) -m pytest -q -p no:cacheprovider test $(PYTEST_ARGS)

# The same suite on QGIS 3.40 LTR (Debian 13 "trixie", Python 3.13, numpy 2), in a chroot built
# once with debootstrap under .build/trixie (needs root; see README for how long the first build
# takes): `make test` runs inside it with Debian 13's /usr/bin/python3, its pins in .deps/python3.13.
lts-rootfs:
	tools/lts_chroot.sh build
test-lts: lts-rootfs
	tools/lts_chroot.sh run make test PYTHON=/usr/bin/python3 PYTEST_ARGS='$(PYTEST_ARGS)'

# DEMO_ARGS: e.g. "--panoramas 6" for a shorter street (demo/run_demo.py --help).
DEMO_ARGS ?=
demo: system deps
	$(PYTHON) demo/run_demo.py --qgis-process "$(QGIS_PROCESS)" $(DEMO_ARGS)

bench: system deps
	$(PYTHON) bench/bench_triangulate.py
	$(PYTHON) bench/bench_triangulate_algorithm.py
	$(PYTHON) bench/bench_map_prior.py
	$(PYTHON) bench/bench_importdetections.py

# Mutation testing of the core modules (cosmic-ray, in a venv of its own; not in CI: it takes
# hours). It mutates the checkout's files in place while it runs. Scores: README.
MUTATION_VENV := $(BUILD)/mutation-venv
mutation: system deps
	@[ -x $(MUTATION_VENV)/bin/cosmic-ray ] || { python3 -m venv $(MUTATION_VENV) && \
	  $(MUTATION_VENV)/bin/pip install --quiet cosmic-ray==8.9.0; }
	$(MUTATION_VENV)/bin/python tools/mutation.py --python $(PYTHON) $(MUTATION_ARGS)

# The ZIP for QGIS's "Install from ZIP" (dist/street_asset_geotagger-<version>.zip).
package:
	$(PYTHON) tools/package.py

# Link the plugin into the QGIS user profile and enable it for QGIS and qgis_process.
install-plugin: system deps
	@mkdir -p "$(QGIS_PROFILE_DIR)/python/plugins"
	@ln -sfn "$(CURDIR)" "$(QGIS_PROFILE_DIR)/python/plugins/$(PLUGIN)"
	@out=$$($(QGIS_PROCESS) plugins enable $(PLUGIN) 2>&1) || echo "$$out" | grep -q "already enabled" || \
	  { echo "$$out"; echo "qgis_process could not enable the plugin"; exit 1; }
	@$(QGIS_PROCESS) list 2>/dev/null | grep -q "geotagger:triangulate" || \
	  { echo "the geotagger provider did not load in qgis_process"; exit 1; }
	@echo "Installed: $(QGIS_PROFILE_DIR)/python/plugins/$(PLUGIN) → $(CURDIR), enabled."

uninstall-plugin:
	-@$(QGIS_PROCESS) plugins disable $(PLUGIN) >/dev/null 2>&1
	rm -f "$(QGIS_PROFILE_DIR)/python/plugins/$(PLUGIN)"

clean:
	@! grep -qs " $(CURDIR)/$(BUILD)/" /proc/mounts || \
	  { echo "mounts under $(BUILD)/ (an interrupted make test-lts?): umount them first"; exit 1; }
	rm -rf --one-file-system $(BUILD) demo/out dist .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

# A Dask worker that runs the plugin's tiles for a cluster (README, "Tiles on Dask"): QGIS's
# Python with the plugin package and its pinned packages on its path. SCHEDULER=tcp://host:8786;
# WORKER_ARGS: any `dask worker` option, e.g. "--nworkers 4 --nthreads 1".
SCHEDULER ?=
WORKER_ARGS ?=
dask-worker: system deps
	@[ -n "$(SCHEDULER)" ] || { echo "Say which scheduler: make dask-worker SCHEDULER=tcp://host:8786"; exit 2; }
	PYTHONPATH="$$($(PYTHON) -c 'import sys; sys.path.insert(0, "tools"); import bootstrap; print(bootstrap.plugins_folder())')" \
	  $(PYTHON) -m $(PLUGIN).dask_worker $(SCHEDULER) $(WORKER_ARGS)
