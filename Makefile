# madview: two commands on a fresh machine — `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.madview-installed
# Blender as a Python module, for the add-on's tests: its own venv, because bpy 5.0.1 pins
# numpy < 2 (madview's venv has numpy 2); the tests run it in a subprocess (docs/authoring.md)
BPY_VENV  := .venv-blender
BPY_SPEC  := bpy==5.0.1
BPY_STAMP := $(BPY_VENV)/.bpy-installed
DEB_PKGS := libegl1 libgl1 libosmesa6 xvfb xdotool chromium

.PHONY: setup system-packages gltf-validator blender-env blender-addon demo test bench lint assets clean baselines fuzz

setup: system-packages $(STAMP) gltf-validator blender-env

system-packages:
	@bash scripts/system-packages.sh $(DEB_PKGS)

# the Khronos glTF validator (npm) checks 'madview export' output in the tests
gltf-validator:
	@if command -v npm >/dev/null 2>&1; then \
	  npm ls -g gltf-validator >/dev/null 2>&1 || { echo "madview: installing the Khronos glTF validator (npm)"; \
	    npm install -g --silent gltf-validator >/dev/null 2>&1 || echo "madview: npm install -g gltf-validator failed" >&2; }; \
	else echo "madview: node/npm not found: the glTF validator test needs 'npm install -g gltf-validator'" >&2; fi

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

blender-env: $(BPY_STAMP)

$(BPY_STAMP): $(STAMP)
	@test -x $(BPY_VENV)/bin/python || $(PY) -m venv $(BPY_VENV)
	@echo "madview: installing Blender's Python module ($(BPY_SPEC), a 374 MB wheel) into $(BPY_VENV)"
	$(BPY_VENV)/bin/python -m pip install --quiet '$(BPY_SPEC)'
	@touch $(BPY_STAMP)

# the add-on as a Blender extension zip (install it with Edit > Preferences > Get Extensions > Install from Disk)
blender-addon:
	@mkdir -p dist
	rm -f dist/madview_homeworld.zip
	$(PY) -m zipfile -c dist/madview_homeworld.zip blender/__init__.py blender/blender_manifest.toml
	@echo "wrote dist/madview_homeworld.zip"

# the demo needs neither the glTF validator nor Blender: only the venv and the GL packages
demo: system-packages $(STAMP)
	$(PY) -m madview.demo_run

test: setup
	$(PY) -m pytest -q -n 2

# coverage-guided fuzzing (atheris), not part of 'make test' (which replays the saved corpus):
# one process per group, FUZZ_SECONDS each: readers; ship loading + pose + render + export; glTF
# import; mesh: a ship whose .geo is mutated, through check + pose + draw data + a 16x16 render
FUZZ_SECONDS ?= 1800
fuzz: setup
	@$(PY) -c "import atheris" 2>/dev/null || $(PY) -m pip install --quiet -e '.[fuzz]'
	@export PYTHONPATH=.; $(PY) tests/fuzz/fuzz.py readers $(FUZZ_SECONDS) & $(PY) tests/fuzz/fuzz.py ship $(FUZZ_SECONDS) & \
	  $(PY) tests/fuzz/fuzz.py gltf $(FUZZ_SECONDS) & $(PY) tests/fuzz/fuzz.py mesh $(FUZZ_SECONDS) & wait
	@ls tests/fuzz/crashes

# every benchmark's output is kept in build/bench/; the benchmark table in docs/performance.md is then
# regenerated from their BENCH lines (benchmarks/perf_table.py), never typed. Clips are cut
# to 24 frames here so that the whole run stays within a few minutes.
bench: setup
	@mkdir -p build/bench
	@for b in benchmarks/bench_*.py; do n=$$(basename $$b .py); echo "== $$b"; a=""; \
	  case $$n in bench_render) a="--frames 24";; esac; \
	  $(PY) $$b $$a > build/bench/$$n.txt 2>&1; rc=$$?; grep -v '^BENCH ' build/bench/$$n.txt; \
	  [ $$rc -eq 0 ] || { echo "$$b failed (rc=$$rc)"; exit 1; }; done
	$(PY) benchmarks/perf_table.py build/bench/bench_*.txt

# the documentation site (mkdocs-material, from the dev extras): built strictly into site/
# (every warning, a broken link or anchor among them, fails); the tests run the same build
.PHONY: docs
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --site-dir site
	@echo "madview: the docs are in site/index.html"

# ruff (lint rules and the formatter) and mypy (every module, check_untyped_defs: pyproject's [tool.mypy]); CI runs it
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

assets: setup
	$(PY) -m tools.demo_fleet --out assets/ships --lod-mistake examples/lod-mistake

baselines: setup
	MADVIEW_UPDATE_BASELINES=1 $(PY) -m pytest -q tests/render

clean:
	rm -rf $(VENV) $(BPY_VENV) build dist *.egg-info .pytest_cache .ruff_cache
