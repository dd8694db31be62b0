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
    assert app.stats.first_frame is not None and app.stats.ema_ms > 0
    del x0


def test_scripted_widget_that_does_not_exist_fails(make_app):
    app = make_app(None, size=(640, 400))
    app.feed([("button", "open:nothing")])
    with pytest.raises(uinput.ScriptError, match="no widget 'open:nothing'"):
        app.run(until_idle=True, timeout=10)


def _run_until(app, pred, timeout=5.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        app.frame()
        if pred():
            return
    raise AssertionError("condition not reached while the viewer ran")


def _same_camera(a, b) -> bool:
    return (a.azimuth, a.elevation, a.distance, a.fov_y) == (
        b.azimuth,
        b.elevation,
        b.distance,
        b.fov_y,
    ) and (np.allclose(a.target, b.target))


# -- with a ship ------------------------------------------------------------------------------------
def test_plays_and_screenshot_shows_ship_and_panel(make_app, tiny_ship, tmp_path):
    app = make_app(tiny_ship, size=(900, 540), anim="Wings_Open")
    assert app.state.current_animation == "Wings_Open" and app.state.player.playing
    app.run(max_frames=3)
    t0 = app.state.player.tau
    _run_until(
        app, lambda: app.state.player.tau > t0 + 0.05 or app.state.player.current is None
    )  # moved, or ended
    shot = tmp_path / "ship.png"
    app.state.select_animation("Wings_Open")  # it may have ended (the game stops a clip at its end)
    app.state.seek(0.1)  # a pose mid-clip, held
    app.run(max_frames=2, screenshot=shot)
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (540, 900, 3)
    _panel_differs(img, app.panel.rect)
    scene = img[:, : int(app.panel.rect[0])]
    bg = np.array([15, 17, 20])  # the renderer's background, about
    drawn = (np.abs(scene.astype(int) - bg).sum(axis=2) > 40).mean()
    assert drawn > 0.02, "the ship is not in the picture"
    assert app.stats.launch_to_first_frame is not None


def test_health_below_threshold_then_open_picks_the_damaged_variant(make_app, tiny_ship):
    app = make_app(tiny_ship, start="built")  # MadStartInfo built: wings folded, dock none (§5)
    rows = {r.kind: r for r in app.state.kind_rows()}
    assert rows["dock"].status == "none"
    assert app.state.thresholds() == {"dock": 0.5}
    # speed 0 holds the clip at its start while the asserts look (a slow frame is up to 0.25 s)
    app.feed([("slider", "speed", 0.0), ("slider", "health", 0.3), ("button", "open:dock"), ("frames", 2)])
    app.run(until_idle=True, timeout=10)
    assert app.state.health == pytest.approx(0.3) and app.state.machine.health == pytest.approx(0.3)
    choice = app.state.machine.last_choice
    assert choice.kind == "dock" and choice.action == "open"
    assert choice.damaged and choice.name == "Wings_Open_Damaged"
    row = {r.kind: r for r in app.state.kind_rows()}["dock"]
    assert row.damaged and row.picked_name == "Wings_Open_Damaged"
    assert app.state.current_animation == "Wings_Open_Damaged"
    app.state.set_speed(1.0)
    _run_until(app, lambda: app.state.machine.status["dock"] == "open")
    # healthy again: the close is the normal one
    app.feed([("slider", "health", 0.9), ("button", "close:dock"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.machine.last_choice.name == "Wings_Close" and not app.state.machine.last_choice.damaged


def test_corrupt_file_keeps_the_last_good_ship_then_a_fix_reloads(make_app, tiny_ship):
    app = make_app(tiny_ship, anim="Wings_Close", reload_interval=0.03)
    app.state.set_speed(0.0)  # time held: slow frames must not end the 0.2 s clip (the game stops it)
    app.feed([("drag", "left", 60, 15), ("scroll", 1)])
    app.run(until_idle=True, timeout=10)
    app.state.seek(0.1)  # scrubbing pauses
    camera, ship = app.camera, app.state.ship
    mad_path = tiny_ship.with_suffix(".mad")
    good = mad_path.read_bytes()
    mad_path.write_bytes(b"Mellonn\0" + b"\xff" * 40)  # a header that promises what is not there
    _run_until(app, lambda: app.error is not None)
    assert "Moth.mad" in app.error
    assert app.state.ship is ship and app.gpu is not None  # the last good ship stays on screen
    app.run(max_frames=3)  # ...and the viewer keeps drawing, error shown
    img = app.window.read_image()
    assert img.std() > 3.0
    assert app.panel.visible
    # the fix: the same file with one animation renamed
    from madview.formats import mad

    m = mad.read(good)
    m.animations[3].name = "Wings_Open_Hurt"
    text = tiny_ship.read_text().replace("Wings_Open_Damaged", "Wings_Open_Hurt")
    mad_path.write_bytes(mad.write(m))
    tiny_ship.write_text(text)
    _run_until(app, lambda: app.error is None and app.state.ship is not ship)
    assert [r.name for r in app.state.animation_rows()][3] == "Wings_Open_Hurt"
    assert _same_camera(app.camera, camera)  # camera, animation and time kept
    assert app.state.current_animation == "Wings_Close"
    assert app.state.player.time == pytest.approx(0.1, abs=1e-6)


def test_keys_drive_playback_display_and_camera(make_app, tiny_ship):
    app = make_app(tiny_ship, start="rest")
    app.state.set_speed(0.0)  # playing but held: a slow frame (up to 0.25 s) would end the 0.2 s clip
    app.run(max_frames=2)
    cam0 = app.camera
    app.feed([("key", "TAB"), ("frames", 1)])
    app.run(until_idle=True, timeout=5)
    assert app.state.current_animation == "Wings_Close" and app.state.player.playing
    app.feed(
        [
            ("key", "TAB"),
            ("key", "shift+TAB"),
            ("key", "SPACE"),
            ("key", "RIGHT"),
            ("key", "RIGHT"),
            ("key", "W"),
            ("key", "G"),
            ("key", "L"),
            ("frames", 1),
        ]
    )
    app.run(until_idle=True, timeout=5)
    assert app.state.player.paused
    assert app.state.player.time == pytest.approx(2 / 30, abs=1e-6)
    assert app.state.display.wireframe and not app.state.display.grid
    assert app.state.loop_mode == "loop"
    assert app.state.current_animation == "Wings_Close"
    app.feed([("drag", "left", 100, 0), ("drag", "right", 20, 20), ("scroll", 2), ("frames", 1)])
    app.run(until_idle=True, timeout=5)
    assert app.camera.azimuth != cam0.azimuth and app.camera.distance < cam0.distance
    assert not np.allclose(app.camera.target, cam0.target)
    app.feed([("key", "1"), ("frames", 1)])
    app.run(until_idle=True, timeout=5)
    assert (app.camera.azimuth, app.camera.elevation) == (0.0, 0.0)
    app.feed([("key", "R"), ("frames", 1)])
    app.run(until_idle=True, timeout=5)
    assert _same_camera(app.camera, cam0)
    app.feed([("key", "H"), ("frames", 1)])
    app.run(until_idle=True, timeout=5)
    assert not app.panel.visible


def test_panel_widgets_drive_the_app(make_app, tiny_ship):
    app = make_app(tiny_ship, size=(900, 900))
    gpu0 = app.gpu
    app.feed(
        [
            ("slider", "speed", 0.0),  # time held: slow frames must not end the 0.2 s clip
            ("select", "start", "built"),
            ("select", "anim", "Wings_Open"),
            ("button", "play"),  # pause
            ("slider", "time", 0.1),
            ("slider", "speed", 0.5),
            ("select", "loop", "once"),
            ("checkbox", "normals", True),
            ("checkbox", "pivots", True),
            ("color", "team:base", (1.0, 0.0, 0.0)),
            ("select", "object", "Wing_R"),
            ("frames", 2),
        ]
    )
    app.run(until_idle=True, timeout=10)
    assert app.state.start_mode == "built"
    assert app.state.current_animation == "Wings_Open" and app.state.player.paused
    assert app.state.player.time == pytest.approx(0.1, abs=1e-6)
    assert app.state.speed == 0.5 and app.state.loop_mode == "once"
    assert (
        app.state.display.normals
        and app.state.display.pivots
        and app.state.display.team_base == (1.0, 0.0, 0.0)
    )
    assert app.gpu is not gpu0  # team colours rebuilt the GPU scene
    assert app.state.selected_object == "Wing_R"
    local, world, animated = app.object_matrices()
    assert animated and local.shape == (4, 4) and np.allclose(world, local)  # a child of the (rest) body
    assert app.state.key_times(all_objects=False) == pytest.approx([0.0, 0.1, 0.2], abs=1e-6)
    with pytest.raises(uinput.ScriptError, match="not one of"):
        app.feed([("select", "anim", "Nope")])
        app.run(until_idle=True, timeout=10)


def test_f12_screenshots_go_beside_the_ship_and_never_overwrite(make_app, tiny_ship):
    folder = tiny_ship.parent
    (folder / "Moth_001.png").write_bytes(b"taken")
    app = make_app(tiny_ship)
    app.feed([("key", "F12"), ("frames", 1), ("key", "F12"), ("frames", 1)])
    app.run(until_idle=True, timeout=5)
    assert (folder / "Moth_001.png").read_bytes() == b"taken"
    for n in (2, 3):
        img = Image.open(folder / f"Moth_{n:03d}.png")
        assert img.size == (800, 500)
    assert app.last_screenshot == folder / "Moth_003.png"


def test_real_x_input_reaches_the_viewer(make_app, tiny_ship, xdisplay):
    """xdotool through the X server: glfw callbacks -> imgui -> the app (not the script feed)."""
    import shutil

    assert shutil.which("xdotool"), "xdotool is missing: make setup installs it (apt-get install xdotool)"
    app = make_app(tiny_ship, size=(800, 500), title="madview-xinput")
    app.run(max_frames=3)
    env = dict(os.environ, DISPLAY=xdisplay)
    wid = subprocess.run(
        ["xdotool", "search", "--name", "madview-xinput"], capture_output=True, text=True, env=env, timeout=10
    ).stdout.split()
    assert wid, "the window is not on the X server"

    def x(*args):
        subprocess.run(["xdotool", *args], env=env, timeout=10, check=True)
        app.run(max_frames=3)

    x("windowfocus", "--sync", wid[0])
    az = app.camera.azimuth
    x("mousemove", "--window", wid[0], "150", "250")
    x("mousedown", "1")
    x("mousemove", "--window", wid[0], "250", "260")
    x("mouseup", "1")
    assert app.camera.azimuth != az
    x("key", "--window", wid[0], "w")
    assert app.state.display.wireframe


# -- command line -----------------------------------------------------------------------------------
def test_cli_view_exit_after_and_screenshot(xdisplay, tiny_ship, tmp_path):
    shot = tmp_path / "cli.png"
    r = _madview(
        str(tiny_ship),
        "--anim",
        "wings_open",
        "--exit-after",
        "0.3",
        "--screenshot",
        str(shot),
        "--size",
        "640x360",
        "--no-vsync",
    )
    assert r.returncode == 0, r.stderr
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (360, 640, 3) and img.std() > 3.0


def test_cli_unknown_animation_is_one_line(xdisplay, tiny_ship, tmp_path):
    script = tmp_path / "s.txt"
    script.write_text("wait 0.1\nquit\n")
    r = _madview(str(tiny_ship), "--anim", "Nope", "--script", str(script))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Nope" in lines[0] and "Wings_Open" in lines[0]


def _demo_ships():
    root = REPO / "assets" / "ships"
    return sorted(root.glob("*/*.shp")) if root.is_dir() else []


def test_demo_fleet_opens_and_draws(make_app, tmp_path):
    assert _demo_ships(), "the demo fleet (assets/ships) is missing"
    for shp in _demo_ships():
        app = make_app(shp, size=(640, 400), watch=False)
        rows = app.state.animation_rows()
        if rows:
            app.state.select_animation(rows[0].name)
        app.run(max_frames=3, screenshot=tmp_path / f"{shp.stem}.png")
        img = np.asarray(Image.open(tmp_path / f"{shp.stem}.png").convert("RGB"))
        assert img.std() > 3.0, shp
        app.close()


def test_built_ship_opens_in_its_madstartinfo_pose(make_app):
    """No --anim, no --start: the demo fighter (MadStartInfo built flag 1) opens paused at the
    start of Wings_Open (wings folded), as a factory-built ship does."""
    from madview.resources import default_ship_path

    app = make_app(str(default_ship_path()))
    app.run(max_frames=2)
    assert app.state.start_mode == "built"
    assert app.state.current_animation == "Wings_Open" and app.state.player.paused
    assert app.state.player.time == 0.0
    app.close()  # one imgui platform backend at a time
    rest = make_app(str(default_ship_path()), start="rest")
    rest.run(max_frames=2)
    assert rest.state.current_animation is None
