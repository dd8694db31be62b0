"""The ``standalone`` backend made for real: moderngl's own hidden context, the one Windows (WGL)
and macOS (CGL) get from ``auto``. Here it is GLX on the private Xvfb, in a subprocess (a GLX
context beside this process's EGL ones would end it with an X error)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests import support

_PROBE = r"""
import json
import numpy as np
from madview.render.context import backend_name, create_context
ctx = create_context("standalone")
fbo = ctx.simple_framebuffer((8, 4), components=4)
fbo.use()
fbo.clear(0.2, 0.4, 0.6, 1.0)
px = np.frombuffer(fbo.read(components=4), np.uint8).reshape(-1, 4)
print(json.dumps({"backend": backend_name(ctx), "version": ctx.version_code,
                  "px": px[0].tolist(), "uniform": bool((px == px[0]).all())}))
"""


def test_standalone_context_clears_and_reads(xdisplay):
    env = dict(support.cli_env(), DISPLAY=xdisplay)
    r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout.strip().splitlines()[-1])
    assert info["backend"] == "standalone" and info["version"] >= 330
    assert info["px"] == [51, 102, 153, 255] and info["uniform"]


def test_render_with_the_standalone_backend(xdisplay, tmp_path):
    """`madview render --backend standalone` writes the same picture the EGL backend does."""
    ship = support.DEMO_SHIPS / "Kestrel.shp"
    env = dict(support.cli_env(), DISPLAY=xdisplay)
    outs = {}
    for backend in ("standalone", "egl"):
        out = tmp_path / f"{backend}.png"
        r = support.run_madview(
            "render", ship, "--size", "160x90", "--samples", "0", "--backend", backend, "-o", out, env=env
        )
        assert r.returncode == 0, r.stderr
        outs[backend] = out
    import numpy as np
    from PIL import Image

    a, b = (np.asarray(Image.open(outs[k]).convert("RGBA"), np.int16) for k in ("standalone", "egl"))
    assert a.shape == b.shape == (90, 160, 4)
    background = a[0, 0]
    assert (np.abs(a - background).max(axis=2) > 16).sum() > 1000  # the ship is there
    assert np.abs(a - b).max() <= 2


def test_auto_standalone_env(xdisplay):
    """MADVIEW_BACKEND=standalone chooses it through auto, as --backend does."""
    env = dict(support.cli_env(), DISPLAY=xdisplay, MADVIEW_BACKEND="standalone")
    r = subprocess.run(
        [sys.executable, "-c", "from madview.render.context import *; print(backend_name(create_context()))"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0 and r.stdout.strip() == "standalone", r.stderr
    assert os.environ.get("DISPLAY") == xdisplay
