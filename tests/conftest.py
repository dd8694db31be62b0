"""Fixtures and settings every test folder shares.

* ``shared``, ``vectors``: the ``../shared`` folder (spec and the game's ground-truth vectors).
* ``madview_cli``: ``madview_cli(*argv) -> (rc, out, err)`` in-process; ``support.run_madview``
  runs it in a subprocess.
* Hypothesis profiles: ``default`` (quick, what ``make test`` runs) and ``fuzz`` (long runs:
  ``pytest --hypothesis-profile=fuzz -m fuzz``); pick one with ``HYPOTHESIS_PROFILE``.
* Markers ``gl`` (needs an EGL/OSMesa context), ``xvfb`` (needs the private X server) and
  ``fuzz`` are set here from the fixtures a test uses, so ``-m "not gl and not xvfb"`` runs the
  rest on a machine without Mesa.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, settings

from tests import support

settings.register_profile(
    "default", max_examples=100, deadline=1000, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("fuzz", max_examples=20_000, deadline=None, suppress_health_check=list(HealthCheck))
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: fixtures that make a GL context / start Xvfb (the marker follows the fixture)
GL_FIXTURES = {"ctx", "gl_ctx", "egl_ctx", "renderer", "headless"}
XVFB_FIXTURES = {"xdisplay", "make_app"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        path = str(getattr(item, "path", ""))
        if names & XVFB_FIXTURES or f"{os.sep}ui{os.sep}" in path:
            item.add_marker(pytest.mark.xvfb)
        if names & GL_FIXTURES or f"{os.sep}render{os.sep}" in path or names & XVFB_FIXTURES:
            item.add_marker(pytest.mark.gl)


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


def pytest_configure(config):
    """A checkout whose compiled kernels (LZSS, scene, GEO scanner) are missing or older than their ``.pyx`` (a git
    worktree sharing another checkout's venv, a merge that changed the source) gets them built in
    place once, before any test, when Cython is importable here. ``pip install -e .`` builds them on a
    fresh machine (Cython comes from [build-system], not from this venv, so a broken install build is
    not hidden); tests/formats/test_lzss_kernels.py, tests/scene/test_scene_kernel.py and
    tests/formats/test_geo_kernel.py assert that they are built and in use."""
    if hasattr(config, "workerinput"):  # an xdist worker: the controller has done it
        return
    import fcntl
    import importlib.util
    import subprocess
    import sys
    import sysconfig

    pyxs = [
        support.ROOT / "madview" / "formats" / "_lzss_c.pyx",
        support.ROOT / "madview" / "_scene_c.pyx",
        support.ROOT / "madview" / "formats" / "_geo_c.pyx",
    ]
    pyxs = [p for p in pyxs if p.exists()]
    if not pyxs or importlib.util.find_spec("Cython") is None:
        return

    def fresh() -> bool:
        for pyx in pyxs:
            so = pyx.with_name(pyx.stem + sysconfig.get_config_var("EXT_SUFFIX"))
            if not (
                so.exists() and so.stat().st_mtime + 2 >= pyx.stat().st_mtime
            ):  # (copies keep whole seconds)
                return False
        return True

    with open(pyxs[0], "rb") as f:
        fcntl.flock(f, fcntl.LOCK_EX)  # two test runs in one checkout: one build
        if fresh():
            return
        r = subprocess.run(
            [sys.executable, "setup.py", "inplace"], cwd=support.ROOT, capture_output=True, text=True
        )
        if r.returncode != 0:
            print(f"conftest: building the compiled kernels failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
