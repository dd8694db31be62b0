"""Benchmark `madview import` (glTF -> ship, key fitting) and `madview pack` (folder -> .big).

    .venv/bin/python benchmarks/bench_import.py [--quick]

* import of a 200-node, 10-clip scene made here (LINEAR and CUBICSPLINE samplers): seconds, keys
  in the glTF vs frames sampled vs keys written, worst fit error; the anchor is the time to read
  and sample the same glTF (what any importer must do), so the ratio is the cost of the fit;
* pack of 1,000 files (ship files, scripts, noise): MB/s and stored/real ratio, with the
  anchor `--compress none` (reading and writing only) and, as the one figure from Relic's own
  tool, the ratio of the shared conformance archive.

Prints figures; asserts nothing about time.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from madview.formats import big  # noqa: E402
from madview.formats.bigpack import pack  # noqa: E402
from madview.importer import gltfread  # noqa: E402
from madview.importer.build import import_scene  # noqa: E402
from tests.importer.gltfmaker import SceneMaker, quat  # noqa: E402


def make_scene(path: Path, n_nodes: int, n_clips: int, seed: int = 3) -> None:
    rng = np.random.default_rng(seed)
    sm = SceneMaker()
    nodes = []
    for i in range(n_nodes):
        parent = None if i == 0 else nodes[int(rng.integers(0, max(1, min(i, 20))))]
        nodes.append(
            sm.node(
                f"Part{i:03d}",
                parent,
                t=rng.normal(0, 2, 3),
                q=quat(rng.normal(size=3), 0),
                mesh=(i % 4 != 3),
            )
        )
    for c in range(n_clips):
        moved = rng.choice(np.arange(1, n_nodes), size=min(n_nodes - 1, 40), replace=False)
        dur = float(rng.choice([1.0, 1.5, 2.0, 3.0]))
        chans = []
        for k, n in enumerate(moved):
            nk = int(rng.integers(3, 7))
            t = np.sort(np.concatenate([[0.0, dur], rng.uniform(0.1, dur - 0.1, nk - 2)]))
            axis = rng.normal(size=3)
            ang = np.cumsum(rng.normal(0, 60, nk))
            rot = [quat(axis, a) for a in ang]
            tr = np.asarray(sm.nodes[n][2]) + np.cumsum(rng.normal(0, 0.3, (nk, 3)), axis=0)
            if k % 3 == 0:  # CUBICSPLINE: (in-tangent, value, out-tangent) per key
                tan = rng.normal(0, 0.5, (nk, 3))
                chans.append((int(n), "translation", t, np.stack([tan, tr, tan], 1), "CUBICSPLINE"))
            else:
                chans.append((int(n), "translation", t, tr, "LINEAR"))
            chans.append((int(n), "rotation", t, rot, "LINEAR"))
        sm.animation(f"Part{c}_Open" if c % 2 == 0 else f"Part{c}_Close", chans)
    sm.save(path)


def bench_import(tmp: Path, n_nodes: int, n_clips: int) -> None:
    glb = tmp / "scene.glb"
    make_scene(glb, n_nodes, n_clips)
    t0 = time.perf_counter()
    scene = gltfread.load(glb)
    fps = 30.0
    for a in scene.animations:
        t = a.t0 + np.arange(int(round((a.t1 - a.t0) * fps)) + 1) / fps
        for n in {c.node for c in a.channels}:
            gltfread.sample_local(scene, a, n, t)
    anchor = time.perf_counter() - t0
    for tol in ((0.01, 0.1), (0.05, 0.5)):
        t0, c0 = time.perf_counter(), time.process_time()
        res = import_scene(glb, tmp / "out", fps=fps, tolerance=tol, force=True)
        secs, cpu = time.perf_counter() - t0, time.process_time() - c0
        d = res.to_dict()
        print(
            f"import: {n_nodes} nodes, {n_clips} clips, {d['triangles']} triangles, {len(res.fits)} tracks, "
            f"--tolerance {tol[0]:g},{tol[1]:g}"
        )
        print(
            f"  {secs:8.2f} s import, {cpu:.2f} s CPU (anchor: read + sample the glTF {anchor:.3f} s; "
            f"ratio {secs / anchor:.0f}x)"
        )
        print(
            f"  keys: {d['keys_in']} in the glTF, {d['sampled']} frames sampled, {d['keys_out']} written "
            f"({d['keys_out'] / max(1, d['sampled']):.1%} of the frames kept)"
        )
        print(
            f"  worst error {d['worst_units']:.3g} units, {d['worst_degrees']:.3g} degrees; out of tolerance: "
            f"{sum(not f.within for f in res.fits)} tracks"
        )


def make_files(root: Path, n: int, seed: int = 5) -> int:
    rng = np.random.default_rng(seed)
    src = sorted(p for p in (ROOT / "assets" / "ships").rglob("*") if p.is_file())
    blobs = [p.read_bytes() for p in src]
    total = 0
    for i in range(n):
        kind = i % 4
        if kind == 0 and blobs:  # a slice of a demo ship file (meshes, textures, scripts)
            b = blobs[i % len(blobs)]
            start = int(rng.integers(0, max(1, len(b) - 8192)))
            data = b[start : start + int(rng.integers(512, 8192))]
        elif kind == 1:  # script text
            data = "".join(
                f"key{j} {rng.integers(0, 1000)}\r\n" for j in range(int(rng.integers(20, 200)))
            ).encode()
        elif kind == 2:  # noise (stored)
            data = rng.integers(0, 256, int(rng.integers(256, 4096)), dtype=np.uint8).tobytes()
        else:  # low-entropy table
            data = rng.integers(0, 8, int(rng.integers(1024, 8192)), dtype=np.uint8).tobytes()
        p = root / f"R{i % 3 + 1}" / f"Ship{i // 10:03d}" / f"File{i:04d}.dat"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        total += len(data)
    return total


def bench_pack(tmp: Path, n: int) -> None:
    data_dir = tmp / "data"
    total = make_files(data_dir, n)
    r0 = pack(data_dir, tmp / "none.big", compress="none", force=True)
    c0 = time.process_time()
    r1 = pack(data_dir, tmp / "auto.big", compress="auto", force=True)
    cpu = time.process_time() - c0
    mb = total / 1e6
    print(f"pack: {n} files, {mb:.2f} MB")
    print(f"  --compress none {r0.seconds:8.2f} s {mb / r0.seconds:8.2f} MB/s (anchor)")
    print(
        f"  --compress auto {r1.seconds:8.2f} s {mb / r1.seconds:8.2f} MB/s ({r1.seconds / r0.seconds:.0f}x the "
        f"anchor; {cpu:.2f} s CPU, {mb / cpu:.2f} MB/s of CPU); stored/real {r1.stored_bytes / r1.real_bytes:.3f}, "
        f"{sum(e.compressed for e in r1.entries)} of {n} entries LZSS"
    )
    t0 = time.perf_counter()
    arc = big.BigArchive(tmp / "auto.big")
    for e in arc.entries:
        arc.read(e)
    rd = time.perf_counter() - t0
    print(f"  reading it all back {rd:.2f} s ({mb / rd:.2f} MB/s)")
    conf = Path(os.environ.get("MADVIEW_SHARED", ROOT.parent / "shared")) / "vectors" / "conformance.big"
    if conf.is_file():
        a = big.BigArchive(conf)
        real = sum(e.real_size for e in a.entries)
        stored = sum(e.stored_size for e in a.entries)
        print(
            f"  Relic's tool on the conformance archive's 7 files: stored/real {stored / real:.3f} "
            "(the only archive from the game's tool here; no game data is in this project)"
        )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="a 50-node, 4-clip scene and 200 files")
    args = ap.parse_args()
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
        f"{os.cpu_count()} cpus"
    )
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if args.quick:
            bench_import(tmp, 50, 4)
            bench_pack(tmp, 200)
        else:
            bench_import(tmp, 200, 10)
            bench_pack(tmp, 1000)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
