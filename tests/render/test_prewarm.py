"""The GL pipeline made on a second thread (``madview.render.prewarm.Prewarmed``) draws the very
pixels of one made on the calling thread, and falls back to the caller's own when it cannot be
made that way. GL is required (EGL): no skipping.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest

from madview.model import SceneData
from madview.render.capture import render_frames
from madview.render.offscreen import Offscreen
from madview.render.prewarm import Prewarmed
from madview.resources import assets_dir
from madview.scenario import Scenario, frames
from madview.ship import load_ship

SIZE = (320, 180)

pytestmark = pytest.mark.gl


@pytest.fixture(scope="module")
def kestrel():
    ship = load_ship(assets_dir() / "ships" / "R1" / "Kestrel.shp")
    scene = SceneData.from_ship(ship)
    poses = np.stack([f.pose.world for f in frames(ship, Scenario(anim="Wings_Open"), [0.75])])
    return scene, poses


def _png_pixels(path):
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


@pytest.mark.parametrize("samples,fxaa", [(4, False), (0, False), (0, True)])
def test_prewarmed_pipeline_draws_the_same_pixels(tmp_path, kestrel, samples, fxaa):
    scene, poses = kestrel
    pre = Prewarmed("egl", lambda: (samples, fxaa, SIZE))
    off = pre.take()
    assert isinstance(off, Offscreen), "EGL is there: the pipeline must be made on the second thread"
    assert off._renderer is not None  # shaders and framebuffers were made there too
    res = render_frames(
        scene, poses, tmp_path / "pre.png", size=SIZE, backend=off, samples=samples, fxaa=fxaa
    )
    assert off.ctx is None  # render_frames closed it
    ref = render_frames(
        scene, poses, tmp_path / "ref.png", size=SIZE, backend="egl", samples=samples, fxaa=fxaa
    )
    a, b = _png_pixels(res.paths[0]), _png_pixels(ref.paths[0])
    assert (a.sum(2) > 0).mean() > 0.01
    assert np.array_equal(a, b), f"{(a != b).any(2).sum()} pixels differ"


def test_a_prewarmed_object_is_taken_by_render_frames(tmp_path, kestrel):
    scene, poses = kestrel
    pre = Prewarmed("egl", lambda: (0, False, SIZE))
    render_frames(scene, poses, tmp_path / "a.png", size=SIZE, backend=pre, samples=0)
    assert pre.take() is None  # handed over once, then nothing is left to take or leak


def test_settings_that_raise_make_nothing_and_the_caller_makes_its_own(tmp_path, kestrel):
    scene, poses = kestrel

    def bad():
        raise ValueError("no such size")

    pre = Prewarmed("egl", bad)
    assert pre.take() is None
    pre = Prewarmed("egl", bad)
    res = render_frames(scene, poses, tmp_path / "b.png", size=SIZE, backend=pre, samples=0)
    assert res.paths and (tmp_path / "b.png").stat().st_size > 0


def test_osmesa_is_not_made_on_a_thread():
    before = threading.active_count()
    pre = Prewarmed("osmesa", lambda: (0, False, SIZE))
    assert threading.active_count() == before
    assert pre.take() is None and pre.backend == "osmesa"


def test_discard_releases_what_was_not_taken():
    pre = Prewarmed("egl", lambda: (4, False, SIZE))
    pre._thread.join()
    off = pre._off
    assert off is not None and off.ctx is not None
    pre.discard()
    assert off.ctx is None and pre.take() is None
