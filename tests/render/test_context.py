"""madview.render.context on Linux: EGL and OSMesa headless contexts, the window/existing-context
path, and the one-line errors for missing libraries (tests/test_portable.py forces the other
systems; tests/ui/test_standalone_context.py makes the standalone context under Xvfb).

These tests FAIL (not skip) when a context cannot be made; set ``MADVIEW_ALLOW_NO_GL=1`` to
skip them on a machine without Mesa. OSMesa runs in a subprocess: EGL and OSMesa share Mesa's
dispatch and do not switch reliably inside one process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

import moderngl  # noqa: E402

from madview.errors import RenderError  # noqa: E402
from madview.render import context as context_mod  # noqa: E402
from madview.render.context import backend_name, create_context, strategy_for  # noqa: E402

ALLOW_NO_GL = os.environ.get("MADVIEW_ALLOW_NO_GL") == "1"


def _no_gl(msg: str):
    if ALLOW_NO_GL:
        pytest.skip(f"{msg} (MADVIEW_ALLOW_NO_GL=1)")
    pytest.fail(f"{msg}; set MADVIEW_ALLOW_NO_GL=1 to skip the GL tests on a machine without Mesa")


@pytest.fixture(scope="module")
def egl_ctx():
    try:
        ctx = create_context("egl")
    except RenderError as exc:
        _no_gl(f"no EGL context: {exc}")
    yield ctx


def _clear_and_read(ctx) -> np.ndarray:
    fbo = ctx.simple_framebuffer((8, 4), components=4)
    fbo.use()
    fbo.clear(0.2, 0.4, 0.6, 1.0)
    px = np.frombuffer(fbo.read(components=4), np.uint8).reshape(4, 8, 4)
    fbo.release()
    return px


def test_egl_context(egl_ctx):
    assert backend_name(egl_ctx) == "egl"
    assert egl_ctx.version_code >= 330
    px = _clear_and_read(egl_ctx)
    assert (px == np.array([51, 102, 153, 255], np.uint8)).all()


_OSMESA_PROBE = r"""
import json, os, sys
import numpy as np
from madview.render.context import create_context, backend_name
ctx = create_context(sys.argv[1])
fbo = ctx.simple_framebuffer((8, 4), components=4)
fbo.use()
fbo.clear(0.2, 0.4, 0.6, 1.0)
px = np.frombuffer(fbo.read(components=4), np.uint8).reshape(-1, 4)
print(json.dumps({"backend": backend_name(ctx), "version": ctx.version_code,
                  "renderer": ctx.info["GL_RENDERER"], "px": px[0].tolist(), "uniform": bool((px == px[0]).all())}))
ctx.release()
"""


def _probe(backend: str, env_extra: dict | None = None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.update(env_extra or {})
    r = subprocess.run(
        [sys.executable, "-c", _OSMESA_PROBE, backend], capture_output=True, text=True, env=env, timeout=120
    )
    if r.returncode != 0:
        _no_gl(
            f"{backend} context failed: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}"
        )
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_osmesa_context():
    info = _probe("osmesa")
    assert info["backend"] == "osmesa"
    assert info["version"] >= 330
    assert info["px"] == [51, 102, 153, 255] and info["uniform"]


def test_auto_prefers_egl_and_env_overrides():
    assert _probe("auto")["backend"] == "egl"
    assert _probe("auto", {"MADVIEW_BACKEND": "osmesa"})["backend"] == "osmesa"


def test_existing_context_is_returned(egl_ctx):
    assert create_context(egl_ctx) is egl_ctx


def test_window_backend_uses_the_current_context(egl_ctx):
    # the EGL context is current on this thread: the "window" path wraps whatever is current
    ctx = create_context("window")
    assert backend_name(ctx) == "window"
    assert isinstance(ctx, moderngl.Context) and ctx.version_code >= 330


def test_unknown_backend_is_one_line():
    with pytest.raises(RenderError) as err:
        create_context("vulkan")
    assert "unknown render backend 'vulkan'" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "backend, package",
    [("egl", "libegl1"), ("osmesa", "libosmesa6")],
)
def test_missing_library_names_the_debian_package(monkeypatch, backend, package):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setattr(context_mod, "_find_lib", lambda names, short: None)
    with pytest.raises(RenderError) as err:
        strategy_for(backend).create()
    msg = str(err.value)
    assert (
        package in msg
        and "\n" not in msg
        and msg.startswith(f"{'EGL' if backend == 'egl' else 'OSMesa'} backend")
    )


def test_missing_libgl_for_egl(monkeypatch):
    real = context_mod._find_lib
    monkeypatch.setattr(
        context_mod, "_find_lib", lambda names, short: None if short == "GL" else real(names, short)
    )
    with pytest.raises(RenderError, match="libgl1"):
        create_context("egl")


def test_auto_without_any_library_lists_both(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setattr(context_mod, "_find_lib", lambda names, short: None)
    monkeypatch.setattr(context_mod, "_live_backends", set)  # this process holds a live EGL context
    monkeypatch.delenv("MADVIEW_BACKEND", raising=False)
    with pytest.raises(RenderError) as err:
        create_context("auto")
    assert "libegl1" in str(err.value) and "libosmesa6" in str(err.value)


_MIX = r"""
import sys
from madview.errors import RenderError
from madview.render.context import create_context
a = create_context("egl")
try:
    create_context("osmesa")
except RenderError as exc:
    print("refused:", exc)
else:
    print("accepted")
a.release()
b = create_context("osmesa")  # fine once the EGL context is gone
fbo = b.simple_framebuffer((2, 2)); fbo.use(); fbo.clear(0, 1, 0, 1)
print("after release:", list(fbo.read()[:3]))
"""


def test_egl_and_osmesa_do_not_mix_while_both_live():
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", _MIX], capture_output=True, text=True, env=env, timeout=120)
    if r.returncode != 0:
        _no_gl(f"mix probe failed: {r.stderr.strip().splitlines()[-1:] or r.returncode}")
    out = r.stdout
    assert "refused: osmesa backend: cannot run beside a live egl context" in out
    assert "after release: [0, 255, 0]" in out
