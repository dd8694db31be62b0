"""Benchmark of madview.anim: one full pose and a batch of poses, against a plain Python loop.

A synthetic .mad of 200 tracks (built in memory) drives 200 mesh objects in a
5-level hierarchy. Timed:

* one full pose: ``Rig.pose`` (all 200 tracks, six channels, local and world
  matrices), median over many runs;
* a batch of 1,000 times: ``Rig.pose_batch`` (world matrices (1000, 200, 4, 4));
* the same work as a straightforward per-track, per-channel Python loop of the
  same formulas (segment search by the game's rule, TCB Hermite, Euler
  matrix, parent @ local), run on a subset of the batch's times and scaled
  per pose (``--loop-times`` sets the subset; ``--loop-times 1000`` runs it all).

Targets: one pose <= 0.2 ms; batch >= 50x faster than the loop. Nothing is
asserted: the figures are printed.

    .venv/bin/python benchmarks/bench_anim.py [--tracks 200] [--keys 40] [--batch 1000]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _report  # noqa: E402

from madview.anim.pose import Rig  # noqa: E402
from madview.anim.tcb import evaluate  # noqa: E402
from madview.formats.mad import MadAnimation, MadFile, MadTrack  # noqa: E402


def synthetic_mad(
    n_tracks: int = 200, n_real: int = 40, fps: float = 30.0, seed: int = 1, jitter: bool = False
) -> MadFile:
    """Three animations of the same key layout; every track takes part in all of them.

    ``jitter``: each track's keys between the animations' first and last keys move by a
    different fraction of a frame, so the tracks share no key times (the segment lookup table
    then grows with the track count, as in a big real file)."""
    rng = np.random.default_rng(seed)
    f32 = np.float32
    per = n_real // 3
    frames = np.arange(n_real, dtype=np.int64) * 3
    times = frames.astype(f32) / f32(fps)
    # windows: [0, per-1], [per, 2per-1], [2per, n_real-1] in key indices
    bounds = [(0, per - 1), (per, 2 * per - 1), (2 * per, n_real - 1)]
    anims = [
        MadAnimation(f"Anim{i}", float(times[a]), float(times[b]), 1 if i == 2 else 0)
        for i, (a, b) in enumerate(bounds)
    ]
    last_end = f32(anims[-1].end)
    tracks = []
    bound_keys = np.zeros(n_real, bool)
    bound_keys[[k for ab in bounds for k in ab]] = True
    for t in range(n_tracks):
        tt = times
        if jitter:
            tt = np.where(bound_keys, times, times + f32(0.04 * ((t * 0.6180339887) % 1.0) / fps * 3)).astype(
                f32
            )
        full_t = np.concatenate([[f32(-1)], tt, [f32(last_end + f32(1))]]).astype(f32)
        v = rng.uniform(-1, 1, (n_real, 6)).astype(f32)
        tcb = rng.uniform(-0.5, 0.5, (n_real, 3)).astype(f32)
        full_v = np.concatenate([v[:1], v, v[-1:]])
        full_tcb = np.concatenate([tcb[:1], tcb, tcb[-1:]])
        tracks.append(MadTrack(f"Obj{t}", 0b111, full_t, full_tcb, full_v))
    return MadFile(anims, tracks, fps=fps)


def hierarchy(n: int, depth: int = 5) -> np.ndarray:
    """Preorder parents: 4 roots, each a chain of subtrees ``depth`` deep."""
    parents = np.full(n, -1, np.int64)
    per_level = max(1, n // depth)
    for i in range(n):
        level = min(i // per_level, depth - 1)
        if level > 0:
            parents[i] = (level - 1) * per_level + (i % per_level)
    return parents


# ------------------------------------------------------------- the plain loop
def loop_channel(times, values, tcb, n, k0, tau, ch):
    k = k0
    while k + 1 < n and tau > times[k + 1]:
        k += 1
    if k < 1 or k > n - 3:
        return float(values[max(n - 2, 0)][ch])
    T = times
    P = values
    L = T[k + 1] - T[k]
    s = (tau - T[k]) / L
    h2 = 3 * s * s - 2 * s * s * s
    h1 = 1 - h2
    h3 = s * s * s - 2 * s * s + s
    h4 = s * s * s - s * s
    a0 = L / (T[k + 1] - T[k - 1])
    a1 = L / (T[k + 2] - T[k])
    t0, c0, b0 = tcb[k]
    t1, c1, b1 = tcb[k + 1]
    A0 = (1 - t0) * (1 + c0) * (1 + b0)
    B0 = (1 - t0) * (1 - c0) * (1 - b0)
    A1 = (1 - t1) * (1 - c1) * (1 + b1)
    B1 = (1 - t1) * (1 + c1) * (1 - b1)
    D = P[k + 1][ch] - P[k][ch]
    return (
        h1 * P[k][ch]
        + h2 * P[k + 1][ch]
        + h3 * a0 * (A0 * (P[k][ch] - P[k - 1][ch]) + B0 * D)
        + h4 * a1 * (A1 * D + B1 * (P[k + 2][ch] - P[k + 1][ch]))
    )


def loop_matrix(c):
    x, y, z, h, p, b = c
    ch, sh, cp, sp, cb, sb = math.cos(h), math.sin(h), math.cos(p), math.sin(p), math.cos(b), math.sin(b)
    return [
        [cp * cb, -sp, -cp * sb, y],
        [ch * sp * cb + sh * sb, ch * cp, sh * cb - ch * sp * sb, z],
        [ch * sb - sh * sp * cb, -sh * cp, sh * sp * sb + ch * cb, -x],
        [0.0, 0.0, 0.0, 1.0],
    ]


def matmul4(a, b):
    return [[sum(a[i][m] * b[m][j] for m in range(4)) for j in range(4)] for i in range(4)]


def loop_pose(py_tracks, start, tau, parents):
    local = []
    for times, values, tcb, n in py_tracks:
        k0 = times.index(start)
        ch = [loop_channel(times, values, tcb, n, k0, tau, c) for c in range(6)]
        local.append(loop_matrix(ch))
    world = []
    for i, m in enumerate(local):
        world.append(m if parents[i] < 0 else matmul4(world[parents[i]], m))
    return world


def median_time(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tracks", type=int, default=200)
    ap.add_argument("--keys", type=int, default=40, help="real keys per track")
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--loop-times", type=int, default=50, help="times the Python loop runs (scaled per pose)")
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument(
        "--sweep", default="100,1000,10000", help="track counts for the no-cliff sweep ('' for none)"
    )
    a = ap.parse_args(argv)

    mad = synthetic_mad(a.tracks, a.keys)
    parents = hierarchy(a.tracks)
    rest = np.tile(np.eye(4, dtype=np.float32), (a.tracks, 1, 1))
    rig = Rig(mad, [t.name for t in mad.tracks], parents, rest)
    anim = 1
    an = mad.animations[anim]
    rng = np.random.default_rng(7)
    taus = rng.uniform(an.start, an.end, a.batch).astype(np.float32)
    tau = float(taus[0])

    rig.pose(anim, tau)  # warm the caches (segment table of this start time)
    rig.pose_batch(anim, taus[:4])
    t_eval = median_time(lambda: evaluate(rig.tracks, an.start, tau, anim), a.repeat)
    t_pose = median_time(lambda: rig.pose(anim, tau), a.repeat)
    t_batch = median_time(lambda: rig.pose_batch(anim, taus), max(5, a.repeat // 200))

    py_tracks = [
        (
            [float(x) for x in t.times],
            t.values.astype(float).tolist(),
            t.tcb.astype(float).tolist(),
            len(t.times),
        )
        for t in mad.tracks
    ]
    start = float(np.float32(an.start))
    plist = parents.tolist()
    nloop = max(1, min(a.loop_times, a.batch))
    t0 = time.perf_counter()
    loop_world = [loop_pose(py_tracks, start, float(x), plist) for x in taus[:nloop]]
    t_loop_per = (time.perf_counter() - t0) / nloop

    # the two agree (float32 vs float64: loose tolerance)
    w = rig.pose_batch(anim, taus[:nloop])
    err = float(np.abs(w - np.asarray(loop_world, np.float64)).max())

    t_batch_per = t_batch / a.batch
    print(
        f"madview.anim benchmark: {a.tracks} tracks x {a.keys + 2} keys, {a.tracks} objects in "
        f"{len(rig.levels) + 1} levels, numpy {np.__version__}"
    )
    print(f"  evaluate (splines only), one time : {t_eval * 1e3:8.4f} ms")
    print(f"  one full pose (splines+world)     : {t_pose * 1e3:8.4f} ms   (target <= 0.2 ms)")
    print(
        f"  batch of {a.batch} poses               : {t_batch * 1e3:8.3f} ms   "
        f"({t_batch_per * 1e6:.2f} us per pose)"
    )
    print(
        f"  Python loop, per pose ({nloop} run)   : {t_loop_per * 1e3:8.3f} ms   "
        f"(x{a.batch}: {t_loop_per * a.batch:.2f} s)"
    )
    print(f"  speed-up batch vs loop            : {t_loop_per / t_batch_per:8.1f}x   (target >= 50x)")
    print(f"  speed-up one pose vs loop         : {t_loop_per / t_pose:8.1f}x")
    print(f"  max |batch - loop| over {nloop} poses : {err:.2e}")
    _report.bench(
        f"one full pose, {a.tracks} tracks + world matrices",
        f"{t_pose * 1e3:.3f} ms",
        "",
        "",
        "<= 0.2 ms",
        t_pose <= 0.2e-3,
        group="animation",
    )
    _report.bench(
        f"{a.batch} poses in one batch ({a.tracks} tracks)",
        f"{t_batch * 1e3:.1f} ms",
        f"per-track, per-channel Python loop: {t_loop_per * a.batch:.2f} s",
        f"{t_loop_per / t_batch_per:.0f}x faster",
        ">= 50x faster",
        t_loop_per / t_batch_per >= 50,
        group="animation",
    )

    # no cliff with the track count: tracks that share no key times (the lookup table grows as
    # tracks x distinct times and is dropped past TABLE_LIMIT); per-track cost against 100 tracks
    sweep = [int(x) for x in a.sweep.split(",") if x.strip()]
    if sweep:
        print("  pose time against the track count (tracks share no key times):")
        per = {}
        for n in sweep:
            m = synthetic_mad(n, a.keys, jitter=True)
            r = Rig(
                m, [t.name for t in m.tracks], hierarchy(n), np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
            )
            an_ = m.animations[anim]
            tau_ = float(np.float32((an_.start + an_.end) / 2))
            r.pose(anim, tau_)
            tp = median_time(lambda r=r, tau_=tau_: r.pose(anim, tau_), max(5, 20000 // n))
            per[n] = tp / n
            table = r.tracks.start_table(an_.start).table is not None
            print(
                f"    {n:>6} tracks: {tp * 1e3:8.3f} ms  ({tp / n * 1e6:.2f} us per track, "
                f"{'lookup table' if table else 'no table: vectorised search'})"
            )
        lo, hi = sweep[0], sweep[-1]
        ratio = per[hi] / per[lo]
        print(f"  per-track cost at {hi} tracks / at {lo}: {ratio:.2f}")
        _report.bench(
            f"pose cost per track, {hi:,} vs {lo} tracks (no shared key times)",
            f"{per[hi] * 1e6:.2f} us/track at {hi:,}",
            f"{per[lo] * 1e6:.2f} us/track at {lo}",
            f"{ratio:.2f}x",
            "no cliff (<= 2x)",
            ratio <= 2.0,
            group="animation",
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
