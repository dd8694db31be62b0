"""Issue 13/15 viewer features under Xvfb: state panel, clock, keys, curves, click select, and the
scripted-QA defects (screenshot at its point of the script, disabled buttons, view --help)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from madview.ui import input as uinput

REPO = Path(__file__).resolve().parents[2]
ALL_EVENTS = (
    "key",
    "slider",
    "button",
    "checkbox",
    "select",
    "color",
    "drag",
    "scroll",
    "wait",
    "frames",
    "screenshot",
    "call",
    "quit",
    "click",
    "state",
)


def _madview(*args, timeout=60):
    return subprocess.run(
        [sys.executable, "-m", "madview", *args], capture_output=True, text=True, timeout=timeout, cwd=REPO
    )


def _img(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def test_view_help_lists_every_script_event():
    r = _madview("view", "--help")
    assert r.returncode == 0
    text = " ".join(r.stdout.split())
    for ev in ALL_EVENTS:
        assert (
            f"; {ev} " in text
            or f"events: {ev} " in text
            or f"; {ev}\n" in text
            or text.endswith(f"; {ev}")
            or f"; {ev}" in text
        ), ev
    assert set(uinput.EVENT_ARITY) == set(ALL_EVENTS)


def test_screenshot_is_the_frame_at_its_point_of_the_script(make_app, tiny_ship, tmp_path):
    """Events after a screenshot, even with no wait between, must not show in it."""
    app = make_app(tiny_ship, size=(800, 500), start="rest")
    app.run(max_frames=2)
    a, b, c = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "c.png"
    app.feed(
        [
            ("screenshot", str(a)),
            ("key", "H"),
            ("screenshot", str(b)),
            ("checkbox", "wireframe", True),
            ("frames", 1),
            ("key", "H"),
            ("screenshot", str(c)),
            ("key", "W"),
        ]
    )
    app.run(until_idle=True, timeout=10)
    ia, ib = _img(a), _img(b)
    x0 = 560  # inside the panel of an 800 px window
    assert ia[:, x0:].std() > ib[:, x0:].std() + 3, "the panel was hidden in the screenshot taken before H"
    assert not app.state.display.wireframe  # W after the last screenshot toggled it back off
    ic = _img(c)
    assert ic[:, x0:].std() > ib[:, x0:].std() + 3  # panel back (H before c)
    # c shows the wireframe the checkbox set; the W after c did not reach it
    scene_c = ic[:, : x0 - 200]
    app.feed([("screenshot", str(tmp_path / "d.png"))])
    app.run(until_idle=True, timeout=10)
    scene_d = _img(tmp_path / "d.png")[:, : x0 - 200]
    assert np.abs(scene_c - scene_d).max() > 40, "the W after screenshot c showed in it"


def test_scripted_press_of_a_disabled_button_is_an_error_naming_why(make_app, tiny_ship, tmp_path):
    app = make_app(tiny_ship)
    app.feed([("button", "open:gun")])
    with pytest.raises(uinput.ScriptError, match="'open:gun' is disabled: the ship declares no MadGunAnims"):
        app.run(until_idle=True, timeout=10)
    script = tmp_path / "s.txt"
    script.write_text("frames 2\nbutton close:special\nquit\n")
    r = _madview(str(tiny_ship), "--script", str(script), "--size", "640x400", "--no-vsync", "--no-watch")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "disabled" in lines[0] and "MadSpecialCaseAnims" in lines[0], r.stderr


def test_state_panel_shows_every_kind_and_the_clock(make_app, tiny_ship, tmp_path):
    app = make_app(tiny_ship, size=(900, 1000), start="built")
    app.feed([("select", "clock", "16"), ("slider", "health", 0.2), ("button", "open:dock"), ("frames", 2)])
    app.run(until_idle=True, timeout=10)
    seen = app.panel._last_seen
    for kind in ("gun", "dock", "special", "door"):
        assert f"open:{kind}" in seen and f"close:{kind}" in seen
    assert "clock" in seen and app.state.clock == "16"
    assert app.state.ticks >= 1
    row = {r.kind: r for r in app.state.kind_rows()}["dock"]
    assert row.status in ("opening", "open") and row.damaged and row.picked_name == "Wings_Open_Damaged"
    app.run(max_frames=2, screenshot=tmp_path / "panel.png")
    assert _img(tmp_path / "panel.png").std() > 3


def test_key_buttons_and_keys_step_between_keys(make_app, tiny_ship):
    app = make_app(tiny_ship, start="rest", anim="Wings_Open")
    app.state.set_speed(0.0)  # time held: slow frames must not end the 0.2 s clip (the game stops it)
    app.feed([("select", "object", "Wing_R"), ("button", "first"), ("button", "key:+1"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.player.paused and app.state.player.time == pytest.approx(0.1, abs=1e-6)
    app.feed([("key", "shift+RIGHT"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.player.time == pytest.approx(0.2, abs=1e-6)
    app.feed([("key", "HOME"), ("key", "PERIOD"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.player.time == pytest.approx(0.1, abs=1e-6)
    app.feed([("key", "END"), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.player.time == pytest.approx(0.2, abs=1e-6)
    app.feed([("select", "loop", "pingpong"), ("checkbox", "reverse", True), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.mode == "pingpong" and app.state.reverse


def test_click_on_the_model_selects_the_object_under_the_cursor(make_app, tiny_ship):
    app = make_app(tiny_ship, size=(800, 500), start="rest")
    app.feed([("key", "5"), ("frames", 1)])  # from above: the body in the middle, a wing each side
    app.run(until_idle=True, timeout=10)
    w, h = app.scene_size()
    assert app.click(w / 2, h / 2) == "Body" and app.state.selected_object == "Body"
    from madview.render.labels import anchor_labels

    pivots = {
        n: (x, y)
        for n, x, y in anchor_labels(
            app.gpu.scene.object_names, app.world_matrices(), app.camera, app.scene_size()
        )
    }
    x, y = pivots["Wing_R"]
    app.feed([("click", x, y), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    assert app.state.selected_object == "Wing_R"
    assert app.click(2, 2) is None and app.state.selected_object == "Wing_R"  # empty space: kept


def test_curves_window_draws_the_selected_objects_channels(make_app, tiny_ship, tmp_path):
    app = make_app(tiny_ship, size=(1000, 640), start="rest", anim="Wings_Open")
    app.state.set_speed(0.0)  # time held: slow frames must not end the 0.2 s clip (the game stops it)
    app.feed(
        [
            ("select", "object", "Wing_L"),
            ("slider", "time", 0.1),
            ("frames", 1),
            ("screenshot", str(tmp_path / "off.png")),
            ("checkbox", "curves", True),
            ("frames", 2),
            ("screenshot", str(tmp_path / "on.png")),
        ]
    )
    app.run(until_idle=True, timeout=10)
    assert "curves" in app.panel._last_seen
    off, on = _img(tmp_path / "off.png"), _img(tmp_path / "on.png")
    bottom = slice(int(640 * 0.6), 640)
    assert np.abs(on[bottom, :500] - off[bottom, :500]).mean() > 10, "no curves window at the bottom"


def test_cached_ui_layer_looks_like_drawing_the_ui_directly(make_app, tiny_ship, tmp_path, monkeypatch):
    """The panel rasterised into its own layer and composited ("over", premultiplied) gives the
    same picture as ImGui drawing straight over the scene: within 8/255 a channel (8-bit rounding
    of the premultiplied layer at antialiased edges), and under 0.5 % of the pixels differ at all."""
    from madview.ui import panel as panel_mod

    monkeypatch.setattr(panel_mod, "FRAME_TEXT_INTERVAL", 1e9)  # the frame-time readout holds still
    app = make_app(tiny_ship, size=(900, 560), start="built")
    app.set_display("curves", True)
    app.state.select_object("Wing_L")
    app.run(max_frames=3)
    shots = {}
    for cache in (False, True):
        app.window.ui_cache = cache
        path = tmp_path / str(cache) / "ui.png"  # the panel shows the last screenshot's name
        app.run(max_frames=3, screenshot=path)
        app.run(max_frames=2, screenshot=path)
        shots[cache] = _img(path)
    assert app.window.ui_draws > 0
    diff = np.abs(shots[True] - shots[False])
    Image.fromarray((np.minimum(diff * 40, 255)).astype(np.uint8)).save(tmp_path / "ui_diff.png")
    assert diff.max() <= 8, f"max difference {diff.max()} (see {tmp_path / 'ui_diff.png'})"
    assert (diff.max(axis=2) > 0).mean() < 0.005
    # still frames reuse the layer: no rasterising while nothing changes
    app.window.ui_cache = True
    app.run(max_frames=3)
    n = app.window.ui_draws
    app.run(max_frames=8)
    assert app.window.ui_draws - n <= 1


def test_onion_skin_and_light_presets_in_the_window(make_app, tiny_ship, tmp_path):
    app = make_app(tiny_ship, size=(800, 500), start="rest", anim="Wings_Open")
    app.state.set_speed(0.0)
    app.feed(
        [
            ("slider", "time", 0.1),
            ("key", "5"),
            ("frames", 2),
            ("screenshot", str(tmp_path / "plain.png")),
            ("slider", "ghosts", 3),
            ("frames", 2),
            ("screenshot", str(tmp_path / "ghosts.png")),
        ]
    )
    app.run(until_idle=True, timeout=10)
    assert app.state.display.ghosts == 3
    g = app.ghosts()
    assert len(g) == 6 and all(gh.objects.tolist() == [False, True, True] for gh in g)  # the wings move
    w = int(app.panel.rect[0])
    plain, ghosts = _img(tmp_path / "plain.png")[:, :w], _img(tmp_path / "ghosts.png")[:, :w]
    changed = (np.abs(plain - ghosts).max(axis=2) > 24).mean()
    assert changed > 0.005, f"the ghosts changed {changed:.4%} of the scene"
    app.feed(
        [
            ("key", "O"),
            ("select", "light", "headlight"),
            ("frames", 2),
            ("screenshot", str(tmp_path / "head.png")),
        ]
    )
    app.run(until_idle=True, timeout=10)
    assert app.state.display.ghosts == 0 and app.state.display.light == "headlight"
    head = _img(tmp_path / "head.png")[:, :w]
    assert np.abs(head - plain).max() > 24, "the headlight looks like the studio light"


def test_fast_frames_while_moving_then_one_refined_still_frame(make_app, tiny_ship):
    """On llvmpipe: a changing picture is drawn without MSAA straight into the window; once it
    holds still it is drawn once with MSAA offscreen and then only copied."""
    app = make_app(tiny_ship, start="rest")
    assert app.refine and app.renderer.samples == 4 and app.samples == 0
    for dx in (10, 10, 10):
        app.feed([("drag", "left", dx, 0), ("frames", 1)])
    app.run(until_idle=True, timeout=10)
    refined, drawn = app.refined_draws, app.scene_draws
    app.run(max_frames=6)
    assert app.refined_draws == refined + 1  # the first still frame refines
    assert app.scene_draws == drawn + 1  # ...and later ones only copy it


def test_hovering_a_curve_key_shows_its_frame_value_and_tcb(make_app, tiny_ship, xdisplay):
    """The mouse (xdotool, through the X server) over a key dot of the curves window."""
    import os
    import shutil

    assert shutil.which("xdotool"), "xdotool is missing: make setup installs it (apt-get install xdotool)"
    app = make_app(tiny_ship, size=(1000, 640), start="rest", anim="Wings_Open", title="madview-curves")
    app.state.set_speed(0.0)
    app.state.select_object("Wing_L")
    app.set_display("curves", True)
    app.run(max_frames=4)
    # the b channel's middle key of Wing_L: frame 10, value 0.6 (folded 1.2 -> 0)
    b_keys = [(k, x, y) for ch, k, x, y in app.panel.curve_keys if ch == "b"]
    assert len(b_keys) == 3
    _k, x, y = b_keys[1]
    env = dict(os.environ, DISPLAY=xdisplay)
    wid = subprocess.run(
        ["xdotool", "search", "--name", "madview-curves"], capture_output=True, text=True, env=env, timeout=10
    ).stdout.split()
    assert wid, "the window is not on the X server"
    subprocess.run(
        ["xdotool", "mousemove", "--window", wid[0], str(int(x)), str(int(y))],
        env=env,
        timeout=10,
        check=True,
    )
    for _ in range(6):
        app.run(max_frames=1)
        if app.panel.curve_hover:
            break
    text = app.panel.curve_hover or ""
    assert "frame 10" in text and "value 0.6" in text and "tension" in text and "bias" in text, text


def test_scripted_screenshot_never_overwrites_or_follows_a_link_unless_forced(xdisplay, tiny_ship, tmp_path):
    mine = tmp_path / "shot.png"
    mine.write_bytes(b"the user's file")
    target = tmp_path / "target.png"
    target.write_bytes(b"the link's target")
    link = tmp_path / "link.png"
    link.symlink_to(target)
    args = ("--size", "320x200", "--no-vsync", "--no-watch")
    for path in (mine, link):
        script = tmp_path / f"s_{path.stem}.txt"
        script.write_text(f"frames 2\nscreenshot {path}\nquit\n")
        r = _madview(str(tiny_ship), "--script", str(script), *args)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "exists" in lines[0] and "--force" in lines[0], r.stderr
    assert mine.read_bytes() == b"the user's file" and target.read_bytes() == b"the link's target"
    for path in (mine, link):
        r = _madview(str(tiny_ship), "--script", str(tmp_path / f"s_{path.stem}.txt"), *args, "--force")
        assert r.returncode == 0, r.stderr
        assert path.read_bytes().startswith(b"\x89PNG") and not path.is_symlink()
    assert target.read_bytes() == b"the link's target"  # --force replaces the link, never writes through it
