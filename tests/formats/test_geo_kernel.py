"""The compiled GEO record scanner (madview/formats/_geo_c.pyx) against the pure-Python reader
(``geo._read``, the reference): for every file the scanner takes, the same GeoFile field for field
(lazy arrays, shared instance lists and attribute order included); for every other file it must
hand over (None), so that ``geo.read`` gives the reference's result, findings and error text. On the
demo fleet, the shared conformance archive's mesh, the fuzz corpus, seeded mutations and hand-made
corner cases. The scanner must be built and in use in this checkout.
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings

from madview.errors import FormatError
from madview.formats import big, geo
from tests import support
from tests.formats import test_geo
from tests.formats.test_reader_paths import _geo_signature, _mutations

PYX = Path(geo.__file__).with_name("_geo_c.pyx")
HOW_TO_BUILD = (
    "the compiled GEO scanner (madview/formats/_geo_c.pyx) is not built or is older than its source: "
    "'.venv/bin/pip install -e .' builds it (needs a C compiler; Cython>=3 comes from [build-system]), or "
    "in this checkout: '.venv/bin/pip install \"Cython>=3\" && .venv/bin/python setup.py inplace'"
)
GEOS = sorted(support.DEMO_SHIPS.rglob("*.geo"))
FUZZ_READERS = Path(__file__).resolve().parents[1] / "fuzz" / "corpus" / "readers"
GEO_TARGET = 1  # tests/fuzz/targets.py READERS: the first byte picks the reader (mod 8); 1 is geo


def _scan(data: bytes, path=None):
    geo.KERNEL  # noqa: B018 - binds the scanner to the classes (first use)
    from madview.formats import _geo_c

    return _geo_c.scan(data, path)


def _array(a) -> tuple:
    return (a.dtype.str, a.shape, a.strides, a.flags.writeable, a.flags.c_contiguous, a.tobytes())


def _signature(g: geo.GeoFile) -> tuple:
    """Everything a caller can see: the attribute names in their order (before any lazy array
    is made), then every field (arrays as dtype, shape, strides, flags and bytes; materials, file
    fields and findings by repr, which tells NaN and -0.0 apart). ``_geo_signature`` of
    test_reader_paths says the same more slowly; the first file of each test compares both."""
    before = ([list(vars(o)) for o in g.objects], [list(vars(m)) for m in g.materials], list(vars(g)))
    objects = [
        (
            o.name,
            _array(o.vertices),
            _array(o.normals),
            o.n_face_normals,
            _array(o.polygons),
            _array(o.local_matrix),
            (o.parent, o.child, o.sibling, o.flags, o.i_object, o.name_crc, o.shares),
            tuple(type(x) for x in (o.name, o.n_face_normals, o.parent, o.flags, o.name_crc, o.shares)),
        )
        for o in g.objects
    ]
    return before, objects, repr(g.materials), repr([vars(g)[k] for k in before[2][2:]])


def _outcome(fn, data: bytes):
    try:
        return _signature(fn(data))
    except FormatError as e:
        return (type(e).__name__, str(e), e.code, e.path, e.offset, e.field, e.message)


def _reference(data: bytes, path=None):
    return geo._read(data, path)


def _agree(data: bytes, path=None, full: bool = True) -> bool:
    """Assert the scanner and ``geo.read`` agree with the reference on ``data``; True when the
    scanner took the file itself."""
    want = _outcome(lambda b: _reference(b, path), data)
    try:
        got = _scan(data, path)
    except Exception as e:  # the scanner must hand over, never fail
        raise AssertionError(f"_geo_c.scan raised {e!r}") from e
    if got is not None:
        assert _signature(got) == want
        if full:
            assert _geo_signature(got) == _geo_signature(_reference(data, path))
        assert not got.findings
    assert _outcome(lambda b: geo._read_compiled(b, path), data) == want
    return got is not None


# ----------------------------------------------------------------------------- built and chosen


def test_compiled_scanner_is_built_and_active(monkeypatch):
    monkeypatch.delenv("MADVIEW_GEO", raising=False)
    monkeypatch.setattr(geo, "_reader", None)
    monkeypatch.setattr(geo, "_kernel", None)
    try:
        from madview.formats import _geo_c
    except ImportError as e:
        raise AssertionError(f"{HOW_TO_BUILD} ({e})") from e
    assert geo.KERNEL == "cython", HOW_TO_BUILD
    assert geo._reader is geo._read_compiled
    so = Path(_geo_c.__file__)
    assert so.parent == PYX.parent, f"{so} is not beside {PYX}: {HOW_TO_BUILD}"
    assert so.stat().st_mtime + 2 >= PYX.stat().st_mtime, HOW_TO_BUILD  # (build copies keep whole seconds)


def _kernel_in_subprocess(env_value: str | None) -> list[str]:
    env = dict(os.environ)
    env.pop("MADVIEW_GEO", None)
    if env_value is not None:
        env["MADVIEW_GEO"] = env_value
    code = (
        "import sys; from madview.formats import geo; "
        "before = 'madview.formats._geo_c' in sys.modules; "
        f"g = geo.read({str(GEOS[0])!r}); "
        "print(before, geo.KERNEL, len(g.objects) > 0, 'madview.formats._geo_c' in sys.modules)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=support.ROOT, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_scanner_is_chosen_on_first_read_and_numpy_can_be_forced():
    # importing geo imports no extension (no start-up cost); the first read picks the scanner
    assert _kernel_in_subprocess(None) == ["False", "cython", "True", "True"]
    assert _kernel_in_subprocess("numpy") == ["False", "numpy", "True", "False"]
    assert _kernel_in_subprocess(" NUMPY") == ["False", "numpy", "True", "False"]


def test_read_goes_to_the_reference_when_the_scanner_hands_over(monkeypatch):
    data = GEOS[0].read_bytes()
    want = _signature(_reference(data))
    geo.KERNEL  # noqa: B018
    calls = []
    reference = geo._read
    monkeypatch.setattr(geo, "_read", lambda d, p: calls.append("reference") or reference(d, p))
    assert _signature(geo.read(data)) == want and calls == []  # a sound file: the scanner alone
    monkeypatch.setattr(geo, "_scan", lambda d, p: None)
    assert _signature(geo.read(data)) == want and calls == ["reference"]

    def broken(d, p):
        raise ValueError("a scanner bug")

    monkeypatch.setattr(geo, "_scan", broken)  # never reaches the user: the reference decides
    assert _signature(geo.read(data)) == want and calls == ["reference"] * 2
    with pytest.raises(FormatError, match="header needs 68 bytes") as e:
        geo.read(data[:40])
    assert e.value.code == "GEO_TRUNCATED"


# ----------------------------------------------------------------------------- the same GeoFile


def _vector_geo() -> tuple[str, bytes]:
    arc = big.BigArchive(support.VECTORS / "conformance.big")
    e = next(e for e in arc.glob() if e.name.lower().endswith(".geo"))
    return e.name, arc.read(e)


def _many_objects() -> bytes:
    """The formats benchmark's big mesh, smaller: 40 objects in a 4-ary tree, 4 materials."""
    sys.path.insert(0, str(support.ROOT / "benchmarks"))
    try:
        import bench_formats
    finally:
        sys.path.pop(0)
    saved = bench_formats.N_OBJECTS, bench_formats.N_TRIANGLES
    bench_formats.N_OBJECTS, bench_formats.N_TRIANGLES = 40, 4_000
    try:
        return bench_formats.make_geo()
    finally:
        bench_formats.N_OBJECTS, bench_formats.N_TRIANGLES = saved


@pytest.mark.parametrize("path", GEOS, ids=lambda p: p.parent.name + "/" + p.name)
def test_demo_fleet_takes_the_scanner(path):
    data = path.read_bytes()
    assert _agree(data, str(path)), "a file the project's writer made must not need the reference"
    assert geo.write(_scan(data)) == data


def test_shared_vector_agrees_and_many_objects_take_the_scanner():
    name, data = _vector_geo()  # the archive's "mesh" is not one (an archive test's stand-in bytes)
    assert not _agree(data, "conformance.big:" + name)
    with pytest.raises(FormatError, match="identifier"):
        geo.read(data)
    data = _many_objects()
    assert _agree(data) and geo.write(_scan(data)) == data


def test_lazy_arrays_and_instances_as_the_reference_makes_them():
    path = next(p for p in GEOS if "Halberd" in str(p) and "LOD0" in str(p))
    data = path.read_bytes()
    g = _scan(data)
    assert g is not None
    o = next(o for o in g.objects if len(o.polygons))
    assert "vertices" not in vars(o)
    v = o.vertices
    assert o.vertices is v and not v.flags.writeable and np.shares_memory(v, np.frombuffer(data, np.uint8))
    shared = [x for x in g.objects if x.shares >= 0]
    assert shared
    for x in shared:
        src = g.objects[x.shares]
        assert x.vertices is src.vertices and x.normals is src.normals and x.polygons is src.polygons
    mats = np.stack([o.local_matrix for o in g.objects])
    assert all(o.local_matrix.base is g.objects[0].local_matrix.base for o in g.objects)
    assert mats.tolist() == [o.local_matrix.tolist() for o in _reference(data).objects]


def test_fuzz_corpus_agrees():
    inputs = [f.read_bytes() for f in sorted(FUZZ_READERS.glob("*"))]
    geo_inputs = [b[1:] for b in inputs if b and b[0] % 8 == GEO_TARGET]
    assert len(geo_inputs) >= 5
    taken = sum(_agree(b) for b in geo_inputs)
    assert 0 < taken < len(geo_inputs)  # the corpus holds both sound and broken meshes
    for b in inputs:  # every other reader's inputs too, read as meshes
        if b and b[0] % 8 != GEO_TARGET:
            _agree(b[1:])


def test_mutations_agree():
    seeds = [p.read_bytes() for p in GEOS] + [_many_objects()]
    taken = handed = 0
    for data in _mutations(seeds, 2500, seed=1818):
        if _agree(data, "ship.geo", full=False):
            taken += 1
        else:
            handed += 1
    assert taken > 300 and handed > 300  # both ways are exercised (float changes, stale CRCs, ...)


# ----------------------------------------------------------------------------- corner cases


def _mesh(n_objects=2, materials=1, name="Mesh", texture="TEX", k_alpha=1.0, ident="RMF97ba", empty=False):
    objects = []
    for i in range(n_objects):
        nv, nt = (0, 0) if empty else (4, 2)
        v = np.zeros(nv, geo.VERTEX_DTYPE)
        v["pos"] = np.arange(nv * 3, dtype=np.float32).reshape(nv, 3)
        v["normal"] = nt + np.arange(nv)
        n = np.zeros(nt + nv, geo.NORMAL_DTYPE)
        p = np.zeros(nt, geo.POLYGON_DTYPE)
        p["v"] = np.array([[0, 1, 2], [1, 2, 3]])[:nt]
        p["face_normal"] = np.arange(nt)
        objects.append(
            geo.GeoObject(f"O{i}", v, n, nt, p, np.eye(4, dtype=np.float32), parent=0 if i else -1)
        )
    for i in range(1, n_objects):  # all daughters of object 0, as a sister chain
        if i == 1:
            objects[0].child = 1
        else:
            objects[i - 1].sibling = i
    mats = [
        geo.GeoMaterial(f"m{k}", (1, 2, 3, 4), (5, 6, 7, 8), (9, 10, 11, 12), k_alpha, texture, 2)
        for k in range(materials)
    ]
    return geo.write(geo.GeoFile(objects, mats, name=name, identifier=ident))


def _record(data: bytes, i: int, off: int, fmt: str, value) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, geo.HEADER_SIZE + geo.OBJECT_SIZE * i + off, value)
    return bytes(b)


def test_corner_cases_agree():
    sound = [
        _mesh(),
        _mesh(n_objects=0),
        _mesh(materials=0, empty=True),
        _mesh(name=None, texture=None),
        _mesh(ident="RMF99ba"),
        _mesh(empty=True),
        _mesh(n_objects=1),
        _mesh(n_objects=5, materials=3),
    ]
    for data in sound:
        assert _agree(data), "sound"
    base = _mesh(n_objects=3)
    vertex_at = struct.unpack_from("<I", base, geo.HEADER_SIZE + 24)[0]
    handed = [
        _mesh(k_alpha=float("nan")),  # sound, but struct's float is the reference's to make
        _mesh(k_alpha=float("inf")),
        _record(base, 1, 36, "<I", 0),  # pMother disagrees with the tree: a finding
        _record(base, 2, 36, "<I", geo.HEADER_SIZE + geo.OBJECT_SIZE * 2),  # its own mother: a cycle
        _record(base, 0, 40, "<I", 0),  # objects 1, 2 never drawn
        _record(base, 1, 44, "<I", geo.HEADER_SIZE + geo.OBJECT_SIZE),  # its own sister
        _record(base, 1, 44, "<I", geo.HEADER_SIZE),  # back to object 0
        _record(base, 1, 40, "<I", geo.HEADER_SIZE + 1),  # not a record's offset
        _record(base, 1, 0, "<I", 0),  # no name
        _record(base, 1, 0, "<I", len(base)),  # name past the end
        _record(base, 1, 8, "<i", -1),  # negative count
        _record(base, 1, 8, "<i", 1 << 20),  # a count that cannot fit
        _record(base, 1, 24, "<I", 8),  # a list over the header
        _record(base, 1, 48, "<f", float("nan")),  # non-finite matrix
        _record(base, 1, 48 + 60, "<f", float("inf")),
        base[:vertex_at] + struct.pack("<f", float("nan")) + base[vertex_at + 4 :],  # NaN vertex
        base[: vertex_at + 12] + struct.pack("<i", 99) + base[vertex_at + 16 :],  # vertex normal out of range
        base[:40] + struct.pack("<I", 999) + base[44:],  # nPolygonObjects too big
        base[:8] + struct.pack("<I", 0x401) + base[12:],  # version
        b"RMF98ba\0" + base[8:],
        base[:67],
    ]
    handed.append(_mesh(materials=0))  # polygons use material 0 of none: a finding
    for data in handed:
        assert not _agree(data), "handed over"
    # a vertex normal index of -1 is "none": sound
    assert _agree(base[: vertex_at + 12] + struct.pack("<i", -1) + base[vertex_at + 16 :])


def test_index_edges_agree():
    """Each index at the last value in range (sound) and the first one out (the reference's
    finding): face normal, v0..v2, material, vertex normal; -1 ("none") and -2 for the normals."""
    base = _mesh(n_objects=3, materials=2)  # per object: 4 vertices, 2 + 4 normals, 2 polygons
    rec = geo.HEADER_SIZE + geo.OBJECT_SIZE * 1
    pv, _, pp = struct.unpack_from("<III", base, rec + 24)
    nv, nn, n_mat = 4, 6, 2

    def put(at: int, fmt: str, value) -> bytes:
        b = bytearray(base)
        struct.pack_into(fmt, b, at, value)
        return bytes(b)

    cases = [(pp + 40, "<i", nn - 1, True), (pp + 40, "<i", nn, False)]  # the second polygon's face normal
    cases += [(pp + 40, "<i", -1, True), (pp + 40, "<i", -2, False)]
    for k in range(3):
        cases += [(pp + 40 + 4 + 2 * k, "<H", nv - 1, True), (pp + 40 + 4 + 2 * k, "<H", nv, False)]
    cases += [(pp + 40 + 10, "<H", n_mat - 1, True), (pp + 40 + 10, "<H", n_mat, False)]
    cases += [(pv + 16 * 3 + 12, "<i", nn - 1, True), (pv + 16 * 3 + 12, "<i", nn, False)]  # the last vertex
    cases += [(pv + 16 * 3 + 12, "<i", -1, True), (pv + 16 * 3 + 12, "<i", -2, False)]
    for k in range(3):
        cases += [(pv + 16 * 3 + 4 * k, "<f", 3e38, True), (pv + 16 * 3 + 4 * k, "<f", -float("inf"), False)]
    for at, fmt, value, sound in cases:
        assert _agree(put(at, fmt, value)) is sound, (at - pp, at - pv, value)


def _sane(g: geo.GeoFile) -> geo.GeoFile:
    """``g`` with every index in range and every float finite (same sizes, hierarchy, names)."""
    n_mat = len(g.materials)
    for o in g.objects:
        if o.shares >= 0:
            src = g.objects[o.shares]
            o.vertices, o.normals, o.polygons = src.vertices, src.normals, src.polygons
            continue
        nv, nn = len(o.vertices), len(o.normals)
        v = o.vertices.copy()
        v["pos"] = np.nan_to_num(v["pos"], posinf=1.0, neginf=-1.0)
        v["normal"] = np.where(v["normal"] % 3 == 0, -1, v["normal"] % nn) if nn else -1
        p = o.polygons.copy() if nv and n_mat else o.polygons[:0].copy()
        p["v"] %= max(nv, 1)
        p["material"] %= max(n_mat, 1)
        p["face_normal"] = np.where(p["face_normal"] % 3 == 0, -1, p["face_normal"] % nn) if nn else -1
        o.vertices, o.polygons = v, p
        o.local_matrix = np.nan_to_num(o.local_matrix, posinf=1.0, neginf=-1.0)
    for o in g.objects:  # instances again, now that their sources changed
        if o.shares >= 0:
            src = g.objects[o.shares]
            o.vertices, o.normals, o.polygons = src.vertices, src.normals, src.polygons
        o.local_matrix = np.nan_to_num(o.local_matrix, posinf=1.0, neginf=-1.0)
    return g


@given(test_geo.geo_files())
@settings(max_examples=150, deadline=None)
def test_random_meshes_agree(g):
    b = geo.write(g)
    _agree(b)  # random arrays: mostly findings, handed over
    b = geo.write(_sane(g))
    taken = _agree(b)
    assert taken == all(math.isfinite(m.k_alpha) for m in g.materials)
    if taken:
        assert geo.write(_scan(b)) == b
