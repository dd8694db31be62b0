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
