"""Blender's "Preview in madview": two presses on a demo ship, the timeline link, the viewer under Xvfb."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
from PIL import Image

from tests import support
from tests.blender.test_blender import ADDON, BPY_PYTHON


def _pose(shp, anim, t):
    r = support.run_madview("pose", shp, "--anim", anim, "--time", f"{t}", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_preview_twice_with_the_timeline_link(tmp_path, xdisplay):
    folder, ev, out = tmp_path / "preview", tmp_path / "ev.jsonl", tmp_path / "out.json"
    env = dict(
        os.environ,
        MADVIEW_COMMAND=f"{sys.executable} -m madview",
        MADVIEW_VIEW_ARGS=f"--events {ev} --size 640x400 --no-vsync",
        PYTHONPATH=str(support.ROOT),
        HOME=str(tmp_path),
    )
    p = subprocess.run(
        [
            BPY_PYTHON,
            str(support.ROOT / "tests" / "blender" / "bl_preview.py"),
            str(ADDON),
            str(support.DEMO_SHIPS / "Kestrel.shp"),
            str(folder),
            str(ev),
            str(out),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert p.returncode == 0, (p.stdout[-3000:], p.stderr[-3000:])
    doc = json.loads(out.read_text())
    # the timeline link: the viewer took Wings_Open at frame 30 / 30 fps
    assert doc["control1"]["clip"] == "Wings_Open" and abs(doc["control1"]["time"] - 1.0) < 1e-9
    assert doc["reload_errors"] == []
    # the second press wrote the new key: at 1.0 s Wing(1) stands elsewhere, Wing(2) does not
    assert doc["shp"] == str(folder / "R1" / "Kestrel.shp")  # named after the scene's root object
    before = _pose(folder.with_name("preview-first") / "R1" / "Kestrel.shp", "Wings_Open", 1.0)
    after = _pose(doc["shp"], "Wings_Open", 1.0)

    def world(rows, name):
        row = rows[0] if isinstance(rows, list) else rows
        objs = row["objects"]
        o = next(o for o in objs if o["name"] == name)
        return np.array(o["world"], float)

    moved = np.linalg.norm(world(after, "Wing(1)")[:3, 3] - world(before, "Wing(1)")[:3, 3])
    still = np.linalg.norm(world(after, "Wing(2)")[:3, 3] - world(before, "Wing(2)")[:3, 3])
    assert moved > 1.0 and still < 5e-3
    # and the viewer showed it: the same clip and time before and after (its state), and its
    # screenshots there differ
    for shot in (doc["shot1"], doc["shot2"]):
        st = shot["state"]
        assert st["animation"] == "Wings_Open" and abs(st["anim_time"] - 1.0) < 1e-6, st
    a = np.asarray(Image.open(doc["shot1"]["png"]).convert("RGB"), np.int16)
    b = np.asarray(Image.open(doc["shot2"]["png"]).convert("RGB"), np.int16)
    assert a.shape == b.shape and (np.abs(a - b).max(axis=2) > 16).sum() > 200
