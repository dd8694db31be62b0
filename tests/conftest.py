"""Fixtures and settings every test folder shares.

* ``shared``, ``vectors``: the ``../shared`` folder (spec and the game's ground-truth vectors).
* ``madview_cli``: ``madview_cli(*argv) -> (rc, out, err)`` in-process; ``support.run_madview``
  runs it in a subprocess.
* Hypothesis profiles: ``default`` (quick, what ``make test`` runs) and ``fuzz`` (long runs:
  ``pytest --hypothesis-profile=fuzz -m fuzz``); pick one with ``HYPOTHESIS_PROFILE``.
* Markers, set here from the fixtures, folders and names a test uses (pyproject lists them):
  ``gl`` (needs an OpenGL 3.3 context), ``xvfb`` (the private X server), ``linux`` (Linux-only
  parts: EGL/OSMesa by name and llvmpipe's baselines (tests/render), Xvfb, Debian's chromium,
  the bpy venv (tests/blender), /proc), ``shared`` (``../shared``: the spec and the game's
  vectors, not in the repository) and ``fuzz``. Off Linux, ``-m "not linux and not shared"``
  (and ``not gl`` where no context can be made) runs the rest: .github/workflows/ci.yml.
  A selected test whose part is missing FAILS, never skips (``MADVIEW_ALLOW_NO_GL=1`` skips the
  GL and viewer tests instead, by hand).
"""

from __future__ import annotations

import os
import types
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from tests import support

settings.register_profile(
    "default", max_examples=100, deadline=1000, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("fuzz", max_examples=20_000, deadline=None, suppress_health_check=list(HealthCheck))
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: fixtures that make a GL context / start Xvfb / need a Linux-only tool / read ../shared
#: (the marker follows the fixture)
GL_FIXTURES = {"ctx", "gl_ctx", "egl_ctx", "renderer", "headless"}
XVFB_FIXTURES = {"xdisplay", "make_app"}
LINUX_FIXTURES = {"browser"}  # Debian's chromium (tests/snapshot/test_report.py)
SHARED_FIXTURES = {"shared", "vectors"}
#: folders whose every test needs Linux: render (EGL/OSMesa named, images compared with what
#: Mesa's llvmpipe drew) and blender (the bpy venv)
LINUX_FOLDERS = ("render", "blender")
#: support's names for ../shared (support.vector(...), support.VECTORS, support.SHARED)
SHARED_NAMES = {"vector", "VECTORS", "SHARED"}


def _in_shared(value: object) -> bool:
    values = value if isinstance(value, list | tuple) else (value,)
    return any(isinstance(v, Path) and v.is_relative_to(support.SHARED) for v in values)


def _names(code: types.CodeType) -> set[str]:
    """The global and attribute names a function's code (and the code nested in it) reads."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _reads_shared(func: object) -> bool:
    """Whether ``func`` names ../shared: support's names, or a global of its module that holds
    a path in it (``CONFORMANCE = support.vector(...)`` at the top of a test module)."""
    code = getattr(func, "__code__", None)
    if code is None:
        return False
    module = getattr(func, "__globals__", {})
    held = {k for k, v in module.items() if _in_shared(v)}
    return bool(_names(code) & (SHARED_NAMES | held))


def _needs_shared(item: pytest.Item, names: set[str]) -> bool:
    if names & SHARED_FIXTURES:
        return True
    params = getattr(getattr(item, "callspec", None), "params", {})
    if any(_in_shared(v) for v in params.values()):
        return True
    fixturedefs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
    funcs = [getattr(item, "function", None)] + [d.func for defs in fixturedefs.values() for d in defs]
    return any(_reads_shared(f) for f in funcs)


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        path = Path(str(getattr(item, "path", "")))
        parts = (
            path.relative_to(config.rootpath).parts if path.is_relative_to(config.rootpath) else path.parts
        )
        if names & XVFB_FIXTURES or "ui" in parts:
            item.add_marker(pytest.mark.xvfb)
        if names & GL_FIXTURES or "render" in parts or names & XVFB_FIXTURES:
            item.add_marker(pytest.mark.gl)
        if item.get_closest_marker("xvfb") or names & LINUX_FIXTURES or set(LINUX_FOLDERS) & set(parts):
            item.add_marker(pytest.mark.linux)
        if _needs_shared(item, names):
            item.add_marker(pytest.mark.shared)


def pytest_runtest_setup(item):
    """A test that needs ../shared fails (never skips) where it is missing."""
    if item.get_closest_marker("shared") and not support.VECTORS.is_dir():
        pytest.fail(
            f"{support.VECTORS} not found: this test needs ../shared beside the clone (or MADVIEW_SHARED)"
        )


@pytest.fixture(scope="session")
def shared():
    assert support.SHARED.is_dir(), f"{support.SHARED} not found: make test needs ../shared beside the clone"
    return support.SHARED


@pytest.fixture(scope="session")
def vectors(shared):
    return support.VECTORS


@pytest.fixture
def madview_cli(capsys):
    def run(*argv):
        return support.run_inprocess(capsys, *argv)

    return run
