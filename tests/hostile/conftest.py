"""Shared helpers of the hostile-input tests: a CLI runner and a private Xvfb."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args, timeout=120, cwd=None, env=None):
    """``python -m madview ARGS`` in a subprocess: (returncode, stdout, stderr)."""
    e = dict(os.environ, PYTHONPATH=str(ROOT))
    e.update(env or {})
    p = subprocess.run(
        [sys.executable, "-m", "madview", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=e,
        errors="replace",
    )
    return p.returncode, p.stdout, p.stderr


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(scope="module")
def xdisplay():
    """A private Xvfb (the viewer tests' own starter, tests/ui/conftest.py) for CLI runs of the viewer."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_ui_conftest", ROOT / "tests" / "ui" / "conftest.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    proc, display = mod._start_xvfb()
    if proc is None:
        pytest.fail(f"{display}: the viewer screenshot tests need Xvfb")
    try:
        yield display
    finally:
        proc.terminate()
        proc.wait(5)
