"""What many test files need, written once: where the repo and ``../shared`` are, and CLI runners.

Import it as ``from tests import support`` (pytest puts the repo root on ``sys.path``; see
``pythonpath`` in pyproject.toml). ``tests/conftest.py`` turns the same things into fixtures.
"""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEMO_SHIPS = ROOT / "assets" / "ships" / "R1"

#: set to 1 by hand on a machine without Mesa/Xvfb to skip (not fail) the GL and viewer tests
ALLOW_NO_GL = os.environ.get("MADVIEW_ALLOW_NO_GL") == "1"


def _find_shared() -> Path:
    """``../shared`` beside the clone (CI lays it there), or ``$MADVIEW_SHARED``.

    A git worktree elsewhere finds it beside the main checkout through ``git rev-parse``'s
    common dir; nothing here names an absolute machine path.
    """
    env = os.environ.get("MADVIEW_SHARED")
    if env:
        return Path(env)
    cands = [ROOT.parent / "shared"]
    try:
        common = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--path-format=absolute", "--git-common-dir"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        if common:
            cands.append(Path(common).parent.parent / "shared")
    except (OSError, subprocess.SubprocessError):
        pass
    for cand in cands:
        if (cand / "vectors").is_dir():
            return cand
    return cands[0]


SHARED = _find_shared()
VECTORS = SHARED / "vectors"
SPEC = SHARED / "spec"


def vector(name: str) -> Path:
    """A file of ``../shared/vectors``. A module may name one at import: where the folder is
    missing, each test that uses it is marked ``shared`` and fails (tests/conftest.py)."""
    return VECTORS / name


def cli_env() -> dict[str, str]:
    """The environment for a ``python -m madview`` subprocess that runs this checkout's code."""
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def run_madview(*args, cwd=None, timeout: float = 120, env=None, input=None) -> subprocess.CompletedProcess:
    """``python -m madview ARGS`` in a subprocess (text output captured)."""
    return subprocess.run(
        [sys.executable, "-m", "madview", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env=env or cli_env(),
        input=input,
    )


def run_inprocess(capsys, *argv) -> tuple[int, str, str]:
    """``madview ARGV`` through ``madview.cli.main`` in this process: ``(exit code, stdout, stderr)``."""
    from madview import cli

    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def load_script(relpath: str) -> ModuleType:
    """A script of the repo that is not in a package (``scripts/gen_check_codes.py``,
    ``benchmarks/perf_table.py``), imported from its path."""
    path = ROOT / relpath
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec and spec.loader, f"{path}: not a Python file"
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def spec_local(ch) -> np.ndarray:
    """PLAYBACK.md §2 written out in the tests, independently of madview: the local matrix of
    channels (x, y, z, h, p, b) is [Rx(-h) Rz(p) Ry(-b) | (y, z, -x)]."""
    x, y, z, h, p, b = (float(v) for v in ch)

    def rot(a: float, i: int, j: int) -> np.ndarray:
        c, s = math.cos(a), math.sin(a)
        r = np.eye(3)
        r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
        return r

    m = np.eye(4)
    m[:3, :3] = rot(-h, 1, 2) @ rot(p, 0, 1) @ rot(-b, 2, 0)  # Rx(-h) Rz(p) Ry(-b)
    m[:3, 3] = (y, z, -x)
    return m
