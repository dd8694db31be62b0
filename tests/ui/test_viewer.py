"""The interactive viewer under Xvfb: window, panel, screenshot, scripted input, hot reload."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from madview.ui import input as uinput
from madview.ui.reload import Reloaded, Reloader, ReloadFailed

REPO = Path(__file__).resolve().parents[2]


def _madview(*args, env=None, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", "madview", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        cwd=REPO,
    )


# -- no display ---------------------------------------------------------------------------------
def test_no_display_is_one_line_and_exit_2():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = _madview("view", "--exit-after", "0", env=env)
    assert r.returncode == 2
    assert r.stderr.strip() == (
        "madview: no display available (DISPLAY is not set); "
        "use 'madview render SHIP -o out.png' for headless images"
    )
    assert "Traceback" not in r.stderr + r.stdout


def test_unreachable_display_is_one_line_too():
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env["DISPLAY"] = ":4093"
    r = _madview("some.shp", env=env)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("madview: no display available (")
    assert "madview render" in lines[0]


# -- scripts (no GL) ------------------------------------------------------------------------------
def test_script_text_and_json_forms():
    text = """
    # comment
    slider health 0.3
    button open:dock
    key shift+TAB
    wait 0.1
    color team:base 1 0 0
    checkbox wireframe on
    quit
    """
    evs = uinput.parse_script(text)
    assert evs == [
        ("slider", "health", 0.3),
        ("button", "open:dock"),
        ("key", "shift+TAB"),
        ("wait", 0.1),
        ("color", "team:base", (1.0, 0.0, 0.0)),
        ("checkbox", "wireframe", True),
        ("quit",),
    ]
    assert uinput.parse_script('[["slider", "health", 0.3], ["frames", 2]]') == [
        ("slider", "health", 0.3),
        ("frames", 2),
    ]
    with pytest.raises(uinput.UsageError, match="line 2"):
        uinput.parse_script("wait 1\nfrobnicate x\n")


def test_feed_gives_widget_events_one_per_frame():
    feed = uinput.EventFeed()
    feed.extend(
        [("slider", "health", 0.1), ("button", "open:dock"), ("key", "SPACE"), ("frames", 2), ("quit",)]
    )
    assert feed.next_events() == [("slider", "health", 0.1)]
    assert feed.next_events() == [("button", "open:dock")]
    assert feed.next_events() == [("key", "SPACE")]  # then 'frames 2' blocks: this frame + 1 more
    assert feed.next_events() == []
    assert feed.next_events() == [("quit",)]
    assert feed.idle


def test_keymap_covers_the_issue_keys():
    want = {
        "SPACE": "play_pause",
        "LEFT": "step_back",
        "RIGHT": "step_forward",
        "L": "toggle_loop",
        "W": "toggle_wireframe",
        "G": "toggle_grid",
        "H": "toggle_panel",
        "TAB": "next_animation",
        "F12": "screenshot",
        "F": "frame_all",
        "R": "reset_view",
    }
    for key, action in want.items():
        assert uinput.key_action(key) == action
    assert uinput.key_action("TAB", {"shift"}) == "previous_animation"
    assert uinput.key_action("1").startswith("view:")


# -- reloader (no GL) -----------------------------------------------------------------------------
def _wait_result(rel, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        r = rel.poll()
        if r is not None:
            return r
        time.sleep(0.02)
    raise AssertionError("no reload result")


def test_reloader_reports_failure_then_success(tmp_path):
    f = tmp_path / "thing.txt"
    f.write_text("1")

    def load():
        text = f.read_text()
        if not text.isdigit():
            raise ValueError(f"not a number: {text!r}")
        return int(text)

    with Reloader(load, [f], interval=0.02, settle=0.02) as rel:
        time.sleep(0.05)
        assert rel.poll() is None
        f.write_text("garbage")
        r = _wait_result(rel)
        assert isinstance(r, ReloadFailed) and "not a number" in r.error and r.changed == [f]
        f.write_text("42")
        r = _wait_result(rel)
        assert isinstance(r, Reloaded) and r.value == 42


# -- the window ---------------------------------------------------------------------------------
def _panel_differs(img: np.ndarray, rect) -> None:
    h, w, _ = img.shape
    x0 = int(rect[0])
    assert 0 < x0 < w, rect
    panel = img[:, x0 + 2 :].astype(np.float32)
    scene = img[h // 4 : 3 * h // 4, : x0 // 2].astype(np.float32)
    assert img.std() > 3.0, "blank image"
    assert abs(panel.mean() - scene.mean()) > 3.0 or abs(panel.std() - scene.std()) > 3.0
    assert panel.std() > 5.0, "the panel region has no text/widgets"


def test_window_opens_and_screenshot_shows_the_panel(make_app, tmp_path):
    app = make_app(None, size=(800, 500))
    shot = tmp_path / "window.png"
    assert app.run(max_frames=5, screenshot=shot) == 0
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (500, 800, 3)
    _panel_differs(img, app.panel.rect)
    # H hides the panel: the same region is now the scene
    app.feed([("key", "H"), ("frames", 2)])
    app.run(until_idle=True, timeout=10)
    assert not app.panel.visible
    img2 = app.window.read_image()
    x0 = int(app.panel.rect[0]) if app.panel.rect[2] else 500
    assert img2[:, 520:].std() < img[:, 520:].std()
    assert app.stats.first_frame is not None and app.frame_ms > 0
    del x0


def test_scripted_widget_that_does_not_exist_fails(make_app):
    app = make_app(None, size=(640, 400))
    app.feed([("button", "open:nothing")])
    with pytest.raises(uinput.ScriptError, match="no widget 'open:nothing'"):
        app.run(until_idle=True, timeout=10)


def test_cli_exit_after_and_screenshot(xdisplay, tmp_path):
    shot = tmp_path / "cli.png"
    r = _madview("view", "--exit-after", "0.3", "--screenshot", str(shot), "--size", "640x360", "--no-vsync")
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (360, 640, 3) and img.std() > 3.0
