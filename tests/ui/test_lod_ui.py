"""Issue 27 in the viewer: the LOD selector, game mode following the camera, the still parts
highlighted (under Xvfb)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def _at(app, distance):
    """The camera moved to ``distance`` from the ship's origin, looking at it."""
    app.camera = replace(app.camera, target=np.zeros(3), distance=float(distance))
    app.run(max_frames=2)


def test_game_lod_follows_the_camera_and_highlights_the_still_wing(make_app, lod_ship, tmp_path):
    app = make_app(lod_ship, start="rest", anim="Wings_Open", size=(900, 600))
    app.state.set_speed(0.0)
    _at(app, 7.0)
    gpu0 = app.gpu
    assert app.state.lod_level == 0 and app.state.distance == pytest.approx(7.0)
    _at(app, 8.0)  # beyond sqrt(100 * 0.6) = 7.746
    assert app.state.lod_level == 1 and app.gpu is not gpu0
    assert app.gpu.scene.object_names == ["Body", "wing_L", "Wing_R"]
    gpu1 = app.gpu
    # the still wing is tinted: more red in the picture than at LOD 0's pose of the same clip
    red1 = _red(app)
    _at(app, 7.5)  # hysteresis: stays at 1
    assert app.state.lod_level == 1 and app.gpu is gpu1
    _at(app, 7.0)
    assert app.state.lod_level == 0 and app.gpu is gpu0  # the level's scene was kept
    assert _red(app) < red1
    _at(app, 8.0)
    assert app.gpu is gpu1  # and so was this one
    # the selector and the scale have script ids
    out = tmp_path / "s.json"
    app.feed([("select", "lod", "0"), ("frames", 2), ("state", str(out))])
    app.run(until_idle=True, timeout=10)
    doc = json.loads(out.read_text())
    assert (doc["lod"], doc["lod_picked"], doc["lod_drawn"], doc["still"]) == (0, False, 0, [])
    assert doc["distance"] is None and doc["camera_distance"] == pytest.approx(8.0)  # chosen: no pick
    app.feed([("select", "lod", "game"), ("slider", "lod_scale", 1.2), ("frames", 2)])
    app.run(until_idle=True, timeout=10)
    assert app.state.lod_scale == 1.2 and app.state.lod_level == 0  # out beyond sqrt(120) = 10.95 now
    _at(app, 11.0)
    assert app.state.lod_level == 1
    assert [(sp.track, sp.near) for sp in app.state.still_parts()] == [("Wing_L", "wing_L")]
    # frames after the switch: why it stays there (inside the last level's range, past bOn0's)
    lines = app.state.lod_lines()
    assert any(x.startswith("game pick: LOD 1 (d = 11 ") and "√(bOn0 · 1.2) = 10.39" in x for x in lines), (
        lines
    )


def _red(app):
    img = app.window.read_image().astype(int)[:, : int(app.panel.rect[0])]
    return int(((img[..., 0] - img[..., 1]) > 60).sum())


def test_view_script_drives_the_lod_selector(xdisplay, lod_ship, tmp_path):
    out = tmp_path / "lod.json"
    script = tmp_path / "s.txt"
    script.write_text(f"select lod 1\nslider lod_scale 0.8\nframes 2\nstate {out}\nquit\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "madview",
            "view",
            str(lod_ship),
            "--script",
            str(script),
            "--size",
            "640x400",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert (doc["lod"], doc["lod_drawn"], doc["lod_picked"], doc["lod_scale"]) == (1, 1, False, 0.8)
    assert doc["still"] == ["Wing_L"] and doc["distance"] is None and doc["camera_distance"] > 0
