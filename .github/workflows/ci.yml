# Lint and tests on Linux, Windows and macOS, Python 3.11 and 3.13.
#
# Linux runs everything, as `make test` does: Mesa's EGL/OSMesa (llvmpipe), the private Xvfb,
# chromium, the bpy venv, the glTF validator. Windows and macOS run what needs none of those
# Linux-only parts (marker `linux`, set in tests/conftest.py), and the GL tests (marker `gl`) only
# where the runner can make an OpenGL 3.3 context (moderngl's standalone context: WGL, CGL).
#
# `../shared` (the spec and the game's ground-truth vectors) is not in the repository and does not
# exist on GitHub: its tests (marker `shared`) are deselected everywhere here. They run where
# ../shared lies beside the clone (`make test`; they fail, not skip, when it is missing).
name: ci

on:
  push:
  pull_request:

permissions:
  contents: read

jobs:
  test:
    name: ${{ matrix.os }} / Python ${{ matrix.python }}
    runs-on: ${{ matrix.os }}
    strategy:
      fail-fast: false
      matrix:
        os: [ubuntu-latest, windows-latest, macos-latest]
        python: ["3.11", "3.13"]
    env:
      PYTHONUTF8: "1"
    steps:
      - name: Keep the files' bytes on Windows (no CRLF in assets, corpus and sources)
        if: runner.os == 'Windows'
        run: git config --global core.autocrlf false
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          # 3.11 as well everywhere: Blender's Python module (bpy 5.0.1, the add-on's tests on
          # Linux) is built for 3.11 only
          python-version: |
            3.11
            ${{ matrix.python }}

      # ---- Linux: everything, through the Makefile ------------------------------------------
      - name: System packages (Mesa EGL/OSMesa, Xvfb, xdotool)
        if: runner.os == 'Linux'
        run: |
          sudo apt-get update -qq
          sudo apt-get install -y -qq libegl1 libgl1 libegl-mesa0 libosmesa6 xvfb xdotool
      - name: Blender's venv on Python 3.11
        if: runner.os == 'Linux'
        run: python3.11 -m venv .venv-blender
      - name: Set up (make setup)
        if: runner.os == 'Linux'
        run: make setup PYTHON=python${{ matrix.python }}
      - name: Lint (make lint)
        if: runner.os == 'Linux'
        run: make lint
      - name: Tests (make test)
        if: runner.os == 'Linux'
        env:
          # no ../shared on GitHub (see the top of this file)
          PYTEST_ADDOPTS: -m "not shared"
          # Ubuntu has no Debian chromium; the runner's Chrome drives the snapshot report test
          MADVIEW_CHROMIUM: /usr/bin/google-chrome
        run: make test

      # ---- Windows and macOS: the package and its dev tools, then what can run there --------
      - name: Install madview[dev]
        if: runner.os != 'Linux'
        run: python -m pip install ".[dev]"
      - name: Lint
        if: runner.os != 'Linux'
        run: |
          ruff check .
          ruff format --check .
          mypy
      - name: Can this runner make an OpenGL 3.3 context?
        if: runner.os != 'Linux'
        id: gl
        shell: bash
        run: |
          if python -c "from madview.render.context import create_context; print(create_context('auto').info['GL_RENDERER'])"; then
            echo "markers=not linux and not shared" >> "$GITHUB_OUTPUT"
          else
            echo "no OpenGL 3.3 context here: the gl tests are deselected"
            echo "markers=not linux and not shared and not gl" >> "$GITHUB_OUTPUT"
          fi
      - name: Tests
        if: runner.os != 'Linux'
        run: python -m pytest -q -n 2 -m "${{ steps.gl.outputs.markers }}"
