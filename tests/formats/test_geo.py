"""madview.formats.geo: hand-made files (built with struct here, not with the writer), round trips,
and one corrupt file per rejection."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError
from madview.formats import geo

HDR = struct.Struct("<8sIIIIIIIII24s")
OBJ = struct.Struct("<IBBHiiiiIIIIII16f")
MAT = struct.Struct("<I4s4s4sfIHBBI")
VERT = struct.Struct("<3fi")
NORM = struct.Struct("<3f4s")
POLY = struct.Struct("<iHHHH6fH2s")
assert (HDR.size, OBJ.size, MAT.size, VERT.size, NORM.size, POLY.size) == (68, 112, 32, 16, 16, 40)


def rec(i: int) -> int:
    """File offset of object record i."""
    return 68 + 112 * i


def column_major(m: np.ndarray) -> list[float]:
    return [float(x) for x in np.asarray(m, np.float32).T.reshape(16)]


def obj(
    name,
    verts=(),
    normals=(),
    nfn=0,
    polys=(),
    mother=-1,
    daughter=-1,
    sister=-1,
    matrix=None,
    flags=0,
    iobj=0,
    crc=None,
    share=None,
):
    return dict(
        name=name,
        verts=list(verts),
        normals=list(normals),
        nfn=nfn,
        polys=list(polys),
        mother=mother,
        daughter=daughter,
        sister=sister,
        matrix=column_major(np.eye(4)) if matrix is None else list(matrix),
        flags=flags,
        iobj=iobj,
        crc=crc,
        share=share,
    )


def mat(
    name=b"mat",
    amb=(1, 2, 3, 4),
    dif=(5, 6, 7, 8),
    spe=(9, 10, 11, 12),
    k=0.5,
    tex=b"HULL",
    flags=2,
    full=3,
    reg=1,
    save=0xDEADBEEF,
):
    return dict(
        name=name, amb=amb, dif=dif, spe=spe, k=k, tex=tex, flags=flags, full=full, reg=reg, save=save
    )


def build(objs, mats=(), ident=b"RMF97ba\0", version=0x402, mesh_name=b"Ship", n_local=0, reserved=b"R" * 24):
    """A GEO laid out unlike the writer: header | objects | strings | materials | normals | vertices
    | polygons, so the reader must follow the offsets. Returns (bytes, info) with list offsets."""
    n = len(objs)
    cursor = 68 + 112 * n
    strings = bytearray()

    def put(s: bytes | None) -> int:
        nonlocal strings
        if s is None:
            return 0
        at = cursor + len(strings)
        strings += s + b"\0"
        return at

    p_mesh = put(mesh_name)
    p_names = [put(o["name"]) for o in objs]
    p_mat = [(put(m["name"]), put(m["tex"])) for m in mats]
    strings += b"\0" * (-len(strings) % 4)
    o_mat = cursor + len(strings)
    body = bytearray()
    pos = o_mat + 32 * len(mats)
    offs: list[dict] = [{} for _ in objs]
    for key, packer, fmt in (
        ("normals", NORM, lambda t: (*t[:3], b"PADS")),
        ("verts", VERT, tuple),
        ("polys", POLY, tuple),
    ):
        for i, o in enumerate(objs):
            if o["share"] is not None:
                offs[i][key] = offs[o["share"]][key]
                continue
            offs[i][key] = pos if o[key] else 0
            for t in o[key]:
                body += packer.pack(*fmt(t))
                pos += packer.size
    total = pos
    out = bytearray(
        HDR.pack(
            ident, version, p_mesh, total, total + 1, len(mats) - n_local, n_local, o_mat, o_mat, n, reserved
        )
    )
    for i, o in enumerate(objs):
        crc = zlib.crc32(o["name"]) & 0xFFFF if o["crc"] is None else o["crc"]
        out += OBJ.pack(
            p_names[i],
            o["flags"],
            o["iobj"],
            crc,
            len(o["verts"]),
            o["nfn"],
            len(o["normals"]) - o["nfn"],
            len(o["polys"]),
            offs[i]["verts"],
            offs[i]["normals"],
            offs[i]["polys"],
            *(0 if j < 0 else rec(j) for j in (o["mother"], o["daughter"], o["sister"])),
            *o["matrix"],
        )
    out += strings
    assert len(out) == o_mat
    for k, m in enumerate(mats):
        out += MAT.pack(
            p_mat[k][0],
            bytes(m["amb"]),
            bytes(m["dif"]),
            bytes(m["spe"]),
            m["k"],
            p_mat[k][1],
            m["flags"],
            m["full"],
            m["reg"],
            m["save"],
        )
    out += body
    assert len(out) == total
    return bytes(out), dict(offs=offs, o_mat=o_mat, p_names=p_names, p_mesh=p_mesh)


TRI = [(0.0, 0.0, 0.0, 1), (1.0, 0.0, 0.0, 2), (0.0, 1.0, 0.0, -1)]
TRI_N = [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)]
TRI_P = [(0, 0, 1, 2, 0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0x55, b"rv")]


def ship_objs():
    """0 Hull (daughters 1 LWing -> 3 Gun(1); 1's sister 2 RWing), sister 4 Extra."""
    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = (10.0, 20.0, 30.0)  # translation
    m[1, 0] = 0.25  # an off-diagonal element: row 1, column 0
    return [
        obj(b"Hull", TRI, TRI_N, 1, TRI_P, daughter=1, sister=4, matrix=column_major(m), flags=7, iobj=0),
        obj(b"LWing", TRI, TRI_N, 1, TRI_P, mother=0, daughter=3, sister=2, iobj=1),
        obj(b"RWing", mother=0, iobj=2),
        obj(b"Gun(1)", [t[:3] + (-1,) for t in TRI], (), 0, (), mother=1, iobj=3),
        obj(b"Extra", iobj=4),
    ]


# ----------------------------------------------------------------------------- reading hand-made files


def test_read_hand_made_values():
    data, info = build(ship_objs(), [mat(), mat(name=None, tex=None, k=0.25, flags=8 | 16 | 64)], n_local=0)
    g = geo.read(data)
    assert g.identifier == "RMF97ba" and g.version == 0x402 and g.name == "Ship"
    assert g.reserved == b"R" * 24
    assert (g.obsolete_size, g.local_size) == (len(data), len(data) + 1)
    assert (g.n_public_materials, g.n_local_materials) == (2, 0)
    assert [o.name for o in g.objects] == ["Hull", "LWing", "RWing", "Gun(1)", "Extra"]
    assert g.findings == []

    hull = g.objects[0]
    assert (hull.flags, hull.i_object, hull.name_crc) == (7, 0, zlib.crc32(b"Hull") & 0xFFFF)
    # column-major in the file -> math convention: translation in column 3, m[1, 0] stays m[1, 0]
    assert hull.local_matrix.dtype == np.float32 and hull.local_matrix.shape == (4, 4)
    np.testing.assert_array_equal(hull.local_matrix[:3, 3], [10, 20, 30])
    assert hull.local_matrix[1, 0] == np.float32(0.25) and hull.local_matrix[0, 1] == 0
    np.testing.assert_array_equal(hull.local_matrix[3], [0, 0, 0, 1])
    v = np.array([1, 0, 0, 1], np.float32)
    np.testing.assert_allclose(hull.local_matrix @ v, [11, 20.25, 30, 1])

    assert hull.vertices.dtype == geo.VERTEX_DTYPE and len(hull.vertices) == 3
    np.testing.assert_array_equal(hull.vertices["pos"], [t[:3] for t in TRI])
    np.testing.assert_array_equal(hull.vertices["normal"], [1, 2, -1])
    assert hull.n_face_normals == 1 and hull.n_vertex_normals == 2
    np.testing.assert_array_equal(hull.normals["n"], TRI_N)
    assert hull.normals["pad"].tobytes() == b"PADS" * 3
    np.testing.assert_array_equal(hull.face_normals["n"], TRI_N[:1])
    p = hull.polygons[0]
    assert p["face_normal"] == 0 and list(p["v"]) == [0, 1, 2] and p["material"] == 0
    np.testing.assert_array_equal(p["uv"], [[0, 0], [1, 0], [0, 1]])
    assert p["flags"] == 0x55 and p["reserved"].tobytes() == b"rv"

    gun = g.objects[3]
    assert len(gun.vertices) == 3 and len(gun.normals) == 0 and len(gun.polygons) == 0
    assert len(g.objects[2].vertices) == 0

    # hierarchy as indices
    assert [(o.parent, o.child, o.sibling) for o in g.objects] == [
        (-1, 1, 4),
        (0, 3, 2),
        (0, -1, -1),
        (1, -1, -1),
        (-1, -1, -1),
    ]
    # pre-order: object, its daughters, then its sisters
    assert g.preorder() == [0, 1, 3, 2, 4]

    m0, m1 = g.materials
    assert (m0.name, m0.texture, m0.ambient, m0.diffuse, m0.specular) == (
        "mat",
        "HULL",
        (1, 2, 3, 4),
        (5, 6, 7, 8),
        (9, 10, 11, 12),
    )
    assert (m0.k_alpha, m0.flags, m0.n_full_ambient, m0.textures_registered, m0.texture_name_save) == (
        0.5,
        2,
        3,
        1,
        0xDEADBEEF,
    )
    assert m0.smooth and not m0.two_sided
    assert m1.name is None and m1.texture is None and m1.k_alpha == 0.25
    assert m1.two_sided and m1.base_team and m1.self_illum and not m1.stripe_team and not m1.allow_flat


def test_preorder_deep_and_independent_of_index_order():
    # 0 -> daughter 3 -> daughter 1; 3's sister 2; 0's sister 4 -> sister 5 (daughter 6)
    objs = [
        obj(b"A", daughter=3, sister=4),
        obj(b"B", mother=3),
        obj(b"C", mother=0),
        obj(b"D", mother=0, daughter=1, sister=2),
        obj(b"E", sister=5),
        obj(b"F", daughter=6),
        obj(b"G", mother=5),
    ]
    g = geo.read(build(objs)[0])
    assert g.preorder() == [0, 3, 1, 2, 4, 5, 6]
    assert g.findings == []


def test_peo_identifier_no_names_no_materials():
    data, _ = build([obj(b"Root")], [], ident=b"RMF99ba\0", mesh_name=None)
    g = geo.read(data)
    assert g.identifier == "RMF99ba" and g.name is None and g.materials == []


def test_empty_mesh():
    g = geo.read(build([], [])[0])
    assert g.objects == [] and g.preorder() == []
    assert geo.read(geo.write(g)) == g


def test_shared_lists_are_kept_shared():
    objs = [obj(b"Gun(1)", TRI, TRI_N, 1, TRI_P, sister=1), obj(b"Gun(2)", TRI, TRI_N, 1, TRI_P, share=0)]
    data, info = build(objs)
    assert info["offs"][0] == info["offs"][1]
    g = geo.read(data)
    assert g.objects[1].shares == 0 and g.objects[0].shares == -1
    for a in ("vertices", "normals", "polygons"):
        assert getattr(g.objects[1], a).tobytes() == getattr(g.objects[0], a).tobytes()
    out = geo.write(g)
    g2 = geo.read(out)
    assert g2.objects[1].shares == 0
    assert geo.write(g2) == out
    # one copy of the lists: the writer's file is smaller than one with two copies
    g.objects[1].shares = -1
    assert len(geo.write(g)) == len(out) + 3 * 16 + 3 * 16 + 40


def test_arrays_are_read_only_views():
    data, _ = build(ship_objs(), [mat()])
    g = geo.read(data)
    for a in (g.objects[0].vertices, g.objects[0].normals, g.objects[0].polygons):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a["flags" if a.dtype == geo.POLYGON_DTYPE else a.dtype.names[0]][0] = 1
    w = g.objects[0].vertices.copy()
    w["pos"][0] = 5  # a copy is writable


def test_read_from_path_names_file(tmp_path):
    data, _ = build(ship_objs(), [mat()])
    p = tmp_path / "Ship.geo"
    p.write_bytes(data)
    g = geo.read(p)
    assert g.path == str(p) and len(g.objects) == 5
    p.write_bytes(data[:40])
    with pytest.raises(FormatError) as e:
        geo.read(p)
    assert "Ship.geo" in str(e.value) and "header" in str(e.value)
    with pytest.raises(FormatError, match="no such GEO file"):
        geo.read(tmp_path / "missing.geo")


# ----------------------------------------------------------------------------- findings (not errors)


def codes(g):
    return sorted(f.code for f in g.findings)


def test_vertex_index_out_of_range_is_a_finding():
    bad = [(0, 0, 1, 3, 0, 0, 0, 0, 0, 0, 0, 0, b"\0\0"), (0, 7, 1, 2, 0, 0, 0, 0, 0, 0, 0, 0, b"\0\0")]
    data, info = build([obj(b"A", TRI, TRI_N, 1, TRI_P + bad)], [mat()])
    g = geo.read(data)
    assert codes(g) == ["GEO_VERTEX_INDEX"]
    f = g.findings[0]
    assert f.severity == "error" and f.objects == ["A"] and "2 polygon(s)" in f.message
    assert f.offset == info["offs"][0]["polys"] + 40


def test_nan_vertex_material_and_normal_indices_are_findings():
    verts = [(float("nan"), 0.0, 0.0, -1), (1.0, float("inf"), 0.0, 9), (0.0, 1.0, 0.0, -2)]
    polys = [(5, 0, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, b"\0\0")]
    g = geo.read(build([obj(b"A", verts, TRI_N, 1, polys)], [mat()])[0])
    assert codes(g) == ["GEO_MATERIAL_INDEX", "GEO_NONFINITE_VERTEX", "GEO_NORMAL_INDEX", "GEO_NORMAL_INDEX"]
    nonfinite = [f for f in g.findings if f.code == "GEO_NONFINITE_VERTEX"][0]
    assert "2 vertex" in nonfinite.message
    # no materials at all: every polygon's material is out of range
    g = geo.read(build([obj(b"A", TRI, TRI_N, 1, TRI_P)], [])[0])
    assert codes(g) == ["GEO_MATERIAL_INDEX"]


def test_unreachable_and_mother_mismatch_are_findings():
    objs = [obj(b"A"), obj(b"B", mother=0)]  # B: nothing links to it
    g = geo.read(build(objs)[0])
    assert codes(g) == ["GEO_MOTHER_MISMATCH", "GEO_UNREACHABLE_OBJECT"]
    assert g.preorder() == [0]


# ----------------------------------------------------------------------------- rejections


def base():
    return build(ship_objs(), [mat(), mat(tex=b"HULL")])


def patch(data: bytes, offset: int, fmt: str, *values) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, offset, *values)
    return bytes(b)


def rejects(data: bytes, *words: str) -> FormatError:
    with pytest.raises(FormatError) as e:
        geo.read(data)
    msg = str(e.value)
    for w in words:
        assert w in msg, msg
    assert e.value.code and e.value.code.startswith("GEO_") and e.value.code != "GEO_INTERNAL", msg
    assert "\n" not in msg
    return e.value


def test_base_is_valid():
    geo.read(base()[0])


@pytest.mark.parametrize("n", [0, 10, 67])
def test_reject_short_header(n):
    rejects(base()[0][:n], "header", f"the file has {n}")


def test_reject_truncated_lists():
    data, _ = base()
    rejects(data[:-1], "polygon list", "past the end")


def test_reject_identifier_and_version():
    data, _ = base()
    rejects(b"RMF98ba\0" + data[8:], "identifier", "RMF97ba")
    rejects(patch(data, 8, "<I", 0x401), "version", "0x401", "0x402")


def test_reject_object_count_too_big():
    data, _ = base()
    e = rejects(patch(data, 40, "<I", 2**31), "nPolygonObjects", "2147483648")
    assert e.offset == 40
    rejects(patch(data, 40, "<I", 0xFFFFFFFF), "nPolygonObjects")


@pytest.mark.parametrize(
    "field_off,name", [(8, "nVertices"), (12, "nFaceNormals"), (16, "nVertexNormals"), (20, "nPolygons")]
)
def test_reject_negative_and_huge_counts(field_off, name):
    data, _ = base()
    e = rejects(patch(data, rec(0) + field_off, "<i", -1), name, "expected a count >= 0")
    assert e.offset == rec(0) + field_off
    rejects(patch(data, rec(0) + field_off, "<i", 2**31 - 1), name, "cannot fit")


def test_reject_material_count_too_big():
    data, _ = base()
    rejects(patch(data, 24, "<I", 2**31), "nPublicMaterials + nLocalMaterials", "cannot fit")
    rejects(patch(data, 28, "<I", 0xFFFFFFFF), "nPublicMaterials + nLocalMaterials")
    n = (len(data) - 40) // 32  # fits the file, not from oLocalMaterial
    rejects(patch(data, 24, "<I", n), "material list", "the file ends")


def test_reject_material_offset_in_header_or_past_end():
    data, _ = base()
    rejects(patch(data, 36, "<I", 8), "oLocalMaterial", "overlaps")
    rejects(patch(data, 36, "<I", len(data) - 10), "material list", "the file ends")


@pytest.mark.parametrize("field_off,name", [(24, "vertex list"), (28, "normal list"), (32, "polygon list")])
def test_reject_list_offsets(field_off, name):
    data, _ = base()
    rejects(patch(data, rec(0) + field_off, "<I", len(data) - 8), name, "past the end")
    rejects(patch(data, rec(0) + field_off, "<I", 0xFFFFFFF0), name, "past the end")
    rejects(patch(data, rec(0) + field_off, "<I", 16), name, "overlaps the 68-byte header")
    rejects(patch(data, rec(0) + field_off, "<I", 0), name, "overlaps")


def test_reject_object_name():
    data, info = base()
    rejects(patch(data, rec(1), "<I", 0), "object 1 pName", "is 0")
    rejects(patch(data, rec(1), "<I", len(data) + 4), "object 1 name", "outside")
    rejects(patch(data, rec(1), "<I", 4), "object 1 name", "outside")
    # a name running to the end of the file without NUL
    rejects(_unterminated(), "no NUL")


def _unterminated() -> bytes:
    data, info = build([obj(b"A")], [], mesh_name=None)
    assert data.endswith(b"A\0\0\0")  # name + padding to 4 bytes
    return data[:-3] + b"BCD"


def test_reject_material_and_mesh_strings():
    data, info = base()
    rejects(patch(data, info["o_mat"], "<I", len(data)), "material 0 name")
    rejects(patch(data, info["o_mat"] + 32 + 20, "<I", 3), "material 1 texture")
    rejects(patch(data, 12, "<I", 0x7FFFFFFF), "mesh name")


@pytest.mark.parametrize("field_off,name", [(36, "pMother"), (40, "pDaughter"), (44, "pSister")])
@pytest.mark.parametrize("value", [1, 67, 68 + 1, 68 + 112 + 56, 68 + 112 * 5, 0xFFFFFFFF])
def test_reject_links_that_are_not_object_records(field_off, name, value):
    data, _ = base()
    e = rejects(patch(data, rec(2) + field_off, "<I", value), f"object 2 'RWing' {name}", "object record")
    assert e.offset == rec(2) + field_off and e.code == "GEO_BAD_LINK"


def test_reject_hierarchy_cycles_and_double_visits():
    # daughter points back at the parent
    objs = [obj(b"A", daughter=1), obj(b"B", mother=0, daughter=0)]
    rejects(build(objs)[0], "cycle")
    # self-sister
    rejects(build([obj(b"A", sister=0)])[0], "itself")
    # two objects claim the same daughter
    objs = [obj(b"A", daughter=2, sister=1), obj(b"B", daughter=2), obj(b"C", mother=0)]
    rejects(build(objs)[0], "object 1 'B' pDaughter", "visit it twice")
    # a sister loop away from object 0 (never drawn, still rejected)
    objs = [obj(b"A"), obj(b"B", sister=2), obj(b"C", sister=1)]
    rejects(build(objs)[0], "cycle")
    # mother links that loop
    objs = [obj(b"A", daughter=1), obj(b"B", mother=2), obj(b"C", mother=1)]
    rejects(build(objs)[0], "pMother", "cycle")


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_reject_non_finite_matrix(bad):
    data, _ = base()
    e = rejects(patch(data, rec(3) + 48 + 4 * 13, "<f", bad), "object 3 localMatrix", "finite")
    assert e.offset == rec(3) + 48


def test_finite_matrix_whose_sum_overflows_is_read():
    # the reader sums all matrices at once to look for NaN/inf: finite values past float32's range
    # in the sum must not be taken for one
    m = [3e38] * 16
    g = geo.read(build([obj(b"A", TRI, TRI_N, 1, TRI_P, matrix=m)], [mat()])[0])
    assert np.array_equal(g.objects[0].local_matrix, np.full((4, 4), 3e38, np.float32))
    assert not g.findings


@pytest.mark.parametrize("where", ["face", "vertex"])
@pytest.mark.parametrize(
    "index, bad",
    [
        (-1, False),
        (0, False),
        (3, False),
        (4, True),
        (5, True),
        (-2, True),
        (2**31 - 1, True),
        (-(2**31), True),
    ],
)
def test_normal_index_edges(where, index, bad):
    """Face and vertex normal indices may be -1 ("none") or 0..n-1 (4 normals here); each kind
    checked on its own (the other indices sound)."""
    vi, fi = (index, 0) if where == "vertex" else (0, index)
    verts = [(0.0, 0.0, 0.0, vi), (1.0, 0.0, 0.0, 0), (0.0, 1.0, 0.0, 1)]
    polys = [(fi, 0, 1, 2, 0, 0, 0, 0, 0, 0, 0, 0, b"\0\0")]
    normals = [(0.0, 0.0, 1.0)] * 4
    g = geo.read(build([obj(b"A", verts, normals, 2, polys)], [mat()])[0])
    assert codes(g) == (["GEO_NORMAL_INDEX"] if bad else [])
    if bad:
        assert (where + "(es)" if where == "vertex" else "polygon(s)") in g.findings[0].message


# ----------------------------------------------------------------------------- writer


def test_writer_layout_and_texture_dedup():
    src = base()[0]
    g = geo.read(src)
    out = geo.write(g)
    h = HDR.unpack_from(out, 0)
    n_obj = 5
    o_mat = 68 + 112 * n_obj
    assert h[0] == b"RMF97ba\0" and h[7] == h[8] == o_mat and (h[5], h[6]) == (2, 0)
    assert (h[3], h[4]) == (len(src), len(src) + 1)  # the values read are written back
    recs = [OBJ.unpack_from(out, rec(i)) for i in range(n_obj)]
    mats_end = o_mat + 2 * 32
    first_poly = min(r[10] for r in recs if r[7])
    first_vert = min(r[8] for r in recs if r[4])
    first_norm = min(r[9] for r in recs if r[5] + r[6])
    assert first_poly == mats_end < first_vert < first_norm < h[2]  # polygons, vertices, normals, names
    assert out[h[2] : h[2] + 5] == b"Ship\0"
    # nameCRC recomputed; texture "HULL" stored once
    assert all(r[3] == zlib.crc32(n.encode()) & 0xFFFF for r, n in zip(recs, [o.name for o in g.objects]))
    assert out.count(b"HULL\0") == 1
    m = [MAT.unpack_from(out, o_mat + 32 * k) for k in range(2)]
    assert m[0][5] == m[1][5] != 0 and m[0][0] != m[1][0]
    # computed sizes when unset
    g.obsolete_size = g.local_size = None
    out2 = geo.write(g)
    assert HDR.unpack_from(out2, 0)[3:5] == (len(out2), len(out2))


def test_writer_recomputes_crc_and_rejects_bad_data():
    g = geo.read(base()[0])
    g.objects[0].name_crc = 1
    assert geo.read(geo.write(g)).objects[0].name_crc == zlib.crc32(b"Hull") & 0xFFFF
    bad_share = geo.read(base()[0])
    bad_share.objects[2].shares = 0
    with pytest.raises(ValueError, match="differ"):
        geo.write(bad_share)
    bad_link = geo.read(base()[0])
    bad_link.objects[0].child = 9
    with pytest.raises(ValueError):
        geo.write(bad_link)
    with pytest.raises(ValueError):
        geo.write(geo.GeoFile([], [], identifier="RMF00ba"))
    with pytest.raises(ValueError):
        geo.write(geo.GeoFile([], [], name="a\0b"))


def test_matrix_round_trip_column_major():
    m = np.arange(16, dtype=np.float32).reshape(4, 4)
    o = geo.GeoObject(
        "A",
        np.zeros(0, geo.VERTEX_DTYPE),
        np.zeros(0, geo.NORMAL_DTYPE),
        0,
        np.zeros(0, geo.POLYGON_DTYPE),
        m,
    )
    out = geo.write(geo.GeoFile([o], []))
    stored = struct.unpack_from("<16f", out, rec(0) + 48)
    assert stored[:4] == (0, 4, 8, 12)  # column 0 first
    np.testing.assert_array_equal(geo.read(out).objects[0].local_matrix, m)


# ----------------------------------------------------------------------------- hypothesis round trips

names = st.text(st.characters(min_codepoint=1, max_codepoint=255), max_size=8)
f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)


def raw(dtype, n):
    return st.binary(min_size=dtype.itemsize * n, max_size=dtype.itemsize * n).map(
        lambda b: np.frombuffer(b, dtype).copy()
    )


@st.composite
def geo_objects(draw, n):
    parents = [-1] + [draw(st.integers(-1, i - 1)) for i in range(1, n)]
    kids: dict[int, list[int]] = {}
    for i, p in enumerate(parents):
        kids.setdefault(p, []).append(i)
    child = [-1] * n
    sibling = [-1] * n
    for p, ks in kids.items():
        if p >= 0:
            child[p] = ks[0]
        for a, b in zip(ks, ks[1:]):
            sibling[a] = b
    objs = []
    for i in range(n):
        share = draw(st.integers(-1, i - 1)) if i else -1
        if (
            share >= 0
            and objs[share].shares < 0
            and (len(objs[share].vertices) or len(objs[share].normals) or len(objs[share].polygons))
        ):
            src = objs[share]
            v, nn, nfn, p = src.vertices, src.normals, src.n_face_normals, src.polygons
        else:
            share = -1
            v = draw(raw(geo.VERTEX_DTYPE, draw(st.integers(0, 5))))
            nn = draw(raw(geo.NORMAL_DTYPE, draw(st.integers(0, 4))))
            nfn = draw(st.integers(0, len(nn)))
            p = draw(raw(geo.POLYGON_DTYPE, draw(st.integers(0, 4))))
        m = np.array(draw(st.lists(f32, min_size=16, max_size=16)), np.float32).reshape(4, 4)
        objs.append(
            geo.GeoObject(
                draw(names),
                v,
                nn,
                nfn,
                p,
                m,
                parent=parents[i],
                child=child[i],
                sibling=sibling[i],
                flags=draw(st.integers(0, 255)),
                i_object=draw(st.integers(0, 255)),
                shares=share,
            )
        )
    return objs


rgba = st.tuples(*[st.integers(0, 255)] * 4)
materials = st.builds(
    geo.GeoMaterial,
    name=st.none() | names,
    ambient=rgba,
    diffuse=rgba,
    specular=rgba,
    k_alpha=f32,
    texture=st.none() | st.sampled_from(["HULL", "hull", "page0", ""]),
    flags=st.integers(0, 0xFFFF),
    n_full_ambient=st.integers(0, 255),
    textures_registered=st.integers(0, 255),
    texture_name_save=st.integers(0, 2**32 - 1),
)
u32_or_none = st.none() | st.integers(0, 2**32 - 1)


@st.composite
def geo_files(draw):
    objs = draw(st.integers(0, 4).flatmap(geo_objects))
    mats = draw(st.lists(materials, max_size=3))
    n_local = draw(st.none() | st.integers(0, len(mats)))
    return geo.GeoFile(
        objs,
        mats,
        identifier=draw(st.sampled_from(geo.IDENTIFIERS)),
        name=draw(st.none() | names),
        n_local_materials=n_local,
        obsolete_size=draw(u32_or_none),
        local_size=draw(u32_or_none),
        reserved=draw(st.binary(min_size=24, max_size=24)),
    )


@given(geo_files())
def test_round_trip(g):
    b = geo.write(g)
    r = geo.read(b)
    assert geo.write(r) == b
    assert r.objects == g.objects and r.materials == g.materials
    assert (r.identifier, r.name, r.reserved) == (g.identifier, g.name, g.reserved)
    assert [o.shares for o in r.objects] == [o.shares for o in g.objects]
    assert r.preorder() == g.preorder() and sorted(r.preorder()) == list(range(len(g.objects)))
    assert r.n_public_materials + r.n_local_materials == len(g.materials)
    if g.obsolete_size is None:
        assert r.obsolete_size == len(b)
    # the read file, compared with itself after a second trip
    assert geo.read(geo.write(r)) == r
    # strings: one copy per distinct texture name
    for t in {m.texture for m in g.materials if m.texture}:
        assert b.count(t.encode("latin-1") + b"\0") >= 1


@given(geo_files())
def test_fast_scan_finds_what_the_per_object_checks_find(g):
    """The reader's whole-section scan only picks objects for the detailed checks: checking every
    object gives the same findings (random arrays are full of bad indices and NaNs)."""
    b = geo.write(g)
    fast = geo._read(b, None).findings
    orig = geo._suspects
    try:
        geo._suspects = lambda data, own, n_materials: list(range(len(own)))
        slow = geo._read(b, None).findings
    finally:
        geo._suspects = orig
    assert fast == slow


def test_findings_when_lists_are_not_back_to_back():
    # object 1 reuses object 0's polygon list but has its own (smaller) vertex list: the polygon
    # lists overlap, so the reader checks each object on its own
    objs = [obj(b"A", TRI, TRI_N, 1, TRI_P, sister=1), obj(b"B", TRI[:2], TRI_N, 1, TRI_P)]
    data, info = build(objs, [mat()])
    data = patch(data, rec(1) + 32, "<I", info["offs"][0]["polys"])
    g = geo.read(data)
    assert g.objects[1].shares == -1
    assert [(f.code, f.objects) for f in g.findings] == [("GEO_VERTEX_INDEX", ["B"])]


def test_writer_rejects_out_of_range_fields():
    o = geo.GeoObject(
        "A",
        np.zeros(0, geo.VERTEX_DTYPE),
        np.zeros(0, geo.NORMAL_DTYPE),
        0,
        np.zeros(0, geo.POLYGON_DTYPE),
        np.eye(4),
        flags=256,
    )
    with pytest.raises(ValueError, match="out of range"):
        geo.write(geo.GeoFile([o], []))
