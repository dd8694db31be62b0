"""Reader speed against a plain read: ``Path.read_bytes()`` + ``np.frombuffer`` of the same file.

Builds, with the project's own writers, into a temporary folder:

* a large MAD: 200 tracks x 2,000 real keys (mad.build / mad.write),
* a large GEO: 100 objects, 200,000 triangles in all (geo.write),

then times ``mad.read`` and ``geo.read`` (median of several runs, file in the page cache) and the
plain read of the same file in the same run, and prints ms and the ratio reader / plain.
Target: every reader within 3x of the plain read. Figures only; nothing here asserts on time.

Run: ``.venv/bin/python benchmarks/bench_formats.py [--runs N]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _report  # noqa: E402

from madview.formats import geo, mad  # noqa: E402

N_TRACKS, N_KEYS = 200, 2_000
N_OBJECTS, N_TRIANGLES = 100, 200_000


def make_mad() -> bytes:
    rng = np.random.default_rng(0)
    frames = np.arange(N_KEYS) * 3  # frames 0, 3, 6, ...
    a, b, last = int(frames[N_KEYS // 3]), int(frames[2 * (N_KEYS // 3)]), int(frames[-1])
    animations = [("Open", 0, a), ("Close", a, b), ("Idle", b, last, 1)]
    tracks = [
        {
            "name": f"Part{i}({i % 4})",
            "frames": frames,
            "values": rng.normal(size=(N_KEYS, 6)).astype(np.float32),
            "tcb": rng.uniform(-1, 1, size=(N_KEYS, 3)).astype(np.float32),
        }
        for i in range(N_TRACKS)
    ]
    return mad.write(mad.build(animations, tracks, fps=30.0))


def make_geo() -> bytes:
    rng = np.random.default_rng(1)
    per = N_TRIANGLES // N_OBJECTS
    nv = per // 2 + 2  # a closed-ish mesh: about half as many vertices as triangles
    nfn, nvn = per, nv
    objects = []
    for i in range(N_OBJECTS):
        v = np.zeros(nv, geo.VERTEX_DTYPE)
        v["pos"] = rng.normal(scale=50, size=(nv, 3))
        v["normal"] = nfn + np.arange(nv)
        n = np.zeros(nfn + nvn, geo.NORMAL_DTYPE)
        n["n"] = rng.normal(size=(nfn + nvn, 3))
        p = np.zeros(per, geo.POLYGON_DTYPE)
        p["v"] = rng.integers(0, nv, (per, 3))
        p["face_normal"] = np.arange(per)
        p["material"] = rng.integers(0, 4, per)
        p["uv"] = rng.random((per, 3, 2))
        m = np.eye(4, dtype=np.float32)
        m[:3, 3] = rng.normal(size=3)
        parent = -1 if i == 0 else (i - 1) // 4
        objects.append(geo.GeoObject(f"Obj{i}", v, n, nfn, p, m, parent=parent))
    kids: dict[int, list[int]] = {}
    for i, o in enumerate(objects):
        kids.setdefault(o.parent, []).append(i)
    for par, ks in kids.items():
        if par >= 0:
            objects[par].child = ks[0]
        for a, b in zip(ks, ks[1:]):
            objects[a].sibling = b
    materials = [
        geo.GeoMaterial(
            f"m{k}", (10, 10, 10, 255), (200, 200, 200, 255), (255, 255, 255, 255), 1.0, f"TEX{k % 2}", 2
        )
        for k in range(4)
    ]
    return geo.write(geo.GeoFile(objects, materials, name="Bench"))


def small_files(tmp: Path) -> list[tuple[str, object, Path, str]]:
    """Real-sized small files: the demo fleet's .mad files (1-10 KB, made by its generator), a
    one-object mesh of 60 triangles as .geo and as .peo (a few KB), and the Kestrel's and the
    Halberd's full-detail .geo (135-140 KB: 3 and 13 objects, 1,700 and 2,550 triangles)."""
    from tools import demo_fleet as demo

    out = []
    meshes = []
    for model in (demo.build_kestrel(), demo.build_halberd()):
        files = demo.ship_files(model)
        rel = next(k for k in files if k.endswith(".mad"))
        p = tmp / Path(rel).name
        p.write_bytes(files[rel])
        out.append(("mad.read", mad.read, p, f"{model.name}.mad ({len(model.clips)} clips)"))
        # the ship's full-detail mesh: several objects (some instanced), a few materials
        rel = next(k for k in files if k.endswith("LOD0/" + model.name + ".geo"))
        p = tmp / f"{model.name}-LOD0.geo"
        p.write_bytes(files[rel])
        g = geo.read(p)
        what = f"{model.name}.geo, {len(g.objects)} obj, {sum(len(o.polygons) for o in g.objects)} tris"
        meshes.append(("geo.read", geo.read, p, what))
    rng = np.random.default_rng(3)
    nv, nt = 32, 60
    v = np.zeros(nv, geo.VERTEX_DTYPE)
    v["pos"] = rng.normal(scale=5, size=(nv, 3))
    v["normal"] = nt + np.arange(nv)
    n = np.zeros(nt + nv, geo.NORMAL_DTYPE)
    n["n"] = rng.normal(size=(nt + nv, 3))
    pl = np.zeros(nt, geo.POLYGON_DTYPE)
    pl["v"] = rng.integers(0, nv, (nt, 3))
    pl["face_normal"] = np.arange(nt)
    pl["uv"] = rng.random((nt, 3, 2))
    obj = geo.GeoObject("Hull", v, n, nt, pl, np.eye(4, dtype=np.float32))
    mats = [
        geo.GeoMaterial("m0", (10, 10, 10, 255), (200, 200, 200, 255), (255, 255, 255, 255), 1.0, "HULL", 2)
    ]
    for ident, ext in (("RMF97ba", ".geo"), ("RMF99ba", ".peo")):
        p = tmp / f"small{ext}"
        p.write_bytes(geo.write(geo.GeoFile([obj], mats, name="Small", identifier=ident)))
        out.append(("geo.read", geo.read, p, f"1 object, {nt} tris ({ext})"))
    return out + meshes


def plain(path: Path):
    data = path.read_bytes()
    return np.frombuffer(data, np.uint8)


def paired_ms(reader, path: Path, runs: int) -> tuple[float, float, float, float]:
    """ms of ``reader(path)`` and of the plain read: (median reader, median plain, best reader,
    best plain), alternating the two so that machine noise (other processes) lands on both alike."""
    reader(path)  # warm: page cache, imports
    plain(path)
    t_read, t_plain = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        reader(path)
        t1 = time.perf_counter()
        plain(path)
        t2 = time.perf_counter()
        t_read.append((t1 - t0) * 1000.0)
        t_plain.append((t2 - t1) * 1000.0)
    return statistics.median(t_read), statistics.median(t_plain), min(t_read), min(t_plain)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=31)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        files = [
            ("mad.read", mad.read, Path(tmp) / "bench.mad", make_mad, f"{N_TRACKS} tracks x {N_KEYS} keys"),
            (
                "geo.read",
                geo.read,
                Path(tmp) / "bench.geo",
                make_geo,
                f"{N_OBJECTS} objects, {N_TRIANGLES} tris",
            ),
        ]
        rows = []
        for label, reader, path, make, what in files:
            path.write_bytes(make())
            check = reader(path)  # sanity: it reads back
            if label == "geo.read":
                assert sum(len(o.polygons) for o in check.objects) == N_TRIANGLES and not check.findings
            else:
                assert len(check.tracks) == N_TRACKS
            t_read, t_plain, b_read, b_plain = paired_ms(reader, path, args.runs)
            rows.append((label, what, path.stat().st_size / 1e6, t_read, t_plain, b_read / b_plain))
        for label, reader, path, what in small_files(Path(tmp)):
            reader(path)
            t_read, t_plain, b_read, b_plain = paired_ms(reader, path, args.runs * 20)
            rows.append((label, what, path.stat().st_size / 1e6, t_read, t_plain, b_read / b_plain))
    print(
        f"median of {args.runs} runs ({args.runs * 20} for the small files; reader and plain read alternating), "
        f"file in the page cache; {_report.load_line()}"
    )
    print(
        f"{'reader':<10} {'file':<34} {'KB':>8} {'reader ms':>10} {'plain ms':>9} {'ratio':>6} {'best ratio':>10}"
    )
    for label, what, mb, t_read, t_plain, best in rows:
        print(
            f"{label:<10} {what:<34} {mb * 1e3:8.1f} {t_read:10.3f} {t_plain:9.3f} {t_read / t_plain:6.2f} {best:10.2f}"
        )
        r = t_read / t_plain
        _report.bench(
            f"`{label}`, {what}, {mb * 1e3:,.1f} KB",
            f"{t_read:.3f} ms",
            f"read_bytes + np.frombuffer: {t_plain:.3f} ms",
            f"{r:.2f}x the plain read",
            "<= 3x",
            r <= 3.0,
            group="readers",
        )
    verdict = ", ".join(f"{r[0]} {r[1]} {'ok' if r[3] / r[4] <= 3.0 else 'SLOW'}" for r in rows)
    print(f"target: median ratio reader / plain <= 3.0 ({verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
