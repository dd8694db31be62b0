"""ShipState, the ship's state of PLAYBACK.md §5, through its Python API (the tick-by-tick rows are
in tests/ship/test_pose_clock.py and tests/anim/test_game_sim.py).

Rewritten for issue 13: the first machine's tests encoded what the spec now contradicts (every
kind starting at its rest status, per-kind queues, a replaced kind jumping to its end status,
requests starting at once, a start animation setting its kind's status)."""

from __future__ import annotations

import random

import numpy as np
import pytest

from madview.anim.pose import Rig
from madview.anim.states import KINDS, Request, ShipState
from madview.errors import AnimationNotFound, MadviewError
from madview.formats import mad as mad_fmt
from madview.formats import shp as shp_fmt
from madview.formats.shp import AnimGroups, MadStartInfo

F32 = np.float32
FPS = 4  # every time an exact quarter second

NAMES = [
    "Gun_Open",
    "Gun_Close",
    "GO_D1",
    "GO_D2",
    "GC_D1",
    "Wings_Open",
    "Wings_Close",
    "WO_D",
    "WC_D",
    "Spec_Open",
    "Spec_Close",
    "SO_D",
    "SC_D",
    "Door_Open",
    "Door_Close",
    "Gun_Open2",
    "Loop_Open",
]
IDX = {n: i for i, n in enumerate(NAMES)}


def start_of(name):
    return 1.25 * IDX[name]  # window i: frames 5i .. 5i+4 at 4 fps -> 1.25 i .. 1.25 i + 1


def make_mad():
    anims = [(n, 5 * i, 5 * i + 4, 1 if n == "Loop_Open" else 0) for i, n in enumerate(NAMES)]
    frames = sorted({f for _, a, b, _ in anims for f in (a, b)})
    rng = np.random.default_rng(0)
    vals = rng.uniform(-1, 1, (len(frames), 6))
    return mad_fmt.build(anims, [{"name": "Gun", "frames": frames, "values": vals}], fps=FPS)


def groups(kind, *gs):
    key = {
        "gun": "MadGunAnims",
        "dock": "MadDockAnims",
        "special": "MadSpecialCaseAnims",
        "door": "MadMothershipDockingAnims",
    }[kind]
    gs = [list(g) for g in gs]
    return AnimGroups(kind, key, 1, gs, gs)


ANIMS = {
    "gun": groups("gun", ["Gun_Open", "Gun_Open2"], ["Gun_Close"], ["GO_D1", "GO_D2"], ["GC_D1"]),
    "dock": groups("dock", ["Wings_Open"], ["Wings_Close"], ["WO_D"], ["WC_D"]),
    "special": groups("special", ["Spec_Open"], ["Spec_Close"], ["SO_D"], ["SC_D"]),
    "door": groups("door", ["Door_Open"], ["Door_Close"]),
}

FIRST_OPEN = {"gun": "Gun_Open", "dock": "Wings_Open", "special": "Spec_Open"}
CLOSE = {"gun": "Gun_Close", "dock": "Wings_Close", "special": "Spec_Close"}


def machine(hz=4, **kw):
    """A ShipState on a 4 Hz game clock: every tick 0.25 s, so each 1 s clip is 4 ticks."""
    mad = make_mad()
    kw.setdefault("anims", ANIMS)
    return ShipState(kw.pop("anims"), mad, hz=hz, **kw)


def ticks(m, n):
    for _ in range(n):
        m.tick()


def test_a_new_ship_is_none_none_none_closed_and_shows_the_rest_pose():
    m = machine()
    assert m.status == {"gun": "none", "dock": "none", "special": "none", "door": "closed"}
    assert m.current is None and m.anim_time is None and not m.paused and m.cued is None
    assert m.follow_up is None and not m.start_pending and m.idle and m.findings == []
    # a ship with no groups at all still holds all four kinds
    m = machine(anims={})
    assert set(m.status) == set(KINDS) and m.request("open", "gun") == "no-clip"


@pytest.mark.parametrize("kind", ["gun", "dock", "special"])
@pytest.mark.parametrize("action", ["open", "close"])
def test_from_none_both_requests_play(kind, action):
    m = machine()
    assert m.request(action, kind) == "accepted"
    want = {"open": FIRST_OPEN, "close": CLOSE}[action][kind]
    assert m.status[kind] == ("opening" if action == "open" else "closing")
    assert m.cued.name == want and m.start_pending and m.current is None  # starts at the next tick
    m.tick()
    assert m.current_name == want and m.anim_time == F32(start_of(want)) and not m.paused
    ticks(m, 4)
    assert m.anim_time == F32(start_of(want) + 1.0)  # a tick lands on the end: shown
    m.tick()
    if action == "open":
        assert m.status[kind] == "open" and m.current is None  # rest = open
    else:
        assert m.status[kind] == "closed" and m.paused
        assert m.current_name == FIRST_OPEN[kind] and m.anim_time == F32(start_of(FIRST_OPEN[kind]))
    assert m.idle


def test_door_starts_closed_close_is_ignored_open_then_close():
    m = machine()
    assert m.request("close", "door") == "ignored"
    assert m.request("open", "door") == "accepted"
    ticks(m, 6)
    assert m.status["door"] == "open" and m.paused and m.current_name == "Door_Close"
    assert m.request("close", "door") == "accepted"
    ticks(m, 6)
    assert m.status["door"] == "closed" and m.current is None


def test_request_outcomes_and_the_one_follow_up_slot():
    m = machine()
    assert m.open("gun") == "accepted"
    assert m.open("gun") == "ignored"  # opening
    assert m.close("gun") == "follow-up" and m.follow_up == Request("close", "gun")
    assert m.close("dock") == "accepted"  # dock none: replaces the cue; gun stays opening
    assert m.cued.kind == "dock" and m.status["gun"] == "opening"
    assert m.open("dock") == "follow-up" and m.follow_up == Request("open", "dock")  # ONE slot: replaced
    assert any("replacing close gun" in n for n in m.notes)
    m.tick()
    assert m.current_name == "Wings_Close"
    ticks(m, 5)  # Wings_Close ends: dock closed, then the follow-up "open dock" is made
    assert m.status["dock"] == "opening" and m.follow_up is None and m.start_pending
    assert m.current_name == "Wings_Open" and m.paused  # the closed pose until the next tick
    m.tick()
    assert m.current_name == "Wings_Open" and not m.paused
    assert m.status["gun"] == "opening"  # replaced, never finishes


def test_a_follow_up_that_finds_its_kind_in_motion_is_dropped():
    m = machine()
    m.open("gun")
    m.tick()
    m.open("dock")  # replaces gun's clip
    m.close("gun")  # gun opening -> follow-up
    ticks(m, 6)
    assert m.status == {"gun": "opening", "dock": "open", "special": "none", "door": "closed"}
    assert m.follow_up is None and m.idle
    assert any("dropped" in n for n in m.notes)


def test_damaged_pick_float32_threshold_and_groups():
    m = machine(gun_threshold=0.4, health=0.4)
    m.open("gun")
    assert not m.cued.choice.damaged and m.cued.name == "Gun_Open"
    m = machine(gun_threshold=0.4, health=float(np.nextafter(F32(0.4), F32(0))))
    m.open("gun")
    assert m.cued.choice.damaged and m.cued.name == "GO_D1" and "float32" in m.cued.choice.reason
    m = machine(gun_threshold=0.5, wing_threshold=0.25, health=0.3)
    m.open("special")
    assert m.cued.name == "SO_D"  # special uses the gun threshold
    m = machine(gun_threshold=0.5, wing_threshold=0.25, health=0.3)
    m.open("dock")
    assert m.cued.name == "Wings_Open"  # 0.3 >= the wing threshold
    m = machine(gun_threshold=1.0, health=0.0)
    m.open("door")
    assert m.cued.name == "Door_Open" and "door" in m.cued.choice.reason
    anims = dict(ANIMS, gun=groups("gun", ["Gun_Open"], ["Gun_Close"], [], []))
    m = machine(anims=anims, gun_threshold=1.0, health=0.0)
    m.open("gun")
    assert m.cued.name == "Gun_Open" and "empty" in m.cued.choice.reason


def test_seeded_picks_and_first_listed():
    m = machine()
    m.open("gun")
    assert m.cued.name == "Gun_Open" and "first of 2" in m.cued.choice.pick
    for seed in (1, 2, 3, 7, 42):
        m = machine(seed=seed, gun_threshold=0.5, health=0.2)
        m.open("gun")
        want = ["GO_D1", "GO_D2"][random.Random(seed).randrange(2)]
        assert m.cued.name == want and f"Random({seed})" in m.cued.choice.pick
        assert m.last_choice is m.cued.choice and want in str(m.last_choice)


def test_start_pose_and_start_statuses():
    si = MadStartInfo(placed=True, placed_name="gun_open", built=True, built_name="Wings_Open", line=3)
    m = machine(start_info=si, start_mode="placed", race="R1", ship_name="Somebody")
    assert m.current_name == "Gun_Open" and m.paused and m.anim_time == F32(start_of("Gun_Open"))
    assert m.status["gun"] == "none"  # only three ship types get a status
    assert m.last_choice.action == "start" and "placed" in m.last_choice.reason
    m = machine(start_info=si, start_mode="placed", race="r1", ship_name="HEAVYDEFENDER")
    assert m.status["gun"] == "closed"
    m = machine(start_info=si, start_mode="built", race="R1", ship_name="Probe")
    assert m.status["dock"] == "closed" and m.current_name == "Wings_Open"
    m.start(None)  # made anew
    assert m.current is None and m.status["dock"] == "none"
    si2 = MadStartInfo(placed=False, placed_name="Gun_Open", built=False, built_name="Gun_Close", line=3)
    m = machine(start_info=si2, start_mode="built", race="R1", ship_name="Probe")
    assert m.current is None and m.status["dock"] == "none"
    si3 = MadStartInfo(placed=True, placed_name="Nope", built=False, built_name=None, line=3)
    with pytest.raises(AnimationNotFound):
        machine(start_info=si3, start_mode="placed")


def test_names_missing_from_the_mad():
    anims = dict(ANIMS, gun=groups("gun", ["Gun_Opn"], ["GUN_CLOSE"], [], []))
    m = machine(anims=anims)
    # one owner per fact: madview check reports the missing name (SHP_ANIM_MISSING), not the machine
    assert m.findings == [] and m.index["Gun_Opn"] is None
    m.close("gun")  # case-insensitive match is fine
    assert m.cued.index == IDX["Gun_Close"]
    m.tick()
    with pytest.raises(AnimationNotFound) as e:  # the closed pose needs the missing first open
        ticks(m, 5)
    assert "Gun_Opn" in str(e.value)


def test_bad_kind_action_and_clock():
    m = machine()
    with pytest.raises(MadviewError):
        m.request("wiggle", "gun")
    with pytest.raises(MadviewError):
        m.request("open", "wings")
    with pytest.raises(MadviewError):
        m.set_clock(0)
    with pytest.raises(MadviewError):
        machine(hz=None).tick()


def test_looping_clip_never_ends_and_wraps_by_one_subtraction():
    anims = dict(ANIMS, special=groups("special", ["Loop_Open"], ["Spec_Close"], [], []))
    m = machine(anims=anims, hz=3)  # dt = float32(1/3): no tick lands on the end
    m.open("special")
    m.tick()
    a, b, dt = F32(start_of("Loop_Open")), F32(start_of("Loop_Open") + 1.0), F32(1 / 3)
    t = a
    for _ in range(20):
        m.tick()
        n = F32(t + dt)
        t = F32(F32(n - b) + a) if n > b else n
        assert m.anim_time == t and m.status["special"] == "opening"
    assert not m.idle


def test_smooth_clock_runs_the_same_rules_at_any_dt():
    m = machine(hz=None)
    m.open("gun")
    m.advance(0.3)  # the flagged start takes the call: no time moves
    assert m.current_name == "Gun_Open" and m.anim_time == F32(start_of("Gun_Open"))
    m.advance(0.3)
    assert m.anim_time == F32(F32(start_of("Gun_Open")) + F32(0.3))
    m.close("gun")
    assert m.follow_up == Request("close", "gun")
    m.advance(0.8)  # past the end: open, rest pose, the follow-up made
    assert m.status["gun"] == "closing" and m.start_pending
    m.advance(0.01)
    assert m.current_name == "Gun_Close" and m.anim_time == F32(start_of("Gun_Close"))
    m.advance(float("nan"))  # ignored
    m.advance(-1)
    assert m.anim_time == F32(start_of("Gun_Close"))


def test_update_runs_the_ticks_due_times_speed():
    m = machine(hz=16)
    m.open("gun")
    assert m.update(1 / 32) == 0  # half a tick
    assert m.update(1 / 32) == 1 and m.current_name == "Gun_Open"
    assert m.update(0.25) == 4 and m.anim_time == F32(start_of("Gun_Open") + 0.25)
    m.player.speed = 0.5
    assert m.update(0.25) == 2
    m.player.speed = 0
    assert m.update(1.0) == 0
    m.set_clock(None)
    m.player.speed = 1
    before = m.anim_time
    assert m.update(0.125) == 0 and m.anim_time > before


def test_play_clip_by_hand_just_plays_and_stops_at_its_end():
    m = machine()
    m.play_clip("Wings_Close")
    assert m.current_name == "Wings_Close" and not m.processing
    ticks(m, 5)
    assert m.current is None and m.status["dock"] == "none"


def test_set_status_shows_what_the_game_shows_there():
    m = machine()
    m.set_status("gun", "closed")
    assert m.status["gun"] == "closed" and m.current_name == "Gun_Open" and m.paused
    m.set_status("door", "open")
    assert m.current_name == "Door_Close" and m.paused
    m.set_status("dock", "open")
    assert m.current is None


def test_poses_follow_the_clock():
    mad = make_mad()
    rig = Rig(mad, ["Gun"], [-1], np.eye(4, dtype=F32)[None])
    m = ShipState(ANIMS, mad, rig=rig, hz=4)
    assert not m.pose().animated[0]
    m.close("gun")
    m.tick()
    m.tick()
    assert m.pose().animated[0]
    assert np.array_equal(m.pose().world, rig.pose(IDX["Gun_Close"], F32(start_of("Gun_Close") + 0.25)).world)


def test_from_shp_and_from_ship(tmp_path):
    text = (
        b"BindAnimations\r\n"
        b"MadGunAnims 1, gun_open, 1, Gun_Close, 2, GO_D1, GO_D2, 1, GC_D1\r\n"
        b"MadMothershipDockingAnims 1, Door_Open, 1, Door_Close\r\n"
        b"madGunOpenDamagedHealthThreshold 0.5\r\n"
        b"MadStartInfo 1 , Gun_Open , 1 , Gun_Close\r\n"
    )
    shp = shp_fmt.read(text)
    m = ShipState.from_shp(
        shp, make_mad(), health=0.25, seed=3, start_mode="built", race="R1", ship_name="HeavyDefender"
    )
    assert m.gun_threshold == 0.5
    assert m.current_name == "Gun_Close" and m.status["gun"] == "closed"
    m.close("gun")
    assert m.request("close", "gun") == "ignored"
    m = ShipState.from_shp(shp, make_mad(), health=0.25, start_mode="built")
    assert m.status["gun"] == "none"
    m.close("gun")
    assert m.cued.choice.damaged and m.cued.name == "GC_D1"
