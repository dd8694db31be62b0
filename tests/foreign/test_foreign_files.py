"""Files made by a foreign writer: spec-valid layouts other than madview's canonical one.

Every file here is written with plain ``struct`` (``foreignwriter.py``), never with madview's
writers, from FORMATS.md / BIG.md alone. Each case checks that the reader follows the offsets
(not the canonical order), that what the spec says is informational or ignored on load stays so,
and that a small ship made of such files loads (``load_ship``), poses (``madview pose --json``,
checked against PLAYBACK.md's formulas at key times) and renders (``madview render``).
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from madview.errors import FormatError  # noqa: E402
from madview.formats import big as big_fmt  # noqa: E402
from madview.formats import geo as geo_fmt  # noqa: E402
from madview.formats import lif as lif_fmt  # noqa: E402
from madview.formats import lod as lod_fmt  # noqa: E402
from madview.formats import mad as mad_fmt  # noqa: E402
from madview.formats import shp as shp_fmt  # noqa: E402
from madview.ship import load_ship  # noqa: E402
from tests import support
from tests.foreign import foreignwriter as fw  # noqa: E402

# --------------------------------------------------------------------------- the test ship


def T(frame: int) -> float:
    """frame / 30 as float32, as FORMATS.md computes key and animation times."""
    return float(np.float32(frame) / np.float32(30.0))


OPEN = ("Open", T(0), T(30), 0)
CLOSE = ("Close", T(31), T(60), 0)
SPIN = ("Spin", T(61), T(90), 1)
# the table is deliberately not in time order (PLAYBACK.md: shipped tables are not)
ANIMS = [CLOSE, SPIN, OPEN]
I_CLOSE, I_SPIN, I_OPEN = 0, 1, 2

ARM1_KEYS = [  # (frame, x, y, z, h, p, b)
    (0, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0),
    (30, 1.5, 2.5, 3.5, 0.3, -0.2, 0.1),
    (31, 1.5, 2.5, 3.5, 0.3, -0.2, 0.1),
    (60, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0),
]
ARM2_KEYS = [(0, -1.0, -2.0, 3.0, 0.0, 0.0, 0.0), (30, -1.0, -2.0, 4.0, 0.0, 0.5, 0.0)]
DISH_KEYS = [(61, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (90, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)]


def track(name, bits, keys, **kw):
    return fw.mad_track(name, bits, [T(k[0]) for k in keys], [k[1:] for k in keys], **kw)


def default_tracks():
    return [
        track("Arm(1)", 1 << I_OPEN | 1 << I_CLOSE, ARM1_KEYS),
        # bits past nAnimations (7, 31) mean nothing
        track("Arm(2)", 1 << I_OPEN | 1 << 7 | 1 << 31, ARM2_KEYS),
        track("Dish", 1 << I_SPIN, DISH_KEYS),
        # a track that takes part in no animation
        track("Hull", 0, [(0, 0, 0, 0, 0, 0, 0), (30, 5, 5, 5, 1, 1, 1)]),
    ]


SCALE = 2.0
HULL_M = [SCALE, 0, 0, 0, 0, SCALE, 0, 0, 0, 0, SCALE, 0, 0, 0, 0.5, 1]  # column-major, scale + move
ARM_M = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 3, 0, 0, 1]
DISH_M = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1]

TRI_UV = (0.0, 0.0, 1.0, 0.0, 0.0, 1.0)


def default_objects():
    """Records: Hull (root), Dish (child of Arm(1), written BEFORE its parent), Arm(1), Arm(2)
    (sharing Arm(1)'s lists)."""
    hull = fw.geo_object(
        "Hull",
        [(0, 0, 0, -1), (1, 0, 0, 0), (0, 1, 0, 1), (0, 0, 1, -1)],
        [(0, 0, 2, 1, 0, TRI_UV), (1, 0, 1, 3, 0), (2, 0, 3, 2, 1), (3, 1, 2, 3, 1)],
        face_normals=[(0, 0, -1), (0, -1, 0), (-1, 0, 0), (0.577, 0.577, 0.577)],
        vertex_normals=[(1, 0, 0), (0, 1, 0)],
        matrix=HULL_M,
        child=2,
    )
    dish = fw.geo_object("Dish", [], [], matrix=DISH_M, parent=2)  # a pivot: 0 vertices, 0 polygons
    arm1 = fw.geo_object(
        "Arm(1)",
        [(0, 0, 0, -1), (0, 1, 0, -1), (0, 0, 1, -1)],
        [(0, 0, 1, 2, 1)],
        face_normals=[(1, 0, 0)],  # face normals only
        matrix=ARM_M,
        parent=0,
        child=1,
        sibling=3,
    )
    arm2 = fw.geo_object("Arm(2)", [], [], matrix=ARM_M, parent=0, share=2)
    return [hull, dish, arm1, arm2]


def default_materials():
    return [
        fw.geo_material(None, "hull", flags=2 | 16),  # pName 0, textured
        fw.geo_material("Paint", None, flags=8),  # texture 0
    ]


def paletted_lif(**kw) -> bytes:
    w = h = 4
    data = bytes((i * 17) % 256 for i in range(w * h))
    palette = b"".join(bytes((i, 255 - i, i // 2, 255)) for i in range(256))
    return fw.write_lif(w, h, data, palette=palette, **kw)


SHP = b"""; a foreign .shp
[Probe]
maxhealth\t100
LODFile=Probe.lod\r
BindAnimations TRUE ; yes
MadDockAnims 1, Open, 1, Close, 0, 0
MadSpecialCaseAnims 1 Spin 1 Spin 0 0
someUnknownStat 42
"""
LOD = b"""[LOD]
type0\tMesh
pMeshFile0 Probe\\Rl0\\LOD0\\Probe.geo
mOn0 0
type1 SubPixel
"""


def make_ship(
    root: Path, *, mad=None, geo=None, lifs=None, shp=SHP, lod=LOD, geo_rel="Probe/Rl0/LOD0/Probe.geo"
):
    r1 = root / "R1"
    (r1 / Path(geo_rel).parent).mkdir(parents=True, exist_ok=True)
    (r1 / "Probe.shp").write_bytes(shp)
    (r1 / "Probe.lod").write_bytes(lod)
    if mad is not False:
        (r1 / "Probe.mad").write_bytes(mad if mad is not None else fw.write_mad(ANIMS, default_tracks()))
    (r1 / geo_rel).write_bytes(
        geo if geo is not None else fw.write_geo(default_objects(), default_materials())
    )
    for name, data in (lifs if lifs is not None else {"HULL.lif": paletted_lif()}).items():
        (r1 / Path(geo_rel).parent / name).write_bytes(data)
    return r1 / "Probe.shp"


# --------------------------------------------------------------------------- expected poses (PLAYBACK.md)


def rot(axis: int, t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(3)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = -s, s
    return m


def key_matrix(key) -> np.ndarray:
    x, y, z, h, p, b = key
    m = np.eye(4)
    m[:3, :3] = rot(0, -h) @ rot(2, p) @ rot(1, -b)
    m[:3, 3] = (y, z, -x)
    return m


def rest(colmajor) -> np.ndarray:
    return np.array(colmajor, np.float64).reshape(4, 4).T


run_cli = support.run_inprocess


def pose(capsys, shp, anim, *times):
    rc, out, err = run_cli(capsys, "pose", shp, "--anim", anim, "--time", *times, "--json")
    assert rc == 0, err
    assert "Traceback" not in err
    return [{o["name"]: o for o in json.loads(line)["objects"]} for line in out.splitlines()]


def check_default_poses(capsys, shp):
    """Open/Close/Spin at their start and end, against the keys (τ at a key time -> that key)."""
    start, end = pose(capsys, shp, "Open", 0, T(30))
    for objs, k in ((start, 0), (end, 1)):
        assert np.allclose(objs["Arm(1)"]["local"], key_matrix(ARM1_KEYS[k][1:]), atol=1e-5)
        assert np.allclose(objs["Arm(2)"]["local"], key_matrix(ARM2_KEYS[k][1:]), atol=1e-5)
        assert np.allclose(objs["Dish"]["local"], rest(DISH_M), atol=1e-6)  # not in Open
        assert np.allclose(objs["Hull"]["local"], rest(HULL_M), atol=1e-6)  # its track is in none
        assert objs["Dish"]["parent"] == "Arm(1)" and objs["Arm(2)"]["parent"] == "Hull"
        w = np.array(objs["Hull"]["world"]) @ np.array(objs["Arm(1)"]["local"])
        assert np.allclose(objs["Arm(1)"]["world"], w, atol=1e-5)
    (mid,) = pose(capsys, shp, "Close", T(29))
    assert np.allclose(mid["Arm(2)"]["local"], rest(ARM_M), atol=1e-6)  # Arm(2) is not in Close
    (spin,) = pose(capsys, shp, "Spin", T(90) - T(61))
    assert np.allclose(spin["Dish"]["local"], key_matrix(DISH_KEYS[1][1:]), atol=1e-5)


def check_ship(capsys, tmp_path, shp, *, poses=True):
    ship = load_ship(shp)
    assert ship.geo is not None and ship.mad is not None
    assert sorted(ship.objects) == ["Arm(1)", "Arm(2)", "Dish", "Hull"]
    assert not [f for f in ship.findings if f.severity == "error"], ship.findings
    if poses:
        check_default_poses(capsys, shp)
    out = tmp_path / "probe.png"
    rc, _, err = run_cli(capsys, "render", shp, "-o", out, "--size", "64x48", "--samples", "0", "--anim", "Open",
                         "--time", "0.5", "--force")  # fmt: skip
    assert rc == 0, err
    assert out.stat().st_size > 0
    return ship


def codes(findings) -> set[str]:
    return {f.code for f in findings}


# --------------------------------------------------------------------------- MAD


@pytest.mark.gl  # renders
def test_foreign_baseline_ship(capsys, tmp_path):
    """The foreign writer's own default layout (spec order, shared and odd bits): loads and plays."""
    shp = make_ship(tmp_path)
    ship = check_ship(capsys, tmp_path, shp)
    assert ship.mad.animation_names() == ["Close", "Spin", "Open"]
    assert ship.mad.track("Arm(2)").animation_bits >> 31 == 1


def _all_key_pieces(n):
    return (
        [("times", i) for i in range(n)]
        + [("tcb", i) for i in range(n)]
        + [("chan", i, c) for i in range(n) for c in range(6)]
    )


MAD_LAYOUTS = {
    # the track array after all key data
    "tracks_after_keys": lambda n: _all_key_pieces(n) + ["tracks"],
    # key data grouped by kind across tracks, channels backwards, tracks in reverse, gaps between
    "interleaved": lambda n: (
        [("gap",)]
        + [("chan", i, c) for c in reversed(range(6)) for i in reversed(range(n))]
        + [("gap",), "tracks", ("gap",)]
        + [("tcb", i) for i in range(n)]
        + [("times", i) for i in reversed(range(n))]
    ),
    # the track array in the middle of the key data
    "tracks_in_middle": lambda n: _all_key_pieces(n)[: n * 4] + ["tracks"],
}


@pytest.mark.gl  # renders
@pytest.mark.parametrize("layout", sorted(MAD_LAYOUTS))
def test_mad_layouts(capsys, tmp_path, layout):
    tracks = default_tracks()
    data = fw.write_mad(ANIMS, tracks, order=MAD_LAYOUTS[layout](len(tracks)), gap=b"\xab" * 12)
    mad = mad_fmt.read(data)
    assert not mad.findings, mad.findings
    for t, w in zip(mad.tracks, tracks):
        assert t.name == w["name"] and t.animation_bits == w["bits"]
        assert np.array_equal(t.times, np.float32(w["times"]))
        assert np.array_equal(t.values, np.float32(w["values"]))
        assert np.array_equal(t.tcb, np.float32(w["tcb"]))
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))


@pytest.mark.gl  # renders
def test_mad_shared_key_arrays(capsys, tmp_path):
    """Two tracks whose times / tcb / several channels point at the same floats."""
    tracks = default_tracks()
    data = bytearray(fw.write_mad(ANIMS, tracks))
    objpath = struct.unpack_from("<I", data, 32)[0]
    # Arm(2) and Dish have the same key count; point Dish's tcb and its x and y channel at Arm(2)'s
    # x channel (all zeros would be too easy: Arm(2)'s y is -2, so use its tcb (all 0) instead)
    a2, dish = objpath + 48, objpath + 96
    tcb_a2 = struct.unpack_from("<I", data, a2 + 20)[0]
    struct.pack_into("<I", data, dish + 20, tcb_a2)
    # Dish's x and y channels (both 0.0 at every key) share one array
    x_off = struct.unpack_from("<I", data, dish + 24)[0]
    struct.pack_into("<I", data, dish + 28, x_off)
    mad = mad_fmt.read(bytes(data))
    assert np.array_equal(mad.tracks[2].values, np.float32(tracks[2]["values"]))
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=bytes(data)))


@pytest.mark.gl  # renders
@pytest.mark.parametrize(
    "strings",
    [
        ["Arm(1)", "Arm(2)", "Dish", "Hull", "Close", "Spin", "Open"],  # object names first
        ["Open", "Dish", "Spin", "Close", "Hull", "Arm(1)", "unused", "Arm(2)"],  # mixed, unused
    ],
)
def test_mad_string_orders(capsys, tmp_path, strings):
    data = fw.write_mad(ANIMS, default_tracks(), strings=strings)
    mad = mad_fmt.read(data)
    assert mad.animation_names() == ["Close", "Spin", "Open"]
    assert [t.name for t in mad.tracks] == ["Arm(1)", "Arm(2)", "Dish", "Hull"]
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))


def test_mad_shared_strings_and_suffix_strings():
    """An animation and a track sharing one string; a name pointing into the middle of another."""
    tracks = default_tracks()
    anims = [("Dish", T(61), T(90), 1), CLOSE, OPEN]
    tracks[2]["bits"] = 1
    data = bytearray(
        fw.write_mad(anims, tracks, strings=["Close", "Open", "Arm(1)", "Arm(2)", "Dish", "Hull"])
    )
    mad = mad_fmt.read(bytes(data))
    names = struct.unpack_from("<I", data, 40)[0], struct.unpack_from("<I", data, 32)[0]
    assert mad.animation_names()[0] == mad.tracks[2].name == "Dish"
    assert names[0] == struct.unpack_from("<I", data, names[1] + 96)[0]  # same offset
    # "pen" is the tail of "Open": a writer may point there
    sb = struct.unpack_from("<I", data, 16)[0]
    open_rel = struct.unpack_from("<I", data, 40 + 32)[0]
    struct.pack_into("<I", data, 40 + 32, open_rel + 1)
    assert mad_fmt.read(bytes(data)).animation_names()[2] == "pen"
    assert sb + struct.unpack_from("<i", data, 12)[0] == len(data)


@pytest.mark.gl  # renders
@pytest.mark.parametrize("crc", [0, 0x1234])
def test_mad_name_crc_ignored(capsys, tmp_path, crc):
    data = fw.write_mad(ANIMS, default_tracks(), name_crcs=[crc] * 4, pads=[b"\xff\xee"] * 4)
    mad = mad_fmt.read(data)
    assert [t.name for t in mad.tracks] == ["Arm(1)", "Arm(2)", "Dish", "Hull"]
    assert all(f.severity != "error" for f in mad.findings)
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))


@pytest.mark.gl  # renders
@pytest.mark.parametrize("sb_field", [0, 40, 0xFFFFFFF0])
def test_mad_string_block_offset_disagrees(capsys, tmp_path, sb_field):
    """The game takes the last stringBlockLength bytes: a wrong header field is only a finding."""
    data = fw.write_mad(ANIMS, default_tracks(), string_block_offset=sb_field)
    mad = mad_fmt.read(data)
    assert "MAD_STRING_BLOCK_OFFSET" in codes(mad.findings)
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))


@pytest.mark.gl  # renders
@pytest.mark.parametrize("fps", [0.0, 24.0, -5.0, float("nan")])
def test_mad_fps_informational(capsys, tmp_path, fps):
    """framesPerSecond is informational: key times are seconds whatever it says."""
    data = fw.write_mad(ANIMS, default_tracks(), fps=fps, length=123.0)
    mad = mad_fmt.read(data)
    assert len(mad.tracks) == 4
    shp = make_ship(tmp_path, mad=data)
    check_ship(capsys, tmp_path, shp)


@pytest.mark.gl  # renders
def test_mad_no_animations(capsys, tmp_path):
    tracks = default_tracks()
    for t in tracks:
        t["bits"] = 0
    data = fw.write_mad([], tracks)
    mad = mad_fmt.read(data)
    assert mad.animations == [] and len(mad.tracks) == 4
    shp = make_ship(tmp_path, mad=data, shp=b"LODFile Probe.lod\nBindAnimations 1\n")
    ship = load_ship(shp)
    assert ship.mad is not None
    rc, out, err = run_cli(capsys, "pose", shp, "--json")
    assert rc == 0, err
    objs = {o["name"]: o for o in json.loads(out.splitlines()[0])["objects"]}
    assert np.allclose(objs["Arm(1)"]["local"], rest(ARM_M))
    rc, _, err = run_cli(capsys, "render", shp, "-o", tmp_path / "x.png", "--size", "32x32", "--samples", "0")
    assert rc == 0, err


@pytest.mark.gl  # renders
@pytest.mark.parametrize("objpath", [0, 40, 0x7FFFFFF0])
def test_mad_no_objects(capsys, tmp_path, objpath):
    """nObjects 0: objPath means nothing (0, the table's end, or garbage)."""
    data = bytearray(fw.write_mad(ANIMS, []))
    struct.pack_into("<I", data, 32, objpath)
    mad = mad_fmt.read(bytes(data))
    assert mad.tracks == [] and len(mad.animations) == 3
    shp = make_ship(tmp_path, mad=bytes(data))
    load_ship(shp)
    (objs,) = pose(capsys, shp, "Open", 0.5)
    assert np.allclose(objs["Arm(1)"]["local"], rest(ARM_M))
    rc, _, err = run_cli(capsys, "render", shp, "-o", tmp_path / "x.png", "--size", "32x32", "--samples", "0",
                         "--anim", "Open")  # fmt: skip
    assert rc == 0, err


@pytest.mark.gl  # renders
def test_mad_odd_padding_keys(capsys, tmp_path):
    """Padding keys that are not copies of the neighbours (times -1 / end+1 still): they shape the
    curve's ends but never the values at key times."""
    tracks = default_tracks()
    tracks[0] = track("Arm(1)", 1 << I_OPEN | 1 << I_CLOSE, ARM1_KEYS,
                      pad_values=([9, 9, 9, 1, 1, 1], [-7, 3, 2, 0, 0, 2]))  # fmt: skip
    tracks[0]["times"][0] = -3.5  # any time before the first real key
    tracks[0]["times"][-1] = 100.0  # any time after the last
    data = fw.write_mad(ANIMS, tracks)
    mad_fmt.read(data)
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))


@pytest.mark.gl  # renders
def test_mad_only_padding_keys(capsys, tmp_path):
    """A track of two keys (both padding) in no animation: harmless."""
    tracks = default_tracks()
    tracks[3] = {"name": "Hull", "bits": 0, "times": [-1.0, 3.0], "tcb": [[0, 0, 0]] * 2,
                 "values": [[0] * 6] * 2}  # fmt: skip
    data = fw.write_mad(ANIMS, tracks)
    assert mad_fmt.read(data).tracks[3].n_keys == 2
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))


@pytest.mark.gl  # renders
def test_mad_track_for_missing_object(capsys, tmp_path):
    tracks = default_tracks() + [track("Ghost", 1 << I_OPEN, ARM2_KEYS)]
    shp = make_ship(tmp_path, mad=fw.write_mad(ANIMS, tracks))
    ship = check_ship(capsys, tmp_path, shp)
    assert "TRACK_UNBOUND" in codes(ship.findings)


# --------------------------------------------------------------------------- GEO


GEO_ORDERS = [
    ("names", "normals", "vertices", "polygons", "materials"),
    ("vertices", "names", "materials", "normals", "polygons"),
    ("polygons", "materials", "names", "vertices", "normals"),
]


def _check_geo(g: geo_fmt.GeoFile):
    names = [o.name for o in g.objects]
    assert names == ["Hull", "Dish", "Arm(1)", "Arm(2)"]
    hull, dish, arm1, arm2 = g.objects
    assert (hull.parent, hull.child, hull.sibling) == (-1, 2, -1)
    assert (arm1.parent, arm1.child, arm1.sibling) == (0, 1, 3)
    assert dish.parent == 2 and len(dish.polygons) == 0 and len(dish.vertices) == 0
    assert np.array_equal(arm2.vertices, arm1.vertices) and np.array_equal(arm2.polygons, arm1.polygons)
    assert len(hull.vertices) == 4 and len(hull.polygons) == 4 and hull.n_face_normals == 4
    assert hull.vertices["normal"].tolist() == [-1, 0, 1, -1]
    assert arm1.n_face_normals == 1 and arm1.n_vertex_normals == 0
    assert np.allclose(hull.local_matrix, rest(HULL_M))
    assert g.preorder() == [0, 2, 1, 3]
    assert [m.name for m in g.materials][:2] == [None, "Paint"]
    assert [m.texture for m in g.materials][:2] == ["hull", None]
    bad = [f for f in g.findings if f.severity == "error"]
    assert not bad, bad


@pytest.mark.gl  # renders
@pytest.mark.parametrize("order", GEO_ORDERS)
@pytest.mark.parametrize("string_order", [("materials", "objects", "mesh"), ("objects", "mesh", "materials")])
def test_geo_section_orders(capsys, tmp_path, order, string_order):
    data = fw.write_geo(default_objects(), default_materials(), order=order, string_order=string_order,
                        mesh_name="ProbeMesh")  # fmt: skip
    g = geo_fmt.read(data)
    _check_geo(g)
    assert g.name == "ProbeMesh"
    check_ship(capsys, tmp_path, make_ship(tmp_path, geo=data), poses=order == GEO_ORDERS[0])


@pytest.mark.gl  # renders
def test_geo_shared_strings(capsys, tmp_path):
    """A texture name shared with a material name, object names written once (same offsets)."""
    mats = [fw.geo_material("hull", "hull", flags=2), fw.geo_material("Paint", None)]
    objs = default_objects()
    data = fw.write_geo(objs, mats, shared_strings=True, mesh_name="Hull")
    g = geo_fmt.read(data)
    assert g.name == "Hull" and g.materials[0].name == g.materials[0].texture == "hull"
    check_ship(capsys, tmp_path, make_ship(tmp_path, geo=data), poses=False)


@pytest.mark.gl  # renders
def test_geo_local_materials_differ_from_public(capsys, tmp_path):
    """nLocal > 0 and oLocal != oPublic: the game indexes the LOCAL list (nLocal + nPublic)."""
    local = default_materials() + [fw.geo_material("Local3", "hull", flags=64)]
    public = [fw.geo_material("PublicOnly", "nosuch")]
    data = fw.write_geo(default_objects(), local, public=public, n_local=2)
    n_public, n_local, o_public, o_local = struct.unpack_from("<IIII", data, 24)
    assert (n_public, n_local) == (1, 2) and o_public != o_local
    g = geo_fmt.read(data)
    assert [m.name for m in g.materials] == [None, "Paint", "Local3"]
    _check_geo(g)
    ship = check_ship(capsys, tmp_path, make_ship(tmp_path, geo=data), poses=False)
    assert "nosuch" not in ship.textures


@pytest.mark.gl  # renders
def test_geo_lists_partly_shared(capsys, tmp_path):
    """Two objects sharing only the vertex list, each with its own polygons; another pointing
    its polygon list into the middle of the first's."""
    objs = default_objects()
    data = bytearray(fw.write_geo(objs, default_materials()))
    hull_at, arm1_at, arm2_at = 68, 68 + 224, 68 + 336
    # Arm(2): Hull's vertex + normal lists, its own count of 2 polygons = Hull's polygons 2..3
    pv, pn, pp = struct.unpack_from("<III", data, hull_at + 24)
    struct.pack_into("<iiii", data, arm2_at + 8, 4, 4, 2, 2)
    struct.pack_into("<III", data, arm2_at + 24, pv, pn, pp + 2 * 40)
    g = geo_fmt.read(bytes(data))
    assert len(g.objects[3].polygons) == 2
    assert np.array_equal(g.objects[3].polygons, g.objects[0].polygons[2:])
    assert not [f for f in g.findings if f.severity == "error"], g.findings
    assert arm1_at  # Arm(1) unchanged
    check_ship(capsys, tmp_path, make_ship(tmp_path, geo=bytes(data)), poses=False)


@pytest.mark.gl  # renders
def test_peo_with_page_textures(capsys, tmp_path):
    mats = [fw.geo_material("m0", "page0", flags=2), fw.geo_material("m1", "page1")]
    data = fw.write_geo(default_objects(), mats, kind="peo")
    g = geo_fmt.read(data)
    assert g.identifier == "RMF99ba" and [m.texture for m in g.materials] == ["page0", "page1"]
    lod = LOD.replace(b"Probe.geo", b"Probe.peo")
    shp = make_ship(tmp_path, geo=data, lod=lod, geo_rel="Probe/Rl0/LOD0/Probe.peo",
                    lifs={"PAGE0.lif": paletted_lif(), "page1.LIF": paletted_lif()})  # fmt: skip
    ship = check_ship(capsys, tmp_path, shp, poses=False)
    assert all(ship.textures[t] is not None for t in ("page0", "page1"))


def test_geo_nonroot_first_sister_chain(capsys, tmp_path):
    """Several roots: object 0 and its sister chain; a root written after its sister's child."""
    objs = default_objects()
    objs[0]["links"] = (-1, 2, 1)  # Hull's sister: Dish (a root now)
    objs[1]["links"] = (-1, -1, -1)
    objs[2]["links"] = (0, -1, 3)
    g = geo_fmt.read(fw.write_geo(objs, default_materials()))
    assert g.preorder() == [0, 2, 3, 1]
    assert not g.findings, g.findings


# --------------------------------------------------------------------------- LIF


W, H = 4, 4
PIX = bytes((i * 17) % 256 for i in range(W * H))
PAL = b"".join(bytes((i, 255 - i, i // 2, 255)) for i in range(256))
TEAM0 = bytes(range(256))
TEAM1 = bytes(255 - i for i in range(256))


def _expected_paletted(team0=None, team1=None, base=(255, 0, 0), stripe=(0, 0, 255)):
    pal = np.frombuffer(PAL, np.uint8).reshape(256, 4).astype(np.float64)
    c = pal[:, :3]
    if team0 is not None:
        e0 = np.minimum(1, np.frombuffer(team0, np.uint8) / 255.0)[:, None]
        c = c * (1 - e0) + np.array(base) * e0
    if team1 is not None:
        e1 = np.minimum(1, np.frombuffer(team1, np.uint8) / 255.0)[:, None]
        c = c * (1 - e1) + np.array(stripe) * e1
    out = pal.copy()
    out[:, :3] = c
    return out[np.frombuffer(PIX, np.uint8)].reshape(H, W, 4)


@pytest.mark.gl  # renders
@pytest.mark.parametrize(
    "order",
    [
        ("data", "palette", "team0", "team1"),
        ("team1", "team0", "palette", "data"),
        ("palette", "data", "team1", "team0"),
        ("team0", "data", "team1", "palette"),
    ],
)
def test_lif_paletted_orders(capsys, tmp_path, order):
    data = fw.write_lif(W, H, PIX, palette=PAL, team0=TEAM0, team1=TEAM1, flags=0x30, order=order)
    lif = lif_fmt.read(data)
    assert bytes(lif.data.reshape(-1)) == PIX and bytes(lif.palette.reshape(-1)) == PAL
    assert bytes(lif.team0) == TEAM0 and bytes(lif.team1) == TEAM1
    rgba = lif.to_rgba((255, 0, 0), (0, 0, 255))
    assert np.abs(rgba.astype(int) - _expected_paletted(TEAM0, TEAM1)).max() <= 1
    if order[0] != "data" or order[1] != "palette":
        assert "LIF_LAYOUT" in codes(lif.findings)  # the layout is reported ...
    assert all(f.severity != "error" for f in lif.findings)  # ... but not refused
    check_ship(capsys, tmp_path, make_ship(tmp_path, lifs={"HULL.lif": data}), poses=False)


def test_lif_paletted_without_team():
    data = fw.write_lif(W, H, PIX, palette=PAL)
    lif = lif_fmt.read(data)
    assert lif.team0 is None and lif.team1 is None and not lif.findings
    assert np.array_equal(lif.to_rgba((255, 0, 0), (0, 0, 255)), _expected_paletted())


def test_lif_rgba_with_team():
    rgba = bytes((i * 7) % 256 for i in range(W * H * 4))
    t0 = bytes((i * 16) % 256 for i in range(W * H))
    data = fw.write_lif(W, H, rgba, team0=t0, team1=t0, flags=0x08 | 0x10, order=("team1", "data", "team0"))
    lif = lif_fmt.read(data)
    assert lif.alpha and lif.palette is None
    assert bytes(lif.team0.reshape(-1)) == t0
    img = np.frombuffer(rgba, np.uint8).reshape(H, W, 4).astype(np.float64)
    e = (np.frombuffer(t0, np.uint8) / 255.0).reshape(H, W, 1)
    want = img.copy()
    want[..., :3] = img[..., :3] * (1 - e) + np.array((0, 255, 0)) * e
    assert np.abs(lif.to_rgba((0, 255, 0), (9, 9, 9)).astype(int) - want).max() <= 1


def test_lif_team_flag_unset_tables_present():
    data = fw.write_lif(W, H, PIX, palette=PAL, team0=TEAM0, flags=0)
    lif = lif_fmt.read(data)
    assert np.array_equal(lif.to_rgba((255, 0, 0), (0, 0, 255)), _expected_paletted())


# --------------------------------------------------------------------------- SHP / LOD text


def test_text_variants(capsys, tmp_path):
    shp = (
        b"[Ship]\r\n"
        b"// a comment\r\n"
        b"\tLODFile\t=\tProbe.lod   \r\n"
        b"BindAnimations\r\n"  # value ignored: even none
        b"MadDockAnims=1,Open,1,Close,0,0 // trailing\r\n"
        b"]\r\n"
        b"madGunOpenDamagedHealthThreshold 0.5;x\r\n"
        b"unknownKey = 1 2 3\r\n"
    )
    lod = (
        b"; levels\r\n"
        b"type0 = Mesh\r\n"
        b"pMeshFile0=.\\Probe/Rl0\\LOD0/Probe.geo\r\n"
        b"type1\tTinySprite\r\n"
        b"type2 subpixel\r\n"
        b"type3 Mesh\r\n"  # a Mesh level after sprite levels ends nothing: it has no file
    )
    p = make_ship(tmp_path, shp=shp, lod=lod)
    s = shp_fmt.read(p)
    assert s.lod_file == "Probe.lod" and s.bind_animations
    lf = lod_fmt.read(p.parent / "Probe.lod")
    assert [lv.type for lv in lf.levels] == ["Mesh", "TinySprite", "SubPixel"]
    assert lf.base_scalar == 1.0 and lf.stripe_scalar == 1.0
    ship = load_ship(p)
    assert ship.geo is not None and ship.mad is not None
    rc, out, err = run_cli(capsys, "pose", p, "--open", "dock", "--time", "0", "--json")
    assert rc == 0, err


def test_lowercase_bindanimations_is_a_finding(capsys, tmp_path):
    """Keys are case-sensitive: 'bindanimations' does not bind, and says so, without a crash."""
    shp = b"LODFile Probe.lod\nbindanimations TRUE\nMadDockAnims 1, Open, 1, Close, 0, 0\n"
    p = make_ship(tmp_path, shp=shp)
    ship = load_ship(p)
    assert not ship.shp.bind_animations
    assert {"SHP_KEY_CASE", "SHP_NO_BIND", "MAD_NOT_BOUND"} <= codes(ship.findings)
    rc, _, err = run_cli(capsys, "check", p)
    assert "Traceback" not in err
    rc, _, err = run_cli(capsys, "pose", p, "--json")
    assert rc == 0 and "Traceback" not in err


def test_lod_sprite_level_first_then_mesh(tmp_path):
    """Level 0 a sprite: a finding; the list still reads."""
    lod = b"type0 TinySprite\ntype1 Mesh\npMeshFile1 Probe\\Rl0\\LOD0\\Probe.geo\n"
    lf = lod_fmt.read(lod)
    assert [lv.type for lv in lf.levels] == ["TinySprite", "Mesh"]
    assert "LOD_LEVEL0_NOT_MESH" in codes(lf.findings)
    p = make_ship(tmp_path, lod=lod)
    ship = load_ship(p)
    assert ship.geo is not None


# --------------------------------------------------------------------------- BIG


def _ship_files():
    return [
        ("R1\\Probe.shp", SHP),
        ("R1\\Probe.lod", LOD),
        ("R1/Probe.mad", fw.write_mad(ANIMS, default_tracks())),  # a writer that kept '/'
        ("R1\\Probe\\Rl0\\LOD0\\Probe.geo", fw.write_geo(default_objects(), default_materials())),
        ("r1\\probe\\rl0\\lod0\\hull.LIF", paletted_lif()),
        ("R1\\Empty.txt", b""),
    ]


@pytest.mark.gl  # renders
@pytest.mark.parametrize("remastered", [False, True])
@pytest.mark.parametrize("sort", [True, False])
def test_big_variants(capsys, tmp_path, remastered, sort):
    files = _ship_files()
    blob_order = [5, 3, 1, 0, 4, 2]  # blobs not in TOC (nor in file-list) order
    data = fw.write_big(files, remastered=remastered, sort=sort, blob_order=blob_order)
    arc = big_fmt.BigArchive.from_bytes(data)
    assert arc.layout == ("remastered" if remastered else "classic")
    for name, blob in files:
        assert arc.read(name) == blob
    assert arc.read("R1\\EMPTY.TXT") == b""
    assert arc.find("r1\\probe.MAD") is not None
    path = tmp_path / "Probe.big"
    path.write_bytes(data)
    shp = f"{path}:R1/Probe.shp"
    ship = load_ship(shp)
    assert ship.geo is not None and ship.mad is not None and ship.textures["hull"] is not None
    check_default_poses(capsys, shp)
    rc, _, err = run_cli(capsys, "render", shp, "-o", tmp_path / "b.png", "--size", "32x32", "--samples", "0")
    assert rc == 0, err


@pytest.mark.parametrize("remastered", [False, True])
def test_big_gap_before_first_blob(tmp_path, capsys, remastered):
    """A TOC whose first blob does not follow it at once (a writer that aligns or leaves junk):
    the count is not 13887 and min(offset) is neither 15+32n nor 15+36n: the one layout whose
    entries are all sound is read, classic or remastered."""
    files = _ship_files()
    esize = 36 if remastered else 32
    data = bytearray(fw.write_big(files, remastered=remastered))
    n = len(files)
    gap = 64
    toc_end = 15 + esize * n
    data[toc_end:toc_end] = b"\xee" * gap
    for i in range(n):
        off = struct.unpack_from("<I", data, 15 + esize * i + 20)[0]
        struct.pack_into("<I", data, 15 + esize * i + 20, off + gap)
    arc = big_fmt.BigArchive.from_bytes(bytes(data))
    assert arc.layout == ("remastered" if remastered else "classic")
    for name, blob in files:
        assert arc.read(name) == blob
    path = tmp_path / "Gap.big"
    path.write_bytes(bytes(data))
    check_default_poses(capsys, f"{path}:R1\\Probe.shp")


@pytest.mark.gl  # renders
def test_mad_trailing_padding_at_table_last_end_plus_one(capsys, tmp_path):
    """FORMATS.md: key n-1's time is the (table's) last animation's endTime + 1. With the table not
    in time order (Open, last in the table, ends at 1 s) that is 2 s, which is at or before the
    real keys of Close (up to 2 s) and Spin (up to 3 s). A writer following the spec to the letter
    makes such a file; the game never checks: it loads, with a finding."""
    tracks = default_tracks()
    pad = fw.f32(T(30) + 1.0)
    for t in tracks:
        t["times"][-1] = pad
    data = fw.write_mad(ANIMS, tracks)
    mad = mad_fmt.read(data)
    warned = sorted(f.objects[0] for f in mad.findings if f.code == "MAD_PADDING")
    assert warned == ["Arm(1)", "Dish"]  # Arm(1)'s last key is at 2 s, Dish's at 3 s
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))
    # any other out-of-order trailing time is still refused
    tracks[2]["times"][-1] = fw.f32(pad + 0.5)
    with pytest.raises(FormatError, match="strictly increasing"):
        mad_fmt.read(fw.write_mad(ANIMS, tracks))


@pytest.mark.parametrize("remastered", [False, True])
def test_big_lzss_from_a_foreign_encoder(capsys, tmp_path, remastered):
    """Entries compressed by an independent LZSS encoder (BIG.md §6): literals only, greedy
    matches with overlaps, and compressionType 2 (the game tests non-zero)."""
    files = _ship_files()
    big_blob = (b"abcabcabcabc" * 50 + bytes(range(256)) * 20 + b"\0" * 5000)[:9000]
    files.append(("R1\\Long.bin", big_blob))
    compress = {
        0: (1, fw.lzss_encode(files[0][1], literals_only=True)),
        2: (1, fw.lzss_encode(files[2][1])),
        3: (2, fw.lzss_encode(files[3][1])),
        6: (1, fw.lzss_encode(big_blob)),
        5: (1, fw.lzss_encode(b"")),  # an empty file, compressed: just the end marker
    }
    data = fw.write_big(files, remastered=remastered, compress=compress, blob_order=[6, 5, 4, 3, 2, 1, 0])
    arc = big_fmt.BigArchive.from_bytes(data)
    for name, blob in files:
        assert arc.read(name) == blob, name
    path = tmp_path / "Z.big"
    path.write_bytes(data)
    check_default_poses(capsys, f"{path}:r1/PROBE.SHP")


@pytest.mark.parametrize("seed", range(12))
def test_mad_random_piece_orders(seed):
    """Any order of the track array and the key arrays reads the same tracks."""
    rng = np.random.default_rng(seed)
    tracks = default_tracks()
    pieces = ["tracks", *_all_key_pieces(len(tracks))]
    if seed % 3 == 0:  # canonical per track, tracks in a random order (the fast path's shape)
        groups = [[("times", i), ("tcb", i)] + [("chan", i, c) for c in range(6)] for i in range(len(tracks))]
        order = ["tracks"] + [p for g in rng.permutation(len(groups)) for p in groups[g]]
    else:
        order = [pieces[k] for k in rng.permutation(len(pieces))]
    if seed % 2:
        order.insert(int(rng.integers(len(order))), ("gap",))
    data = fw.write_mad(ANIMS, tracks, order=order, gap=b"\x7f\xff\xff\xff" * 3)  # NaN-ish junk in a gap
    want = mad_fmt.read(fw.write_mad(ANIMS, tracks))
    got = mad_fmt.read(data)
    assert got.tracks == want.tracks and got.animations == want.animations


@pytest.mark.parametrize("seed", range(8))
def test_geo_random_section_orders(seed):
    rng = np.random.default_rng(seed)
    secs = ("materials", "polygons", "vertices", "normals", "names")
    groups = ("mesh", "objects", "materials")
    order = tuple(secs[k] for k in rng.permutation(5))
    sorder = tuple(groups[k] for k in rng.permutation(3))
    g = geo_fmt.read(fw.write_geo(default_objects(), default_materials(), order=order, string_order=sorder))
    want = geo_fmt.read(fw.write_geo(default_objects(), default_materials()))
    _check_geo(g)
    assert g.objects == want.objects and g.materials == want.materials


@pytest.mark.parametrize("flags", [1, 3, 0xFF00])
def test_big_sdl_crcs_and_odd_flags(capsys, tmp_path, flags):
    """HomeworldSDL's biggie CRCs (odd-length names differ) and flag bits other than 'sorted'."""
    files = _ship_files()
    data = fw.write_big(files, sdl_crcs=True, flags=flags, sort=True)
    arc = big_fmt.BigArchive.from_bytes(data)
    assert arc.crc_variant in ("sdl", "both")
    assert not [f for f in arc.findings if f.code in ("BIG_CRC_MISMATCH", "BIG_NOT_SORTED")]
    path = tmp_path / "S.big"
    path.write_bytes(data)
    check_default_poses(capsys, f"{path}:R1\\Probe.shp")
    rc, out, err = run_cli(capsys, "ls", path)
    assert rc == 0, err
    assert "Probe.geo" in out


@pytest.mark.gl  # renders
def test_mad_unaligned_pieces(capsys, tmp_path):
    """A packing writer: an odd-sized gap puts the track array and key data at odd offsets."""
    tracks = default_tracks()
    order = [("gap",), *_all_key_pieces(len(tracks))[:5], ("gap",), "tracks"]
    data = fw.write_mad(ANIMS, tracks, order=order, gap=b"\x01\x02\x03")
    assert struct.unpack_from("<I", data, 32)[0] % 4 != 0
    assert mad_fmt.read(data).tracks == mad_fmt.read(fw.write_mad(ANIMS, tracks)).tracks
    check_ship(capsys, tmp_path, make_ship(tmp_path, mad=data))
