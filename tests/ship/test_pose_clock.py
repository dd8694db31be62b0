"""``madview pose --clock HZ``: PLAYBACK.md §4–§5 tick by tick, worked out by hand and asserted on the rows.

Ships are written by ``tests/anim/gameships.py`` (marker objects, one track). At 16 Hz a tick is
0.0625 s exactly, so the clip times below are exact float32 sums unless a test says otherwise.
Row k is written after tick k ran; requests for tick k are made before it runs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from madview import cli
from tests.anim.gameships import FULL_CLIPS, FULL_GROUPS, full_ship, write_ship

F32 = np.float32
#: one schema on both clocks (issue 28 item 12; docs/clock.md "The rows")
ROW_KEYS = {
    "ship", "clock", "tick", "time", "lod", "lod_type", "distance", "lod_reason", "animation", "anim_time",
    "paused", "ended", "status", "cued", "follow_up", "start_pending", "choice", "requests", "notes", "objects",
}  # fmt: skip
NEW = {"gun": "none", "dock": "none", "special": "none", "door": "closed"}


def run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def rows(capsys, ship, *args) -> list[dict]:
    rc, out, err = run(capsys, "pose", ship, "--clock", 16, *args, "--json")
    assert rc == 0, err

    def no_constants(c):
        raise AssertionError(f"non-JSON token {c} in pose --json")

    return [json.loads(line, parse_constant=no_constants) for line in out.splitlines()]


def fails(capsys, *argv) -> str:
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def st(**kw) -> dict:
    d = dict(NEW)
    d.update(kw)
    return d


def shown(r) -> tuple:
    """(animation, anim_time, paused) of a row."""
    return r["animation"], r["anim_time"], r["paused"]


@pytest.fixture
def ship(tmp_path):
    return full_ship(tmp_path)


# ------------------------------------------------------------------------------------ schema


def test_rows_schema_times_and_row_zero(capsys, ship):
    rs = rows(capsys, ship, "--ticks", 3)
    assert [r["tick"] for r in rs] == [0, 1, 2, 3]
    for k, r in enumerate(rs):
        assert set(r) == ROW_KEYS
        assert r["time"] == k / 16
        assert r["ship"] == "Tester"
        assert set(r["status"]) == {"gun", "dock", "special", "door"}
        assert r["objects"] and set(r["objects"][0]) == {"name", "parent", "animated", "local", "world"}
    # a new ship, no start mode: nothing current, gun/dock/special none, door closed
    assert all(shown(r) == (None, None, False) and r["status"] == NEW for r in rs)


def test_text_output_is_one_line_per_tick(capsys, ship):
    rc, out, err = run(
        capsys,
        "pose",
        ship,
        "--clock",
        16,
        "--ticks",
        5,
        "--request",
        "2:open:gun",
        "--request",
        "3:close:gun",
    )
    assert rc == 0, err
    lines = out.splitlines()
    assert len(lines) == 6
    assert "tick    1" in lines[1] and "rest pose" in lines[1] and "gun=none" in lines[1]
    assert "tick    2" in lines[2] and "gun=opening" in lines[2] and "cued=open gun: Gun_Open" in lines[2]
    assert "Gun_Open t=0 " in lines[2] and "Gun_Open t=0.0625" in lines[3]
    assert "follow-up=close gun" in lines[3]


# ------------------------------------------------------------------------- none -> open


def test_none_to_open_starts_at_the_next_tick_and_ends_on_the_last_tick(capsys, ship):
    rs = rows(capsys, ship, "--ticks", 8, "--request", "1:open:gun")
    assert rs[0]["status"] == NEW
    # tick 1: accepted (status opening) and, in the same tick, the flagged start: Gun_Open at 0.0
    assert rs[1]["status"] == st(gun="opening") and shown(rs[1]) == ("Gun_Open", 0.0, False)
    assert [r["anim_time"] for r in rs[1:6]] == [0.0, 0.0625, 0.125, 0.1875, 0.25]
    # tick 6: 0.25 + 0.0625 > 0.25: the clip ends; gun open; rest pose (rest = open)
    assert shown(rs[6]) == (None, None, False) and rs[6]["status"] == st(gun="open")
    assert not any(o["animated"] for o in rs[6]["objects"])
    assert rs[7] == {**rs[6], "tick": 7, "time": 7 / 16} and rs[8]["status"] == st(gun="open")


def test_none_to_close_plays_the_close_clip_then_pauses_open_at_its_start(capsys, ship):
    rs = rows(capsys, ship, "--ticks", 7, "--request", "1:close:gun")
    assert rs[1]["status"] == st(gun="closing") and shown(rs[1]) == ("Gun_Close", 0.5, False)
    assert rs[5]["anim_time"] == 0.75
    # the closed pose: the first normal open clip, started and paused at its start
    assert shown(rs[6]) == ("Gun_Open", 0.0, True) and rs[6]["status"] == st(gun="closed")
    assert shown(rs[7]) == ("Gun_Open", 0.0, True)


def test_a_request_accepted_while_a_start_is_flagged_time_does_not_move_that_tick(capsys, ship):
    """The tick that starts a clip advances nothing: two ticks show startTime then start + dt."""
    rs = rows(capsys, ship, "--ticks", 3, "--request", "2:open:dock")
    assert shown(rs[1]) == (None, None, False)
    assert shown(rs[2]) == ("Wings_Open", 2.0, False) and shown(rs[3]) == ("Wings_Open", 2.0625, False)


def test_open_while_open_or_opening_is_ignored(capsys, ship):
    rs = rows(
        capsys,
        ship,
        "--ticks",
        9,
        "--request",
        "1:open:gun",
        "--request",
        "3:open:gun",
        "--request",
        "8:open:gun",
    )
    # tick 3's open changes nothing: the clip runs on
    assert [r["anim_time"] for r in rs[1:6]] == [0.0, 0.0625, 0.125, 0.1875, 0.25]
    assert rs[6]["status"] == st(gun="open")
    # tick 8: already open -> ignored, nothing starts
    assert shown(rs[8]) == shown(rs[9]) == (None, None, False) and rs[9]["status"] == st(gun="open")


# -------------------------------------------------------------------------------- follow-up


def test_close_while_opening_waits_in_the_follow_up_slot(capsys, ship):
    rs = rows(capsys, ship, "--ticks", 13, "--request", "1:open:gun", "--request", "3:close:gun")
    assert rs[3]["status"] == st(gun="opening") and rs[3]["anim_time"] == 0.125  # nothing else happens
    # tick 6: Gun_Open ends -> gun open, rest pose, then the follow-up close is made: closing, cued
    assert rs[6]["status"] == st(gun="closing") and shown(rs[6]) == (None, None, False)
    # tick 7: one tick after the clip before it ended, Gun_Close starts
    assert shown(rs[7]) == ("Gun_Close", 0.5, False)
    assert rs[11]["anim_time"] == 0.75
    assert shown(rs[12]) == ("Gun_Open", 0.0, True) and rs[12]["status"] == st(gun="closed")


def test_the_follow_up_slot_is_one_per_ship_and_the_last_request_wins(capsys, ship):
    """gun opening, dock ... : a close gun then an open special (special none -> accepted, replaces)
    are different; here both follow-ups target kinds in motion: the second replaces the first."""
    rs = rows(
        capsys,
        ship,
        "--ticks",
        20,
        "--request",
        "1:close:dock",
        "--request",
        "2:open:dock",
        "--request",
        "2:open:dock",
        "--request",
        "4:close:gun",
    )
    # close dock accepted before tick 1 (dock closing), started by tick 1; open dock at 2 ->
    # follow-up (twice, same slot); close gun at 4: gun is none -> accepted, and tick 4 replaces
    # the dock's clip with it; dock stays closing
    assert shown(rs[1]) == ("Wings_Close", 3.0, False) and shown(rs[3]) == ("Wings_Close", 3.125, False)
    assert rs[4]["status"] == st(gun="closing", dock="closing")
    assert shown(rs[4]) == ("Gun_Close", 0.5, False)
    # Gun_Close: 0.5 at tick 4 .. 0.75 at tick 8; tick 9 ends it -> gun closed, Gun_Open paused,
    # then the follow-up "open dock" is made: dock is closing -> back into the slot, which clears
    assert rs[8]["anim_time"] == 0.75
    assert rs[9]["status"] == st(gun="closed", dock="closing")
    assert shown(rs[9]) == ("Gun_Open", 0.0, True)
    assert all(shown(r) == ("Gun_Open", 0.0, True) and r["status"] == rs[9]["status"] for r in rs[9:])


def test_follow_up_of_another_kind_replaces_the_slot(capsys, ship):
    rs = rows(
        capsys,
        ship,
        "--ticks",
        30,
        "--request",
        "1:close:gun",
        "--request",
        "2:open:gun",
        "--request",
        "3:close:special",
        "--request",
        "3:open:special",
        "--request",
        "4:open:gun",
    )
    # 1: close gun accepted; 2: open gun -> slot = open gun; 3: close special accepted (special none)
    #    -> cue replaced (gun stays closing), and the same tick open special -> slot = open special
    #    (replacing open gun); 4: open gun -> slot = open gun again (replacing open special)
    assert rs[3]["status"] == st(gun="closing", special="closing")
    assert shown(rs[3]) == ("Spec_Close", 4.5, False)
    # Spec_Close 4.5 (tick 3) .. 4.75 (tick 7); tick 8 ends it: special closed, Spec_Open paused;
    # follow-up open gun: gun is closing -> slot again -> cleared: dropped
    assert rs[7]["anim_time"] == 4.75
    assert rs[8]["status"] == st(gun="closing", special="closed") and shown(rs[8]) == ("Spec_Open", 4.0, True)
    assert all(r["status"] == rs[8]["status"] and shown(r) == shown(rs[8]) for r in rs[8:])


# ------------------------------------------------------------------ replaced kind, dropped follow-up


def test_replaced_kind_stays_opening_and_its_close_is_dropped(capsys, ship):
    rs = rows(
        capsys,
        ship,
        "--ticks",
        24,
        "--request",
        "1:open:gun",
        "--request",
        "3:open:dock",
        "--request",
        "5:close:gun",
        "--request",
        "6:open:gun",
    )
    assert rs[2]["anim_time"] == 0.0625
    # 3: dock accepted, tick 3 replaces Gun_Open with its clip; gun STAYS opening
    assert shown(rs[3]) == ("Wings_Open", 2.0, False) and rs[3]["status"] == st(gun="opening", dock="opening")
    # 5: close gun while gun is opening -> follow-up; 6: open gun while opening -> ignored
    # Wings_Open 2.0 (tick 3) .. 2.5 (tick 11); tick 12 ends it: dock open, rest pose; the follow-up
    # close gun is made again, finds gun still opening -> dropped
    assert rs[11]["anim_time"] == 2.5
    assert shown(rs[12]) == (None, None, False) and rs[12]["status"] == st(gun="opening", dock="open")
    assert all(r["status"] == rs[12]["status"] and shown(r) == (None, None, False) for r in rs[12:])
    rc, out, _ = run(
        capsys,
        "pose",
        ship,
        "--clock",
        16,
        "--ticks",
        12,
        "--request",
        "1:open:gun",
        "--request",
        "3:open:dock",
        "--request",
        "5:close:gun",
    )
    last = out.splitlines()[-1]
    assert "follow-up" in last and "dropped" in last
    assert "follow-up=" not in last


def test_replaced_kind_ignores_later_opens_forever(capsys, ship):
    rs = rows(
        capsys,
        ship,
        "--ticks",
        40,
        "--request",
        "1:open:special",
        "--request",
        "2:open:door",
        "--request",
        "20:open:special",
        "--request",
        "30:close:special",
    )
    assert rs[2]["status"] == st(special="opening", door="opening")
    # Door_Open: 5.0 at tick 2 .. 5.5 at tick 10; tick 11 ends: door open, Door_Close paused
    assert shown(rs[2]) == ("Door_Open", 5.0, False) and rs[10]["anim_time"] == 5.5
    assert shown(rs[11]) == ("Door_Close", 6.0, True) and rs[11]["status"] == st(
        special="opening", door="open"
    )
    # 20: open special ignored (still opening); 30: close special -> follow-up slot, never made
    assert all(shown(r) == ("Door_Close", 6.0, True) and r["status"] == rs[11]["status"] for r in rs[11:])


# ------------------------------------------------------------------------------- door


def test_door_from_closed(capsys, ship):
    rs = rows(
        capsys,
        ship,
        "--ticks",
        30,
        "--request",
        "1:close:door",
        "--request",
        "2:open:door",
        "--request",
        "14:close:door",
    )
    # closed: close ignored; open accepted at 2, starts at 2 (flag) -> Door_Open 5.0
    assert rs[1]["status"] == NEW and shown(rs[1]) == (None, None, False)
    assert shown(rs[2]) == ("Door_Open", 5.0, False) and rs[2]["status"] == st(door="opening")
    assert rs[10]["anim_time"] == 5.5
    # 11: ends -> open, the first door-close clip paused at its start
    assert shown(rs[11]) == ("Door_Close", 6.0, True) and rs[11]["status"] == st(door="open")
    # 14: close -> Door_Close from its start, unpaused
    assert shown(rs[14]) == ("Door_Close", 6.0, False) and rs[14]["status"] == st(door="closing")
    assert rs[22]["anim_time"] == 6.5
    # 23: ends -> closed, rest pose (the door's rest = closed)
    assert shown(rs[23]) == (None, None, False) and rs[23]["status"] == NEW
    assert not any(o["animated"] for o in rs[23]["objects"])


# --------------------------------------------------------------------------- start statuses


@pytest.mark.parametrize(
    "race,name,mode,want",
    [
        ("R1", "HeavyDefender", "placed", st(gun="closed")),
        ("R1", "HeavyDefender", "built", st(gun="closed")),
        ("R1", "Probe", "built", st(dock="closed")),
        ("R1", "Probe", "placed", NEW),
        ("R2", "HeavyCorvette", "built", st(dock="closed")),
        ("R2", "HeavyCorvette", "placed", NEW),
        ("R2", "HeavyDefender", "placed", NEW),  # the race matters
        ("R2", "Probe", "built", NEW),
        ("R1", "Tester", "built", NEW),  # every other ship keeps none
        ("R1", "Tester", "placed", NEW),
    ],
)
def test_start_statuses_by_ship_type(capsys, tmp_path, race, name, mode, want):
    ship = full_ship(tmp_path, name=name, race=race)
    rs = rows(capsys, ship, "--ticks", 2, "--start", mode)
    # flag 1: Gun_Open, flag 2: Wings_Open, started and paused at their start, before any tick
    anim = ("Gun_Open", 0.0) if mode == "placed" else ("Wings_Open", 2.0)
    for r in rs:
        assert shown(r) == (*anim, True) and r["status"] == want


def test_start_status_names_are_case_insensitive(capsys, tmp_path):
    ship = full_ship(tmp_path, name="heavydefender", race="r1")
    (r,) = rows(capsys, ship, "--ticks", 0, "--start", "built")
    assert r["status"] == st(gun="closed")


def test_start_pose_then_a_request_stops_it_at_the_next_tick(capsys, tmp_path):
    ship = full_ship(tmp_path, name="HeavyDefender")
    rs = rows(capsys, ship, "--ticks", 7, "--start", "placed", "--request", "1:open:gun")
    assert shown(rs[0]) == ("Gun_Open", 0.0, True) and rs[0]["status"] == st(gun="closed")
    assert shown(rs[1]) == ("Gun_Open", 0.0, False) and rs[1]["status"] == st(gun="opening")
    assert rs[5]["anim_time"] == 0.25 and rs[6]["status"] == st(gun="open")


def test_no_start_mode_or_flag_zero_keeps_the_new_ship(capsys, tmp_path):
    ship = full_ship(tmp_path, name="HeavyDefender", start_info="0 , Gun_Open , 0 , Gun_Open")
    (r,) = rows(capsys, ship, "--ticks", 0, "--start", "placed")
    assert shown(r) == (None, None, False) and r["status"] == NEW
    (r,) = rows(capsys, ship, "--ticks", 0)
    assert shown(r) == (None, None, False) and r["status"] == NEW


# ---------------------------------------------------------------------------- damaged pick


@pytest.mark.parametrize(
    "health,want",
    [
        (0.4, "Gun_Open"),  # float32(0.4) == float32(0.4): not below
        (0.399999995, "Gun_Open"),  # below float32(0.4) as a double, equal to it as float32
        (0.4000000059604645, "Gun_Open"),  # exactly float32(0.4)
        (float(np.nextafter(F32(0.4), F32(0))), "Gun_Open_D"),  # the float32 just below
        (0.2, "Gun_Open_D"),
        (1.0, "Gun_Open"),
    ],
)
def test_damaged_pick_compares_in_float32(capsys, tmp_path, health, want):
    ship = full_ship(tmp_path, gun_threshold=0.4)
    rs = rows(capsys, ship, "--ticks", 1, "--request", "1:open:gun", "--health", health)
    assert rs[1]["animation"] == want


def test_special_uses_the_gun_threshold_and_dock_the_wing_threshold(capsys, tmp_path):
    groups = dict(FULL_GROUPS)
    groups["special"] = [["Spec_Open"], ["Spec_Close"], ["Gun_Open_D"], []]
    groups["dock"] = [["Wings_Open"], ["Wings_Close"], ["Gun_Close_D"], []]
    ship = write_ship(tmp_path, "Tester", FULL_CLIPS, groups, gun_threshold=0.5, wing_threshold=0.25)
    a = rows(capsys, ship, "--ticks", 1, "--request", "1:open:special", "--health", 0.3)
    b = rows(capsys, ship, "--ticks", 1, "--request", "1:open:dock", "--health", 0.3)
    c = rows(capsys, ship, "--ticks", 1, "--request", "1:open:dock", "--health", 0.2)
    d = rows(capsys, ship, "--ticks", 1, "--request", "1:close:special", "--health", 0.3)
    assert a[1]["animation"] == "Gun_Open_D"
    assert b[1]["animation"] == "Wings_Open" and c[1]["animation"] == "Gun_Close_D"
    assert d[1]["animation"] == "Spec_Close"  # the damaged close group is empty: the normal one


def test_no_normal_clip_means_nothing_happens_even_with_a_damaged_one(capsys, tmp_path):
    groups = {"gun": [[], ["Gun_Close"], ["Gun_Open_D"], []]}
    ship = write_ship(tmp_path, "Tester", FULL_CLIPS, groups, gun_threshold=1.0)
    rs = rows(
        capsys, ship, "--ticks", 3, "--request", "1:open:gun", "--request", "1:open:dock", "--health", 0.1
    )
    assert all(shown(r) == (None, None, False) and r["status"] == NEW for r in rs)


# ------------------------------------------------------------------------- loop, stop, end


def test_loop_wraps_at_the_tick_with_one_float32_subtraction(capsys, tmp_path):
    clips = [("Spin", 1.0, 1.3, True), ("Spin_Close", 2.0, 2.25, False)]
    ship = write_ship(tmp_path, "Tester", clips, {"special": [["Spin"], ["Spin_Close"], [], []]})
    rs = rows(capsys, ship, "--ticks", 14, "--request", "1:open:special")
    dt, start, end = F32(0.0625), F32(1.0), F32(1.3)
    t, want = start, [float(start)]
    for _ in range(13):
        nxt = F32(t + dt)
        t = F32(F32(nxt - end) + start) if nxt > end else nxt  # §4: time + dt - end + start
        want.append(float(t))
    assert [r["anim_time"] for r in rs[1:]] == want
    assert want[5] == float(F32(F32(F32(1.25) + dt - end) + start))  # the first wrap, at tick 6
    assert 1.0 < want[5] < 1.0625
    assert all(r["animation"] == "Spin" and r["status"] == st(special="opening") for r in rs[1:])


def test_stop_before_the_end_when_no_tick_lands_on_it(capsys, tmp_path):
    """A 1.5333 s clip at 16 Hz: its last shown time is 1.5; the next tick stops it."""
    clips = [("Long_Open", 0.0, 1.5333333, False), ("Long_Close", 2.0, 3.5, False)]
    ship = write_ship(tmp_path, "Tester", clips, {"dock": [["Long_Open"], ["Long_Close"], [], []]})
    rs = rows(capsys, ship, "--ticks", 27, "--request", "1:open:dock")
    assert rs[25]["anim_time"] == 1.5 and rs[25]["animation"] == "Long_Open"
    assert shown(rs[26]) == (None, None, False) and rs[26]["status"] == st(dock="open")
    # the 1.5 s close clip: a tick lands on its end exactly, so the end pose is shown
    rs = rows(capsys, ship, "--ticks", 27, "--request", "1:close:dock")
    assert rs[25]["anim_time"] == 3.5 and rs[25]["animation"] == "Long_Close"
    assert shown(rs[26]) == ("Long_Open", 0.0, True) and rs[26]["status"] == st(dock="closed")


def test_64_hz_clock(capsys, ship):
    rc, out, err = run(
        capsys, "pose", ship, "--clock", 64, "--ticks", 18, "--request", "1:open:gun", "--json"
    )
    assert rc == 0, err
    rs = [json.loads(x) for x in out.splitlines()]
    assert rs[17]["anim_time"] == 0.25 and rs[17]["time"] == 17 / 64
    assert rs[18]["animation"] is None and rs[18]["status"]["gun"] == "open"


def test_default_ticks_run_until_the_game_ends(capsys, ship):
    rs = rows(capsys, ship, "--request", "1:open:gun", "--request", "3:close:gun")
    assert rs[-1]["tick"] == 12 and shown(rs[-1]) == ("Gun_Open", 0.0, True)
    assert rs[-2]["animation"] == "Gun_Close"
    (r,) = rows(capsys, ship)  # nothing asked: row 0 only
    assert r["tick"] == 0


def test_open_option_is_the_request_at_tick_one(capsys, ship):
    a = rows(capsys, ship, "--ticks", 7, "--open", "gun")
    b = rows(capsys, ship, "--ticks", 7, "--request", "1:open:gun")
    assert a == b


def test_anim_option_plays_the_clip_from_tick_zero(capsys, ship):
    rs = rows(capsys, ship, "--ticks", 6, "--anim", "gun_open")
    assert [r["anim_time"] for r in rs[:5]] == [0.0, 0.0625, 0.125, 0.1875, 0.25]
    assert shown(rs[5]) == (None, None, False) and rs[5]["status"] == NEW


def test_object_filter(capsys, ship):
    rs = rows(capsys, ship, "--ticks", 1, "--object", "Arm")
    assert [o["name"] for o in rs[0]["objects"]] == ["Arm"]


# ----------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "req",
    [
        "1:open",
        "x:open:gun",
        "1:shut:gun",
        "1:open:wings",
        "0:open:gun",
        "-1:open:gun",
        "1:open:gun:2x",
        "1:open:gun:2",
        "",
    ],
)
def test_bad_request_syntax(capsys, ship, req):
    line = fails(capsys, "pose", ship, "--clock", 16, "--ticks", 3, "--request", req)
    assert "--request" in line


@pytest.mark.parametrize("hz", ["0", "-16", "nan", "inf", "x", "1e-60"])
def test_bad_clock(capsys, ship, hz):
    assert "--clock" in fails(capsys, "pose", ship, "--clock", hz, "--ticks", 1)


def test_option_combinations(capsys, ship):
    assert "--clock" in fails(capsys, "pose", ship, "--request", "1:open:gun")
    assert "--clock" in fails(capsys, "pose", ship, "--ticks", 3)
    assert "--ticks" in fails(capsys, "pose", ship, "--clock", 16, "--time", 0.5)
    assert "after the last row" in fails(
        capsys, "pose", ship, "--clock", 16, "--ticks", 3, "--request", "4:open:gun"
    )
    assert "--ticks" in fails(capsys, "pose", ship, "--clock", 16, "--ticks", -1)
    assert "at most" in fails(capsys, "pose", ship, "--clock", 16, "--ticks", 10**7)


# ----------------------------------------------------------------------------- strict JSON


def test_non_finite_poses_never_print_nan_tokens(capsys, tmp_path):
    """Keys whose spline overflows (a hostile .mad): pose --json stays strict JSON, with or without
    --clock (a non-finite number is written as null with a warning, or the pose layer already
    drew the object at rest)."""
    from madview.formats import mad as mad_fmt

    ship = full_ship(tmp_path)
    mad_path = ship.with_suffix(".mad")
    mad = mad_fmt.read(mad_path)
    vals = np.array(mad.tracks[0].values, np.float32)
    # finite keys whose spline overflows float32 (differences of +-3.3e38): inf and nan poses
    vals[1:-1, 1] = np.float32(3.3e38) * np.where(np.arange(len(vals) - 2) % 2 == 0, 1, -1).astype(np.float32)
    vals[1:-1, 4] = vals[1:-1, 1]
    mad.tracks[0].values = vals
    mad_path.write_bytes(mad_fmt.write(mad))
    for args in (
        ["--clock", 16, "--ticks", 4, "--request", "1:open:gun"],
        ["--anim", "Gun_Open", "--time", 0.1],
    ):
        rc, out, err = run(capsys, "pose", ship, *args, "--json")
        assert rc == 0, err
        assert "NaN" not in out and "Infinity" not in out
        for line in out.splitlines():
            json.loads(line, parse_constant=lambda c: pytest.fail(f"token {c}"))
        assert "Traceback" not in err


def test_strict_json_helper_writes_null_and_warns():
    from madview.commands.pose import strict_json

    said = []
    text = strict_json({"a": [1.0, float("nan")], "b": {"c": float("inf")}, "d": "x"}, "tick 3", said.append)
    assert json.loads(text) == {"a": [1.0, None], "b": {"c": None}, "d": "x"}
    assert len(said) == 1 and "2 non-finite" in said[0] and "tick 3.a[1]" in said[0]
    said.clear()
    assert strict_json({"a": 1.0}, "x", said.append) == '{"a": 1.0}' and said == []


def test_start_status_of_a_ship_kept_in_a_folder_of_its_own(capsys, tmp_path):
    """R2/HeavyCorvette/HeavyCorvette.shp: the race is the enclosing R2, not the ship's folder."""
    ship = full_ship(tmp_path, name="HeavyCorvette", race="R2/HeavyCorvette")
    (r,) = rows(capsys, ship, "--ticks", 0, "--start", "built")
    assert r["status"] == st(dock="closed")
    ship = full_ship(tmp_path / "b", name="HeavyCorvette", race="R1/HeavyCorvette")
    (r,) = rows(capsys, ship, "--ticks", 0, "--start", "built")
    assert r["status"] == NEW
