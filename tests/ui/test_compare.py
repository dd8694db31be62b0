"""madview compare: two ships or two variants side by side, one camera and one time (under Xvfb)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from madview.commands._options import parse_variant
from madview.errors import UsageError

REPO = Path(__file__).resolve().parents[2]


def test_variant_specs():
    v = parse_variant("open:gun@0.3")
    assert (v.action, v.kind, v.health) == ("open", "gun", 0.3)
    v = parse_variant("Wings_Open,lod:1,clock:16Hz,start:built")
    assert (v.anim, v.lod, v.clock, v.start) == ("Wings_Open", 1, "16", "built")
    for bad in ("open:wings", "open:gun@2", "lod:x", "clock:30", "frob:1"):
        with pytest.raises(UsageError):
            parse_variant(bad)


@pytest.fixture
def make_compare(xdisplay):
    from madview.ui.compare import CompareApp

    apps = []

    def make(*args, **kw):
        kw.setdefault("size", (900, 500))
        kw.setdefault("vsync", False)
        app = CompareApp(*args, **kw)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.close()


def test_two_variants_share_one_time_and_one_camera(make_compare, tiny_ship, tmp_path):
    app = make_compare(str(tiny_ship), a=parse_variant("open:dock@1.0"), b=parse_variant("open:dock@0.2"))
    a, b = app.state.a, app.state.b
    assert a.current_animation == "Wings_Open" and b.current_animation == "Wings_Open_Damaged"
    app.feed([("slider", "time", 0.1), ("frames", 1), ("key", "RIGHT"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert a.player.paused and b.player.paused
    # one time (float32 on each clip's own timeline)
    assert a.player.time == pytest.approx(0.1 + 1 / 30, abs=1e-6) and b.player.time == pytest.approx(
        a.player.time, abs=1e-6
    )
    shot = tmp_path / "ab.png"
    app.run(max_frames=2, screenshot=shot)
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert img.shape == (500, 900, 3)
    w, h = app.half_size()
    left, right = img[80 : h - 40, :w], img[80 : h - 40, w + 2 : 2 * w + 2]
    assert np.abs(left - right).max() > 40, "the damaged variant looks like the normal one"


def test_same_variant_both_halves_are_the_same_picture(make_compare, tiny_ship, tmp_path):
    app = make_compare(str(tiny_ship), str(tiny_ship), anim="Wings_Close")
    app.state.set_speed(0.0)  # time held: slow frames must not end the 0.2 s clip (the game stops it)
    app.feed([("drag", "left", 30, 10), ("slider", "time", 0.07), ("frames", 2)])
    app.run(until_idle=True, timeout=10)
    shot = tmp_path / "same.png"
    app.run(max_frames=2, screenshot=shot)
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    w, h = app.half_size()
    # below the titles: the two halves match (one camera, one time); rounding at most
    left, right = img[80:h, :w], img[80:h, w + 2 : 2 * w + 2]
    diff = np.abs(left - right).max(axis=2)
    assert (diff > 16).mean() < 0.001, (diff > 16).mean()
    assert left.std() > 3


def test_cli_bad_variant_is_one_line(tiny_ship):
    r = subprocess.run(
        [sys.executable, "-m", "madview", "compare", str(tiny_ship), "--b", "open:wings"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "--b" in lines[0] and "wings" in lines[0]
