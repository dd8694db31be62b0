"""``madview info PATH [--json]`` for .shp .lod .mad .geo .peo .lif: text, JSON, and bad files."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import pytest

from madview import info, resources
from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt
from madview.formats import mad as mad_fmt
from tests import support

R1 = resources.assets_dir() / "ships" / "R1"
KESTREL_GEO = R1 / "Kestrel" / "Rl0" / "LOD0" / "Kestrel.geo"
HALBERD_GEO = R1 / "Halberd" / "Rl0" / "LOD0" / "Halberd.geo"
HULL_LIF = R1 / "Kestrel" / "Rl0" / "LOD0" / "HULL.lif"


run = support.run_inprocess


def info_json(capsys, *paths):
    rc, out, err = run(capsys, "info", *paths, "--json")
    assert rc == 0, err
    return json.loads(out)


def info_text(capsys, *paths) -> str:
    rc, out, err = run(capsys, "info", *paths)
    assert rc == 0, err
    assert err == ""
    return out


def fails(capsys, *argv) -> str:
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (rc, out, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def peo(tmp_path_factory) -> Path:
    g = geo_fmt.read(KESTREL_GEO)
    p = tmp_path_factory.mktemp("peo") / "Kestrel.peo"
    p.write_bytes(geo_fmt.write(dataclasses.replace(g, identifier="RMF99ba")))
    return p


# --------------------------------------------------------------------------- .mad


def test_mad_json(capsys):
    d = info_json(capsys, R1 / "Kestrel.mad")
    assert d["kind"] == "mad"
    assert d["file"].endswith("Kestrel.mad")
    assert d["fps"] == 30.0
    assert {"animations", "tracks", "findings", "length"} <= set(d)
    mad = mad_fmt.read(R1 / "Kestrel.mad")
    assert [a["name"] for a in d["animations"]] == [a.name for a in mad.animations]
    for i, a in enumerate(d["animations"]):
        assert set(a) >= {"index", "name", "start", "end", "duration", "loop", "tracks"}
        assert a["index"] == i
        assert a["start"] == mad.animations[i].start and a["end"] == mad.animations[i].end
        assert a["duration"] == pytest.approx(a["end"] - a["start"], abs=1e-6)
        assert a["loop"] is False
        assert a["tracks"] == ["Wing(1)", "Wing(2)"]
    wo = d["animations"][0]
    assert (wo["name"], wo["start"], wo["end"], wo["duration"]) == ("Wings_Open", 0.0, 1.5, 1.5)
    for t, mt in zip(d["tracks"], mad.tracks):
        assert set(t) >= {"index", "name", "keys", "animations"}
        assert t["name"] == mt.name
        assert t["keys"] == len(mt.times)
        assert t["animations"] == [a.name for a in mad.animations]
    assert [t["keys"] for t in d["tracks"]] == [12, 20]


def test_mad_loop_flag_and_text(capsys):
    d = info_json(capsys, R1 / "Lantern.mad")
    assert [(a["name"], a["loop"]) for a in d["animations"]] == [
        ("Dish_Spin", True),
        ("Dish_Spin_Damaged", True),
    ]
    out = info_text(capsys, R1 / "Lantern.mad")
    assert "(mad)" in out and "2 animations, 1 tracks, 30 fps" in out
    assert "Dish_Spin" in out and "loop" in out
    assert "Dish" in out and "19 keys" in out


def test_mad_track_in_some_animations_only(tmp_path, capsys):
    mad = mad_fmt.build(
        [("A", 0, 10), ("B", 11, 20)],
        [
            {"name": "One", "frames": [0, 10], "values": [[0] * 6] * 2},
            {"name": "Two", "frames": [0, 10, 11, 20], "values": [[0] * 6] * 4},
        ],
    )
    p = tmp_path / "t.mad"
    p.write_bytes(mad_fmt.write(mad))
    d = info_json(capsys, p)
    assert [a["tracks"] for a in d["animations"]] == [["One", "Two"], ["Two"]]
    assert [t["animations"] for t in d["tracks"]] == [["A"], ["A", "B"]]


def test_mad_summary_of_an_object_without_a_length():
    # length None (objects made in code): the summary says what write would store, not NaN
    mad = mad_fmt.build(
        [("A", 0, 10), ("B", 11, 25)], [{"name": "One", "frames": [0, 10, 11, 25], "values": [[0] * 6] * 4}]
    )
    mad.length = None
    d = info.mad_info(mad)
    assert d["length"] == mad_fmt.read(mad_fmt.write(mad)).length == mad.total_length() > 0


# --------------------------------------------------------------------------- .geo / .peo


def test_geo_json_tree(capsys):
    d = info_json(capsys, HALBERD_GEO)
    assert d["kind"] == "geo" and d["identifier"] == "RMF97ba"
    assert {"objects", "materials", "textures", "triangles", "findings"} <= set(d)
    geo = geo_fmt.read(HALBERD_GEO)
    assert len(d["objects"]) == len(geo.objects) == 13
    by_name = {o.name: o for o in geo.objects}
    for o in d["objects"]:
        assert set(o) >= {"name", "parent", "depth", "vertices", "triangles"}
        g = by_name[o["name"]]
        assert o["vertices"] == len(g.vertices) and o["triangles"] == len(g.polygons)
        assert o["parent"] == (geo.objects[g.parent].name if g.parent >= 0 else None)
    depth = {o["name"]: o["depth"] for o in d["objects"]}
    assert depth["Halberd"] == 0 and depth["TurretRing(1)"] == 1 and depth["Turret(1)"] == 2
    assert depth["Barrel(1)"] == 3
    # preorder: every parent before its children
    seen = set()
    for o in d["objects"]:
        assert o["parent"] is None or o["parent"] in seen
        seen.add(o["name"])
    assert d["triangles"] == sum(len(o.polygons) for o in geo.objects)
    assert [m["name"] for m in d["materials"]] == [m.name for m in geo.materials]
    for m in d["materials"]:
        assert set(m) >= {"index", "name", "texture", "flags"}
    assert d["textures"] == sorted({m.texture for m in geo.materials if m.texture})
    assert "Hull" in d["textures"]


def test_geo_text(capsys):
    out = info_text(capsys, HALBERD_GEO)
    assert "(geo)" in out and "RMF97ba  13 objects" in out
    assert "\n    Halberd  (" in out
    assert "\n          Barrel(1)  (" in out  # indented three levels
    assert "6 materials:" in out and "texture Hull" in out


def test_peo(capsys, peo):
    d = info_json(capsys, peo)
    assert d["kind"] == "geo" and d["identifier"] == "RMF99ba"
    assert [o["name"] for o in d["objects"]] == ["Kestrel", "Wing(1)", "Wing(2)"]
    out = info_text(capsys, peo)
    assert "RMF99ba" in out and "Kestrel.peo" in out


# --------------------------------------------------------------------------- .lif


def test_lif(capsys):
    lif = lif_fmt.read(HULL_LIF)
    d = info_json(capsys, HULL_LIF)
    assert d["kind"] == "lif"
    assert (d["width"], d["height"]) == (lif.width, lif.height) == (128, 128)
    assert d["format"] == "paletted" and d["flags"] == lif.flags
    assert d["team_base"] is True and d["team_stripe"] is True
    out = info_text(capsys, HULL_LIF)
    assert "(lif)" in out and "128x128 paletted" in out


def test_rgba_lif(tmp_path, capsys):
    rgba = dataclasses.replace(
        lif_fmt.read(HULL_LIF),
        flags=0x08,
        data=lif_fmt.read(HULL_LIF).to_rgba(),
        palette=None,
        team0=None,
        team1=None,
    )
    p = tmp_path / "x.lif"
    p.write_bytes(lif_fmt.write(rgba))
    d = info_json(capsys, p)
    assert d["format"] == "rgba" and d["team_base"] is False


# --------------------------------------------------------------------------- .lod / .shp


def test_lod(capsys):
    d = info_json(capsys, R1 / "Kestrel.lod")
    assert d["kind"] == "lod"
    assert [(lv["index"], lv["type"], lv["mesh"]) for lv in d["levels"]] == [
        (0, "Mesh", "Kestrel\\Rl0\\LOD0\\Kestrel.geo"),
        (1, "Mesh", "Kestrel\\Rl0\\LOD1\\Kestrel.geo"),
        (2, "SubPixel", None),
    ]
    assert d["base_scalar"] == 1.0 and d["stripe_scalar"] == 1.0
    assert d["findings"] == []
    out = info_text(capsys, R1 / "Kestrel.lod")
    assert "level 0: Mesh  Kestrel\\Rl0\\LOD0\\Kestrel.geo" in out and "baseScalar 1" in out


def test_lod_switch_distances_at_scale_0_6(tmp_path, capsys):
    """Each level's bOn/bOff as written (squared, over the scale) beside √(value · 0.6): the
    distance the game switches at by default (issue 27)."""
    from tests.lod import lodships

    shp = lodships.write(tmp_path)
    d = info_json(capsys, shp.with_suffix(".lod"))
    got = [(lv["index"], lv["bOn"], lv["bOff"], lv["scale"], lv["unset"]) for lv in d["levels"]]
    assert got == [
        (0, 54000.0, 60000.0, 0.6, []),
        (1, 216000.0, 240000.0, 0.6, []),
        (2, 864000.0, 960000.0, 0.6, []),
        (3, 0.0, pytest.approx(1e21, rel=1e-6), 0.6, []),
    ]
    # √(54000·0.6) = 180, √(216000·0.6) = 360, √(864000·0.6) = 720; √(60000·0.6) = 189.74 ...
    assert [lv["in"] for lv in d["levels"][:3]] == [pytest.approx(v, abs=1e-3) for v in (180, 360, 720)]
    outs = [math.sqrt(v * 0.6) for v in (60000, 240000, 960000)]
    assert [lv["out"] for lv in d["levels"][:3]] == [pytest.approx(v, rel=1e-6) for v in outs]
    text = info_text(capsys, shp.with_suffix(".lod"))
    assert "bOff0 60000: LOD 1 beyond √(bOff0 · 0.6) = 189.7" in text
    assert "bOn0 54000: LOD 0 again inside √(bOn0 · 0.6) = 180" in text
    assert (
        "bOff3 1e+21: the last level; beyond √(bOff3 · 0.6) = 2.449e+10 the game never steps back in" in text
    )
    assert "unset" not in text


def test_lod_values_the_file_does_not_set(tmp_path, capsys):
    p = tmp_path / "Part.lod"
    p.write_text("type0 Mesh\npMeshFile0 a\\a.geo\nbOn0 100\ntype1 SubPixel\nbOff1 1e21\n")
    d = info_json(capsys, p)
    l0, l1 = d["levels"]
    assert (l0["bOff"], l0["out"], l0["unset"]) == (None, None, ["bOff"])
    assert l0["in"] == pytest.approx(math.sqrt(60.0), rel=1e-6)  # bOn0 100: √(100 · 0.6)
    assert l1["unset"] == ["bOn"] and d["unset_means"].startswith("unset: the game uses what the previous")
    text = info_text(capsys, p)
    assert "bOff0 unset;" in text and "bOn1 unset" in text
    assert "(unset: the game uses what the previous .lod left, 0 if none)" in text


def test_shp_kestrel(capsys):
    d = info_json(capsys, R1 / "Kestrel.shp")
    assert d["kind"] == "shp"
    assert d["lod_file"] == "Kestrel.lod" and d["bind_animations"] is True
    assert d["wing_threshold"] == 0.5 and d["gun_threshold"] == 0.0
    assert d["start_info"] == {
        "placed": False,
        "placed_name": "Wings_Open",
        "built": True,
        "built_name": "Wings_Open",
    }
    dock = d["animations"]["dock"]
    assert dock["key"] == "MadDockAnims" and isinstance(dock["line"], int)
    assert dock["groups"] == [
        ["Wings_Open"],
        ["Wings_Close"],
        ["Wings_Open_Damaged"],
        ["Wings_Close_Damaged"],
    ]
    assert set(d["animations"]) == {"dock"}
    assert d["findings"] == []
    out = info_text(capsys, R1 / "Kestrel.shp")
    assert "LODFile Kestrel.lod  BindAnimations yes" in out
    assert "MadStartInfo placed=0 Wings_Open  built=1 Wings_Open" in out
    assert "MadDockAnims (line" in out and "wing threshold 0.5" in out
    # the groups are labelled, not printed as Python lists (issue 28 item 12)
    assert (
        "open: Wings_Open; close: Wings_Close; damaged open: Wings_Open_Damaged; "
        "damaged close: Wings_Close_Damaged"
    ) in out
    assert "[[" not in out and "['" not in out
    assert [dock[k] for k in ("open", "close", "damaged_open", "damaged_close")] == dock["effective"]


def test_shp_thresholds_and_kinds(capsys):
    docs = info_json(capsys, R1 / "Halberd.shp", R1 / "Bastion.shp", R1 / "Lantern.shp")
    assert isinstance(docs, list) and [d["kind"] for d in docs] == ["shp"] * 3
    halberd, bastion, lantern = docs
    assert halberd["gun_threshold"] == pytest.approx(0.4) and set(halberd["animations"]) == {"gun"}
    assert bastion["animations"]["door"]["groups"] == [["Door_Open"], ["Door_Close"]]
    door = bastion["animations"]["door"]
    assert (door["open"], door["close"]) == (["Door_Open"], ["Door_Close"]) and "damaged_open" not in door
    text = info_text(capsys, R1 / "Bastion.shp")
    assert re.search(r"MadMothershipDockingAnims \(line \d+\): open: Door_Open; close: Door_Close\n", text)
    assert lantern["animations"]["special"]["groups"][0] == ["Dish_Spin"]


def test_shp_findings(tmp_path, capsys):
    p = tmp_path / "Bad.shp"
    p.write_bytes(
        b"[Bad]\r\nLODFile Bad.lod\r\nBindAnimations TRUE\r\n"
        b"MadDockAnims 1, Wings_Open, 1, Wings Close, 0, 0\r\n"
        b"madWingOpenDamagedHealthThreshold 0.5x\r\n"
    )
    d = info_json(capsys, p)
    got = {(f["code"], f["line"]) for f in d["findings"]}
    assert ("SHP_NAME_SPACE", 4) in got and ("SHP_THRESHOLD_PARSE", 5) in got
    for f in d["findings"]:
        assert set(f) >= {"code", "severity", "message", "line"}
    out = info_text(capsys, p)
    assert f"findings ({len(d['findings'])}):" in out
    assert "SHP_NAME_SPACE line 4" in out


# --------------------------------------------------------------------------- lookups


def test_case_insensitive_and_through_data(tmp_path, capsys, monkeypatch):
    shutil.copyfile(R1 / "Kestrel.mad", tmp_path / "kestrel.MAD")
    monkeypatch.chdir(tmp_path)
    d = info_json(capsys, "KESTREL.mad", "--data", tmp_path)
    assert d["kind"] == "mad" and d["file"].endswith("kestrel.MAD")


def test_each_kind_in_text(capsys, peo):
    paths = [R1 / "Kestrel.shp", R1 / "Kestrel.lod", R1 / "Kestrel.mad", KESTREL_GEO, peo, HULL_LIF]
    out = info_text(capsys, *paths)
    for p, kind in zip(paths, ["shp", "lod", "mad", "geo", "geo", "lif"]):
        assert f"{p}  ({kind})" in out


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "name,make",
    [
        ("cut.mad", lambda: (R1 / "Kestrel.mad").read_bytes()[:100]),
        ("junk.mad", lambda: b"not a mad file at all" * 4),
        ("cut.geo", lambda: KESTREL_GEO.read_bytes()[:300]),
        ("junk.geo", lambda: b"garbage\n"),
        ("junk.peo", lambda: b"\0" * 80),
        ("cut.lif", lambda: HULL_LIF.read_bytes()[:60]),
        ("empty.lif", lambda: b""),
    ],
)
def test_corrupt_file_is_one_line_exit_2(tmp_path, capsys, name, make):
    p = tmp_path / name
    p.write_bytes(make())
    line = fails(capsys, "info", p)
    assert line.startswith("madview: ") and name in line
    assert "internal error" not in line
    line = fails(capsys, "info", p, "--json")
    assert name in line


def test_mad_key_times_not_increasing(tmp_path, capsys):
    mad = mad_fmt.read(R1 / "Kestrel.mad")
    times = mad.tracks[1].times.copy()
    times[[5, 6]] = times[[6, 5]]
    mad.tracks[1].times = times
    p = tmp_path / "order.mad"
    p.write_bytes(mad_fmt.write(mad))
    line = fails(capsys, "info", p)
    assert "order.mad" in line and "Wing(2)" in line


def test_missing_and_unknown_files(tmp_path, capsys):
    assert "no such file" in fails(capsys, "info", tmp_path / "nothing.mad")
    p = tmp_path / "notes.txt"
    p.write_text("hello")
    assert "'.txt'" in fails(capsys, "info", p)


def test_one_bad_file_among_several(tmp_path, capsys):
    p = tmp_path / "cut.mad"
    p.write_bytes(b"Mellonn\0")
    assert "cut.mad" in fails(capsys, "info", R1 / "Kestrel.mad", p)
