"""The level pick and the per-level binding (madview.lod), worked by hand from PLAYBACK.md §7."""

import math

import pytest

from madview import lod
from madview.formats import lod as lod_fmt


def table(*levels, types=None):
    """levels: (bOn, bOff) pairs; types: the .lod type words (default Mesh)."""
    lines = []
    for i, (on, off) in enumerate(levels):
        t = (types or {}).get(i, "Mesh")
        lines.append(f"type{i} {t}")
        if t == "Mesh":
            lines.append(f"pMeshFile{i} x\\LOD{i}\\x.geo")
        if on is not None:
            lines.append(f"bOn{i} {on}")
        if off is not None:
            lines.append(f"bOff{i} {off}")
    return lod.Table.of(lod_fmt.read("\n".join(lines).encode()))


# bOff0 = 100²/0.6: level 1 beyond d = 100 at the default scale; bOn0 = 0.9 · bOff0 (d ≈ 94.87)
T3 = table(
    (15000, 100**2 / 0.6), (0.9 * 300**2 / 0.6, 300**2 / 0.6), (0, lod.REALLY_BIG), types={2: "SubPixel"}
)


def test_out_and_back_in_with_hysteresis():
    p = lod.Picker(T3)
    assert p.update(99.9).level == 0
    assert p.update(100.1).level == 1
    # between √(bOn0·s) ≈ 94.87 and 100 the level it had stays
    assert p.update(97.0).level == 1
    assert p.update(94.0).level == 0
    assert p.update(97.0).level == 0


def test_several_levels_in_one_frame_and_the_last_level():
    assert lod.pick(T3, 1000.0).level == 2
    assert lod.pick(T3, 1000.0).type == "subpixel"
    p = lod.Picker(T3, start=2)
    assert p.update(10.0).level == 0  # REALlyBig: steps back in, both levels in one frame


def test_a_last_level_with_bOff_0_never_comes_back():
    t = table((15000, 100**2 / 0.6), (None, 0), types={1: "SubPixel"})
    p = lod.Picker(t)
    assert p.update(150.0).level == 1
    pk = p.update(1.0)
    assert pk.level == 1
    assert "never steps back" in pk.reason


def test_scale():
    # at scale 1.0 the switch is at √bOff0 = 100/√0.6 ≈ 129.1
    assert lod.pick(T3, 120.0, scale=1.0).level == 0
    assert lod.pick(T3, 130.0, scale=1.0).level == 1
    assert lod.pick(T3, 120.0, scale=0.6).level == 1


def test_reason_names_the_boundary():
    r = lod.pick(T3, 180.0).reason
    assert r.startswith("LOD 1 (d = 180 > √(bOff0 · 0.6) = 100")


def test_unset_values_come_from_the_previous_lod_read():
    first = lod_fmt.read(
        b"type0 Mesh\npMeshFile0 a\\a.geo\nbOn0 50\nbOff0 60000\ntype1 SubPixel\nbOff1 1e21\n"
    )
    second = lod_fmt.read(b"type0 Mesh\npMeshFile0 b\\b.geo\ntype1 SubPixel\n")
    mem = lod.Memory()
    mem.read(first)
    t = mem.read(second)
    assert t.levels[0].b_off == pytest.approx(60000) and not t.levels[0].b_off_set
    alone = lod.Table.of(second)
    assert alone.levels[0].b_off == 0.0
    assert lod.pick(alone, 0.001).level == 1  # bOff0 0: level 1 at any distance


def test_bare_mesh_never_switches():
    t = lod.Table.of(None)
    assert lod.pick(t, 1e30).level == 0
    assert math.isinf(t.out_distance(0))


def test_object_binding_by_exact_name_first_track():
    tr = lod.object_tracks(["LWing", "RWing", "LWing"], ["Hull", "LWing", "lwing", "LWing"])
    assert tr.tolist() == [-1, 0, -1, 0]


def test_near_names():
    assert lod.near_name("LWing", ["Hull", "Lwing"]) == "Lwing"
    assert lod.near_name("Gun", ["Gun(2)"]) == "Gun(2)"
    assert lod.near_name("Gun", ["Gun", "Hull"]) is None


def test_still_parts():
    parts = lod.still_parts(
        T3,
        [("LWing", ["Open"]), ("Hull", []), ("RWing", ["Open"])],
        {0: ["Hull", "LWing", "RWing"], 1: ["Hull", "Lwing", "RWing"]},
    )
    assert [(p.track, p.level, p.near) for p in parts] == [("LWing", 1, "Lwing")]
    assert parts[0].distance == pytest.approx(100.0, rel=1e-4)
