"""Issue 28 item 11 in the window: a broken ship opens, labels fit, the playback mode has an id,
compare shows side B's pick (under Xvfb)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def test_view_opens_a_ship_whose_start_clip_is_missing(xdisplay, tiny_ship, tmp_path):
    tiny_ship.write_text(
        tiny_ship.read_text().replace(
            "MadStartInfo 0 , Wings_Open , 1 , Wings_Open", "MadStartInfo 0 , x , 1 , Mech"
        )
    )
    state = tmp_path / "state.json"
    script = tmp_path / "s.txt"
    script.write_text(f"frames 2\nstate {state}\nquit\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "madview",
            "view",
            str(tiny_ship),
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
    assert r.returncode == 0, r.stderr  # was exit 2: "no animation 'Mech'"
    import json

    doc = json.loads(state.read_text())
    assert doc["clip"] is None and doc["start_mode"] == "built" and "'Mech'" in doc["start_error"]


def test_panel_labels_fit_left_of_the_edge(make_app, tiny_ship):
    app = make_app(tiny_ship, size=(800, 700))
    app.run(max_frames=3)
    labels = app.panel.labels
    assert {"ghosts", "speed", "health", "clock", "team:base"} <= set(labels)
    cut = {wid: v for wid, v in labels.items() if not v[3] and v[1] > v[2]}
    assert cut == {}
    assert labels["ghosts"][3]  # "onion skin +-frames (O)" is too long for the room: a line of its own
    assert not labels["speed"][3]


def test_playback_mode_and_repeat_have_script_ids(make_app, tiny_ship):
    app = make_app(tiny_ship, start="rest", anim="Wings_Open")
    app.feed(
        [("slider", "speed", 0.0), ("select", "playback", "repeat"), ("slider", "repeat", 3), ("frames", 1)]
    )
    app.run(until_idle=True, timeout=10)
    assert app.state.mode == "repeat" and app.state.repeat == 3
    app.feed([("select", "loop", "pingpong"), ("frames", 1)])  # the older id still works
    app.run(until_idle=True, timeout=10)
    assert app.state.mode == "pingpong"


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


def test_compare_shows_side_bs_picked_clip(make_compare, tiny_ship):
    from madview.commands._options import parse_variant

    app = make_compare(str(tiny_ship), a=parse_variant("open:dock@1.0"), b=parse_variant("open:dock@0.2"))
    app.state.set_speed(0.0)  # both sides held at the start: a slow frame must not end the 0.2 s clips
    app.run(max_frames=2)
    lines = app.other_side()
    assert any("picked Wings_Open_Damaged (open, damaged variant)" in line for line in lines), lines
    titles = [t for _x, _y, t in app.view_titles()]
    assert titles[1].startswith("B: Moth") and "Wings_Open_Damaged" in titles[1]
    assert "Wings_Open" in titles[0] and "Damaged" not in titles[0]


def _drawn(img, x1):
    bg = np.array([15, 17, 20])
    return int((np.abs(img[:, :x1].astype(int) - bg).sum(axis=2) > 40).sum())


def test_up_focus_isolate_and_turntable_mean_what_render_means(make_app, tiny_ship):
    from madview.render.offscreen import Up, apply_up

    plain = make_app(tiny_ship, start="rest", size=(800, 500))
    plain.run(max_frames=3)
    rest = plain.world_matrices()
    area = _drawn(plain.window.read_image(), int(plain.panel.rect[0]))
    plain.close()
    app = make_app(tiny_ship, start="rest", size=(800, 500), up=Up.MINUS_Z, isolate="Wing_L", focus="Wing_R")
    app.run(max_frames=3)
    assert np.allclose(app.world_matrices(), apply_up(rest, Up.MINUS_Z))
    # framed on Wing_R (turned: its pivot at ship y=+4 is drawn at z... wherever -z up puts it)
    wing_r = app.world_matrices()[2, :3, 3]
    assert np.linalg.norm(np.asarray(app.camera.target) - wing_r) < 0.5
    # only Wing_L's triangles are drawn: far fewer pixels than the whole ship
    assert 0 < _drawn(app.window.read_image(), int(app.panel.rect[0])) < 0.5 * area
    app.close()
    spin = make_app(tiny_ship, start="rest", size=(640, 400), turntable=True)
    spin.run(max_frames=2)
    az = spin.camera.azimuth
    spin.feed([("wait", 0.3)])
    spin.run(until_idle=True, timeout=10)
    assert spin.camera.azimuth != az


def test_view_takes_render_s_up_focus_isolate_and_turntable(xdisplay, tiny_ship):
    r = subprocess.run(
        [
            sys.executable, "-m", "madview", "view", str(tiny_ship), "--up", "-y", "--focus", "Body",
            "--isolate", "Body", "--turntable", "--exit-after", "0.2", "--size", "400x300",
        ],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "madview", "view", str(tiny_ship), "--isolate", "Nope", "--exit-after", "0"],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )  # fmt: skip
    assert r.returncode == 2 and "--isolate 'Nope': no such object" in r.stderr
