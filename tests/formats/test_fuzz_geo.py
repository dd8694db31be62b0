"""Fuzzing madview.formats.geo.read: truncated and mutated files raise FormatError and nothing else."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview.errors import FormatError
from madview.formats import geo

pytestmark = pytest.mark.filterwarnings("error")  # no numpy RuntimeWarning on garbage either


def _obj(name, nv, npoly, nn, nfn, parent=-1, child=-1, sibling=-1, shares=-1, seed=0):
    rng = np.random.default_rng(seed)
    v = np.zeros(nv, geo.VERTEX_DTYPE)
    v["pos"] = rng.normal(size=(nv, 3))
    v["normal"] = rng.integers(-1, max(nn, 1), nv)
    n = np.zeros(nn, geo.NORMAL_DTYPE)
    n["n"] = rng.normal(size=(nn, 3))
    p = np.zeros(npoly, geo.POLYGON_DTYPE)
    p["v"] = rng.integers(0, max(nv, 1), (npoly, 3))
    p["face_normal"] = rng.integers(0, max(nfn, 1), npoly)
    p["material"] = rng.integers(0, 2, npoly)
    p["uv"] = rng.random((npoly, 3, 2))
    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = rng.normal(size=3)
    return geo.GeoObject(name, v, n, nfn, p, m, parent=parent, child=child, sibling=sibling, shares=shares)


def _seeds() -> list[bytes]:
    mats = [
        geo.GeoMaterial("hull", (1, 2, 3, 255), (4, 5, 6, 255), (7, 8, 9, 255), 1.0, "HULL", 2),
        geo.GeoMaterial(None, (0, 0, 0, 0), (9, 9, 9, 9), (1, 1, 1, 1), 0.5, None, 8),
    ]
    a = _obj("Hull", 6, 4, 5, 4, child=1, sibling=3, seed=1)
    b = _obj("LWing", 4, 2, 3, 2, parent=0, sibling=2, seed=2)
    c = _obj("RWing", 4, 2, 3, 2, parent=0, seed=3)
    d = _obj("Gun(1)", 3, 1, 2, 1, sibling=4, seed=4)
    e = geo.GeoObject("Gun(2)", d.vertices, d.normals, d.n_face_normals, d.polygons, d.local_matrix, shares=3)
    full = geo.GeoFile([a, b, c, d, e], mats, name="Ship")
    peo = geo.GeoFile([_obj("Root", 3, 1, 1, 1, seed=5)], mats, identifier="RMF99ba")
    return [geo.write(full), geo.write(peo), geo.write(geo.GeoFile([], []))]


SEEDS = _seeds()
INTERESTING = [0, 1, 3, 4, 67, 68, 69, 180, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF, 0xFFFF, 2**31 - 1, 2**24]


def _check(data: bytes) -> None:
    try:
        g = geo.read(data)
    except FormatError as e:
        assert e.code != "GEO_INTERNAL", str(e)  # the reader's safety net caught a bug
        assert e.code and e.code.startswith("GEO_"), str(e)
        assert "\n" not in str(e)
        return
    # whatever the reader accepts, the rest of the API handles
    order = g.preorder()
    assert len(order) == len(set(order))
    for o in g.objects:
        assert o.local_matrix.shape == (4, 4) and np.isfinite(o.local_matrix).all()
        assert 0 <= o.n_face_normals <= len(o.normals)
        for a in (o.vertices, o.normals, o.polygons):
            assert not a.flags.writeable
    geo.write(g)


def test_seeds_are_valid():
    for s in SEEDS:
        g = geo.read(s)
        assert [f.code for f in g.findings] == ([] if g.objects else ["GEO_NO_OBJECTS"])
        assert geo.write(g) == s


@pytest.mark.parametrize("seed", range(len(SEEDS)))
def test_every_truncation(seed):
    data = SEEDS[seed]
    for n in range(len(data)):
        with pytest.raises(FormatError) as e:
            geo.read(data[:n])
        assert e.value.code.startswith("GEO_") and e.value.code != "GEO_INTERNAL"


@given(st.sampled_from(SEEDS), st.data())
def test_random_byte_mutations(data, d):
    b = bytearray(data)
    for _ in range(d.draw(st.integers(1, 8))):
        b[d.draw(st.integers(0, len(b) - 1))] = d.draw(st.integers(0, 255))
    _check(bytes(b))


@given(st.sampled_from(SEEDS[:2]), st.data())
def test_field_mutations(data, d):
    """Overwrite aligned 32-bit fields of the header, object records and materials with edge values."""
    b = bytearray(data)
    n_obj = struct.unpack_from("<I", b, 40)[0]
    tables_end = 68 + 112 * n_obj + 32 * 2
    for _ in range(d.draw(st.integers(1, 4))):
        at = 4 * d.draw(st.integers(2, tables_end // 4 - 1))
        value = d.draw(st.sampled_from(INTERESTING) | st.integers(0, len(b) + 8) | st.integers(0, 2**32 - 1))
        struct.pack_into("<I", b, at, value)
    _check(bytes(b))


@given(st.sampled_from(SEEDS[:2]), st.integers(0, 2**32 - 1), st.binary(max_size=64))
def test_truncate_and_append(data, cut, tail):
    _check(data[: cut % (len(data) + 1)] + tail)


@given(st.binary(max_size=400))
def test_random_bytes_after_valid_header(tail):
    _check(SEEDS[0][:68] + tail)
    _check(tail)
