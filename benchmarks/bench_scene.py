"""Benchmark building draw data for big meshes: ``SceneData.from_geo`` through the compiled scene kernel
(``madview/_scene_c.pyx``) against its numpy path, on the same GEO, in the same run.

The ships are the benchmarks' big ships (``benchmarks/big_ship.py``: the demo fighter subdivided to
50k, 200k and 1M triangles, every material smooth; ``--big``), made in a temporary folder. Every
timed run is a fresh process, as in ``madview render``: it loads the ship, makes its textures, then
times one ``from_geo`` (objects, materials, every object's validated, merged, indexed meshes: what
the renderer uploads), with ``MADVIEW_SCENE=numpy`` for the numpy path. A first call in a process
pays for fresh memory and cold caches, which repeated calls in one process would hide. The two
paths alternate run by run (who goes first alternates) after one untimed warm-up each; the medians
are compared (the ratio is the numpy path's time over the kernel's), and in this process both
paths' scenes are checked equal (warnings, meshes, every vertex, normal, UV and index).

The scene step is a part of ``madview render``'s first PNG, whose goal (3x faster than f3d,
issue 18) is measured whole by ``bench_export.py``; the goal column here is only that the kernel
builds the same scene as the numpy path. (An earlier round gave the step budgets of its own,
5/10/50 ms at 50k/200k/1M triangles, derived from that goal's figures at the time; they are no
longer printed.) Figures only; asserts nothing.

    python benchmarks/bench_scene.py [--runs 7] [--big 50000,200000,1000000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the madview CLI runs (before numpy is imported)

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _report  # noqa: E402
import big_ship  # noqa: E402


def _label(n: int) -> str:
    return f"{n // 1000}k" if n < 1_000_000 else f"{n / 1e6:g}M"


CHILD = """
import os, sys, time
from madview import model
from madview.ship import load_ship
ship = load_ship(sys.argv[1])
tex = model.team_textures(ship.textures, model.DEFAULT_BASE_COLOR, model.DEFAULT_STRIPE_COLOR,
                          ship.base_scalar, ship.stripe_scalar)
model._scene_kernel()  # (the extension's import is start-up, not the scene step)
t = time.perf_counter()
model.SceneData.from_geo(ship.geo, tex, order=[int(i) for i in ship.geo_index] or None,
                         warn_missing_textures=False)
print(time.perf_counter() - t, model.KERNEL)
"""


def cold(shp: Path, path: str) -> float:
    """Seconds of one from_geo in a fresh process (after loading the ship), through ``path``."""
    env = dict(
        os.environ, MADVIEW_SCENE=path, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")
    )
    r = subprocess.run(
        [sys.executable, "-c", CHILD, str(shp)], env=env, capture_output=True, text=True, check=True
    )
    secs, kernel = r.stdout.split()
    assert kernel == path, (kernel, path)
    return float(secs)


def build(fn, geo):
    from madview import model

    saved, model._object_fn = model._object_fn, fn
    try:
        t = time.perf_counter()
        scene = model.SceneData.from_geo(geo)
        return time.perf_counter() - t, scene
    finally:
        model._object_fn = saved


def same_scene(a, b) -> bool:
    if a.warnings != b.warnings or len(a.meshes) != len(b.meshes):
        return False
    for x, y in zip(a.meshes, b.meshes):
        if (x.object, x.material) != (y.object, y.material):
            return False
        for f in ("vertices", "vertex_normals", "vertex_uvs", "indices"):
            if getattr(x, f).tobytes() != getattr(y, f).tobytes():
                return False
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--big", default="50000,200000,1000000", help="triangle counts of the big ships")
    args = ap.parse_args(argv)
    from madview import model
    from madview.ship import load_ship

    if model.KERNEL != "cython":
        print("the compiled scene kernel is not built (python setup.py inplace): nothing to compare")
        return 1
    sizes = [int(s) for s in args.big.split(",") if s.strip()]
    rows = []
    with tempfile.TemporaryDirectory(prefix="madview-bench-scene-") as tmp:
        for n in sizes:
            shp = big_ship.make_big_ship(Path(tmp), n)
            geo = load_ship(shp).geo
            paths = {"numpy": model._object_numpy, "cython": model._object_kernel}
            scenes = {name: build(fn, geo)[1] for name, fn in paths.items()}
            ok = same_scene(scenes["numpy"], scenes["cython"])
            scene = scenes["cython"]
            del scenes, geo
            times: dict[str, list[float]] = {"numpy": [], "cython": []}
            for name in paths:
                cold(shp, name)  # warm-up: page cache, bytecode
            for r in range(args.runs):
                for name in ("numpy", "cython") if r % 2 == 0 else ("cython", "numpy"):
                    times[name].append(cold(shp, name))
            rows.append((n, scene.triangle_count, scene.unique_vertex_count, times, ok))
            del scene
    print(
        f"SceneData.from_geo on the big ships, one call in a fresh process (ship loaded), median of "
        f"{args.runs} runs each, alternating; {_report.load_line()}"
    )
    print(
        f"{'ship':<8} {'triangles':>10} {'vertices':>9} {'numpy ms':>9} {'kernel ms':>10} {'ratio':>7}  same"
    )
    for n, tris, verts, times, ok in rows:
        t_np = statistics.median(times["numpy"]) * 1e3
        t_c = statistics.median(times["cython"]) * 1e3
        print(
            f"Big{_label(n):<5} {tris:>10,} {verts:>9,} {t_np:9.1f} {t_c:10.1f} {t_np / t_c:6.1f}x  {'yes' if ok else 'NO'}"
        )
        _report.bench(
            f"scene step (`SceneData.from_geo`), Big{_label(n)} ({tris:,} triangles)",
            f"{t_c:.1f} ms",
            f"numpy path: {t_np:.1f} ms",
            _report.times(t_np / t_c),
            "the same scene as the numpy path",
            ok,
            group="scene",
        )
    return 0 if all(r[4] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
