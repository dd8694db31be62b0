# madview: two commands on a fresh machine — `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.madview-installed
DEB_PKGS := libegl1 libgl1 libosmesa6 xvfb xdotool

.PHONY: setup system-packages gltf-validator demo test bench lint assets clean baselines fuzz

setup: system-packages $(STAMP) gltf-validator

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

demo: setup
	$(PY) -m madview.demo_run

test: setup
	$(PY) -m pytest -q

# coverage-guided fuzzing (atheris), not part of 'make test' (which replays the saved corpus):
# two processes, readers and ship loading + pose + render + export, FUZZ_SECONDS each
FUZZ_SECONDS ?= 1800
fuzz: setup
	@$(PY) -c "import atheris" 2>/dev/null || $(PY) -m pip install --quiet -e '.[fuzz]'
	@$(PY) tests/fuzz/fuzz.py readers $(FUZZ_SECONDS) & $(PY) tests/fuzz/fuzz.py ship $(FUZZ_SECONDS) & wait
	@ls tests/fuzz/crashes

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

lint: setup
	$(VENV)/bin/ruff check .

assets: setup
	$(PY) -m madview.demo --out assets/ships

baselines: setup
	MADVIEW_UPDATE_BASELINES=1 $(PY) -m pytest -q tests/render

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .ruff_cache
