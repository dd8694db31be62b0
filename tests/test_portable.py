"""Every guard on a call that belongs to one system, forced to the other systems (``sys.platform``
patched): what madview does on Windows and macOS, checked on any machine.

No GL is needed: where a context would be made, moderngl's call is replaced by one that records
it, and ``ctypes.CDLL`` by one that fails the test, so "loads no libEGL" is checked, not assumed.
"""

from __future__ import annotations

import ctypes
import io
import os
import sys
from types import SimpleNamespace

import moderngl
import pytest

from madview import demo_run
from madview.cli import build_parser
from madview.errors import RenderError
from madview.qa.snapshot import parallel
from madview.qa.snapshot import spec as snapshot_spec
from madview.render import context
from madview.ui import window

OFF_LINUX = ["win32", "darwin"]


class _FakeContext:
    """What ``moderngl.create_standalone_context`` returns, as far as madview looks at it."""

    version_code = 410

    def __init__(self) -> None:
        self.extra = None


@pytest.fixture
def no_dlopen(monkeypatch):
    """``ctypes.CDLL`` fails the test: no shared library may be loaded by name."""
    loaded: list[str] = []

    def refuse(name, *a, **k):
        loaded.append(str(name))
        raise AssertionError(f"ctypes.CDLL({name!r}) called")

    monkeypatch.setattr(ctypes, "CDLL", refuse)
    return loaded


@pytest.fixture
def standalone_calls(monkeypatch):
    calls: list[dict] = []
    monkeypatch.setattr(
        moderngl, "create_standalone_context", lambda **kw: calls.append(kw) or _FakeContext()
    )
    monkeypatch.delenv("MADVIEW_BACKEND", raising=False)
    return calls


@pytest.mark.parametrize("system", OFF_LINUX)
def test_auto_off_linux_is_the_standalone_context(monkeypatch, no_dlopen, standalone_calls, system):
    monkeypatch.setattr(sys, "platform", system)
    assert context.auto_order() == ("standalone",)
    ctx = context.create_context("auto")
    assert context.backend_name(ctx) == "standalone"
    assert standalone_calls == [{"require": 330}]
    assert no_dlopen == []


@pytest.mark.parametrize("system", ["linux", "freebsd14"])
def test_auto_on_linux_tries_egl_then_osmesa(monkeypatch, standalone_calls, system):
    monkeypatch.setattr(sys, "platform", system)
    tried = []

    def fail(self, size=(16, 16)):
        tried.append(self.name)
        raise RenderError(f"{self.name} backend: fake failure")

    monkeypatch.setattr(context.EGLStrategy, "create", fail)
    monkeypatch.setattr(context.OSMesaStrategy, "create", fail)
    monkeypatch.setattr(context, "_live_backends", set)
    with pytest.raises(RenderError) as err:
        context.create_context("auto")
    assert tried == ["egl", "osmesa"] and standalone_calls == []
    assert str(err.value) == "no headless OpenGL: egl backend: fake failure; osmesa backend: fake failure"


@pytest.mark.parametrize("system", OFF_LINUX)
@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_linux_backends_are_refused_elsewhere_in_one_line(monkeypatch, no_dlopen, system, backend):
    monkeypatch.setattr(sys, "platform", system)
    with pytest.raises(RenderError) as err:
        context.strategy_for(backend).create()
    msg = str(err.value)
    assert "only on Linux" in msg and "--backend standalone" in msg and "\n" not in msg
    assert no_dlopen == []


@pytest.mark.parametrize(
    "system, api, hint",
    [("win32", "WGL", "mesa-dist-win"), ("darwin", "CGL", "macOS 10.9"), ("linux", "GLX", "libgl1")],
)
def test_standalone_failure_says_what_to_install_there(monkeypatch, system, api, hint):
    monkeypatch.setattr(sys, "platform", system)
    monkeypatch.delenv("MADVIEW_BACKEND", raising=False)

    def fail(**kw):
        raise Exception("wglCreateContextAttribsARB failed\n  (no pixel format)")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(RenderError) as err:
        context.create_context("standalone")
    msg = str(err.value)
    assert msg.startswith(f"standalone backend: cannot create an OpenGL 3.3 core context through {api} (")
    assert hint in msg and "\n" not in msg and "(no pixel format)" in msg
    assert ("Debian" in msg) == (system == "linux")  # Debian package names only on Linux
    if system != "linux":  # auto's message is the same single cause
        with pytest.raises(RenderError, match=f"^no headless OpenGL: standalone backend: .*{api}"):
            context.create_context("auto")


def test_every_headless_command_offers_every_backend():
    parser, _ = build_parser()
    for argv in (["render", "x.shp", "-o", "x.png"], ["snapshot", "record", "s.toml", "-o", "d"]):
        for backend in context.HEADLESS_BACKENDS:
            assert parser.parse_args([*argv, "--backend", backend]).backend == backend
    assert snapshot_spec.BACKENDS == context.HEADLESS_BACKENDS
    assert context.BACKENDS == (*context.HEADLESS_BACKENDS, "window")
    assert set(context.BACKENDS) - {"auto"} == set(context._STRATEGIES)


# ---- the viewer's window ----------------------------------------------------------------------------------
_GLFW = SimpleNamespace(
    CONTEXT_VERSION_MAJOR=1,
    CONTEXT_VERSION_MINOR=2,
    OPENGL_PROFILE=3,
    OPENGL_CORE_PROFILE=30,
    OPENGL_FORWARD_COMPAT=4,
    CONTEXT_CREATION_API=5,
    NATIVE_CONTEXT_API=50,
    EGL_CONTEXT_API=51,
)


@pytest.mark.parametrize("system", ["darwin", "win32", "linux"])
def test_window_asks_for_a_forward_compatible_core_33_context(monkeypatch, system):
    """macOS makes a 3.2+ core context only when it is forward-compatible."""
    monkeypatch.setattr(sys, "platform", system)
    monkeypatch.delenv("MADVIEW_GL_API", raising=False)
    api = window.choose_gl_api("auto")
    hints = dict(window.context_hints(_GLFW, api))
    assert hints[_GLFW.CONTEXT_VERSION_MAJOR] == 3 and hints[_GLFW.CONTEXT_VERSION_MINOR] == 3
    assert hints[_GLFW.OPENGL_PROFILE] == _GLFW.OPENGL_CORE_PROFILE
    assert hints[_GLFW.OPENGL_FORWARD_COMPAT] is True
    if system != "linux":  # no EGL there: the native API (WGL, CGL), and no EGL retry
        assert api == "native" and hints[_GLFW.CONTEXT_CREATION_API] == _GLFW.NATIVE_CONTEXT_API
    assert window.egl_fallback() == (system == "linux")
    assert dict(window.context_hints(_GLFW, "egl"))[_GLFW.CONTEXT_CREATION_API] == _GLFW.EGL_CONTEXT_API


@pytest.mark.parametrize("system", OFF_LINUX)
def test_egl_in_use_reads_proc_only_on_linux(monkeypatch, system):
    opened = []

    def fake_open(path, *a, **k):
        opened.append(str(path))
        return io.StringIO("7f00 r-xp /usr/lib/x86_64-linux-gnu/libEGL.so.1\n")

    monkeypatch.setattr("builtins.open", fake_open)
    monkeypatch.setattr(sys, "platform", system)
    assert window._egl_in_use() is False and opened == []
    monkeypatch.setattr(sys, "platform", "linux")
    assert window._egl_in_use() is True and opened == ["/proc/self/maps"]


@pytest.mark.parametrize("system", OFF_LINUX)
def test_a_desktop_needs_no_display_variable(monkeypatch, system):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", system)
    assert window.display_problem() is None and demo_run.has_display()
    monkeypatch.setattr(sys, "platform", "linux")
    assert window.display_problem() == "DISPLAY is not set" and not demo_run.has_display()


def test_snapshot_jobs_without_an_affinity_mask(monkeypatch):
    """os.sched_getaffinity is Linux's: Windows and macOS count every CPU."""
    if hasattr(os, "sched_getaffinity"):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2})
        assert parallel.default_jobs() == 3
        monkeypatch.delattr(os, "sched_getaffinity")
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert parallel.default_jobs() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert parallel.default_jobs() == 1


@pytest.mark.parametrize("system", OFF_LINUX)
def test_preload_does_nothing_off_linux(monkeypatch, no_dlopen, system):
    monkeypatch.setattr(sys, "platform", system)
    assert context.preload("auto") is None
    assert no_dlopen == []


def test_preload_only_for_the_egl_backend(monkeypatch, no_dlopen):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("MADVIEW_BACKEND", raising=False)
    for backend in ("osmesa", "standalone", "window"):
        assert context.preload(backend) is None
    monkeypatch.setenv("MADVIEW_BACKEND", "osmesa")  # what auto stands for
    assert context.preload("auto") is None
    assert no_dlopen == []


@pytest.mark.linux
@pytest.mark.gl
def test_preload_on_linux_loads_egl_on_a_thread_and_a_context_follows(monkeypatch):
    monkeypatch.delenv("MADVIEW_BACKEND", raising=False)
    thread = context.preload("auto")
    assert thread is not None
    thread.join(30)
    assert not thread.is_alive()
    ctx = context.create_context("egl")
    try:
        assert context.backend_name(ctx) == "egl"
    finally:
        ctx.release()


def test_render_joins_the_gl_preload_however_it_ends(monkeypatch, capsys, tmp_path):
    """A render that fails early (a missing ship) still waits for the preload thread: a process
    that exits while another thread is inside dlopen can hang or crash in the loader."""
    import threading

    import madview.render.context as context

    joined = []

    class Loading(threading.Thread):
        def join(self, timeout=None):
            joined.append(True)
            super().join(timeout)

    def fake_preload(backend="auto"):
        t = Loading(target=lambda: None)
        t.start()
        return t

    monkeypatch.setattr(context, "preload", fake_preload)
    from madview.cli import main

    assert main(["render", str(tmp_path / "missing.shp"), "-o", str(tmp_path / "x.png")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert joined == [True]
