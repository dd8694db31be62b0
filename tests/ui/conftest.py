"""Viewer tests run under a private Xvfb, started here and stopped at the end of the session.

Without Xvfb the GL tests *fail* (the viewer is a product feature, not an optional
extra); set ``MADVIEW_ALLOW_NO_GL=1`` to skip them instead.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

# a checkout whose venv lacks 'pip install -e .' (plain `pytest`, not `python -m pytest`)
if importlib.util.find_spec("madview") is None:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

ALLOW_NO_GL = os.environ.get("MADVIEW_ALLOW_NO_GL") == "1"


def _start_xvfb():
    exe = shutil.which("Xvfb")
    if exe is None:
        return None, "Xvfb is not installed (apt-get install xvfb)"
    r, w = os.pipe()
    try:
        proc = subprocess.Popen(
            [exe, "-displayfd", str(w), "-screen", "0", "1600x1000x24", "-nolisten", "tcp", "-noreset"],
            pass_fds=(w,),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    finally:
        os.close(w)
    number = b""
    deadline = time.monotonic() + 10
    with os.fdopen(r, "rb") as fh:
        while time.monotonic() < deadline and not number.endswith(b"\n"):
            ch = fh.read(1)
            if not ch:
                break
            number += ch
    if not number.strip():
        proc.kill()
        proc.wait()
        return None, "Xvfb did not start"
    return proc, f":{number.decode().strip()}"


@pytest.fixture(scope="session")
def xdisplay():
    """The DISPLAY of a private Xvfb for this test session (set in os.environ while it runs)."""
    proc, display = _start_xvfb()
    if proc is None:
        if ALLOW_NO_GL:
            pytest.skip(f"{display}; MADVIEW_ALLOW_NO_GL=1")
        pytest.fail(f"{display}: the viewer tests need it (set MADVIEW_ALLOW_NO_GL=1 to skip them)")
    old = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = display
    try:
        yield display
    finally:
        if old is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = old
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def make_app(xdisplay):
    """``make_app(ship=None, **kw)`` -> a started App, closed after the test."""
    from madview.ui.app import App

    apps = []

    def make(ship=None, **kw):
        kw.setdefault("size", (800, 500))
        kw.setdefault("vsync", False)
        app = App(ship, **kw)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.close()
