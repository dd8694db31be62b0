"""Issue 28 item 3: ``export`` -> ``import`` gives back what the game does.

Every demo ship, and ships made for it (a probe whose special kind opens and closes; a ship with
``_DMG`` / ``Damage_`` damaged variants, both thresholds, MadStartInfo, three levels of detail and
rest matrices away from any clip's end), must give the same ``pose --clock`` rows and check codes
after the round trip. A scene without madview's record gets its choices reported, one line each.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from madview.importer.build import import_scene, kind_of
from madview.ship import load_ship
from tests import support
from tests.importer import roundtrip

DEMO = ["Kestrel", "Halberd", "Bastion", "Lantern"]


def _round_trip(tmp_path, shp, ext=".glb"):
    out = tmp_path / f"{shp.stem}{ext}"
    rc, _o, err = roundtrip.run("export", shp, "-o", out)
    assert rc == 0, err
    rc, text, err = roundtrip.run("import", out, "-o", tmp_path / "back")
    assert rc == 0, err
    return tmp_path / "back" / "R1" / shp.name, text, err


def _assert_same(a, b):
    bad, worst, n = roundtrip.differences(a, b)
    print(f"{a.stem}: {n} rows compared, largest world difference {worst:.3g}")
    assert not bad, "\n".join(bad[:20])
    assert n > 50
    assert roundtrip.check_codes(a) == roundtrip.check_codes(b)


@pytest.mark.parametrize("name", DEMO)
def test_demo_ship_round_trip_plays_the_same(tmp_path, name):
    src = support.DEMO_SHIPS / f"{name}.shp"
    back, text, err = _round_trip(tmp_path, src)
    assert "re-derived" not in text, text  # madview's own export: nothing had to be guessed
    _assert_same(src, back)
    a, b = load_ship(str(src)), load_ship(str(back))
    assert b.lod_levels == a.lod_levels
    assert [lv.type for lv in b.lod.levels] == [lv.type for lv in a.lod.levels]


def test_probe_with_a_special_kind(tmp_path):
    src = roundtrip.probe(tmp_path / "made")
    back, _text, _err = _round_trip(tmp_path, src)
    assert "MadSpecialCaseAnims 1, Dish_Opening, 1, Dish_Closing, 0, 0" in back.read_text()
    _assert_same(src, back)


@pytest.mark.parametrize("ext", [".glb", ".gltf"])
def test_damaged_variants_thresholds_start_info_and_three_levels(tmp_path, ext):
    src = roundtrip.warden(tmp_path / "made")
    back, _text, _err = _round_trip(tmp_path, src, ext)
    shp = back.read_text()
    assert "MadDockAnims 1, Wings_Open, 1, Wings_Close, 1, Wings_Open_DMG, 1, Wings_Close_DMG" in shp
    assert "MadGunAnims 1, Gun_Open, 1, Gun_Close, 1, Damage_Gun_Open, 0" in shp
    assert "madWingOpenDamagedHealthThreshold 0.35" in shp and "madGunOpenDamagedHealthThreshold 0.6" in shp
    assert "MadStartInfo 1 , Wings_Open , 1 , Gun_Close" in shp
    a, b = load_ship(str(src)), load_ship(str(back))
    assert b.lod_levels == [0, 1, 2]
    for la, lb in zip(a.lod.levels, b.lod.levels, strict=True):  # the switch values as the file sets them
        assert (la.type, la.m_on, la.m_off, la.b_on, la.b_off) == (
            lb.type,
            lb.m_on,
            lb.m_off,
            lb.b_on,
            lb.b_off,
        )
    assert b.lod.levels[2].b_on is None  # unset stays unset: the game fills it from another ship
    assert b.lod.point_color == "210,200,190" and b.lod.base_scalar == np.float32(0.8)
    # the rest matrices are the file's, not the end of an open clip (the gun stands stowed)
    for level in (0, 1, 2):
        ga, gb = (s.lods[s.lod_levels.index(level)] for s in (a, b))
        assert [o.name for o in gb.objects] == [o.name for o in ga.objects]
        for oa, ob in zip(ga.objects, gb.objects):
            assert np.array_equal(oa.local_matrix, ob.local_matrix), (level, oa.name)
    _assert_same(src, back)


def test_kinds_from_names_keep_damaged_and_special_clips():
    assert kind_of("Wings_Open_DMG") == ("dock", "damaged-open")
    assert kind_of("Wings_Close_Dmg") == ("dock", "damaged-close")
    assert kind_of("Damage_Gun_Open") == ("gun", "damaged-open")
    assert kind_of("damage_Wings_Close") == ("dock", "damaged-close")
    assert kind_of("Wings_OpenDamaged") == ("dock", "damaged-open")
    assert kind_of("WingsClose_Damaged") == ("dock", "damaged-close")
    assert kind_of("Dish_Opening") == ("special", "open")
    assert kind_of("Dish_Closing") == ("special", "close")
    assert kind_of("Gun_Opened") == ("gun", "open")
    assert kind_of("HangarDoor_Open") == ("door", "open")
    assert kind_of("Dish_Spin") is None


def _glb_doc(path):
    data = path.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20 : 20 + n]), data[20 + n :]


def _write_glb(path, doc, rest):
    text = json.dumps(doc).encode()
    text += b" " * ((-len(text)) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)


def _strip_records(doc):
    for nd in doc["nodes"]:
        nd.get("extras", {}).pop("homeworld", None)
    for a in doc.get("animations", []):
        a.pop("extras", None)
    doc.pop("extras", None)


def test_a_scene_without_the_record_reports_every_choice(tmp_path):
    """Authored from scratch (no record): kinds come from the names, the threshold, the one level
    and the timeline are chosen, and each choice is one line of the report."""
    src = roundtrip.warden(tmp_path / "made")
    glb = tmp_path / "w.glb"
    assert roundtrip.run("export", src, "-o", glb)[0] == 0
    doc, rest = _glb_doc(glb)
    _strip_records(doc)
    _write_glb(glb, doc, rest)
    res = import_scene(glb, tmp_path / "out")
    joined = "\n".join(res.choices)
    for clip, what in (
        ("Wings_Open_DMG", "MadDockAnims damaged-open"),
        ("Wings_Close_DMG", "MadDockAnims damaged-close"),
        ("Damage_Gun_Open", "MadGunAnims damaged-open"),
        ("Gun_Close", "MadGunAnims close"),
    ):
        assert f"animation {clip!r}: {what} (from its name)" in joined, joined
    assert "madWingOpenDamagedHealthThreshold 0.5" in joined
    assert "levels of detail: one Mesh level" in joined
    assert "no ship record" in joined
    assert all("\n" not in c for c in res.choices)
    shp = res.shp.read_text()
    assert "MadDockAnims 1, Wings_Open, 1, Wings_Close, 1, Wings_Open_DMG, 1, Wings_Close_DMG" in shp
    rc, text, _err = roundtrip.run("import", glb, "-o", tmp_path / "cli", "--name", "W2")
    assert rc == 0 and "\nre-derived: animation 'Wings_Open': MadDockAnims open (from its name)\n" in text


def test_an_edited_clip_is_fitted_and_said(tmp_path):
    """A track whose glTF samples no longer match its recorded keys (edited in another tool) gets
    keys fitted to the glTF; the others keep the recorded keys."""
    src = support.DEMO_SHIPS / "Kestrel.shp"
    glb = tmp_path / "k.glb"
    assert roundtrip.run("export", src, "-o", glb)[0] == 0
    doc, rest = _glb_doc(glb)
    wing1 = next(i for i, n in enumerate(doc["nodes"]) if n.get("name") == "Wing(1)")
    a = doc["animations"][0]
    ch = next(c for c in a["channels"] if c["target"] == {"node": wing1, "path": "translation"})
    acc = doc["accessors"][a["samplers"][ch["sampler"]]["output"]]
    view = doc["bufferViews"][acc["bufferView"]]
    blob = bytearray(rest[8:])
    vals = np.frombuffer(blob, np.float32, acc["count"] * 3, view["byteOffset"]).copy().reshape(-1, 3)
    vals[:, 1] += np.linspace(0, 0.5, len(vals), dtype=np.float32)  # Wing(1) drifts out while it opens
    blob[view["byteOffset"] : view["byteOffset"] + vals.nbytes] = vals.tobytes()
    _write_glb(glb, doc, rest[:8] + bytes(blob))
    res = import_scene(glb, tmp_path / "out")
    got = {f.name: f.recorded for f in res.fits}
    assert got == {"Wing(1)": False, "Wing(2)": True}
    assert any("track 'Wing(1)': keys fitted" in c for c in res.choices)


def test_a_hostile_record_is_reported_and_left_out(tmp_path):
    src = support.DEMO_SHIPS / "Halberd.shp"
    glb = tmp_path / "h.glb"
    assert roundtrip.run("export", src, "-o", glb)[0] == 0
    doc, rest = _glb_doc(glb)
    hw = doc["nodes"][0]["extras"]["homeworld"]
    hw["fps"] = "fast"
    hw["shp"]["groups"]["MadGunAnims"] = [["Gun_Open"], "x"]
    hw["shp"]["startInfo"]["placedName"] = "Gun_Open\nmaxhealth 1"
    hw["shp"]["thresholds"]["madGunOpenDamagedHealthThreshold"] = 1e39
    hw["lod"]["levels"][1] = {"level": 1, "type": "Sprite"}
    hw["tracks"][0]["values"] = [[0.0]]
    hw["clips"][1].update(start=1e8, end=1e8 + 2)  # where no fit may size its tables
    doc["nodes"][2]["extras"]["homeworld"]["rest"] = [[1, 2], [3]]
    _write_glb(glb, doc, rest)
    res = import_scene(glb, tmp_path / "out")
    w = "\n".join(res.warnings)
    for path in (
        "nodes[0].extras.homeworld.fps",
        "nodes[0].extras.homeworld.shp.groups.MadGunAnims",
        "nodes[0].extras.homeworld.shp.startInfo.placedName",
        "nodes[0].extras.homeworld.shp.thresholds.madGunOpenDamagedHealthThreshold",
        "nodes[0].extras.homeworld.lod.levels[1]",
        "nodes[0].extras.homeworld.tracks[0]",
    ):
        assert path in w, w
    assert any(c.startswith("timeline: clips end to end") for c in res.choices), res.choices
    assert res.clips[-1].end < 300
    shp = res.shp.read_text()
    assert "maxhealth 1" not in shp and "\nmaxhealth" not in shp
    assert load_ship(str(res.shp)).lod_levels == [0]  # the .lod ends before the level it cannot read


@pytest.mark.parametrize("race,name", [("R1", "Gunship"), ("R2", "Carrier"), ("R1", "Scout")])
def test_relic_style_ships_play_the_same(tmp_path, race, name):
    """Shipped-style ships (tests/check/relicstyle.py): a table out of time order, two windows
    sharing a key, a trailing padding key before later keys. Their rows come back within 5e-3
    and their warnings and errors are the same (the text's own infos, such as trailing comments,
    are the file's form, not what the game does)."""
    from tests.check import relicstyle

    relicstyle.write_pack(tmp_path / "pack")
    src = tmp_path / "pack" / race / f"{name}.shp"
    out = tmp_path / f"{name}.glb"
    assert roundtrip.run("export", src, "-o", out)[0] == 0
    rc, _text, err = roundtrip.run("import", out, "-o", tmp_path / "back")
    assert rc == 0, err
    back = tmp_path / "back" / race / src.name
    bad, worst, n = roundtrip.differences(src, back)
    print(f"{name}: {n} rows, largest world difference {worst:.3g}")
    assert not bad, "\n".join(bad[:20])

    def serious(p):
        return [c for c in roundtrip.check_codes(p) if c[1] in ("error", "warning")]

    assert serious(src) == serious(back)
