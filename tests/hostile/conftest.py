"""Shared helpers of the hostile-input tests: the check tests' ShipFactory and a CLI runner."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "check"))


def run_cli(*args, timeout=120, cwd=None, env=None):
    """``python -m madview ARGS`` in a subprocess: (returncode, stdout, stderr)."""
    e = dict(os.environ, PYTHONPATH=str(ROOT))
    e.update(env or {})
    p = subprocess.run([sys.executable, "-m", "madview", *map(str, args)], capture_output=True, text=True,
                       timeout=timeout, cwd=cwd, env=e, errors="replace")
    return p.returncode, p.stdout, p.stderr


@pytest.fixture
def cli():
    return run_cli
