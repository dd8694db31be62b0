"""``madview pose --distance`` and ``--lod``: the level the game picks, and what its own mesh and
binding pose there (PLAYBACK.md §7), on the four-level ship of ``tests/lod/lodships.py``.

The expected levels come from the rules written out in this file (:func:`game_pick`), never from
``madview.lod``; the expected matrices from the keys and PLAYBACK.md §2's channel formula.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from madview import lod
from madview.anim.pose import Rig
from madview.ship import level_objects, load_ship, lod_table, use_level
from tests import support
from tests.lod import lodships

run = support.run_inprocess
S = 0.6


@pytest.fixture(scope="module")
def tri(tmp_path_factory):
    return lodships.write(tmp_path_factory.mktemp("tri"))


def rows(capsys, *argv) -> list[dict]:
    rc, out, err = run(capsys, "pose", *map(str, argv), "--json")
    assert rc == 0, err
    return [json.loads(line) for line in out.splitlines()]


def fails(capsys, *argv) -> str:
    rc, out, err = run(capsys, *map(str, argv))
    assert rc == 2, (rc, out, err)
    assert out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# ---------------------------------------------------------------- the rules, written out here


def game_pick(cur: int, d: float, b_on, b_off, s: float = S) -> int:
    """PLAYBACK.md §7, word for word: out while d² > bOff[cur]·s (the last level tested too, then
    clamped), otherwise in while cur > 0 and d² < bOn[cur − 1]·s."""
    n = len(b_off)
    d2 = d * d
    if d2 > b_off[cur] * s:
        while cur < n and d2 > b_off[cur] * s:
            cur += 1
        return min(cur, n - 1)
    while cur > 0 and d2 < b_on[cur - 1] * s:
        cur -= 1
    return cur


def channels_local(*ch) -> np.ndarray:
    return support.spec_local(ch)


#: Open ends at frame 15 = 0.5 s: every track is at its key of frame 15 there
T_END = 0.5
END_VALUE = {n: dict(lodships.KEYS[n])[15] for n in lodships.TRACKS}


def expected_objects(level: int) -> list[dict]:
    """name, parent, animated, local and world of every object of a mesh level at Open's end."""
    spec = lodships.LEVELS[level]
    out = []
    for name, parent, t in spec:
        animated = name in lodships.TRACKS  # exact names only: 'Lwing' and 'RWing(1)' stay at rest
        if animated:
            local = channels_local(*END_VALUE[name])
        else:
            local = np.eye(4)
            local[:3, 3] = t
        world = local if parent < 0 else out[parent]["world"] @ local
        out.append(
            {"name": name, "parent": spec[parent][0] if parent >= 0 else None, "animated": animated}
            | {"local": local, "world": world}
        )
    return out


def assert_objects(row: dict, level: int) -> None:
    want = expected_objects(level)
    got = row["objects"]
    assert [(o["name"], o["parent"], o["animated"]) for o in got] == [
        (o["name"], o["parent"], o["animated"]) for o in want
    ]
    for g, w in zip(got, want):
        np.testing.assert_allclose(g["local"], w["local"], atol=2e-5, err_msg=g["name"])
        np.testing.assert_allclose(g["world"], w["world"], atol=2e-5, err_msg=g["name"])


# ---------------------------------------------------------------------------------- the dolly

DOLLY = [50, 185, 189.5, 190, 185, 181, 179, 250, 379, 380, 365, 359, 500, 760, 10, 2000, 730, 700, 20]


def test_a_dolly_row_by_row_against_the_rules(capsys, tri):
    got = rows(capsys, tri, "--anim", "Open", "--time", T_END, "--distance", *DOLLY)
    assert len(got) == len(DOLLY)  # one time: one row per distance
    cur = 0  # a new ship
    seen = set()
    for d, row in zip(DOLLY, got):
        cur = game_pick(cur, d, lodships.B_ON, lodships.B_OFF)
        seen.add(cur)
        assert (row["distance"], row["lod"]) == (d, cur), row["lod_reason"]
        assert row["lod_type"] == ("subpixel" if cur == 3 else "mesh")
        assert row["animation"] == "Open" and not row["ended"]
        if cur == 3:
            assert row["objects"] == [] and "no objects to pose" in row["lod_reason"]
        else:
            assert_objects(row, cur)
    assert seen == {0, 1, 2, 3}  # the dolly visits every level


def test_each_distance_gives_a_block_of_rows(capsys, tri):
    """Times x distances: each distance's rows, every time, then the next distance."""
    got = rows(capsys, tri, "--anim", "Open", "--time", 0, T_END, "--distance", 100, 300, 100)
    assert [(r["distance"], r["time"]) for r in got] == [
        (100, 0),
        (100, T_END),
        (300, 0),
        (300, T_END),
        (100, 0),
        (100, T_END),
    ]
    # 300 shows LOD 1; back at 100 (< 180) the ship is at LOD 0 again
    assert [r["lod"] for r in got] == [0, 0, 1, 1, 0, 0]
    assert_objects(got[3], 1)


def test_a_dolly_on_the_game_clock(capsys, tri):
    got = rows(capsys, tri, "--clock", 16, "--ticks", 2, "--request", "1:open:dock", "--distance", 200, 100)
    assert [(r["distance"], r["tick"], r["lod"]) for r in got] == [
        (200, 0, 1),
        (200, 1, 1),
        (200, 2, 1),
        (100, 0, 0),
        (100, 1, 0),
        (100, 2, 0),
    ]
    # the game's state does not depend on the level: the same clock rows in both blocks
    keys = ("animation", "anim_time", "status", "cued", "requests")
    assert [[r[k] for k in keys] for r in got[:3]] == [[r[k] for k in keys] for r in got[3:]]
    assert [o["name"] for o in got[1]["objects"]] == ["Body", "Lwing", "RWing(1)", "Turret", "Turret"]


# ------------------------------------------------------------------- hand-worked boundaries


@pytest.mark.parametrize(
    "distances,levels",
    [
        ([189.7], [0]),  # √(60000 · 0.6) = 189.74
        ([189.8], [1]),
        ([190, 180.1], [1, 1]),  # back in only inside √(54000 · 0.6) = 180
        ([190, 179.9], [1, 0]),
        ([379.4], [1]),  # a new ship steps out once: 379.4 ≤ √(240000 · 0.6) = 379.47
        ([379.5], [2]),  # ... or twice in one frame
        ([380, 360.1], [2, 2]),  # √(216000 · 0.6) = 360
        ([380, 359.9], [2, 1]),
        ([758.9], [2]),  # √(960000 · 0.6) = 758.95
        ([759.0], [3]),
        ([759.0, 10], [3, 0]),  # bOff3 1e21: the SubPixel level steps back in, all the way
        ([0], [0]),
    ],
)
def test_picks_either_side_of_each_boundary(capsys, tri, distances, levels):
    got = rows(capsys, tri, "--distance", *distances)
    assert [r["lod"] for r in got] == levels


def test_scale(capsys, tri):
    # at scale 1.0, level 1 appears beyond √60000 = 244.95
    assert [r["lod"] for r in rows(capsys, tri, "--distance", 244.9, "--lod-scale", 1)] == [0]
    assert [r["lod"] for r in rows(capsys, tri, "--distance", 245, "--lod-scale", 1)] == [1]
    assert [r["lod"] for r in rows(capsys, tri, "--distance", 244.9)] == [1]  # 0.6


def test_text_says_which_level_and_why(capsys, tri):
    rc, out, err = run(capsys, "pose", str(tri), "--distance", "190", "100", "800")
    assert rc == 0, err
    heads = [line for line in out.splitlines() if "distance" in line]
    assert heads == [
        "Tri  distance 190: LOD 1 (d = 190 > √(bOff0 · 0.6) = 189.7)",
        "Tri  distance 100: LOD 0 (d = 100 < √(bOn0 · 0.6) = 180)",
        "Tri  distance 800: LOD 3 (d = 800 > √(bOff2 · 0.6) = 758.9); "
        "a subpixel level is drawn as a sprite or point: no objects to pose",
    ]
    assert "no objects: LOD 3 is a subpixel level" in out


def test_a_last_level_with_bOff_0_never_comes_back(tmp_path, capsys):
    shp = lodships.write(tmp_path, lodships.lod_text(b_off=lodships.B_OFF[:3] + (0.0,)))
    got = rows(capsys, shp, "--distance", 800, 10)
    assert [r["lod"] for r in got] == [3, 3]
    assert "never steps back in" in got[1]["lod_reason"]
    assert game_pick(3, 10, lodships.B_ON, lodships.B_OFF[:3] + (0.0,)) == 3  # the rule agrees


def test_unset_bOff_is_0_when_no_lod_was_read_before(tmp_path, capsys):
    shp = lodships.write(tmp_path, lodships.lod_text(b_off=(None,) + lodships.B_OFF[1:]))
    # bOff0 0: any distance above 0 shows level 1
    assert [r["lod"] for r in rows(capsys, shp, "--distance", 1)] == [1]


# --------------------------------------------------------------------- forced levels, binding


@pytest.mark.parametrize("level", [0, 1, 2])
def test_lod_forces_a_level_and_binds_its_own_mesh(capsys, tri, level):
    (row,) = rows(capsys, tri, "--anim", "Open", "--time", T_END, "--lod", level)
    assert (row["lod"], row["lod_type"], row["distance"]) == (level, "mesh", None)
    assert row["lod_reason"] == f"LOD {level} (forced by --lod)"
    assert_objects(row, level)


def test_binding_at_each_level_by_exact_name(tri):
    ship = load_ship(tri)
    moved = {}
    for level in (0, 1, 2):
        assert use_level(ship, level)
        rig = Rig.from_ship(ship)
        _, ob, _ = rig.binding(0)
        moved[level] = [rig.object_names[i] for i in ob]
    # the tracks that move at LOD 0 and bind nothing at a level: madview.lod, as check reports them
    tracks = [
        (t.name, [a.name for i, a in enumerate(ship.mad.animations) if t.animation_bits >> i & 1])
        for t in ship.mad.tracks
    ]
    still = {
        (p.level, p.track): p.near for p in lod.still_parts(lod_table(ship), tracks, level_objects(ship))
    }
    # level 1: 'Lwing' differs in case, 'RWing(1)' by its suffix: neither binds; level 2 lacks LWing
    assert still == {(1, "LWing"): "Lwing", (1, "RWing"): "RWing(1)", (2, "LWing"): None}
    assert moved == {0: ["LWing", "RWing", "Turret"], 1: ["Turret", "Turret"], 2: ["RWing", "Turret"]}
    assert not use_level(ship, 3)  # SubPixel: no mesh


def test_object_filter_over_the_levels_a_dolly_draws(capsys, tri):
    got = rows(capsys, tri, "--distance", 100, 200, "--object", "Lwing")
    assert [[o["name"] for o in r["objects"]] for r in got] == [[], ["Lwing"]]
    assert "'Nope'" in fails(capsys, "pose", tri, "--distance", 100, "--object", "Nope")


# ------------------------------------------------------------------------------ usage errors


@pytest.mark.parametrize(
    "args,words",
    [
        (["--distance", "100", "--lod", "1"], "give one"),
        (["--lod-scale", "1"], "give --distance"),
        (["--distance=-1"], ">= 0"),
        (["--distance", "nan"], "finite"),
        (["--distance", "100", "--lod-scale", "0"], "above 0"),
        (["--distance", "100", "--lod-scale", "inf"], "finite"),
    ],
)
def test_usage_errors(capsys, tri, args, words):
    line = fails(capsys, "pose", tri, *args)
    assert words in line


@pytest.mark.parametrize("name", ["Kestrel.mad", "Kestrel/Rl0/LOD0/Kestrel.geo"])
def test_a_file_without_a_lod_is_one_level_at_every_distance(capsys, name):
    from madview import resources

    path = resources.assets_dir() / "ships" / "R1" / name
    got = rows(capsys, path, "--distance", 10, 1e9)
    assert [(r["lod"], r["lod_type"], r["distance"]) for r in got] == [(0, "mesh", 10), (0, "mesh", 1e9)]
    assert all(
        r["objects"] and r["lod_reason"] == "LOD 0 (no .lod: one level at every distance)" for r in got
    )
