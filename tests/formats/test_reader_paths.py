"""The readers' short cuts give what their full checks give.

``mad.read`` reads the writers' layout in one pass (``_read_canonical``) and hands anything else to
the full reader (``_read_checked``); ``geo.read`` checks a small section's indices in one reduction
(``_small_polygons`` / ``_small_vertices``) and a big one in several. These tests hold each short cut
to the long way on the demo fleet, the conformance vector and seeded mutations of them: the same
result field for field, or the same error.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle
import random
import struct

import numpy as np
import pytest

from madview.errors import FormatError
from madview.formats import geo, mad
from tests import support

MADS = sorted(support.DEMO_SHIPS.glob("*.mad")) + [support.vector("conformance.mad")]
GEOS = sorted(support.DEMO_SHIPS.rglob("*.geo"))


def _array(a) -> tuple:
    a = np.asarray(a)
    return (a.dtype.str, a.shape, a.tobytes(), a.flags.writeable)


def _mad_signature(m: mad.MadFile) -> tuple:
    return (
        [(a.name, a.start, a.end, a.flags) for a in m.animations],
        [
            (
                t.name,
                t.animation_bits,
                t.name_crc,
                bytes(t.pad),
                _array(t.times),
                _array(t.tcb),
                _array(t.values),
            )
            for t in m.tracks
        ],
        repr((m.fps, m.length, m.version, m.path)),
        m.findings,
        repr(m),
    )


def _outcome(fn, data: bytes, signature):
    try:
        return signature(fn(data))
    except FormatError as e:
        return (type(e).__name__, str(e), e.code, e.offset, e.field)


def _mutations(seeds: list[bytes], n: int, seed: int):
    """``n`` mutated copies of the seeds: a byte, a 32-bit field nudged or set to a special value,
    a float set to NaN / inf / huge, or the file cut short."""
    rng = random.Random(seed)
    for j in range(n):
        b = bytearray(seeds[j % len(seeds)])
        if rng.random() < 0.1:
            yield bytes(b[: rng.randrange(1, len(b))])
            continue
        for _ in range(rng.choice([1, 1, 2, 4])):
            i = rng.randrange(len(b) - 4) & ~3
            op = rng.random()
            if op < 0.3:
                b[i + rng.randrange(4)] = rng.randrange(256)
            elif op < 0.7:
                v = struct.unpack_from("<i", b, i)[0]
                v = rng.choice([v + 1, v - 1, v + 4, v - 4, v + 40, 0, -1, 2 * v, len(b), 0x7FFFFFFF])
                struct.pack_into("<I", b, i, v & 0xFFFFFFFF)
            else:
                struct.pack_into(
                    "<f", b, i, rng.choice([float("nan"), float("inf"), -float("inf"), 3e38, -1.0])
                )
        yield bytes(b)


# --------------------------------------------------------------------------- MAD


@pytest.mark.parametrize("path", MADS, ids=lambda p: p.name)
def test_writer_layout_takes_the_one_pass_reader(path):
    data = path.read_bytes()
    fast = mad._read_canonical(data, str(path))
    assert fast is not None, "a file the project's writer made must not need the full reader"
    assert _mad_signature(fast) == _mad_signature(mad._read_checked(data, str(path)))
    assert mad.write(fast) == mad.write(mad._read_checked(data, None))


def test_one_pass_reader_agrees_with_the_full_reader_on_mutations():
    seeds = [p.read_bytes() for p in MADS]
    taken = 0
    for data in _mutations(seeds, 800, seed=18):
        want = _outcome(lambda b: mad._read_checked(b, None), data, _mad_signature)
        assert _outcome(mad.read, data, _mad_signature) == want
        try:
            with np.errstate(all="ignore"):  # as inside mad.read
                fast = mad._read_canonical(data, None)
        except Exception as e:  # the short cut must never fail where the full reader reports
            raise AssertionError(f"_read_canonical raised {e!r}") from e
        if fast is not None:
            taken += 1
            assert _mad_signature(fast) == want
    assert taken > 50  # mutations the short cut still takes (float changes, stale CRCs, ...)


def test_stale_name_crc_is_reported_by_the_one_pass_reader():
    data = bytearray(MADS[0].read_bytes())
    obj_path = struct.unpack_from("<I", data, 32)[0]
    struct.pack_into("<H", data, obj_path + 48 + 4, 0x1234)  # track 1's nameCRC
    m = mad._read_canonical(bytes(data), None)
    assert m is not None and [f.code for f in m.findings] == ["MAD_NAME_CRC"]
    assert m.findings == mad._read_checked(bytes(data), None).findings


def test_track_arrays_made_on_first_use_behave_like_fields():
    data = MADS[0].read_bytes()
    m = mad.read(data)
    t = m.tracks[0]
    assert "times" not in vars(t)  # not made yet
    times = t.times
    assert (
        t.times is times
        and not times.flags.writeable
        and np.shares_memory(times, np.frombuffer(data, np.uint8))
    )
    # built eagerly with the same values: equal, and the same repr
    eager = mad.MadTrack(
        t.name, t.animation_bits, t.times.copy(), t.tcb.copy(), t.values.copy(), t.name_crc, t.pad
    )
    fresh = mad.read(data).tracks[0]
    assert fresh == eager and repr(fresh) == repr(eager)
    # assignment replaces, as for a field
    v = np.array(t.values)
    v[1, 0] += 1.0
    t.values = v
    assert t.values is v and t != eager
    # dataclasses.replace, copy and pickle see the fields
    r = dataclasses.replace(fresh, times=fresh.times + np.float32(0))
    assert r == fresh and r.times is not fresh.times
    assert copy.copy(fresh) == fresh and pickle.loads(pickle.dumps(mad.read(data))) == mad.read(data)
    assert [f.name for f in dataclasses.fields(mad.MadTrack)][:5] == [
        "name",
        "animation_bits",
        "times",
        "tcb",
        "values",
    ]


def test_values_view_reads_the_channel_arrays():
    data = MADS[0].read_bytes()
    m = mad.read(data)
    obj_path = struct.unpack_from("<I", data, 32)[0]
    for i, t in enumerate(m.tracks):
        rec = struct.unpack_from("<IH2sIiII6I", data, obj_path + 48 * i)
        n, t_off, p_off, paths = rec[4], rec[5], rec[6], rec[7:]
        assert t.times.tolist() == list(struct.unpack_from(f"<{n}f", data, t_off))
        assert t.tcb.ravel().tolist() == list(struct.unpack_from(f"<{3 * n}f", data, p_off))
        for c, off in enumerate(paths):
            assert t.values[:, c].tolist() == list(struct.unpack_from(f"<{n}f", data, off))


# --------------------------------------------------------------------------- GEO


def _geo_signature(g: geo.GeoFile) -> str:
    return repr(
        (
            [
                (
                    o.name,
                    _array(o.vertices),
                    _array(o.normals),
                    o.n_face_normals,
                    _array(o.polygons),
                    _array(o.local_matrix),
                    o.local_matrix.flags.c_contiguous,
                    (o.parent, o.child, o.sibling, o.flags, o.i_object, o.name_crc, o.shares),
                )
                for o in g.objects
            ],
            [dataclasses.astuple(m) for m in g.materials],
            (g.identifier, g.version, g.name, g.n_public_materials, g.n_local_materials),
            (g.obsolete_size, g.local_size, g.reserved, g.path),
            g.findings,
        )
    )


def test_small_and_big_section_checks_agree(monkeypatch):
    seeds = [p.read_bytes() for p in GEOS]
    mutated = list(_mutations(seeds, 400, seed=19))

    def reference(b):
        return geo._read(b, None)

    small = [_outcome(reference, b, _geo_signature) for b in mutated]
    monkeypatch.setattr(geo, "_SMALL", -1)  # every section the many-pass way
    big = [_outcome(reference, b, _geo_signature) for b in mutated]
    assert small == big
    findings = sum(1 for s in small if isinstance(s, str) and "Finding(" in s)
    assert findings > 20  # the mutations reach the index and NaN findings


@pytest.mark.parametrize("path", GEOS[:2], ids=lambda p: p.parent.name + "/" + p.name)
def test_matrices_are_the_column_major_floats_transposed(path):
    data = path.read_bytes()
    g = geo.read(data)
    for i, o in enumerate(g.objects):
        floats = struct.unpack_from("<16f", data, geo.HEADER_SIZE + geo.OBJECT_SIZE * i + 48)
        m = o.local_matrix
        assert m.dtype == np.float32 and m.shape == (4, 4) and m.flags.c_contiguous and m.flags.writeable
        assert m.tolist() == np.array(floats, np.float32).reshape(4, 4).T.tolist()


def test_object_arrays_made_on_first_use_behave_like_fields():
    path = next(p for p in GEOS if "Halberd" in str(p))  # instanced parts: objects sharing lists
    data = path.read_bytes()
    g = geo.read(data)
    k, o = next((k, o) for k, o in enumerate(g.objects) if len(o.polygons))
    fresh = geo.read(data).objects[k]
    assert "vertices" not in vars(fresh)  # made on first use, kept beside the file's offsets
    v = fresh.vertices
    assert (
        fresh.vertices is v and not v.flags.writeable and np.shares_memory(v, np.frombuffer(data, np.uint8))
    )
    assert v.dtype == geo.VERTEX_DTYPE and fresh.polygons.dtype == geo.POLYGON_DTYPE
    eager = geo.GeoObject(
        o.name, o.vertices.copy(), o.normals.copy(), o.n_face_normals, o.polygons.copy(), o.local_matrix.copy(),
        o.parent, o.child, o.sibling, o.flags, o.i_object, o.name_crc, o.shares,
    )  # fmt: skip
    assert fresh == eager and repr(fresh) == repr(eager)
    # an instance gets the very arrays of the object whose lists it shares, as before
    shared = [x for x in g.objects if x.shares >= 0]
    assert shared
    for x in shared:
        src = g.objects[x.shares]
        assert x.vertices is src.vertices and x.normals is src.normals and x.polygons is src.polygons
    # assignment replaces, and only on that object, as for a field
    x, src = shared[0], g.objects[shared[0].shares]
    before = src.vertices
    x.vertices = np.array(before)
    assert x.vertices is not before and src.vertices is before and x.vertices.flags.writeable
    assert dataclasses.replace(eager) == fresh
    assert copy.copy(g) == g and pickle.loads(pickle.dumps(geo.read(data))) == geo.read(data)
    assert geo.write(geo.read(data)) == data
