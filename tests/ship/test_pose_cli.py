"""``madview pose``: what the game shows at given times, checked against the formulas of PLAYBACK.md.

Expected values are computed here from the keys as ``madview.formats.mad`` reads them (float64
arithmetic written out in the test), never from madview's own evaluator.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from madview import cli, resources, scenario
from madview.formats import geo as geo_fmt
from madview.formats import mad as mad_fmt
from tests import support

R1 = resources.assets_dir() / "ships" / "R1"
KESTREL = str(R1 / "Kestrel.shp")
HALBERD = str(R1 / "Halberd.shp")
BASTION = str(R1 / "Bastion.shp")
LANTERN = str(R1 / "Lantern.shp")

#: one schema on both clocks (issue 28 item 12): docs/clock.md "The rows"
TOP_KEYS = {
    "ship", "clock", "tick", "time", "lod", "lod_type", "distance", "lod_reason", "animation", "anim_time",
    "paused", "ended", "status", "cued", "follow_up", "start_pending", "choice", "requests", "notes", "objects",
}  # fmt: skip
NEW = {"gun": "none", "dock": "none", "special": "none", "door": "closed"}
OBJ_KEYS = {"name", "parent", "animated", "local", "world"}


# --------------------------------------------------------------------------- helpers


run = support.run_inprocess


def pose_json(capsys, ship, *args) -> list[dict]:
    rc, out, err = run(capsys, "pose", ship, *args, "--json")
    assert rc == 0, err
    return [json.loads(line) for line in out.splitlines()]


def fails(capsys, *argv) -> str:
    """The command exits 2 with one line on stderr and nothing on stdout; returns that line."""
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def playing(d: dict) -> bool:
    """A row showing a clip that moves: not paused, not held at a non-looping end."""
    return d["animation"] is not None and not d["paused"] and not d["ended"]


def mats(line: dict, which: str) -> dict[str, np.ndarray]:
    return {o["name"]: np.array(o[which], np.float64) for o in line["objects"]}


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


expected_local = support.spec_local  # PLAYBACK.md §2, written out in the tests


def hermite(track, tau: float) -> np.ndarray:
    """PLAYBACK.md §1 for all six channels at tau (segment: advance while tau > T[k+1])."""
    T = track.times.astype(np.float64)
    P = track.values.astype(np.float64)
    k = 1
    while tau > T[k + 1]:
        k += 1
    L = T[k + 1] - T[k]
    s = (tau - T[k]) / L
    h1 = 1 - (3 * s * s - 2 * s**3)
    h2 = 3 * s * s - 2 * s**3
    h3 = s**3 - 2 * s * s + s
    h4 = s**3 - s * s
    a0 = L / (T[k + 1] - T[k - 1])
    a1 = L / (T[k + 2] - T[k])
    t0, c0, b0 = track.tcb[k].astype(np.float64)
    t1, c1, b1 = track.tcb[k + 1].astype(np.float64)
    A0 = (1 - t0) * (1 + c0) * (1 + b0)
    B0 = (1 - t0) * (1 - c0) * (1 - b0)
    A1 = (1 - t1) * (1 - c1) * (1 + b1)
    B1 = (1 - t1) * (1 + c1) * (1 - b1)
    D = P[k + 1] - P[k]
    return (
        h1 * P[k]
        + h2 * P[k + 1]
        + h3 * a0 * (A0 * (P[k] - P[k - 1]) + B0 * D)
        + h4 * a1 * (A1 * D + B1 * (P[k + 2] - P[k + 1]))
    )


def check_world_chain(line: dict) -> None:
    """world = parent world @ local, for every object, parents listed before children."""
    world = mats(line, "world")
    seen = set()
    for o in line["objects"]:
        local = np.array(o["local"])
        if o["parent"] is None:
            np.testing.assert_allclose(world[o["name"]], local, atol=1e-5)
        else:
            assert o["parent"] in seen, "objects come in preorder"
            np.testing.assert_allclose(world[o["name"]], world[o["parent"]] @ local, atol=1e-4)
        seen.add(o["name"])


def copy_ship(name: str, root: Path) -> Path:
    race = root / "R1"
    shutil.copytree(R1 / name, race / name)
    for ext in (".shp", ".lod", ".mad"):
        shutil.copyfile(R1 / f"{name}{ext}", race / f"{name}{ext}")
    return race / f"{name}.shp"


# --------------------------------------------------------------------------- schema


def test_json_lines_schema(capsys):
    lines = pose_json(capsys, KESTREL, "--anim", "Wings_Open", "--time", 0, 0.5, 1.25)
    assert [d["time"] for d in lines] == [0.0, 0.5, 1.25]
    for d in lines:
        assert list(d) == list(scenario.ROW_KEYS) and set(d) == TOP_KEYS
        assert d["ship"] == "Kestrel" and d["clock"] is None and d["tick"] is None
        assert d["animation"] == "Wings_Open" and playing(d)
        assert d["status"] == NEW  # --anim plays a clip by hand: the statuses stay a new ship's
        assert (d["lod"], d["lod_type"], d["distance"]) == (0, "mesh", None)
        assert d["cued"] is None and d["follow_up"] is None and d["requests"] == []
        assert [o["name"] for o in d["objects"]] == ["Kestrel", "Wing(1)", "Wing(2)"]
        for o in d["objects"]:
            assert set(o) == OBJ_KEYS
            assert isinstance(o["animated"], bool)
            for which in ("local", "world"):
                m = o[which]
                assert len(m) == 4 and all(len(r) == 4 for r in m)
                assert all(isinstance(v, float) for r in m for v in r)
                assert m[3] == [0.0, 0.0, 0.0, 1.0]  # row-major, translation in the last column
        parents = {o["name"]: o["parent"] for o in d["objects"]}
        assert parents == {"Kestrel": None, "Wing(1)": "Kestrel", "Wing(2)": "Kestrel"}
        animated = {o["name"]: o["animated"] for o in d["objects"]}
        assert animated == {"Kestrel": False, "Wing(1)": True, "Wing(2)": True}


def test_animation_name_is_case_insensitive(capsys):
    (d,) = pose_json(capsys, KESTREL, "--anim", "wINGS_oPEN")
    assert d["animation"] == "Wings_Open"


def test_default_time_is_zero(capsys):
    (d,) = pose_json(capsys, KESTREL, "--anim", "Wings_Open")
    assert d["time"] == 0.0


def test_text_table(capsys):
    rc, out, err = run(capsys, "pose", KESTREL, "--anim", "Wings_Open", "--time", 0, 0.5)
    assert rc == 0, err
    assert "Kestrel  t=0s  animation=Wings_Open  status=playing" in out
    assert "t=0.5s" in out
    assert "Wing(1)  (parent Kestrel, animated)" in out
    assert "Kestrel  (parent -, rest)" in out
    rc, out, err = run(capsys, "pose", KESTREL, "--anim", "Wings_Open", "--object", "Wing(1)")
    assert rc == 0 and "Wing(1)" in out and "Wing(2)" not in out


# --------------------------------------------------------------------------- the formulas


def test_world_is_parent_world_times_local_at_t0(capsys):
    (d,) = pose_json(capsys, KESTREL, "--anim", "Wings_Open", "--time", 0)
    check_world_chain(d)
    w = mats(d, "world")
    loc = mats(d, "local")
    np.testing.assert_allclose(w["Wing(1)"], w["Kestrel"] @ loc["Wing(1)"], atol=1e-6)


def test_halberd_world_through_four_levels(capsys):
    lines = pose_json(capsys, HALBERD, "--anim", "Gun_Open", "--time", 0, 0.37, 1.1, 2)
    for d in lines:
        check_world_chain(d)
        loc = mats(d, "local")
        w = mats(d, "world")
        # written out: root @ ring @ turret @ barrel
        for ring, turret, barrel in (
            ("TurretRing(1)", "Turret(1)", "Barrel(1)"),
            ("TurretRing(3)", "Turret(3)", "Barrel(6)"),
        ):
            chain = loc["Halberd"] @ loc[ring] @ loc[turret] @ loc[barrel]
            np.testing.assert_allclose(w[barrel], chain, atol=1e-4)
    # the hierarchy really is four deep and really rotates somewhere on the way
    parents = {o["name"]: o["parent"] for o in lines[0]["objects"]}
    assert parents["Barrel(1)"] == "Turret(1)" and parents["Turret(1)"] == "TurretRing(1)"
    assert parents["TurretRing(1)"] == "Halberd"
    mid = mats(lines[2], "local")
    assert any(not np.allclose(mid[n][:3, :3], np.eye(3), atol=1e-3) for n in mid)


def test_local_matrix_at_key_times_matches_the_formula(capsys):
    """Halberd Gun_Open (start 0): every key of every track inside the window."""
    mad = mad_fmt.read(R1 / "Halberd.mad")
    a = mad.animations[0]
    assert a.name == "Gun_Open" and a.start == 0.0
    keys = {}
    for t in mad.tracks:
        if not t.animation_bits & 1:
            continue
        for i in range(1, len(t.times) - 1):
            if a.start <= t.times[i] <= a.end:
                keys.setdefault(float(t.times[i]), []).append((t.name, t.values[i]))
    assert len(keys) > 5
    times = sorted(keys)
    lines = pose_json(capsys, HALBERD, "--anim", "Gun_Open", "--time", *[repr(t) for t in times])
    checked = 0
    for t, d in zip(times, lines):
        assert d["time"] == t
        loc = mats(d, "local")
        for name, ch in keys[t]:
            np.testing.assert_allclose(loc[name], expected_local(ch), atol=1e-5, err_msg=f"{name} at {t}")
            checked += 1
    assert checked >= 24


def test_all_six_channels_and_in_between_times(tmp_path, capsys):
    """A hand-made .mad that uses every channel at once, on a mesh whose root is rotated and moved."""
    shp = copy_ship("Kestrel", tmp_path)
    rng = np.random.default_rng(7)
    frames = [0, 20, 45]
    tracks = []
    for name in ("Wing(1)", "Wing(2)"):
        vals = np.concatenate([rng.uniform(-5, 5, (3, 3)), rng.uniform(-2.5, 2.5, (3, 3))], axis=1)
        tcb = rng.uniform(-0.6, 0.6, (3, 3))
        tracks.append({"name": name, "frames": frames, "values": vals, "tcb": tcb})
    mad = mad_fmt.build([("Wings_Open", 0, 45)], tracks, fps=30)
    shp.with_suffix(".mad").write_bytes(mad_fmt.write(mad))
    geo_path = tmp_path / "R1" / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo"
    g = geo_fmt.read(geo_path)
    root = np.eye(4, dtype=np.float32)
    root[:3, :3] = rx(0.3) @ ry(-0.7) @ rz(1.1)
    root[:3, 3] = (3.0, -2.0, 7.5)
    g.objects[0].local_matrix = root
    geo_path.write_bytes(geo_fmt.write(g))

    mad = mad_fmt.read(shp.with_suffix(".mad"))
    key_times = [float(t) for t in mad.tracks[0].times[1:-1]]
    between = [0.1, 0.4, 0.9, 1.37]
    lines = pose_json(capsys, shp, "--anim", "Wings_Open", "--time", *[repr(t) for t in key_times + between])
    for d in lines:
        check_world_chain(d)
        w = mats(d, "world")
        np.testing.assert_allclose(w["Kestrel"], root, atol=1e-6)
    for i, d in enumerate(lines[:3]):
        loc = mats(d, "local")
        for t in mad.tracks:
            np.testing.assert_allclose(loc[t.name], expected_local(t.values[i + 1]), atol=1e-5)
    for tau, d in zip(between, lines[3:]):
        loc = mats(d, "local")
        for t in mad.tracks:
            ch = hermite(t, float(np.float32(tau)))
            np.testing.assert_allclose(
                loc[t.name], expected_local(ch), atol=1e-4, err_msg=f"{t.name} at {tau}"
            )


def test_objects_outside_the_animation_keep_their_rest_matrix(capsys):
    from madview.ship import load_ship

    s = load_ship(HALBERD)
    (d,) = pose_json(capsys, HALBERD, "--anim", "Gun_Open", "--time", 0.5)
    o = d["objects"][0]
    assert o["name"] == "Halberd" and o["animated"] is False
    np.testing.assert_array_equal(np.array(o["local"], np.float32), s.rest[0])


# --------------------------------------------------------------------------- time


def test_past_the_end_of_a_non_looping_animation_is_its_last_frame(capsys):
    mad = mad_fmt.read(R1 / "Kestrel.mad")
    a = mad.animations[1]
    assert a.name == "Wings_Close" and not a.loop
    lines = pose_json(capsys, KESTREL, "--anim", "Wings_Close", "--time", 2, 9, 1000)
    assert all(d["ended"] and d["animation"] == "Wings_Close" for d in lines)
    for d in lines:
        loc = mats(d, "local")
        for t in mad.tracks:
            (end_key,) = np.flatnonzero(t.times == np.float32(a.end))
            np.testing.assert_allclose(loc[t.name], expected_local(t.values[end_key]), atol=1e-5)
    # the folded pose is not the rest pose (so holding the last frame is visible)
    (rest,) = pose_json(capsys, KESTREL)
    assert not np.allclose(mats(lines[0], "local")["Wing(1)"], mats(rest, "local")["Wing(1)"], atol=1e-3)


def test_at_the_end_it_is_still_playing(capsys):
    (d,) = pose_json(capsys, KESTREL, "--anim", "Wings_Open", "--time", 1.5)
    assert playing(d)
    (m,) = pose_json(capsys, KESTREL, "--open", "dock", "--time", 1.5)
    assert m["status"] == {**NEW, "dock": "opening"} and m["animation"] == "Wings_Open" and playing(m)
    np.testing.assert_allclose(mats(d, "local")["Wing(2)"], mats(m, "local")["Wing(2)"], atol=1e-6)


def test_negative_time_clamps_to_the_start(capsys):
    a, b = pose_json(capsys, KESTREL, "--anim", "Wings_Close", "--time", -3, 0)
    np.testing.assert_allclose(mats(a, "local")["Wing(1)"], mats(b, "local")["Wing(1)"], atol=1e-6)


@pytest.mark.parametrize("anim,period", [("Dish_Spin", 4.0), ("Dish_Spin_Damaged", 6.0)])
def test_looping_animation_wraps(capsys, anim, period):
    mad = mad_fmt.read(R1 / "Lantern.mad")
    a = mad.animations[mad.find_animation(anim)]
    assert a.loop and math.isclose(a.end - a.start, period, abs_tol=1e-5)
    base = [0.3, 1.7, 2.9]
    times = base + [t + period for t in base] + [t + 2 * period for t in base]
    lines = pose_json(capsys, LANTERN, "--anim", anim, "--time", *times)
    assert all(playing(d) for d in lines)
    n = len(base)
    for i in range(n):
        p0 = mats(lines[i], "local")["Dish"]
        for j in (1, 2):
            np.testing.assert_allclose(mats(lines[i + j * n], "local")["Dish"], p0, atol=1e-5)
            np.testing.assert_allclose(
                mats(lines[i + j * n], "world")["Dish"], mats(lines[i], "world")["Dish"], atol=1e-5
            )
    # and it does move
    assert not np.allclose(mats(lines[0], "local")["Dish"], mats(lines[1], "local")["Dish"], atol=1e-3)


# --------------------------------------------------------------------------- the state machine


def test_damaged_variant_below_the_wing_threshold(capsys):
    (d,) = pose_json(capsys, KESTREL, "--open", "dock", "--health", 0.3, "--time", 0.5)
    assert d["animation"] == "Wings_Open_Damaged"
    assert d["status"]["dock"] == "opening"
    assert "'Wings_Open_Damaged'" in d["choice"] and "damaged" in d["choice"]
    assert "0.5" in d["choice"]  # the threshold it compared against
    (anim,) = pose_json(capsys, KESTREL, "--anim", "Wings_Open_Damaged", "--time", 0.5)
    np.testing.assert_allclose(mats(d, "local")["Wing(1)"], mats(anim, "local")["Wing(1)"], atol=1e-6)


@pytest.mark.parametrize("health", [0.9, 0.5, 1.0])
def test_normal_variant_at_or_above_the_wing_threshold(capsys, health):
    (d,) = pose_json(capsys, KESTREL, "--open", "dock", "--health", health, "--time", 0.5)
    assert d["animation"] == "Wings_Open"
    assert "'Wings_Open'" in d["choice"] and "normal" in d["choice"]


@pytest.mark.parametrize("health,want", [(0.39, "Gun_Open_Damaged"), (0.4, "Gun_Open")])
def test_gun_threshold(capsys, health, want):
    (d,) = pose_json(capsys, HALBERD, "--open", "gun", "--health", health, "--time", 0.1)
    assert d["animation"] == want and d["status"]["gun"] == "opening"


def test_default_health_is_full(capsys):
    (d,) = pose_json(capsys, KESTREL, "--close", "dock", "--time", 0.2)
    assert d["animation"] == "Wings_Close" and d["status"]["dock"] == "closing"


def test_dock_after_open_is_the_rest_pose(capsys):
    from madview.ship import load_ship

    s = load_ship(KESTREL)
    (d,) = pose_json(capsys, KESTREL, "--open", "dock", "--time", 2.0)
    assert d["animation"] is None and d["status"]["dock"] == "open"
    assert not any(o["animated"] for o in d["objects"])
    for i, o in enumerate(d["objects"]):
        np.testing.assert_array_equal(np.array(o["local"], np.float32), s.rest[i])


def test_dock_after_close_pauses_the_first_wings_open_at_its_start(capsys):
    (d,) = pose_json(capsys, KESTREL, "--close", "dock", "--time", 2.0)
    assert d["animation"] == "Wings_Open" and d["paused"] and d["status"]["dock"] == "closed"
    (start,) = pose_json(capsys, KESTREL, "--anim", "Wings_Open", "--time", 0)
    for n in ("Wing(1)", "Wing(2)"):
        np.testing.assert_allclose(mats(d, "local")[n], mats(start, "local")[n], atol=1e-6)


def test_door_is_the_other_way_round(capsys):
    """Bastion: after the door OPENS the first door-close clip is paused at its start; after it
    CLOSES, the rest pose."""
    from madview.ship import load_ship

    s = load_ship(BASTION)
    opening, after_open = pose_json(capsys, BASTION, "--open", "door", "--time", 1.0, 3.0)
    assert opening["animation"] == "Door_Open" and opening["status"]["door"] == "opening"
    assert "no damaged variants" in opening["choice"]
    (anim,) = pose_json(capsys, BASTION, "--anim", "Door_Open", "--time", 1.0)
    np.testing.assert_allclose(
        mats(opening, "local")["HangarDoor(1)"], mats(anim, "local")["HangarDoor(1)"], atol=1e-6
    )
    assert after_open["animation"] == "Door_Close" and after_open["status"]["door"] == "open"
    (close0,) = pose_json(capsys, BASTION, "--anim", "Door_Close", "--time", 0)
    for n in ("HangarDoor(1)", "HangarDoor(2)"):
        np.testing.assert_allclose(mats(after_open, "local")[n], mats(close0, "local")[n], atol=1e-6)

    closing, after_close = pose_json(capsys, BASTION, "--close", "door", "--time", 1.0, 3.0)
    assert closing["animation"] == "Door_Close" and closing["status"]["door"] == "closing"
    assert after_close["animation"] is None and after_close["status"]["door"] == "closed"
    for i, o in enumerate(after_close["objects"]):
        assert o["animated"] is False
        np.testing.assert_array_equal(np.array(o["local"], np.float32), s.rest[i])
    # health does not matter for the door
    (d,) = pose_json(capsys, BASTION, "--open", "door", "--health", 0, "--time", 1.0)
    assert d["animation"] == "Door_Open"


def test_looping_special_keeps_opening(capsys):
    lines = pose_json(capsys, LANTERN, "--open", "special", "--health", 0.2, "--time", 0, 7, 30)
    assert [d["animation"] for d in lines] == ["Dish_Spin_Damaged"] * 3
    assert [d["status"]["special"] for d in lines] == ["opening"] * 3


def test_start_info(capsys):
    (placed,) = pose_json(capsys, HALBERD, "--start", "placed")
    assert placed["animation"] == "Gun_Open" and placed["paused"]
    assert placed["status"] == NEW  # only R1 HeavyDefender, R1 Probe, R2 HeavyCorvette get start statuses
    assert "MadStartInfo" in placed["choice"]
    (g0,) = pose_json(capsys, HALBERD, "--anim", "Gun_Open", "--time", 0)
    np.testing.assert_allclose(mats(placed, "local")["Turret(2)"], mats(g0, "local")["Turret(2)"], atol=1e-6)
    (kp,) = pose_json(capsys, KESTREL, "--start", "placed")  # flag 0: rest pose
    assert kp["animation"] is None and not kp["paused"]
    (kb,) = pose_json(capsys, KESTREL, "--start", "built")
    assert kb["animation"] == "Wings_Open" and kb["paused"]


def test_no_scenario_is_the_rest_pose(capsys):
    (d,) = pose_json(capsys, KESTREL)
    assert d["animation"] is None and d["status"] == NEW and not d["paused"]
    assert not any(o["animated"] for o in d["objects"])


# --------------------------------------------------------------------------- bare files


def test_bare_mad_poses_markers(capsys):
    (d,) = pose_json(capsys, R1 / "Kestrel.mad", "--anim", "Wings_Close", "--time", 0.75)
    assert [o["name"] for o in d["objects"]] == ["Wing(1)", "Wing(2)"]
    assert all(o["parent"] is None and o["animated"] for o in d["objects"])
    mad = mad_fmt.read(R1 / "Kestrel.mad")
    tau = float(np.float32(np.float32(mad.animations[1].start) + np.float32(0.75)))
    for o, t in zip(d["objects"], mad.tracks):
        np.testing.assert_allclose(o["local"], expected_local(hermite(t, tau)), atol=1e-4)
        np.testing.assert_allclose(o["world"], o["local"], atol=1e-6)


def test_bare_geo_rest_pose_and_no_animation(capsys):
    geo = R1 / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo"
    (d,) = pose_json(capsys, geo)
    assert d["animation"] is None and len(d["objects"]) == 3
    assert "no .mad" in fails(capsys, "pose", geo, "--anim", "Wings_Open")
    assert "no .mad" in fails(capsys, "pose", geo, "--open", "dock")


def test_ship_through_data(tmp_path, capsys, monkeypatch):
    data = tmp_path / "data"
    copy_ship("Kestrel", data)
    monkeypatch.chdir(tmp_path)
    (d,) = pose_json(capsys, "r1\\KESTREL.shp", "--data", data, "--anim", "Wings_Open", "--time", 0.5)
    assert d["ship"] == "KESTREL" and d["animation"] == "Wings_Open"
    assert [o["name"] for o in d["objects"]] == ["Kestrel", "Wing(1)", "Wing(2)"]


# --------------------------------------------------------------------------- errors


def test_unknown_animation_lists_the_names(capsys):
    line = fails(capsys, "pose", KESTREL, "--anim", "Wings_Opne")
    assert "'Wings_Opne'" in line
    for name in ("Wings_Open", "Wings_Close", "Wings_Open_Damaged", "Wings_Close_Damaged"):
        assert f"'{name}'" in line


@pytest.mark.parametrize("health", ["1.5", "-0.1", "nan"])
def test_health_outside_0_1(capsys, health):
    assert "--health" in fails(capsys, "pose", KESTREL, "--open", "dock", f"--health={health}")


@pytest.mark.parametrize("t", ["nan", "inf", "-inf"])
def test_time_must_be_finite(capsys, t):
    assert "finite" in fails(capsys, "pose", KESTREL, "--anim", "Wings_Open", f"--time={t}")
    assert "finite" in fails(capsys, "pose", KESTREL, "--open", "dock", f"--time={t}")


def test_negative_time_for_a_request(capsys):
    assert ">= 0" in fails(capsys, "pose", KESTREL, "--open", "dock", "--time=-1")


def test_unknown_kind(capsys):
    line = fails(capsys, "pose", KESTREL, "--open", "hatch")
    assert "'hatch'" in line and "gun" in line and "door" in line


def test_kind_the_ship_lacks(capsys):
    line = fails(capsys, "pose", KESTREL, "--close", "gun")
    assert "MadGunAnims" in line and "MadDockAnims" in line


def test_anim_and_open_together_is_a_usage_error(capsys):
    # an argument error is one line with a hint (issue 15), exit 2, not a usage dump
    assert cli.main(["pose", KESTREL, "--anim", "Wings_Open", "--open", "dock"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not allowed with argument" in err and "madview pose --help" in err


def test_missing_ship(capsys, tmp_path):
    line = fails(capsys, "pose", tmp_path / "Nope.shp")
    assert "Nope.shp" in line


def test_bare_mad_cannot_run_the_state_machine(capsys):
    assert "need a .shp" in fails(capsys, "pose", R1 / "Kestrel.mad", "--open", "dock")


def test_shp_without_its_mad(tmp_path, capsys):
    shp = copy_ship("Kestrel", tmp_path)
    shp.with_suffix(".mad").unlink()
    assert "no .mad" in fails(capsys, "pose", shp, "--anim", "Wings_Open")
    (d,) = pose_json(capsys, shp)
    assert d["animation"] is None


def test_request_times_in_any_order(capsys):
    lines = pose_json(capsys, KESTREL, "--open", "dock", "--time", 2, 0.5, 0)
    assert [d["time"] for d in lines] == [2.0, 0.5, 0.0]
    assert [d["status"]["dock"] for d in lines] == ["open", "opening", "opening"]


def test_no_start_key_is_a_warning_on_stderr(tmp_path, capsys):
    """PLAYBACK.md §6: a participating track without a key at the start: evaluated from the nearest
    earlier key, and said so; stdout stays valid JSON Lines."""
    shp = copy_ship("Kestrel", tmp_path)
    mad = mad_fmt.build(
        [("Wings_Open", 0, 45)],
        [
            {
                "name": "Wing(1)",
                "frames": [5, 20, 45],
                "values": [[0, 0, 0, 0, 0.1 * i, 0] for i in range(3)],
                "animation_bits": 1,
            }
        ],
    )
    shp.with_suffix(".mad").write_bytes(mad_fmt.write(mad))
    rc, out, err = run(capsys, "pose", shp, "--anim", "Wings_Open", "--time", 0, 0.5, 1, "--json")
    assert rc == 0
    lines = [json.loads(x) for x in out.splitlines()]
    assert len(lines) == 3
    for d in lines:
        for o in d["objects"]:
            assert all(math.isfinite(v) for r in o["world"] for v in r)
    assert "Wing(1)" in err and "no key at the start" in err
    assert err.count("no key at the start") == 1  # once, not once per time
    # ... and once a run, not once per --distance block
    rc, out, err = run(
        capsys, "pose", shp, "--anim", "Wings_Open", "--time", 0, "--distance", 1, 2, 3, "--json"
    )
    assert rc == 0 and len(out.splitlines()) == 3
    assert err.count("no key at the start") == 1


def test_clean_ship_prints_nothing_on_stderr(capsys):
    rc, out, err = run(capsys, "pose", HALBERD, "--anim", "Gun_Open_Damaged", "--time", 0, 1, 2, "--json")
    assert rc == 0 and err == ""
