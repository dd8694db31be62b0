"""madview check on levels of detail (issue 27): a part that stands still at range, and switch
values the game misreads, on ships built for them; none on the demo fleet or Relic-style data."""

from __future__ import annotations

import math
from pathlib import Path

from madview.findings import INFO, WARNING
from madview.qa import check
from tests import support
from tests.check.shipfactory import ShipFactory
from tests.check.test_check import lod_levels, rename_object, reparent_wing_r, run_check

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "assets" / "ships"
EXAMPLE = ROOT / "examples" / "lod-mistake"
LOD_CODES = {
    "LOD_PART_STILL",
    "LOD_SWITCH_UNSET",
    "LOD_NO_HYSTERESIS",
    "LOD_SWITCH_ORDER",
    "LOD_NO_WAY_BACK",
    "LOD_HIERARCHY_DIFFERS",
}


def drop_wing_r(g):
    """The factory mesh without Wing_R (the last object, Wing_L's sister)."""
    assert g.objects[2].name == "Wing_R"
    g.objects.pop()
    g.objects[1].sibling = -1


def lod_findings(tmp_path, *levels, geos=None):
    fac = ShipFactory()
    lod_levels(*levels, geos=geos)(fac)
    return [f for f in run_check(tmp_path, fac) if f.code in LOD_CODES]


def test_part_still_names_object_level_near_name_and_distance(tmp_path):
    """Wing_L is 'wing_l' at LOD 1 (case), Wing_R is missing at LOD 2: each level binds on its own."""
    levels = (("Mesh", 15000, 16667), ("Mesh", 135000, 150000), ("Mesh", 9e20, "10e20"))
    found = lod_findings(tmp_path, *levels, geos={1: rename_object("Wing_L", "wing_l"), 2: drop_wing_r})
    assert [(f.code, f.objects, f.severity) for f in found] == [
        ("LOD_PART_STILL", ["Wing_L"], WARNING),
        ("LOD_PART_STILL", ["Wing_R"], WARNING),
    ]
    one, two = found
    # LOD 1 appears beyond √(bOff0 · 0.6) = √(16667 · 0.6) = 100.0 units; LOD 2 beyond √(150000 · 0.6) = 300
    assert "at LOD 1" in one.message and "'wing_l' instead" in one.message
    assert f"from {math.sqrt(16667 * 0.6):.4g} units on" in one.message and "from 100 units on" in one.message
    assert "Wings_Close, Wings_Open" in one.message
    assert one.file.endswith("Moth.lod") and one.line == 6  # pMeshFile1
    assert "at LOD 2" in two.message and "no object of that name" in two.message
    assert "from 300 units on" in two.message and two.line == 10


def test_part_still_with_an_instance_suffix(tmp_path):
    found = lod_findings(tmp_path, *GOOD, geos={1: rename_object("Wing_R", "Wing_R(1)")})
    assert [f.code for f in found] == ["LOD_PART_STILL"]
    assert "'Wing_R(1)' instead" in found[0].message and found[0].objects == ["Wing_R"]


GOOD = (("Mesh", 15000, 16667), ("Mesh", 135000, 150000), ("SubPixel", None, "10e20"))


def test_consistent_levels_are_quiet(tmp_path):
    assert lod_findings(tmp_path, *GOOD) == []


def test_a_level_whose_hierarchy_differs_is_info(tmp_path):
    found = lod_findings(tmp_path, *GOOD, geos={1: reparent_wing_r})
    assert [(f.code, f.severity, f.objects) for f in found] == [("LOD_HIERARCHY_DIFFERS", INFO, ["Wing_R"])]
    assert "'Wing_L'" in found[0].message and "'Body'" in found[0].message and "LOD 1" in found[0].message


def test_switch_values_by_hand(tmp_path):
    found = lod_findings(
        tmp_path,
        ("Mesh", 16667, 16667),  # bOn0 = bOff0: no hysteresis
        ("Mesh", None, 10000),  # bOn1 unset; bOff1 below bOff0: LOD 1 never shown going out
        ("SubPixel", None, 0),  # the last bOff 0: never back
    )
    by = {}
    for f in found:
        by.setdefault(f.code, []).append(f)
    assert set(by) == {"LOD_NO_HYSTERESIS", "LOD_SWITCH_UNSET", "LOD_SWITCH_ORDER", "LOD_NO_WAY_BACK"}
    (o,) = by["LOD_SWITCH_ORDER"]
    assert "bOff1 10000 is not above bOff0 16667" in o.message and o.line == 7
    (h,) = by["LOD_NO_HYSTERESIS"]
    assert "bOn0 16667 is not below bOff0 16667" in h.message and "100 units" in h.message
    (u,) = by["LOD_SWITCH_UNSET"]
    assert u.message.startswith("bOn1 is not set") and u.severity == WARNING
    (w,) = by["LOD_NO_WAY_BACK"]
    assert "bOff2 0" in w.message and "never comes back" in w.message and w.line == 9
    # order needs two levels that have a next level
    found = lod_findings(
        tmp_path / "b", ("Mesh", 15000, 16667), ("Mesh", 9000, 10000), ("SubPixel", None, "10e20")
    )
    order = [f for f in found if f.code == "LOD_SWITCH_ORDER"]
    assert len(order) == 2 and {"bOff1 10000" in f.message or "bOn1 9000" in f.message for f in order} == {
        True
    }
    assert any("never shown going out" in f.message for f in order)
    assert any("never shown going in" in f.message for f in order)


def test_no_way_back_thresholds(tmp_path):
    """The camera comes no closer than 10 units: √(bOff · 0.6) < 10 is bOff < 166.67."""

    def back(tmp, b_off, b_on0=15000):
        found = lod_findings(tmp, ("Mesh", b_on0, 16667), ("Mesh", None, b_off))
        return [f for f in found if f.code == "LOD_NO_WAY_BACK"]

    assert back(tmp_path / "a", 166) and "never comes back" in back(tmp_path / "a2", 166)[0].message
    # 167: the ship comes back within 10.0 units, but bOn0 brings LOD 0 back at 94.9: it comes back only nearer
    late = back(tmp_path / "b", 167)
    assert late and "until the camera is within 10.01 units" in late[0].message
    # a last bOff at or above bOn0 (15000): it comes back where bOn0 says
    assert back(tmp_path / "c", 15000) == []
    # a bOn0 of 0: LOD 0 never comes back
    (f,) = back(tmp_path / "d", "10e20", b_on0=0)
    assert "bOn0 0" in f.message and "level 0 never comes back" in f.message
    # unset: the game uses what another .lod left
    found = lod_findings(tmp_path / "e", ("Mesh", 15000, 16667), ("SubPixel", None, None))
    assert [f.code for f in found] == ["LOD_NO_WAY_BACK"] and "not set" in found[0].message


def test_demo_fleet_binds_at_every_level_and_is_quiet():
    from madview.ship import level_objects, load_ship

    found = check.check_paths([str(DEMO)], jobs=1, progress=False)
    assert not [str(f) for f in found if f.code in LOD_CODES or f.severity != INFO]
    several = 0
    for shp in sorted(DEMO.glob("R1/*.shp")):
        ship = load_ship(shp)
        objects = level_objects(ship)
        tracks = {t.name for t in ship.mad.tracks}
        several += len(objects) > 1
        for lv, names in objects.items():
            assert tracks <= set(names), (shp.name, lv)  # every track binds at every mesh level
    assert several >= 3  # Kestrel, Halberd and Bastion have two mesh levels


def test_lod_mistake_example_is_generated_and_gives_its_finding(capsys):
    from tools import demo_fleet

    files = demo_fleet.lod_mistake_files()
    on_disk = {p.relative_to(EXAMPLE).as_posix(): p.read_bytes() for p in EXAMPLE.rglob("*") if p.is_file()}
    assert on_disk == files, "examples/lod-mistake is out of date: run `make assets` and commit it"
    rc, out, _ = support.run_inprocess(capsys, "check", str(EXAMPLE))
    assert rc == 0
    lines = [ln for ln in out.splitlines() if "LOD_" in ln]
    assert len(lines) == 1 and "warning LOD_PART_STILL" in lines[0]
    assert "track 'Wing(2)'" in lines[0] and "at LOD 1" in lines[0] and "'wing(2)' instead" in lines[0]
    assert "from 1200 units on" in lines[0]
    # the docs show that finding (the text there is wrapped)
    doc = " ".join((ROOT / "docs" / "check.md").read_text(encoding="utf-8").split())
    assert "'wing(2)' instead" in doc and "from 1200 units on" in doc
