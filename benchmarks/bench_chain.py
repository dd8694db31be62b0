"""Deep-hierarchy benchmark: ``madview export`` (.glb, .gltf), ``import``, ``info``, ``render``, ``check`` and ``pose`` of 2,000- and 20,000-deep chains.

The chains are made with the project's own ``.geo`` writer (the hostile-input tests' maker,
``tests/hostile/test_inputs.py``): N objects, each the child of the one before, one triangle
each. Every command runs in a fresh process (``python -m madview ...`` through ``cli.main``);
its wall time and its own peak resident memory (VmHWM) are printed, with the time per object and
the ratio of the two depths' times (linear: about 10x for 10x the objects). The memory bound is
issue 19's, 64 MB + 4 x the largest file read or written, on what the command uses for its input:
its peak minus its peak on a one-object chain (the interpreter, numpy and madview's modules, the
same for every input; docs/robustness.md says why). Figures only; asserts nothing.

    python benchmarks/bench_chain.py [--depths 2000,20000] [--out DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(REPO / "tests" / "hostile"))

import _report  # noqa: E402

#: every command timed; ``render`` writes a 1280x720 PNG with madview's defaults (Mesa's context
#: and framebuffers are in its one-object peak too)
COMMANDS = ("export .glb", "export .gltf", "import .glb", "info", "render", "check", "pose")

_CHILD = """
import sys
from madview import cli
rc = cli.main(sys.argv[1:])
for line in open("/proc/self/status"):
    if line.startswith("VmHWM:"):
        print("PEAK_KB", line.split()[1])
sys.exit(rc)
"""


def run(args: list[str]) -> tuple[float, float]:
    """(seconds, peak MB) of ``madview ARGS`` in a fresh process."""
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}
    t = time.perf_counter()
    p = subprocess.run(
        [sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, env=env, cwd=REPO
    )
    dt = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"madview {' '.join(args)} failed ({p.returncode}): {p.stderr.strip()[-500:]}")
    kb = [int(ln.split()[1]) for ln in p.stdout.splitlines() if ln.startswith("PEAK_KB")]
    return dt, kb[-1] / 1024 if kb else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--depths", default="2000,20000")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    from test_inputs import _chain  # the tests' deep-chain maker (the project's .geo writer)

    depths = [int(x) for x in a.depths.split(",") if x]
    out = a.out or Path(tempfile.mkdtemp(prefix="bench_chain_"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"python {sys.version.split()[0]}; {_report.load_line()}")
    print("one process per command; wall time and the process's peak resident memory (VmHWM):")
    print(
        f"  {'depth':>6} {'command':<14} {'s':>7} {'us/object':>10} {'peak MB':>8} {'bound MB':>9} {'file MB':>8}"
    )
    res: dict[tuple[int, str], tuple[float, float, float]] = {}
    for n in [1, *depths]:  # depth 1: each command's fixed runtime
        geo = out / f"Chain{n}.geo"
        geo.write_bytes(_chain(n))
        for what, args, made in (
            ("export .glb", ["export", geo, "-o", out / f"c{n}.glb", "--force"], [out / f"c{n}.glb"]),
            ("export .gltf", ["export", geo, "-o", out / f"c{n}.gltf", "--force"], [out / f"c{n}.gltf"]),
            ("import .glb", ["import", out / f"c{n}.glb", "-o", out / f"imp{n}", "--force"], []),
            ("info", ["info", geo], []),
            ("render", ["render", geo, "-o", out / f"r{n}.png", "--force"], [out / f"r{n}.png"]),
            ("check", ["check", geo], []),
            ("pose", ["pose", geo, "--time", "0"], []),
        ):
            dt, mb = run([str(x) for x in args])
            largest = max(f.stat().st_size for f in [geo, *made, *(out / f"imp{n}").rglob("*.geo")]) / 1e6
            bound = 64 + 4 * largest
            res[(n, what)] = (dt, mb, bound)
            print(
                f"  {n:>6} {what:<14} {dt:>7.2f} {dt / n * 1e6:>10.0f} {mb:>8.0f} {bound:>9.0f} {largest:>8.1f}"
            )
    if len(depths) >= 2:
        lo, hi = depths[0], depths[-1]
        for what in COMMANDS:
            t0, _m0, _b0 = res[(lo, what)]
            t1, m1, b1 = res[(hi, what)]
            base = res[(1, what)][1]
            grow = t1 / t0
            print(
                f"  {what}: {hi:,} deep takes {grow:.1f}x the time of {lo:,} deep ({hi / lo:.0f}x the objects)"
            )
            _report.bench(
                f"madview {what}, {hi:,}-deep object chain",
                f"{t1:.1f} s, {m1:.0f} MB ({m1 - base:.0f} MB over a one-object chain's {base:.0f})",
                anchor=f"{lo:,} deep: {t0:.2f} s",
                ratio=f"{grow:.1f}x the time for {hi / lo:.0f}x the depth",
                goal=f"linear in depth; memory <= 64 MB + 4x the largest file ({b1:.0f} MB)",
                holds=bool(grow <= 1.5 * hi / lo and m1 - base <= b1),
                group="deep hierarchies",
            )
    print(f"  files: {out}")


if __name__ == "__main__":
    main()
