"""Benchmark of ``madview snapshot`` over a mod pack: views per second with 1 and 2 worker
processes (``--jobs``), and what a 300-ship pack would take.

The pack is the demo fleet (assets/ships/R1: 4 ships) copied ``--copies`` times under other
names (so every ship is loaded from disk like a real pack's): per ship one view per
animation (times 0, middle, end) and a rest view, at ``--size`` (default 320x180, the SPEC's
default). Timed, wall clock, each in a fresh process pool:

* ``record`` with 1 process (the anchor) and with 2;
* ``compare`` (image metric) with 1 and 2 processes, and ``compare --exact`` with 2;

and the CPU seconds each took (this process and its workers: what more free cores divide).

The 300-ship figure scales the per-ship time of each run (views per ship as in this pack).
Nothing is asserted: the figures are printed (and a ``BENCH`` line each for the table in docs/performance.md).

    .venv/bin/python benchmarks/bench_snapshot.py [--copies 3] [--size 320x180]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _report  # noqa: E402

from madview.qa import snapshot  # noqa: E402
from madview.ship import load_ship  # noqa: E402

FLEET = ROOT / "assets" / "ships" / "R1"


def make_pack(top: Path, copies: int, size: str) -> tuple[Path, int]:
    """Copies of the demo fleet under top/Pack<k>/ and a SPEC over them; returns (spec, ships)."""
    views = [f'[defaults]\nsize = "{size}"\n']
    ships = 0
    for k in range(copies):
        dst = top / f"Pack{k}"
        shutil.copytree(FLEET, dst)
        for shp in sorted(dst.glob("*.shp")):
            ships += 1
            s = load_ship(shp)
            stem = f"p{k}-{shp.stem.lower()}"
            views.append(f'[[view]]\nname = "{stem}-rest"\nship = "{shp.relative_to(top).as_posix()}"\n')
            for a in s.mad.animations if s.mad else []:
                views.append(
                    f'[[view]]\nname = "{stem}-{a.name.lower()}"\nship = "{shp.relative_to(top).as_posix()}"\n'
                    f'anim = "{a.name}"\ntimes = [0, "middle", "end"]\n'
                )
    spec = top / "pack.toml"
    spec.write_text("\n".join(views))
    return spec, ships


def timed(fn):
    """(wall seconds, CPU seconds of this process and its finished workers, result)."""
    import os

    c0, t0 = os.times(), time.perf_counter()
    res = fn()
    c1, t1 = os.times(), time.perf_counter()
    cpu = sum(b - a for a, b in zip(c0[:4], c1[:4]))
    return t1 - t0, cpu, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--copies", type=int, default=3, help="copies of the 4-ship demo fleet (default 3: 12 ships)"
    )
    ap.add_argument("--size", default="320x180")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="madview-bench-snapshot-") as tmp:
        top = Path(tmp)
        spec_path, ships = make_pack(top, args.copies, args.size)
        spec = snapshot.load_spec(spec_path)
        n_views = len(spec.views)
        n_images = sum(len(v.shots) for v in spec.views)
        print(
            f"pack: {ships} ships, {n_views} views, {n_images} images at {args.size}; {_report.load_line()}"
        )
        runs = []
        t1, c1, _ = timed(lambda: snapshot.record(spec, top / "base1", jobs=1, progress=False))
        runs.append(("record, 1 process", t1, c1))
        t2, c2, _ = timed(lambda: snapshot.record(spec, top / "base2", jobs=2, progress=False))
        runs.append(("record, 2 processes", t2, c2))
        same = (top / "base1" / "manifest.json").read_bytes() == (
            top / "base2" / "manifest.json"
        ).read_bytes()
        for label, kw in (
            ("compare, 1 process", {"jobs": 1}),
            ("compare, 2 processes", {"jobs": 2}),
            ("compare --exact, 2 processes", {"jobs": 2, "exact": True}),
        ):
            t, c, res = timed(
                lambda kw=kw: snapshot.compare(spec, top / "base1", top / "fail", progress=False, **kw)
            )
            assert res.ok, snapshot.format_table(res)
            runs.append((label, t, c))
        hashes = top / "hashes"
        snapshot.record(spec, hashes, jobs=2, progress=False, hashes_only=True)
        kb = (hashes / "manifest.json").stat().st_size / 1024
        png_kb = sum(p.stat().st_size for p in (top / "base1").glob("*.png")) / 1024
        print(f"record --jobs 1 and --jobs 2 manifests identical: {same}")
        print(
            f"baselines: {png_kb:.0f} kB of PNGs + manifest; --hashes-only: {kb:.1f} kB "
            f"({kb / ships:.2f} kB a ship)"
        )
        print(
            f"{'run':32s} {'seconds':>8s} {'CPU s':>7s} {'views/s':>8s} {'images/s':>9s} {'300 ships':>10s}"
        )
        for label, t, c in runs:
            per_ship = t / ships
            print(
                f"{label:32s} {t:8.2f} {c:7.2f} {n_views / t:8.2f} {n_images / t:9.2f} {300 * per_ship / 60:8.1f} min"
            )
        anchor = {label: t for label, t, _ in runs}
        for label, t, _ in runs:
            base = anchor["record, 1 process"] if label.startswith("record") else anchor["compare, 1 process"]
            _report.bench(
                f"snapshot {label}",
                f"{n_views / t:.2f} views/s ({300 * t / ships / 60:.1f} min for 300 ships)",
                anchor=f"{n_views / base:.2f} views/s with 1 process",
                ratio=_report.times(base / t),
                group="snapshot",
            )


if __name__ == "__main__":
    main()
