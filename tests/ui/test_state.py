"""ViewerState without a window: no GL, no Xvfb, no imgui."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from madview.errors import UsageError
from madview.ship import load_ship
from madview.ui.state import KINDS, AnimationRow, CurveData, KindRow, ViewerState

F32 = np.float32
REPO = Path(__file__).resolve().parents[2]


def test_state_formats_and_anim_import_no_gl_glfw_or_imgui(tiny_ship):
    code = (
        "import sys\n"
        "import madview.formats, madview.anim, madview.ui.state\n"
        "import madview.anim.states, madview.anim.player, madview.anim.pose, madview.anim.tcb\n"
        "from madview.formats import mad, geo, lif, shp, lod, big, script\n"
        "from madview.ship import load_ship\n"
        "from madview.ui.state import ViewerState\n"
        f"st = ViewerState(load_ship({str(tiny_ship)!r}), start='built')\n"
        "st.select_animation('Wings_Open'); st.advance(0.05); st.curves(); st.kind_rows(); st.ghost_poses(2)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('moderngl', 'glfw', 'imgui_bundle', 'OpenGL'))\n"
        "print('LOADED', bad)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "LOADED []" in r.stdout, r.stdout


def _state(tiny_ship, **kw) -> ViewerState:
    return ViewerState(load_ship(str(tiny_ship)), **kw)


def test_rows_are_typed_and_every_kind_is_shown(tiny_ship):
    st = _state(tiny_ship, start="built")
    rows = st.kind_rows()
    assert [r.kind for r in rows] == list(KINDS) and all(isinstance(r, KindRow) for r in rows)
    by = {r.kind: r for r in rows}
    # MadStartInfo built: the wings folded (Wings_Open paused at its start), but an R1 "Moth" is
    # none of the three types the game gives a start status: dock stays none (PLAYBACK.md §5)
    assert by["dock"].declared and by["dock"].status == "none"
    assert by["dock"].can_open and by["dock"].can_close
    assert "docks" in by["dock"].trigger and "launches" in by["dock"].trigger
    for kind in ("gun", "special"):
        assert not by[kind].declared and by[kind].status == "none"
        assert not by[kind].can_open and "declares no" in by[kind].open_reason
    assert by["door"].status == "closed" and not by["door"].can_close
    anims = st.animation_rows()
    assert all(isinstance(a, AnimationRow) for a in anims)
    assert [a.name for a in anims] == [
        "Wings_Close",
        "Wings_Open",
        "Wings_Close_Damaged",
        "Wings_Open_Damaged",
    ]
    assert anims[1].duration == pytest.approx(0.2, abs=1e-6) and anims[1].objects == ("Wing_L", "Wing_R")
    m = st.machine_row()
    assert m.current == "Wings_Open" and m.paused and m.follow_up is None


def test_requests_work_from_none_and_fill_the_follow_up_slot(tiny_ship):
    st = _state(tiny_ship, start="built")
    st.set_health(0.3)  # below the dock threshold 0.5: the damaged variant
    st.request("dock", "open")  # from none: plays
    by = {r.kind: r for r in st.kind_rows()}
    assert by["dock"].status == "opening"
    assert by["dock"].picked_name == "Wings_Open_Damaged" and by["dock"].damaged
    m = st.machine_row()
    assert "Wings_Open_Damaged" in m.cued and m.current == "Wings_Open"  # starts at the next tick
    st.advance(0.02)
    assert st.machine_row().current == "Wings_Open_Damaged" and st.player.time == 0.0  # no time moved
    st.request("dock", "close")  # while opening: the follow-up slot
    assert st.machine_row().follow_up == "close dock"
    for _ in range(15):
        st.advance(0.02)
    assert st.machine_row().follow_up is None  # made when the open ended
    assert {r.kind: r for r in st.kind_rows()}["dock"].status == "closing"
    # close from none plays its clip too
    st2 = _state(tiny_ship, start="rest")
    st2.request("dock", "close")
    assert {r.kind: r for r in st2.kind_rows()}["dock"].status == "closing"
    with pytest.raises(UsageError):
        st.request("wings", "open")


def test_key_stepping_first_last(tiny_ship):
    st = _state(tiny_ship, start="rest")
    st.select_animation("Wings_Open")
    st.select_object("Wing_L")
    st.seek(0.0)
    assert st.key_times() == pytest.approx([0.0, 0.1, 0.2], abs=1e-6)
    assert st.next_key(+1) and st.player.time == pytest.approx(0.1, abs=1e-6) and st.player.paused
    assert st.next_key(+1) and st.player.time == pytest.approx(0.2, abs=1e-6)
    assert not st.next_key(+1)  # no key after the last
    assert st.next_key(-1) and st.player.time == pytest.approx(0.1, abs=1e-6)
    st.first_frame()
    assert st.player.time == 0.0
    st.last_frame()
    assert st.player.time == pytest.approx(0.2, abs=1e-6)
    # keys of any object: the body has no track, so the same three here; step() is on the frame grid
    assert st.key_times(all_objects=True) == pytest.approx([0.0, 0.1, 0.2], abs=1e-6)
    st.first_frame()
    st.step(+2)
    assert st.player.time == pytest.approx(2 / 30, abs=1e-6)


def _play(st, name, mode=None, **kw):
    st.select_animation(name)
    if mode:
        st.set_mode(mode, **kw)
    st.player.seek(0.0)


def test_ping_pong_turns_at_both_ends(tiny_ship):
    st = _state(tiny_ship, start="rest")
    _play(st, "Wings_Open", "pingpong")  # 0.2 s long
    st.advance(0.25)
    assert st.player.time == pytest.approx(0.15, abs=1e-5) and st.player.playing
    st.advance(0.1)
    assert st.player.time == pytest.approx(0.05, abs=1e-5)
    st.advance(0.1)  # turns at the start: forward again
    assert st.player.time == pytest.approx(0.05, abs=1e-5)
    st.advance(0.05)
    assert st.player.time == pytest.approx(0.10, abs=1e-5)


def test_repeat_n_then_holds_the_end_and_reverse_plays_backwards(tiny_ship):
    st = _state(tiny_ship, start="rest")
    _play(st, "Wings_Open", "repeat", repeat=2)
    st.advance(0.25)
    assert st.player.time == pytest.approx(0.05, abs=1e-5) and st.player.playing
    st.advance(0.2)  # the second pass ends: held at the end, paused
    assert st.player.paused and st.player.time == pytest.approx(0.2, abs=1e-6)
    st.set_mode("once")
    st.set_reverse(True)
    st.select_animation("Wings_Open")
    assert st.player.time == pytest.approx(0.2, abs=1e-6)  # reverse starts at the end
    st.advance(0.05)
    assert st.player.time == pytest.approx(0.15, abs=1e-5)


def test_game_clock_runs_whole_float32_ticks(tiny_ship):
    st = _state(tiny_ship, start="rest")
    st.select_animation("Wings_Open")
    st.set_clock("16")
    st.advance(0.1)  # one tick (1/16 = 0.0625) and 0.0375 s carried over
    assert st.ticks == 1
    st.advance(0.1)  # 0.1375 s: two more ticks
    assert st.ticks == 3
    start = F32(st.player.start)
    want = start
    for _ in range(3):
        want = F32(want + F32(1 / 16))
    assert st.player.tau == float(want)
    st.step(-1)  # on the game clock a step is one tick (back: the game run again to tick 2)
    assert st.player.tau == float(F32(want - F32(1 / 16))) and not st.running and st.ticks == 2
    st.step(+1)  # tick 3 again: 0.1875; tick 4 would be 0.25 > 0.2: the game stops the clip there
    st.step(+1)
    assert st.ticks == 4 and st.current_animation is None  # the rest pose, as the game shows it
    st.set_clock("64")
    assert st.hz == 64
    with pytest.raises(UsageError, match="clock"):
        st.set_clock("30")


def test_curves_of_the_selected_object(tiny_ship):
    st = _state(tiny_ship, start="rest")
    st.select_animation("Wings_Open")
    st.select_object("Wing_L")
    c = st.curves()
    assert isinstance(c, CurveData) and c.object == "Wing_L" and c.animation == "Wings_Open"
    track = st.ship.mad.tracks[[t.name for t in st.ship.mad.tracks].index("Wing_L")]
    real = np.asarray(track.times)[1:-1]
    inside = (real >= c.start - 1e-6) & (real <= c.end + 1e-6)
    assert np.array_equal(c.key_times, real[inside]) and len(c.key_times) == 3
    assert np.allclose(c.key_values, np.asarray(track.values)[1:-1][inside])
    assert c.key_tcb.shape == (3, 3) and list(c.key_frames) == [7, 10, 13]
    # the sampled curve passes through the keys at the clip's ends; b folds from +1.2 to 0
    assert c.samples.shape == (len(c.sample_times), 6)
    assert np.allclose(c.samples[0], c.key_values[0], atol=1e-5)
    assert np.allclose(c.samples[-1], c.key_values[-1], atol=1e-5)
    assert c.samples[0, 5] == pytest.approx(1.2, abs=1e-5) and c.samples[-1, 5] == pytest.approx(0, abs=1e-5)
    assert c.padding_times[0] == -1.0 and c.padding_times[1] == pytest.approx(real.max() + 1, abs=1e-5)
    st.select_object("Body")  # no track: no curves
    assert st.curves() is None


def test_ghosts_and_reload_keep_time(tiny_ship):
    st = _state(tiny_ship, start="rest")
    st.select_animation("Wings_Open")
    st.seek(0.1)  # frame 3 of 6
    g = st.ghost_poses(2)
    assert [k for k, _w in g] == [-2, -1, 1, 2]
    assert not np.allclose(g[0][1], g[-1][1])
    st.last_frame()
    assert [k for k, _w in st.ghost_poses(2)] == [-2, -1]  # none past the clip's end
    st.seek(0.1)
    st.set_mode("loop")
    st.swap_ship(load_ship(str(tiny_ship)))
    assert st.current_animation == "Wings_Open" and st.player.time == pytest.approx(0.1, abs=1e-6)
    assert st.player.paused and st.mode == "loop" and st.player.loop is True


def test_display_options_are_the_renderers_own_type(tiny_ship):
    from madview.render.options import RenderOptions
    from madview.ui.state import StatePair

    st = _state(tiny_ship)
    assert type(st.display) is RenderOptions
    rev = st.revision
    assert st.set_display("team_base", (1, 0, 0)) is True  # a new colour: the scene is made again
    assert st.set_display("team_base", (1.0, 0.0, 0.0)) is False
    assert st.display.team_colors()[0] == (255, 0, 0) and st.revision == rev + 2
    st.set_display("light", "headlight")
    assert st.display.lighting.name == "headlight" and st.display_option("light") == "headlight"
    st.set_display("curves", True)  # the viewer's own toggles stay on the state, not in RenderOptions
    assert st.show_curves and st.display_option("curves") and not hasattr(st.display, "curves")
    with pytest.raises(UsageError, match="unknown display option 'sparkle'"):
        st.set_display("sparkle", True)
    pair = StatePair(st, _state(tiny_ship))
    pair.set_display("wireframe", True)
    assert pair.b.display is st.display and pair.b.display.wireframe


def _pose_rows(ship, *args):
    """``pose --clock ... --json`` rows, as the command writes them."""
    import json

    r = subprocess.run(
        [sys.executable, "-m", "madview", "pose", str(ship), *args, "--json"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    return [json.loads(line) for line in r.stdout.splitlines()]


SHARED = ("tick", "time", "animation", "anim_time", "paused", "status")


def _same(row, state):
    return {k: row[k] for k in SHARED} == {k: state[k] for k in SHARED}


def test_game_clock_steps_go_where_the_games_ticks_go(gun_ship):
    """Issue 28 item 1: a gun clip 0 -> 2.7333 s stepped at 16 Hz shows what pose --clock shows,
    row by row, up to and past its end (status open, the rest pose), and back."""
    rows = _pose_rows(gun_ship, "--clock", "16", "--open", "gun")
    assert len(rows) == 46 and rows[44]["anim_time"] == 2.6875 and rows[45]["status"]["gun"] == "open"
    st = _state(gun_ship)
    st.set_clock("16")
    st.set_speed(0.0)
    seen = [st.state_json()]
    st.request("gun", "open")  # made at tick 0: tick 1 starts the clip, as pose's --open
    for _ in range(len(rows) - 1):
        st.step(+1)
        seen.append(st.state_json())
    assert [s["tick"] for s in seen] == list(range(len(rows)))
    bad = [k for k, (r, s) in enumerate(zip(rows, seen)) if not _same(r, s)]
    assert bad == [], (rows[bad[0]], seen[bad[0]])
    assert seen[-1]["clip"] is None and seen[-1]["cued"]["animation"] == "Gun_Open"
    # back, one tick at a time, by running the game again
    st.step(-3)
    assert _same(rows[42], st.state_json())
    # Home: the tick the clip starts at, then tick 0; End: its last shown tick, then the game's stop
    st.first_frame()
    assert st.ticks == 1 and st.player.time == 0.0
    st.first_frame()  # tick 0 with the request made there: cued, its start flagged
    now = st.state_json()
    assert now["tick"] == 0 and now["clip"] is None and now["start_pending"]
    assert now["status"]["gun"] == "opening"
    st.last_frame()  # no clip shown at tick 0: End is where the game stops
    assert st.ticks == 45 and _same(rows[45], st.state_json())
    st.first_frame()
    st.step(+3)
    st.last_frame()  # in the clip: the last tick it is shown at, still opening
    assert st.ticks == 44 and _same(rows[44], st.state_json())
    st.last_frame()
    assert st.ticks == 45 and _same(rows[45], st.state_json())
    # scrubbing snaps to a tick of this pass of the clip
    st.first_frame()
    st.first_frame()
    st.step(+5)
    st.seek(1.0)
    assert st.ticks == 17 and _same(rows[17], st.state_json())
    st.seek(2.7333)  # the clip's end is between two ticks: the last one it is shown at
    assert st.ticks == 44 and st.player.tau == 2.6875
    # keys: the first tick at or past the next key (the tiny ship's keys are at frames 0, 41, 82)
    st.first_frame()
    st.select_object("Wing_L")
    assert st.next_key(+1) and st.ticks == 1 + 22 and st.player.tau == 1.375  # 41/30 = 1.3667
    assert st.next_key(+1) and st.ticks == 44  # the end key is never reached: the last tick before
    assert not st.next_key(+1)
    assert st.next_key(-1) and st.player.tau == 1.3125  # the last tick at or before 41/30
    # ten steps from the request: ten ticks, the tick counter and the clip agree
    st.first_frame()
    st.first_frame()
    st.step(+10)
    assert _same(rows[10], st.state_json()) and st.timeline().status.endswith("tick 10 (clock held)")


def _broken(tiny_ship):
    """The tiny ship with MadStartInfo built naming a clip the .mad lacks (issue 28 item 11)."""
    text = tiny_ship.read_text().replace(
        "MadStartInfo 0 , Wings_Open , 1 , Wings_Open", "MadStartInfo 0 , x , 1 , Mech"
    )
    tiny_ship.write_text(text)
    return tiny_ship


def test_a_start_clip_the_mad_lacks_opens_at_the_rest_pose_with_the_error(tiny_ship):
    st = _state(_broken(tiny_ship))  # no --start: the .shp says built
    assert st.start_mode == "built" and st.current_animation is None
    assert "'Mech'" in st.start_error and "Wings_Open" in st.start_error and "rest pose" in st.start_error
    assert st.state_json()["start_error"] == st.start_error
    st.set_start_mode("rest")
    assert st.start_error is None
    st.set_start_mode("built")
    assert "'Mech'" in st.start_error
    st.request("dock", "open")  # the rest of the ship works
    st.advance(0.0)
    assert st.current_animation == "Wings_Open"


def test_a_start_clip_of_another_kind_says_why_it_shows_in_this_row(tmp_path):
    """An R1 Probe started built: its Special clip paused at its start, Dock set closed by the game."""
    from tests.ui.conftest import write_tiny_ship

    shp = write_tiny_ship(
        tmp_path / "probe",
        "LODFile Moth.lod\nBindAnimations TRUE\n"
        "MadSpecialCaseAnims 1, Wings_Open, 1, Wings_Close, 0, 0\n"
        "MadStartInfo 0 , x , 1 , Wings_Open\n",
    )
    for ext in (".shp", ".mad"):
        shp.with_suffix(ext).rename(shp.with_name("Probe" + ext))
    st = _state(shp.with_name("Probe.shp"))
    by = {r.kind: r for r in st.kind_rows()}
    assert by["dock"].status == "closed" and by["dock"].picked_name == "Wings_Open"
    assert by["dock"].action == "start"
    note = by["dock"].note
    assert note and "MadSpecialCaseAnims" in note and "R1 Probe" in note and "dock closed" in note
    assert by["special"].note is None and by["gun"].note is None


def test_game_lod_follows_the_distance_with_the_games_hysteresis(lod_ship):
    """Issue 27: out beyond sqrt(bOff0 * s), back in inside sqrt(bOn0 * s); the level's own
    mesh and binding (its misspelt wing_L stands still), the clock going on."""
    st = _state(lod_ship, start="rest")
    st.select_animation("Wings_Open")
    st.seek(0.1)
    assert st.lod_mode == "game" and st.lod_level == 0
    st.set_camera_distance(7.7)  # inside sqrt(60) = 7.746
    assert st.lod_level == 0 and st.object_names()[1] == "Wing_L"
    st.set_camera_distance(7.8)
    assert st.lod_level == 1 and st.object_names() == ["Body", "wing_L", "Wing_R"]
    assert "bOff0" in st.lod_pick.reason
    pose = st.pose()
    assert list(pose.animated) == [False, False, True]  # wing_L: no track of its name at LOD 1
    assert [sp.track for sp in st.still_parts()] == ["Wing_L"] and st.still_parts()[0].near == "wing_L"
    assert list(st.still_mask()) == [False, True, False]
    assert st.player.time == pytest.approx(0.1, abs=1e-6)  # the clip goes on where it was
    st.set_camera_distance(7.5)  # between sqrt(54) = 7.348 and 7.746: stays out (hysteresis)
    assert st.lod_level == 1
    st.set_camera_distance(7.3)
    assert st.lod_level == 0 and st.still_parts() == [] and list(st.pose().animated) == [False, True, True]
    st.set_lod_scale(1.0)  # now out beyond 10
    st.set_camera_distance(9.9)
    assert st.lod_level == 0
    st.set_camera_distance(10.1)
    assert st.lod_level == 1
    doc = st.state_json()
    assert (doc["lod"], doc["lod_type"], doc["lod_picked"], doc["distance"]) == (1, "mesh", True, 10.1)
    assert doc["lod_reason"].startswith("LOD 1 (d = 10.1 > √(bOff0 · 1)")
    assert doc["still"] == ["Wing_L"] and doc["lod_scale"] == 1.0
    lines = st.lod_lines()
    assert any("beyond 10 (back in inside 9.487)" in line for line in lines), lines
    st.set_lod("0")  # chosen by hand: the distance no longer picks
    st.set_camera_distance(100.0)
    assert st.lod_level == 0 and not st.state_json()["lod_picked"]
    with pytest.raises(UsageError, match="game or 0..1"):
        st.set_lod("2")


def test_the_timeline_runs_again_from_kept_states_with_what_was_done(gun_ship, monkeypatch):
    """Steps back across kept states (every 4 ticks here) and a request made mid-clip (a close
    while opening: the follow-up slot) give pose --clock's rows with --request 21:close:gun."""
    import madview.ui.state as state_mod

    monkeypatch.setattr(state_mod, "CHECKPOINT_TICKS", 4)
    rows = _pose_rows(gun_ship, "--clock", "16", "--open", "gun", "--request", "21:close:gun")
    st = _state(gun_ship)
    st.set_clock("16")
    st.set_speed(0.0)
    st.request("gun", "open")
    st.step(+30)
    st.step(-10)  # back to tick 20, from a kept state
    st.request("gun", "close")  # made at tick 20: pose's request before tick 21
    assert st.state_json()["follow_up"] == {"kind": "gun", "action": "close"}
    st.last_frame()
    st.last_frame()
    end = st.ticks
    assert end == len(rows) - 1, (end, len(rows))
    for k in range(end, 0, -1):
        assert _same(rows[k], st.state_json()), k
        st.step(-1)
    st.step(+len(rows) - 1)  # and forward again over the same ticks
    assert _same(rows[-1], st.state_json())


def test_lod_lines_are_written_in_the_panels_glyphs(lod_ship):
    """The panel's font has ASCII and Latin-1 only: the pick's "√(bOff0 · 0.6)" showed as "?"."""
    from madview.ui.panel import plain

    st = _state(lod_ship)
    for d in (8.0, 7.5, 7.0):
        st.set_camera_distance(d)
        lines = [plain(x) for x in st.lod_lines()]
        assert lines and all(ord(c) < 256 for line in lines for c in line), lines
    assert "sqrt(bOn0 · 0.6) = 7.348" in " ".join(lines)


def test_a_reload_in_game_lod_mode_shows_the_level_the_distance_picks(lod_ship):
    st = _state(lod_ship, start="rest")
    st.set_camera_distance(8.0)
    assert st.lod_drawn == 1
    st.swap_ship(load_ship(str(lod_ship)))  # the reloaded ship comes at level 0
    st.set_camera_distance(8.0)
    assert st.lod_level == st.lod_drawn == 1 and st.object_names()[1] == "wing_L"
    st.set_lod("0")
    st.swap_ship(load_ship(str(lod_ship)))  # a level chosen by hand is kept
    assert st.lod_drawn == 0 and st.lod_mode == "0"


def test_a_clip_picked_on_the_game_clock_is_pose_clock_anim_row_by_row(gun_ship):
    rows = _pose_rows(gun_ship, "--clock", "16", "--anim", "Gun_Open")
    st = _state(gun_ship)
    st.set_clock("16")
    st.select_animation("Gun_Open")  # tick 0: the clip at its start, as pose --clock --anim
    st.set_speed(0.0)
    for k, row in enumerate(rows):
        assert _same(row, st.state_json()), k
        st.step(+1)
    assert st.state_json()["clip"] is None and st.state_json()["status"]["gun"] == "none"  # not a request
