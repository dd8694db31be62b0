"""Screenshot regression tests: every demo ship at the start, middle and end of each animation.

Metric: madview.qa.imagecompare (a pixel differs when its largest channel
difference exceeds 16; an image passes when at most 0.05 % of its pixels
differ). A failure writes NAME.actual.png, NAME.expected.png and NAME.diff.png
to tests/_failures/. Regenerate deliberately: ``make baselines``
(MADVIEW_UPDATE_BASELINES=1). GL is required: no skipping.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from madview.qa.imagecompare import check_baseline, compare_images
from madview.render.headless import Headless
from madview.resources import assets_dir
from madview.scenario import Scenario, clip_duration
from madview.ship import load_ship

BASELINES = Path(__file__).resolve().parent.parent / "baselines"
SIZE = (320, 180)
SHIPS = ["Kestrel", "Halberd", "Bastion", "Lantern"]


def _ship(name):
    return load_ship(assets_dir() / "ships" / "R1" / f"{name}.shp")


def _cases():
    out = []
    for name in SHIPS:
        ship = _ship(name)
        for a in ship.mad.animations:
            out.append((name, a.name))
    return out


@pytest.fixture(scope="module")
def hl():
    h = Headless(backend="egl")
    yield h
    h.close()


@pytest.mark.parametrize("ship_name,anim", _cases())
def test_demo_ship_animation_matches_baselines(hl, ship_name, anim):
    ship = _ship(ship_name)
    sc = Scenario(anim=anim)
    dur = clip_duration(ship, sc)
    times = [0.0, dur / 2, dur]
    imgs = hl.images(ship, sc, times, size=SIZE, frame_over_times=[0.0, dur / 4, dur / 2, 3 * dur / 4, dur])
    for label, img in zip(("start", "middle", "end"), imgs):
        assert img.shape == (SIZE[1], SIZE[0], 4)
        check_baseline(img, BASELINES / f"demo_{ship_name}_{anim}_{label}.png")
    # the animation visibly moves something between start and middle
    assert not compare_images(imgs[0], imgs[1]).ok, f"{ship_name} {anim}: start and middle look the same"


def test_renders_are_byte_identical_run_after_run(hl):
    ship = _ship("Kestrel")
    sc = Scenario(anim="Wings_Open")
    a = hl.images(ship, sc, [0.7], size=SIZE)[0]
    b = hl.images(ship, sc, [0.7], size=SIZE)[0]
    assert np.array_equal(a, b)


def test_bare_mad_and_bare_geo_render(hl):
    mad = load_ship(assets_dir() / "ships" / "R1" / "Kestrel.mad")
    assert mad.markers_only
    img = hl.images(mad, Scenario(anim="Wings_Open"), [0.5], size=SIZE)[0]
    check_baseline(img, BASELINES / "demo_bare_mad_Kestrel.png")
    geo = load_ship(assets_dir() / "ships" / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo")
    assert geo.mad is None
    img = hl.images(geo, Scenario(), [0.0], size=SIZE)[0]
    check_baseline(img, BASELINES / "demo_bare_geo_Kestrel.png")
