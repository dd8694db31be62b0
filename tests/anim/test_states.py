"""The Gun/Dock/Special/Door state machine: every row of PLAYBACK.md §5, damaged variants, queues, start info."""

from __future__ import annotations

import random

import numpy as np
import pytest

from madview.anim.pose import Rig
from madview.anim.states import StateMachine, simulate
from madview.errors import AnimationNotFound, MadviewError
from madview.formats import mad as mad_fmt
from madview.formats import shp as shp_fmt
from madview.formats.shp import AnimGroups, MadStartInfo

F32 = np.float32
FPS = 4  # every time an exact quarter second

NAMES = ["Gun_Open", "Gun_Close", "GO_D1", "GO_D2", "GC_D1", "Wings_Open", "Wings_Close", "WO_D", "WC_D",
         "Spec_Open", "Spec_Close", "SO_D", "SC_D", "Door_Open", "Door_Close", "Gun_Open2", "Loop_Open"]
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
    key = {"gun": "MadGunAnims", "dock": "MadDockAnims", "special": "MadSpecialCaseAnims",
           "door": "MadMothershipDockingAnims"}[kind]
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


def machine(**kw):
    mad = make_mad()
    kw.setdefault("anims", ANIMS)
    return StateMachine(kw.pop("anims"), mad, **kw)


def test_initial_state_is_the_rest_pose():
    m = machine()
    assert m.status == {"gun": "open", "dock": "open", "special": "open", "door": "closed"}
    s = m.shown()
    assert s.anim_index is None and s.tau is None and s.last_choice is None and m.findings == []


@pytest.mark.parametrize("kind", ["gun", "dock", "special"])
def test_rows_gun_dock_special(kind):
    m = machine()
    ch = m.close(kind)
    assert ch.name == CLOSE[kind] and ch.index == IDX[CLOSE[kind]] and not ch.damaged
    assert m.status[kind] == "closing"
    s = m.shown()
    assert s.anim_name == CLOSE[kind] and s.tau == start_of(CLOSE[kind]) and not s.paused
    m.update(0.5)
    assert m.status[kind] == "closing" and m.shown().time == 0.5
    m.update(0.75)  # past the end (1 s): the close ends
    s = m.shown()
    assert m.status[kind] == "closed"
    # after close: the first open animation, paused at its start (the closed pose)
    assert s.anim_name == FIRST_OPEN[kind] and s.paused and s.tau == start_of(FIRST_OPEN[kind])
    m.update(3)  # paused: nothing moves
    assert m.shown().tau == start_of(FIRST_OPEN[kind])
    ch = m.open(kind)
    assert ch.name == FIRST_OPEN[kind] and m.status[kind] == "opening"
    s = m.shown()
    assert not s.paused and s.player_status == "playing"
    m.update(1.5)
    # after open: no animation, the rest pose (rest = open)
    assert m.status[kind] == "open"
    s = m.shown()
    assert s.anim_index is None and s.player_status == "stopped"


def test_row_door_is_the_other_way_round():
    m = machine()
    ch = m.open("door")
    assert ch.name == "Door_Open" and m.status["door"] == "opening"
    m.update(1.25)
    s = m.shown()
    # after open: the first door-close animation, paused at its start
    assert m.status["door"] == "open"
    assert s.anim_name == "Door_Close" and s.paused and s.tau == start_of("Door_Close")
    ch = m.close("door")
    assert ch.name == "Door_Close" and m.status["door"] == "closing"
    m.update(1.25)
    # after close: the rest pose (rest = closed)
    assert m.status["door"] == "closed" and m.shown().anim_index is None


def test_open_while_closing_is_queued_and_runs_when_the_close_ends():
    m = machine()
    m.close("gun")
    assert m.open("gun") is None
    assert m.status["gun"] == "closing" and m.queued["gun"] == "open"
    assert m.shown().anim_name == "Gun_Close"
    m.update(1.25)
    assert m.status["gun"] == "opening" and m.queued["gun"] is None
    s = m.shown()
    assert s.anim_name == "Gun_Open" and not s.paused and s.tau == start_of("Gun_Open")
    m.update(1.25)
    assert m.status["gun"] == "open" and m.shown().anim_index is None


def test_close_while_opening_is_queued():
    m = machine()
    m.open("door")
    assert m.close("door") is None and m.queued["door"] == "close"
    m.update(2)
    assert m.status["door"] == "closing" and m.shown().anim_name == "Door_Close"
    m.update(2)
    assert m.status["door"] == "closed"


def test_repeated_requests_do_nothing():
    m = machine()
    assert m.open("gun") is None  # already open
    assert m.shown().anim_index is None and m.choices == []
    m.close("gun")
    assert m.close("gun") is None  # already closing
    m.update(0.5)
    assert m.shown().time == 0.5  # the clip was not restarted
    m.update(1)
    assert m.close("gun") is None  # closed
    m.open("gun")
    assert m.open("gun") is None  # opening
    assert len(m.choices) == 2


def test_damaged_gun_on_each_side_of_the_threshold():
    m = machine(gun_threshold=0.5, health=0.49)
    ch = m.close("gun")
    assert ch.damaged and ch.name == "GC_D1" and "0.49 < threshold 0.5" in ch.reason
    m = machine(gun_threshold=0.5, health=0.5)  # not below: normal
    ch = m.close("gun")
    assert not ch.damaged and ch.name == "Gun_Close" and ">= threshold" in ch.reason
    # the wing threshold does not affect guns
    m = machine(gun_threshold=0.0, wing_threshold=0.9, health=0.3)
    assert not m.close("gun").damaged


def test_damaged_special_uses_the_gun_threshold():
    m = machine(gun_threshold=0.5, wing_threshold=0.1, health=0.4)
    assert m.close("special").name == "SC_D"
    m = machine(gun_threshold=0.3, wing_threshold=0.9, health=0.4)
    assert m.close("special").name == "Spec_Close"


def test_damaged_dock_uses_the_wing_threshold():
    m = machine(gun_threshold=0.9, wing_threshold=0.25, health=0.2)
    ch = m.close("dock")
    assert ch.damaged and ch.name == "WC_D"
    m = machine(gun_threshold=0.9, wing_threshold=0.25, health=0.25)
    assert m.close("dock").name == "Wings_Close"
    # damaged open after the damaged close ended
    m = machine(wing_threshold=0.25, health=0.1)
    m.close("dock")
    m.update(2)
    assert m.shown().anim_name == "Wings_Open"  # the paused closed pose is the first NORMAL open
    assert m.open("dock").name == "WO_D"


def test_thresholds_default_to_zero_never_damaged():
    m = machine(health=0.0)
    ch = m.close("gun")
    assert not ch.damaged and "0 >= threshold 0" in ch.reason


def test_empty_damaged_group_falls_back_to_normal():
    anims = dict(ANIMS, gun=groups("gun", ["Gun_Open"], ["Gun_Close"], [], []))
    m = machine(anims=anims, gun_threshold=0.5, health=0.1)
    ch = m.close("gun")
    assert not ch.damaged and ch.name == "Gun_Close" and "empty" in ch.reason


def test_door_has_no_damaged_variants():
    m = machine(gun_threshold=1.0, wing_threshold=1.0, health=0.0)
    ch = m.open("door")
    assert not ch.damaged and "door" in ch.reason


def test_choice_among_several_is_seeded_and_reported():
    m = machine(seed=None)
    m.close("gun")
    m.update(2)
    ch = m.open("gun")
    assert ch.name == "Gun_Open" and ch.candidates == ["Gun_Open", "Gun_Open2"] and "first" in ch.pick
    for seed in (1, 2, 3, 7, 42):
        want = ["GO_D1", "GO_D2"][random.Random(seed).randrange(2)]
        m = machine(seed=seed, gun_threshold=0.5, health=0.2)
        m.close("gun")
        m.update(2)
        ch = m.open("gun")
        assert ch.damaged and ch.name == want and f"Random({seed})" in ch.pick
        assert m.last_choice is ch and m.shown().last_choice is ch
        assert m.shown().anim_name == want
        assert want in str(ch) and "damaged" in str(ch)


def test_start_info_placed_vs_built():
    si = MadStartInfo(placed=True, placed_name="gun_open", built=True, built_name="Gun_Close", line=3)
    m = machine(start_info=si, start_mode="placed")
    s = m.shown()
    assert s.anim_name == "Gun_Open" and s.paused and s.tau == start_of("Gun_Open")
    assert m.status["gun"] == "closed"  # paused at the start of an open clip: closed
    assert m.last_choice.action == "start" and "placed" in m.last_choice.reason
    # from there, opening plays the open clip
    assert m.open("gun").name == "Gun_Open"
    m = machine(start_info=si, start_mode="built")
    s = m.shown()
    assert s.anim_name == "Gun_Close" and s.paused and s.tau == start_of("Gun_Close")
    assert m.status["gun"] == "open" and "built" in m.last_choice.reason
    # flag not set -> rest pose
    si2 = MadStartInfo(placed=False, placed_name="Gun_Open", built=False, built_name="Gun_Close", line=3)
    for mode in ("placed", "built"):
        m = machine(start_info=si2, start_mode=mode)
        assert m.shown().anim_index is None and m.status["gun"] == "open"
    # no mode -> rest pose
    m = machine(start_info=si)
    assert m.shown().anim_index is None
    # switch later
    m.start("placed")
    assert m.shown().anim_name == "Gun_Open"
    m.start(None)
    assert m.shown().anim_index is None


def test_start_info_name_missing_aborts():
    si = MadStartInfo(placed=True, placed_name="Nope", built=False, built_name=None, line=3)
    with pytest.raises(AnimationNotFound):
        machine(start_info=si, start_mode="placed")


def test_names_missing_from_the_mad():
    anims = dict(ANIMS, gun=groups("gun", ["Gun_Opn"], ["GUN_CLOSE"], [], []))
    m = machine(anims=anims)
    errs = [f for f in m.findings if f.code == "anim.name-not-in-mad"]
    assert len(errs) == 1 and errs[0].severity == "error" and errs[0].animation == "Gun_Opn"
    ch = m.close("gun")  # case-insensitive match is fine
    assert ch.index == IDX["Gun_Close"]
    # the close ends -> the game would pause the first open, which does not exist: abort
    with pytest.raises(AnimationNotFound) as e:
        m.update(2)
    assert "Gun_Opn" in str(e.value)


def test_unknown_kind_and_action():
    anims = {"gun": ANIMS["gun"]}
    m = machine(anims=anims)
    with pytest.raises(MadviewError) as e:
        m.open("door")
    assert "MadMothershipDockingAnims" in str(e.value)
    with pytest.raises(ValueError):
        m.request("gun", "wiggle")


def test_empty_normal_group_is_an_error():
    anims = dict(ANIMS, dock=groups("dock", [], [], [], []))
    m = machine(anims=anims)
    with pytest.raises(MadviewError):
        m.close("dock")


def test_another_kind_interrupts_a_running_clip():
    m = machine()
    m.close("gun")
    m.open("gun")  # queued
    m.update(0.25)
    ch = m.close("dock")
    assert ch.name == "Wings_Close"
    assert m.status["gun"] == "closed" and m.queued["gun"] is None
    assert any("interrupted" in n for n in m.notes)
    m.update(2)
    assert m.status["dock"] == "closed" and m.shown().anim_name == "Wings_Open"


def test_looping_clip_never_ends():
    anims = dict(ANIMS, special=groups("special", ["Loop_Open"], ["Spec_Close"], [], []))
    m = machine(anims=anims)
    m.close("special")
    m.update(2)
    m.open("special")
    m.update(10)
    assert m.status["special"] == "opening" and m.shown().player_status == "playing"


def test_simulate_gun_open():
    m = machine()
    frames = m.simulate("gun", "open", 1.0, [0.0, 0.5, 1.0, 1.5])
    assert [f.status for f in frames] == ["opening", "opening", "opening", "open"]
    assert [f.shown.anim_name for f in frames] == ["Gun_Open", "Gun_Open", "Gun_Open", None]
    assert [f.shown.time for f in frames[:3]] == [0.0, 0.5, 1.0]
    assert m.status["gun"] == "open" and m.choices == []  # the original machine is untouched


def test_simulate_gun_close_and_door_close_and_order():
    m = machine()
    frames = m.simulate("gun", "close", None, [2.0, 0.0, 0.25])
    assert [f.t for f in frames] == [2.0, 0.0, 0.25]
    assert frames[1].shown.anim_name == "Gun_Close" and frames[1].status == "closing"
    assert frames[0].status == "closed"
    assert frames[0].shown.anim_name == "Gun_Open" and frames[0].shown.paused
    frames = m.simulate("door", "close", times=[0.0, 5.0])
    assert frames[0].shown.anim_name == "Door_Close" and frames[0].status == "closing"
    assert frames[1].status == "closed" and frames[1].shown.anim_index is None
    frames = m.simulate("door", "open", times=[0.0])
    assert frames[0].shown.anim_name == "Door_Open"
    with pytest.raises(ValueError):
        m.simulate("gun", "open", times=[-1])


def test_simulate_damaged_and_with_poses():
    mad = make_mad()
    rig = Rig(mad, ["Gun"], [-1], np.eye(4, dtype=F32)[None])
    frames = simulate(ANIMS, mad, "gun", "close", 0.1, [0.0, 0.5], rig=rig, gun_threshold=0.5)
    assert frames[0].shown.last_choice.name == "GC_D1" and frames[0].shown.last_choice.damaged
    pose = frames[1].pose
    assert pose is not None and pose.animated[0]
    assert np.allclose(pose.world, rig.pose(IDX["GC_D1"], start_of("GC_D1") + 0.5).world)


def test_from_shp():
    text = (b"BindAnimations\r\n"
            b"MadGunAnims 1, gun_open, 1, Gun_Close, 2, GO_D1, GO_D2, 1, GC_D1\r\n"
            b"MadMothershipDockingAnims 1, Door_Open, 1, Door_Close\r\n"
            b"madGunOpenDamagedHealthThreshold 0.5\r\n"
            b"MadStartInfo 1 , Gun_Open , 1 , Gun_Close\r\n")
    shp = shp_fmt.read(text)
    m = StateMachine.from_shp(shp, make_mad(), health=0.25, seed=3, start_mode="built")
    assert m.gun_threshold == 0.5
    assert m.shown().anim_name == "Gun_Close" and m.status["gun"] == "open"
    ch = m.close("gun")
    assert ch.damaged and ch.name == "GC_D1"
