"""``madview check`` on many ships: 2 worker processes against 1, and where the time goes.

Makes ``--ships`` ships (default 200) in a temporary folder: copies of the demo fleet's ships,
each copy a pack of its own (``packNNN/R1/...``), then times ``check_report`` over all of them
with ``jobs=1`` and with ``jobs=2``, interleaved for ``--rounds`` rounds (who goes first
alternates), and prints the medians, the ratio, and the CPU seconds each run used (this
process and its workers) against its wall time: with 2 workers the CPU/wall figure says how
much of two cores the machine actually gave. Finally a profile of one ship's check.

    python benchmarks/bench_check.py [--ships 200] [--rounds 3]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _report  # noqa: E402


def make_fleet(out: Path, n: int) -> list[Path]:
    src = REPO / "assets" / "ships"
    if not (src / "R1").is_dir():
        from tools import demo_fleet

        demo_fleet.generate(out / "_fleet")
        src = out / "_fleet"
    per = len(list((src / "R1").glob("*.shp")))
    packs = []
    for k in range((n + per - 1) // per):
        dst = out / f"pack{k:03d}"
        shutil.copytree(src / "R1", dst / "R1")
        packs.append(dst)
    return packs


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _autogroup() -> str:
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip()
    except OSError:
        return "?"


def timed(paths, jobs: int) -> tuple[float, float, int]:
    from madview.qa.check import check_report

    c0, t0 = _cpu(), time.perf_counter()
    res = check_report(paths, jobs=jobs, progress=False)
    wall = time.perf_counter() - t0
    return wall, _cpu() - c0, sum(1 for c in res if c.kind == "ship")


def _spin(seconds: float) -> None:
    """Busy CPU for about ``seconds`` of CPU time (Python work, no I/O)."""
    end = time.process_time() + seconds
    x = 0
    while time.process_time() < end:
        for i in range(10_000):
            x += i * i


def capacity(seconds: float = 1.0) -> float:
    """How many cores this process tree gets: the wall time of one busy process against two at once
    (each ``seconds`` of CPU). 2.0 = two free cores; 1.0 = two processes share one core's worth."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as ex:
        list(ex.map(_spin, [0.05, 0.05]))  # workers up
        t0 = time.perf_counter()
        list(ex.map(_spin, [seconds]))
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        list(ex.map(_spin, [seconds, seconds]))
        two = time.perf_counter() - t0
    return 2 * one / two


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ships", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_check_") as tmp:
        packs = make_fleet(Path(tmp), args.ships)
        paths = [str(p) for p in packs]
        print(
            f"madview check on {len(packs)} packs of the demo fleet; {os.cpu_count()} CPUs; "
            f"{_report.load_line()} at the start"
        )
        timed(paths[:2], 1)  # warm: imports, page cache
        runs: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
        n_ships = 0
        for i in range(args.rounds):
            for jobs in (1, 2) if i % 2 == 0 else (2, 1):
                wall, cpu, n_ships = timed(paths, jobs)
                runs[jobs].append((wall, cpu))
                print(
                    f"  round {i + 1}, {jobs} worker(s): {wall:6.2f} s wall, {cpu:6.2f} s CPU "
                    f"({cpu / wall:.2f} cores busy)"
                )
        w1 = statistics.median(w for w, _ in runs[1])
        w2 = statistics.median(w for w, _ in runs[2])
        c1 = statistics.median(c for _, c in runs[1])
        c2 = statistics.median(c for _, c in runs[2])
        ratio = w1 / w2
        print(
            f"{n_ships} ships: 1 worker {w1:.2f} s ({w1 / n_ships * 1e3:.1f} ms a ship), 2 workers {w2:.2f} s: "
            f"{ratio:.2f}x; CPU per run {c1:.2f} s vs {c2:.2f} s (2 workers' CPU/wall: {c2 / w2:.2f} of 2 cores)"
        )
        cap = capacity()
        print(f"  ({_report.load_line()} at the end)")
        print(
            f"machine capacity: two busy processes ran {cap:.2f}x as fast as one (2.00 = two free cores). "
            "The kernel shares CPU between sessions (sched_autogroup_enabled="
            f"{_autogroup()}), so a session's workers split its share instead of adding to it."
        )
        _report.bench(
            f"`madview check`, {n_ships} ships, 2 workers",
            f"{w2:.2f} s ({c2 / w2:.2f} cores busy)",
            f"1 worker: {w1:.2f} s; two busy processes vs one on this machine now: {cap:.2f}x",
            f"{ratio:.2f}x faster",
            ">= 1.7x faster (2 vs 1)",
            ratio >= 1.7,
            group="check",
        )
        # where one ship's check goes
        from madview.qa.check import check_ship

        shp = next(Path(paths[0]).rglob("*.shp"))
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(5):
            check_ship(str(shp))
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("cumulative").print_stats(12)
        print(f"profile of check_ship({shp.name}) x5, by cumulative time:")
        print("\n".join("  " + ln for ln in s.getvalue().splitlines() if ln.strip())[:3000])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
