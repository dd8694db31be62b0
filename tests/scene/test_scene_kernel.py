"""The two paths of ``SceneData.from_geo`` (the compiled per-object kernel madview/_scene_c.pyx and the
numpy reference ``madview.model._object_numpy``) give the same scene: the same warnings (text and
order), meshes (object, material) in the same order, and in each mesh the same vertices, normals,
UVs and indices, byte for byte (so the vertex order is the same too). Checked on the demo fleet, on
the benchmarks' big ships at small sizes, on the fuzz corpus's meshes and on hostile and mutated
meshes. The compiled kernel must be built and in use in this checkout.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from madview import model
from madview.errors import MadviewError
from madview.formats import geo as geo_fmt
from madview.ship import load_ship
from tests import support

PYX = Path(model.__file__).with_name("_scene_c.pyx")
HOW_TO_BUILD = (
    "the compiled scene kernel (madview/_scene_c.pyx) is not built or is older than its source: "
    "'.venv/bin/pip install -e .' builds it (needs a C compiler; Cython>=3 comes from [build-system]), or "
    "in this checkout: '.venv/bin/pip install \"Cython>=3\" && .venv/bin/python setup.py inplace'"
)
SHIPS = support.ROOT / "madview" / "assets" / "ships"
PATHS = {"cython": model._object_kernel, "numpy": model._object_numpy}


def scene_outcome(fn, geo, **kw):
    """Everything a caller sees of ``from_geo`` through one path (or the exception it raised)."""
    saved = model._object_fn
    model._object_fn = fn
    try:
        s = model.SceneData.from_geo(geo, **kw)
    except Exception as e:  # noqa: BLE001 - the numpy path's exception is an outcome too
        return ("error", type(e).__name__, str(e))
    finally:
        model._object_fn = saved
    meshes = [
        (m.object, m.material, *(a.dtype.str + str(a.shape) + a.tobytes().hex() for a in arrays(m)))
        for m in s.meshes
    ]
    mats = [(m.name, m.flags) for m in s.materials]
    return ("ok", s.warnings, meshes, mats, s.object_names, s.local_bounds.tobytes())


def arrays(m):
    return (m.vertices, m.vertex_normals, m.vertex_uvs, m.indices, m.positions, m.normals, m.uvs)


def same(geo, **kw):
    """Both paths' outcome, asserted equal; returns it."""
    a = scene_outcome(model._object_kernel, geo, **kw)
    b = scene_outcome(model._object_numpy, geo, **kw)
    if a != b and a[0] == b[0] == "ok":  # say where they part
        assert a[1] == b[1], "warnings differ"
        assert [m[:2] for m in a[2]] == [m[:2] for m in b[2]], "meshes differ"
        for x, y in zip(a[2], b[2]):
            for name, u, v in zip(("vertices", "normals", "uvs", "indices"), x[2:], y[2:]):
                assert u == v, f"mesh {x[:2]}: {name} differ"
    assert a == b
    return a


# ----------------------------------------------------------------------------- built and chosen


def test_compiled_kernel_is_built_and_active(monkeypatch):
    monkeypatch.delenv("MADVIEW_SCENE", raising=False)
    monkeypatch.setattr(model, "_object_fn", None)
    monkeypatch.setattr(model, "_kernel", None)
    try:
        from madview import _scene_c
    except ImportError as e:
        raise AssertionError(f"{HOW_TO_BUILD} ({e})") from e
    assert model.KERNEL == "cython", HOW_TO_BUILD
    assert model._object_fn is model._object_kernel
    so = Path(_scene_c.__file__)
    assert so.parent == PYX.parent, f"{so} is not beside {PYX}: {HOW_TO_BUILD}"
    assert so.stat().st_mtime + 2 >= PYX.stat().st_mtime, HOW_TO_BUILD  # (build copies keep whole seconds)


def _kernel_in_subprocess(env_value: str | None) -> list[str]:
    env = dict(os.environ)
    env.pop("MADVIEW_SCENE", None)
    if env_value is not None:
        env["MADVIEW_SCENE"] = env_value
    code = (
        "import sys; from madview import model; from madview.ship import load_ship; "
        "before = 'madview._scene_c' in sys.modules; "
        f"s = model.SceneData.from_ship(load_ship({str(SHIPS / 'R1' / 'Kestrel.shp')!r})); "
        "print(before, model.KERNEL, s.triangle_count > 0, 'madview._scene_c' in sys.modules)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=support.ROOT, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def test_kernel_is_chosen_on_first_use_and_numpy_can_be_forced():
    # importing madview.model imports no extension (no start-up cost); the first scene picks the kernel
    assert _kernel_in_subprocess(None) == ["False", "cython", "True", "True"]
    assert _kernel_in_subprocess("numpy") == ["False", "numpy", "True", "False"]
    assert _kernel_in_subprocess(" NumPy") == ["False", "numpy", "True", "False"]


def test_from_geo_uses_the_chosen_path(monkeypatch):
    calls = []
    ship = load_ship(SHIPS / "R1" / "Kestrel.shp")
    for name, fn in PATHS.items():
        monkeypatch.setattr(model, "_object_fn", lambda *a, fn=fn, name=name: calls.append(name) or fn(*a))
        model.SceneData.from_ship(ship)
    n = len(ship.geo.objects)
    assert calls == ["cython"] * n + ["numpy"] * n


# ----------------------------------------------------------------------------- real ships


@pytest.mark.parametrize("shp", sorted(p.name for p in (SHIPS / "R1").glob("*.shp")))
def test_demo_fleet(shp):
    ship = load_ship(SHIPS / "R1" / shp)
    out = same(ship.geo, order=[int(i) for i in ship.geo_index] or None)
    assert out[0] == "ok" and out[2], shp
    for g in ship.lods:  # every LOD's mesh, in its own object order
        assert same(g)[0] == "ok"


@pytest.fixture(scope="module")
def big_ships(tmp_path_factory):
    sys.path.insert(0, str(support.ROOT / "benchmarks"))
    import big_ship

    out = tmp_path_factory.mktemp("big")
    return [big_ship.make_big_ship(out, n) for n in (3000, 12000)]


def test_big_ships(big_ships):
    for shp in big_ships:
        ship = load_ship(shp)
        out = same(ship.geo)
        assert sum(len(m[3]) for m in out[2]) > 0
        # and flat: every material's smoothing flag cleared, so normals come from the face table
        for m in ship.geo.materials:
            m.flags &= ~geo_fmt.MAT_SMOOTH
        same(ship.geo)


def _corpus(group: str) -> list[bytes]:
    sys.path.insert(0, str(support.ROOT / "tests" / "fuzz"))
    import targets

    files = sorted((targets.CORPUS / group).glob("*")) + sorted(targets.CRASHES.glob(f"{group}-*"))
    return [f.read_bytes()[1:] for f in files]  # (the first byte picks the target of the group)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_fuzz_corpus(tmp_path):
    """The fuzz corpus's ship inputs (the Kestrel with one file replaced) that load, and its .geo inputs."""
    import shutil

    sys.path.insert(0, str(support.ROOT / "tests" / "fuzz"))
    import targets

    shutil.copytree(SHIPS / "R1", tmp_path / "R1")
    loaded = 0
    for payload in _corpus("ship"):
        if not payload:
            continue
        target = tmp_path / targets.SHIP_FILES[payload[0] % len(targets.SHIP_FILES)]
        original = target.read_bytes()
        target.write_bytes(payload[1:])
        try:
            ship = load_ship(tmp_path / "R1" / "Kestrel.shp")
        except MadviewError:
            continue
        finally:
            target.write_bytes(original)
        if ship.geo is not None:
            loaded += 1
            same(ship.geo, order=[int(i) for i in ship.geo_index] or None)
    assert loaded >= 10
    for payload in _corpus("readers"):
        if payload and payload[0] % len(targets.READERS) == 1:  # the .geo reader's inputs
            try:
                g = geo_fmt.read(payload[1:])
            except MadviewError:
                continue
            same(g)


# ----------------------------------------------------------------------------- hostile meshes


def obj(pos, vnorm, normals, v, mat, face, uv, name="part", parent=-1, pdtype=None):
    """An object as the GeoFile contract describes it, from plain arrays (any dtypes)."""
    v = np.asarray(v)
    fields = [
        ("face_normal", np.asarray(face).dtype),
        ("v", v.dtype, (3,)),
        ("material", np.asarray(mat).dtype),
        ("uv", np.asarray(uv).dtype, (3, 2)),
    ]
    polys = np.zeros(len(v), pdtype or fields)
    if len(v):
        polys["face_normal"], polys["v"], polys["material"], polys["uv"] = face, v, mat, uv
    pos = np.asarray(pos)
    vnorm = np.asarray(vnorm)
    verts = np.zeros(len(pos), [("pos", pos.dtype, (3,)), ("normal", vnorm.dtype, vnorm.shape[1:])])
    if len(pos):
        verts["pos"], verts["normal"] = pos, vnorm
    nrm = np.asarray(normals)
    narr = np.zeros(len(nrm), [("n", nrm.dtype, (3,))])
    if len(nrm):
        narr["n"] = nrm
    return SimpleNamespace(
        name=name, vertices=verts, polygons=polys, normals=narr, parent=parent, local_matrix=np.eye(4)
    )


def geo(objects, flags):
    mats = [SimpleNamespace(name=f"m{i}", flags=f, texture=None) for i, f in enumerate(flags)]
    return SimpleNamespace(objects=objects, materials=mats, preorder=lambda: list(range(len(objects))))


def grid(n=4, seed=0):
    """A bumpy n x n grid of quads (two triangles each), with per-vertex normals after the face normals."""
    rng = np.random.default_rng(seed)
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pos = np.stack([ii.ravel(), jj.ravel(), rng.random(n * n)], 1).astype(np.float32)
    q = (ii[:-1, :-1] * n + jj[:-1, :-1]).ravel()
    tri = np.concatenate([np.stack([q, q + n, q + 1], 1), np.stack([q + 1, q + n, q + n + 1], 1)])
    nf = len(tri)
    normals = np.concatenate([rng.normal(size=(nf, 3)), rng.normal(size=(n * n, 3))]).astype(np.float32)
    vnorm = (nf + np.arange(n * n)).astype(np.int32)
    uv = pos[tri][:, :, :2] / n
    return pos, vnorm, normals, tri.astype(np.uint16), np.arange(nf, dtype=np.int32), uv.astype(np.float32)


def test_hostile_objects():
    pos, vnorm, normals, tri, face, uv = grid(5)
    nf = len(tri)
    mat = (np.arange(nf) % 3).astype(np.uint16)
    bad_v = tri.astype(np.int64)
    bad_v[1, 2], bad_v[4, 0], bad_v[7, 1] = 25, -1, 1 << 40  # out of range
    nan_pos = pos.copy()
    nan_pos[3, 1], nan_pos[10, 0] = np.nan, np.inf
    zero_v = tri.copy()
    zero_v[2] = (3, 3, 4)  # zero area: a repeated vertex
    zero_v[5] = (0, 1, 2)  # three points on a line
    bad_mat = mat.astype(np.int32)
    bad_mat[::4] = 9
    bad_mat[1] = -2
    bad_face = face.copy()
    bad_face[::3] = 10_000
    bad_face[1::5] = -3
    bad_vn = vnorm.copy()
    bad_vn[::2] = -1
    bad_vn[1::3] = 99_999
    zero_normals = normals.copy()
    zero_normals[::3] = 0
    zero_normals[1::4, 0] = np.nan
    nan_uv = uv.copy()
    nan_uv[::3, 1, 0] = np.nan
    nan_uv[1::4, 2, 1] = -np.inf
    seam_uv = uv.copy()
    seam_uv[::2] += 0.5  # the same vertex with two UVs
    neg_zero_uv = uv.copy()
    neg_zero_uv[neg_zero_uv == 0] = -0.0
    e = np.zeros((0, 3), np.float32)
    cases = [
        obj(pos, vnorm, normals, tri, mat, face, uv, "plain"),
        obj(pos, vnorm, normals, bad_v, mat, face, uv, "bad indices"),
        obj(nan_pos, vnorm, normals, tri, mat, face, uv, "nan vertices"),
        obj(pos, vnorm, normals, zero_v, mat, face, uv, "zero area"),
        obj(pos, vnorm, normals, tri, bad_mat, face, uv, "bad materials"),
        obj(pos, vnorm, normals, tri, mat, bad_face, uv, "bad face normals"),
        obj(pos, bad_vn, normals, tri, mat, face, uv, "bad vertex normals"),
        obj(pos, vnorm, zero_normals, tri, mat, face, uv, "zero normals"),
        obj(pos, vnorm, normals, tri, mat, face, nan_uv, "nan uvs"),
        obj(pos, vnorm, normals, tri, mat, face, seam_uv, "seams"),
        obj(pos, vnorm, normals, tri, mat, face, neg_zero_uv, "-0 uvs"),
        obj(pos, vnorm, normals, tri, mat[::-1].copy(), face, uv, "materials out of order"),
        obj(pos, vnorm, e, tri, mat, face, uv, "no normal table"),
        obj(
            pos,
            np.stack([vnorm, vnorm], 1),
            normals,
            tri,
            mat,
            face,
            uv,
            "vertex normal list of another length",
        ),
        obj(e, np.zeros(0, np.int32), normals, tri, mat, face, uv, "no vertices"),
        obj(pos, vnorm, normals, tri[:0], mat[:0], face[:0], uv[:0], "no triangles"),
        obj(nan_pos * np.nan, vnorm, normals, tri, mat, face, uv, "all nan"),
        obj(pos * 0, vnorm, normals, tri, mat, face, uv, "all at the origin"),
        obj(
            pos.astype(np.float64),
            vnorm.astype(np.int64),
            normals.astype(np.float64),
            tri.astype(np.uint64),
            mat.astype(np.int8),
            face.astype(np.uint32),
            uv.astype(np.float64),
            "other dtypes",
        ),
        obj(
            pos.astype(np.float16),
            vnorm.astype(">i4"),
            normals.astype(">f4"),
            tri.astype(">u2"),
            mat.astype(np.float32),
            face.astype(np.float64),
            uv.astype(">f4"),
            "odd dtypes",
        ),
    ]
    for flags in ([0, 0, 0], [2, 2, 2], [2, 0, 2], [2]):
        for c in cases:
            same(geo([c], flags))
        same(geo(cases, flags))


def test_sort_path_and_mixed_groups():
    """Few triangles over many vertices (every corner sorted), and a flat material among smooth ones
    (the (material, vertex) table with mixed groups appended material by material)."""
    rng = np.random.default_rng(3)
    nv = 70_000
    pos = rng.normal(size=(nv, 3)).astype(np.float32)
    vnorm = rng.integers(0, 40, nv).astype(np.int32)
    normals = rng.normal(size=(40, 3)).astype(np.float32)
    tri = rng.integers(0, 50, (60, 3)).astype(np.uint16)  # shared vertices, some repeated (zero area)
    tri[::7, 2] = rng.integers(0, nv, 9)[: len(tri[::7])]
    mat = rng.integers(0, 4, 60).astype(np.uint16)
    face = rng.integers(-2, 45, 60).astype(np.int32)
    uv = rng.integers(0, 3, (60, 3, 2)).astype(np.float32)
    o = obj(pos, vnorm, normals, tri, np.sort(mat), face, uv)
    for flags in ([2, 2, 2, 2], [0, 2, 0, 2], [0, 0, 0, 0]):
        same(geo([o], flags))
        same(geo([obj(pos, vnorm, normals, tri, mat, face, uv)], flags))
    p2, vn2, n2, t2, f2, uv2 = grid(40, seed=1)
    m2 = (np.arange(len(t2)) // 300 % 3).astype(np.uint16)
    for flags in ([2, 0, 2], [0, 2, 2]):
        out = same(geo([obj(p2, vn2, n2, t2, m2, f2, uv2)], flags))
        assert len(out[2]) == 3


def test_table_rows_only_for_kept_materials():
    """Many materials named only by skipped triangles (and many vertices): the table is built for the
    kept triangles' materials, not for every material named."""
    rng = np.random.default_rng(5)
    nv, n_mat = 60_000, 300
    pos = rng.normal(size=(nv, 3)).astype(np.float32)
    tri = np.concatenate([[[0, 1, 2], [2, 1, 3], [4, 5, 6]], np.repeat([[7, 7, 8]], n_mat, 0)]).astype(
        np.uint16
    )
    mat = np.concatenate([[0, 0, 1], np.arange(n_mat)]).astype(np.uint16)
    mat[2] = 299  # kept, and last: out of order with the skipped ones
    p = len(tri)
    o = obj(
        pos,
        np.zeros(nv, np.int32),
        np.ones((1, 3), np.float32),
        tri,
        mat,
        np.zeros(p, np.int32),
        np.zeros((p, 3, 2), np.float32),
    )
    for order in (mat, np.sort(mat)):
        o.polygons["material"] = order
        out = same(geo([o], [2] * n_mat))
        assert "skipped 300 of 303 triangles (300 zero area)" in out[1][0]


def test_odd_shapes_go_to_the_numpy_path():
    pos, vnorm, normals, tri, face, uv = grid(3)
    nf = len(tri)
    two_mats = np.dtype(
        [("face_normal", "<i4"), ("v", "<u2", (3,)), ("material", "<u2", (2,)), ("uv", "<f4", (3, 2))]
    )
    o = obj(pos, vnorm, normals, tri, np.zeros((nf, 2), np.uint16), face, uv, pdtype=two_mats)
    assert same(geo([o], [2]))[0] == "error"  # the numpy path's own failure, through both
    junk = SimpleNamespace(name="junk", vertices=np.zeros(3), polygons=None, normals=None, parent=-1)
    assert "mesh data unreadable" in same(geo([junk], [2]))[1][0]


@st.composite
def mutated(draw):
    """The Kestrel's first mesh object with random damage to its fields."""
    ship = _kestrel()
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    o = ship.geo.objects[0]
    verts, polys, normals = o.vertices.copy(), o.polygons.copy(), o.normals.copy()
    n = len(polys)
    for _ in range(draw(st.integers(0, 6))):
        what = draw(st.sampled_from(["v", "material", "face_normal", "uv", "pos", "normal", "n", "dup"]))
        k = draw(st.integers(1, 8))
        if what in ("v", "material", "face_normal", "uv"):
            rows = rng.integers(0, n, k)
            if what == "uv":
                polys["uv"][rows, rng.integers(0, 3), rng.integers(0, 2)] = rng.choice(
                    [np.nan, np.inf, -0.0, 0.0, 1e30], k
                )
            else:
                hi = {
                    "v": len(verts) + 3,
                    "material": len(ship.geo.materials) + 3,
                    "face_normal": len(normals) + 3,
                }
                vals = (
                    rng.integers(0, hi[what], k) if what != "face_normal" else rng.integers(-3, hi[what], k)
                )
                if what == "v":
                    polys["v"][rows, rng.integers(0, 3)] = vals
                else:
                    polys[what][rows] = vals
        elif what == "dup":  # a triangle with a repeated corner (zero area)
            rows = rng.integers(0, n, k)
            polys["v"][rows, 1] = polys["v"][rows, 0]
        elif what == "pos":
            verts["pos"][rng.integers(0, len(verts), k), rng.integers(0, 3)] = rng.choice(
                [np.nan, np.inf, 0.0], k
            )
        elif what == "normal":
            verts["normal"][rng.integers(0, len(verts), k)] = rng.integers(-3, len(normals) + 3, k)
        else:
            normals["n"][rng.integers(0, len(normals), k)] = rng.choice([0.0, np.nan, 1e-20], (k, 3))
    flags = [draw(st.sampled_from([0, 2, 3, 6])) for _ in ship.geo.materials]
    o2 = SimpleNamespace(
        name=o.name, vertices=verts, polygons=polys, normals=normals, parent=-1, local_matrix=o.local_matrix
    )
    return geo([o2], flags)


_KESTREL = []


def _kestrel():
    if not _KESTREL:
        _KESTREL.append(load_ship(SHIPS / "R1" / "Kestrel.shp"))
    return _KESTREL[0]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@given(mutated())
def test_mutated_kestrel(g):
    same(g)


@st.composite
def random_mesh(draw):
    """Tiny random meshes: indices, materials and normal ids around their valid ranges, shared
    vertices, repeated corners, a few distinct positions and UVs (so groups agree or disagree)."""
    nv = draw(st.integers(0, 9))
    P = draw(st.integers(0, 24))
    nn = draw(st.integers(0, 6))
    n_mat = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    vals = np.array([0.0, 1.0, -1.0, 0.5, 2.0, np.nan, 3e38], np.float32)
    p = rng.choice(vals[: draw(st.integers(2, 7))], (nv, 3)) + rng.integers(0, 3, (nv, 3))
    v = rng.integers(-1, nv + 2, (P, 3)) if draw(st.booleans()) else rng.integers(0, max(nv, 1), (P, 3))
    m = rng.integers(-1, n_mat + 1, P) if draw(st.booleans()) else np.sort(rng.integers(0, n_mat, P))
    f = rng.integers(-1, nn + 1, P)
    vn = rng.integers(-1, nn + 1, nv)
    normals = rng.choice(np.array([0.0, 1.0, -2.0, np.nan], np.float32), (nn, 3))
    uv = rng.choice(np.array([0.0, -0.0, 0.25, np.nan], np.float32), (P, 3, 2))
    flags = [draw(st.sampled_from([0, 2])) for _ in range(n_mat)]
    dt = draw(st.sampled_from([np.int64, np.int32, np.int16]))
    o = obj(p.astype(np.float32), vn.astype(dt), normals, v.astype(dt), m.astype(dt), f.astype(dt), uv)
    return geo([o], flags)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@given(random_mesh())
def test_random_meshes(g):
    same(g)


def test_kernel_arrays_are_plain_numpy_arrays():
    """The kernel hands back the arrays it made (a Cython memoryview wrapped in an array would keep
    its own object alive per array: +80 MB on a 20,000-object chain)."""
    ship = load_ship(SHIPS / "R1" / "Kestrel.shp")
    saved, model._object_fn = model._object_fn, model._object_kernel
    try:
        scene = model.SceneData.from_ship(ship)
    finally:
        model._object_fn = saved
    for m in scene.meshes:
        for a in (m.vertices, m.vertex_normals, m.vertex_uvs, m.indices):
            while a.base is not None:
                assert isinstance(a.base, np.ndarray), type(a.base)
                a = a.base


# ----------------------------------------------------------------------------- objects on two threads


@pytest.fixture
def threaded(monkeypatch):
    """Every mesh of two or more objects goes through the kernel on two threads (the threshold is
    for speed, not for what comes out); returns the scratch sets the objects ran on."""
    monkeypatch.setattr(model, "THREADS_MIN_TRIANGLES", 0)
    monkeypatch.delenv("MADVIEW_SCENE_THREADS", raising=False)
    slots: list[int | None] = []
    run = model._object_kernel

    def spy(*a, scratch=None, **k):
        slots.append(scratch)
        return run(*a, scratch=scratch, **k)

    monkeypatch.setattr(model, "_object_kernel", spy)
    return slots


def test_threads_are_used_for_a_big_mesh_of_several_objects(big_ships, threaded, monkeypatch):
    """Above the threshold, objects run on both scratch sets; below it, or with
    MADVIEW_SCENE_THREADS=1, on the calling thread with the shared output pool."""
    ship = load_ship(big_ships[1])
    assert len(ship.geo.objects) >= 2
    a = scene_outcome(model._object_kernel, ship.geo)
    assert set(threaded) == {0, 1}
    threaded.clear()
    monkeypatch.setenv("MADVIEW_SCENE_THREADS", "1")
    assert scene_outcome(model._object_kernel, ship.geo) == a
    assert set(threaded) == {None}
    threaded.clear()
    monkeypatch.delenv("MADVIEW_SCENE_THREADS")
    monkeypatch.setattr(model, "THREADS_MIN_TRIANGLES", 10**9)
    assert scene_outcome(model._object_kernel, ship.geo) == a
    assert set(threaded) == {None}


def test_threads_give_the_same_scene(big_ships, threaded):
    """The fleet, the big ships (smooth and flat) and hostile meshes of several objects: the same
    warnings in the same order, the same meshes, through threads as through numpy."""
    for shp in sorted((SHIPS / "R1").glob("*.shp")):
        ship = load_ship(shp)
        same(ship.geo, order=[int(i) for i in ship.geo_index] or None)
    for shp in big_ships:
        g = load_ship(shp).geo
        same(g)
        for m in g.materials:
            m.flags &= ~geo_fmt.MAT_SMOOTH
        same(g)
    assert 1 in threaded
    # hostile: bad indices, NaN vertices, zero area, bad materials, an empty object, in many
    # objects, so that each thread meets some and the warnings must come back in object order
    pos, vnorm, normals, tri, face, uv = grid(5)
    nf = len(tri)
    parts = []
    for k in range(9):
        v = tri.astype(np.int64)
        mat = (np.arange(nf) % 3).astype(np.int32)
        p = pos.copy()
        if k % 3 == 0:
            v[k % nf, 1] = 99
        if k % 3 == 1:
            p[k, 0] = np.nan
        if k % 4 == 2:
            mat[::3] = 7
        if k == 5:
            v, mat, f, u = v[:0], mat[:0], face[:0], uv[:0]
        else:
            f, u = face, uv
        parts.append(obj(p, vnorm, normals, v, mat, f, u, name=f"part{k}", parent=k - 1))
    out = same(geo(parts, [2, 0, 2]))
    assert out[0] == "ok" and len(out[1]) >= 6


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@given(st.lists(random_mesh(), min_size=2, max_size=4))
def test_threads_on_random_meshes(gs):
    """Random meshes put together as the objects of one mesh, through threads and through numpy."""
    objects = [g.objects[0] for g in gs]
    flags = [m.flags for m in gs[0].materials]
    saved, model.THREADS_MIN_TRIANGLES = model.THREADS_MIN_TRIANGLES, 0  # (no function fixtures
    try:  # under hypothesis; and unittest.mock would import ssl, which f3d's own libssl then meets)
        same(geo(objects, flags))
    finally:
        model.THREADS_MIN_TRIANGLES = saved


def test_a_failing_object_on_a_thread_raises_on_the_caller(big_ships, threaded, monkeypatch):
    ship = load_ship(big_ships[1])
    run = model._object_kernel

    def boom(p, *a, **k):
        if p == 1:
            raise RuntimeError("object 1 failed")
        return run(p, *a, **k)

    monkeypatch.setattr(model, "_object_kernel", boom)
    saved, model._object_fn = model._object_fn, model._object_kernel
    try:
        with pytest.raises(RuntimeError, match="object 1 failed"):
            model.SceneData.from_geo(ship.geo)
    finally:
        model._object_fn = saved


def test_scratch_sets_are_safe_from_concurrent_callers(big_ships):
    """Two threads building scenes at once (each on scratch set 0, as a plain caller does) get
    what each gets alone: a scratch set is locked while a call uses it."""
    import threading

    from madview import _scene_c  # type: ignore[attr-defined]

    geos = [load_ship(p).geo for p in big_ships]
    alone = [scene_outcome(model._object_kernel, g) for g in geos]
    got: dict[int, list] = {0: [], 1: []}

    def build(i):
        for _ in range(3):
            got[i].append(scene_outcome(model._object_kernel, geos[i]))

    ts = [threading.Thread(target=build, args=(i,)) for i in (0, 1)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert got[0] == [alone[0]] * 3 and got[1] == [alone[1]] * 3
    with pytest.raises(ValueError, match="scratch"):
        z = np.zeros((1, 3), np.float32)
        _scene_c.object_meshes(
            z,
            np.zeros(1, np.int64),
            z,
            np.zeros((1, 3), np.int64),
            np.zeros(1, np.int64),
            np.zeros(1, np.int64),
            np.zeros((1, 3, 2), np.float32),
            np.zeros(2, np.uint8),
            1,
            scratch=_scene_c.SCRATCH_SETS,
        )
