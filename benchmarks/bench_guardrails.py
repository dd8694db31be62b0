"""Issue 26's guard rails: two checkouts of madview, timed against each other in one interleaved run.

"before" (a checkout and the Python that runs it, e.g. the commit before a change) and "after"
(by default the checkout this script is in, run by ``sys.executable``) are measured on the same
inputs, in fresh processes, with the checkout's own code first on PYTHONPATH and the checkout as
the working directory (``python -m`` puts the working directory first on ``sys.path``):

* ``png0``, ``png4``: Kestrel's first PNG, process start to exit: ``madview render Kestrel.shp
  --anim Wings_Open --time 0.75 --size 1280x720 -o OUT.png`` with ``--samples 0`` (no AA) and
  ``--samples 4`` (the default, 4x MSAA);
* ``check``: ``madview check`` over a 200-ship pack (50 copies of the demo fleet, each a pack of
  its own, as ``bench_check.py`` makes them), process start to exit, default ``--jobs``;
* ``snapshot``: ``madview snapshot record`` of the demo fleet (the four ships; one view per
  animation at 0, middle and end plus a rest view, 320x180, the SPEC ``bench_snapshot.py``
  writes), process start to exit;
* ``viewer``: the viewer's frame rate under a private Xvfb, 1280x720, panel shown, vsync off,
  Kestrel's longest clip looping, after 10 warm-up frames, as ``bench_viewer.py`` measures it
  (frames per second: higher is better, so its after/before ratio reads the other way);
* ``f3d``: f3d (PyPI) on the ``.glb`` that ``madview export`` writes for Kestrel, with madview's
  camera, as ``bench_export.py`` runs it, process start to exit, against ``png0`` (no AA on
  both sides: f3d's default): f3d's time over madview's must stay >= 2x for "after";
* ``big0``, ``big4``: the same render of a 1M-triangle ship (``benchmarks/big_ship.py``, made
  once for both sides), no AA and 4x MSAA: reported, no guard rail (the issue lets it get slower).

Each round runs every measure for both sides, who goes first alternating round by round, after
one untimed warm-up of each (page cache, bytecode caches: both sides cache bytecode in one
folder outside the checkouts, PYTHONPYCACHEPREFIX, so nothing is written into them). The table
gives each side's median of the rounds and its spread (+-half the range, max - min, over the
median), and after/before as the median of the round-by-round ratios (the two runs of a pair ran
back to back, so a load that drifts from round to round cancels). A time is "within 10 %" when
after/before <= 1.10, a frame rate when after/before >= 0.90; a verdict whose round-by-round
ratios spread by more than +-10 % is marked as within the noise. Before each timed run the
harness samples for a quarter second how many cores other processes use, and prints how busy the
machine was; ``--wait-idle S`` waits up to S seconds a run for them to use less than half a core.
Without ``--before`` only "after" is measured (what ``make bench`` runs). Figures only; the exit
status is 1 only when a run failed.

    python benchmarks/bench_guardrails.py --before DIR --before-python PY [--after DIR]
        [--after-python PY] [--rounds 5] [--wait-idle S] [--only png0,png4,check,snapshot,viewer,f3d,big0,big4]
        [--doc docs/performance.md]

``--doc FILE`` also puts the table (with a line naming the date, the commits and the load) between
FILE's ``<!-- guard-rails:begin -->`` and ``<!-- guard-rails:end -->`` markers.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import _report

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
SIZE = "1280x720"
ANIM, T = "Wings_Open", 0.75
CHECK_SHIPS = 200
VIEWER_SECONDS = 3.0
TIMEOUT = 600
DOC_BEGIN, DOC_END = "<!-- guard-rails:begin -->", "<!-- guard-rails:end -->"
MEASURES = ("png0", "png4", "check", "snapshot", "viewer", "f3d", "big0", "big4")
RUN_ORDER = ("png0", "f3d", "png4", "check", "snapshot", "viewer", "big0", "big4")
BIG_TRIANGLES = 1_000_000  # the synthetic ship the removed compiled layer was tuned to: reported, no guard rail  # f3d beside the PNG it is held to


@dataclass
class Side:
    name: str
    dir: Path
    python: Path
    failed: dict[str, str] = field(default_factory=dict)

    def env(self, ctx: Ctx) -> dict[str, str]:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(self.dir)] + [p for p in [env.get("PYTHONPATH")] if p])
        env.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's Python caches bytecode: so does each side
        env["PYTHONPYCACHEPREFIX"] = str(ctx.tmp / "pycache")
        if ctx.display:
            env["DISPLAY"] = ctx.display
        return env


@dataclass
class Ctx:
    tmp: Path
    fleet: Path  # a copy of the demo fleet's R1 folder: the same files for both sides
    display: str | None = None
    packs: list[Path] = field(default_factory=list)
    spec: Path | None = None
    glb: Path | None = None
    big: Path | None = None  # the 1M-triangle ship (benchmarks/big_ship.py), made once for both sides
    camera: str | None = None
    f3d_script: str | None = None
    f3d: Side | None = None  # the Python that has f3d (as a pseudo-side)
    wait_idle: float = 0.0  # seconds a run may wait for the machine to be quiet
    busy: list[float] = field(default_factory=list)  # cores other processes used just before each run


def busy_cores(interval: float = 0.25) -> float | None:
    """How many cores the machine's processes used over ``interval`` (this one sleeps meanwhile),
    from /proc/stat; None where there is none (not Linux)."""

    def sample() -> tuple[int, int]:
        with open("/proc/stat") as fh:
            v = [int(x) for x in fh.readline().split()[1:9]]
        return sum(v), v[3] + v[4]  # all, idle + iowait

    try:
        t0, i0 = sample()
        time.sleep(interval)
        t1, i1 = sample()
    except (OSError, ValueError):
        return None
    return (1 - (i1 - i0) / max(1, t1 - t0)) * (os.cpu_count() or 1)


def quiet_gate(ctx: Ctx) -> None:
    """Before a timed run: note how busy the machine is (a quarter of a second) and, with
    --wait-idle, wait (at most that long) until other processes use less than half a core."""
    end = time.perf_counter() + ctx.wait_idle
    while True:
        b = busy_cores()
        if b is None:
            return
        if b < 0.5 or time.perf_counter() >= end:
            ctx.busy.append(b)
            return


class RunError(Exception):
    pass


def run_timed(side: Side, ctx: Ctx, argv: list[str], tag: str) -> tuple[float, float, str]:
    """One fresh process of ``side``: (seconds from just before it starts to its exit, CPU seconds
    it and its children used, its stdout). Output goes to files (no pipe to drain while timing)."""
    log = ctx.tmp / "logs"
    log.mkdir(exist_ok=True)
    out_p, err_p = log / f"{side.name}-{tag}.out", log / f"{side.name}-{tag}.err"
    if not tag.endswith("warm"):
        quiet_gate(ctx)
    with out_p.open("wb") as out, err_p.open("wb") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(
            [str(side.python), *argv], cwd=side.dir, env=side.env(ctx), stdout=out, stderr=err
        )
        watchdog = threading.Timer(TIMEOUT, p.kill)  # a hung process ends the measure, not the run
        watchdog.start()
        try:
            _, status, usage = os.wait4(p.pid, 0)
        except BaseException:
            p.kill()
            p.wait()
            raise
        finally:
            watchdog.cancel()
        wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if wall >= TIMEOUT:
        raise RunError(f"killed after {TIMEOUT} s")
    text = out_p.read_text(errors="replace")
    if p.returncode != 0:
        msg = (err_p.read_text(errors="replace").strip() or text.strip())[-400:]
        raise RunError(f"rc={p.returncode}: {msg}")
    return wall, usage.ru_utime + usage.ru_stime, text


def side_call(sides: list[Side], ctx: Ctx, code: str, *args: str) -> tuple[str, str]:
    """Run ``code`` (python -c, with the side's benchmarks/ importable) under the first side it
    works for; returns (its stdout, the side's name). Used to prepare inputs, untimed."""
    errors = []
    for s in sides:
        pre = f"import sys; sys.path.insert(0, {str(s.dir / 'benchmarks')!r})\n"
        r = subprocess.run(
            [str(s.python), "-c", pre + code, *args],
            cwd=s.dir,
            env=s.env(ctx),
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
        )
        if r.returncode == 0:
            return r.stdout, s.name
        errors.append(f"{s.name}: {(r.stderr or r.stdout).strip()[-300:]}")
    raise RunError("; ".join(errors))


# ---- inputs ---------------------------------------------------------------------------------


def find_fleet(sides: list[Side]) -> Path:
    for s in sides:
        for cand in (s.dir / "assets" / "ships" / "R1", s.dir / "madview" / "assets" / "ships" / "R1"):
            if (cand / "Kestrel.shp").is_file():
                return cand
    raise SystemExit("bench_guardrails: no demo fleet (assets/ships/R1/Kestrel.shp) in either checkout")


def make_packs(ctx: Ctx, n: int) -> list[Path]:
    """``n`` ships as copies of the demo fleet, each copy a pack of its own (bench_check's layout)."""
    per = len(list(ctx.fleet.glob("*.shp")))
    packs = []
    for k in range((n + per - 1) // per):
        dst = ctx.tmp / "packs" / f"pack{k:03d}"
        shutil.copytree(ctx.fleet, dst / "R1")
        packs.append(dst)
    return packs


_SPEC = """
import bench_snapshot
from pathlib import Path
bench_snapshot.FLEET = Path(sys.argv[1])
spec, ships = bench_snapshot.make_pack(Path(sys.argv[2]), 1, "320x180")
print(spec)
"""

_EXPORT_CAMERA = """
from pathlib import Path
from madview.cli import main
Path(sys.argv[2]).unlink(missing_ok=True)  # a side tried before this one may have written it
rc = main(["export", sys.argv[1], "-o", sys.argv[2]])
if rc:
    raise SystemExit(rc)
from bench_export import madview_camera
print(madview_camera(Path(sys.argv[1]), sys.argv[3]))
"""

# bench_viewer.fps, for one ship, with the forwarders App may have dropped looked up on its state
_VIEWER = r"""
import sys, time
from madview.ui.app import App
ship, w, h, seconds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
app = App(ship, size=(w, h), vsync=False, watch=False, samples=None)
def api(name):
    f = getattr(app, name, None)
    return f if f is not None else getattr(app.state, name)
try:
    rows = api("animation_rows")()
    if rows:  # the longest clip, looping: the pose changes every frame
        longest = max(rows, key=lambda r: r.end - r.start)
        api("select_animation")(longest.name)
        api("set_loop_mode")("loop")
    app.run(max_frames=10)  # warm up (shaders, textures, first check)
    t0 = time.perf_counter()
    frames = 0
    while time.perf_counter() - t0 < seconds:
        app.frame()
        frames += 1
    print("FPS", frames / (time.perf_counter() - t0), flush=True)
finally:
    app.close()
"""


# ---- the measures: each returns (value, CPU seconds) -----------------------------------------


def m_png(samples: int, big: bool = False) -> Callable[[Side, Ctx, str], tuple[float, float]]:
    def run(side: Side, ctx: Ctx, tag: str) -> tuple[float, float]:
        png = ctx.tmp / f"{side.name}-{'big' if big else 'png'}{samples}.png"
        png.unlink(missing_ok=True)
        ship = ctx.big if big else ctx.fleet / "Kestrel.shp"
        assert ship is not None
        argv = ["-m", "madview", "render", str(ship), "--anim", ANIM]
        argv += ["--time", str(T), "--size", SIZE, "--samples", str(samples), "-o", str(png)]
        wall, cpu, _ = run_timed(side, ctx, argv, tag)
        if not png.is_file():
            raise RunError(f"no PNG written ({png})")
        return wall, cpu

    return run


def m_check(side: Side, ctx: Ctx, tag: str) -> tuple[float, float]:
    wall, cpu, out = run_timed(side, ctx, ["-m", "madview", "check", *map(str, ctx.packs)], tag)
    if out.count(".shp") < CHECK_SHIPS:  # each ship's line names it (a sanity check, not a parse)
        raise RunError(f"check named fewer than {CHECK_SHIPS} .shp files: {out.strip()[-200:]}")
    return wall, cpu


def m_snapshot(side: Side, ctx: Ctx, tag: str) -> tuple[float, float]:
    assert ctx.spec is not None
    dst = ctx.tmp / f"{side.name}-snapshot"
    shutil.rmtree(dst, ignore_errors=True)
    wall, cpu, _ = run_timed(
        side, ctx, ["-m", "madview", "snapshot", "record", str(ctx.spec), "-o", str(dst)], tag
    )
    if not (dst / "manifest.json").is_file():
        raise RunError("snapshot record wrote no manifest.json")
    return wall, cpu


def m_viewer(side: Side, ctx: Ctx, tag: str) -> tuple[float, float]:
    w, h = SIZE.split("x")
    argv = ["-c", _VIEWER, str(ctx.fleet / "Kestrel.shp"), w, h, str(VIEWER_SECONDS)]
    _, cpu, out = run_timed(side, ctx, argv, tag)
    fps = next((float(ln.split()[1]) for ln in out.splitlines() if ln.startswith("FPS ")), None)
    if fps is None:
        raise RunError(f"the viewer printed no FPS: {out.strip()[-200:]}")
    return fps, cpu


def f3d_script(sides: list[Side]) -> tuple[str, str]:
    """bench_export.py's f3d script (``_F3D``) of the first side that has it, read without running
    the module: (the script, the side's name)."""
    for s in sides:
        try:
            tree = ast.parse((s.dir / "benchmarks" / "bench_export.py").read_text())
        except (OSError, SyntaxError):
            continue
        for node in tree.body:
            if (
                isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == "_F3D" for t in node.targets)
                and isinstance(node.value, ast.Constant)
                and isinstance(node.value.value, str)
            ):
                return node.value.value, s.name
    raise RunError("no side's benchmarks/bench_export.py has the f3d script (_F3D)")


def m_f3d(side: Side, ctx: Ctx, tag: str) -> tuple[float, float]:
    assert ctx.glb is not None and ctx.camera is not None and ctx.f3d_script is not None
    png = ctx.tmp / "f3d.png"
    png.unlink(missing_ok=True)
    argv = ["-c", ctx.f3d_script, str(ctx.glb), str(png), SIZE, ANIM, str(T), ctx.camera]
    wall, cpu, _ = run_timed(side, ctx, argv, tag)
    if not png.is_file():
        raise RunError("f3d wrote no PNG")
    return wall, cpu


@dataclass
class Measure:
    key: str
    label: str
    fn: Callable[[Side, Ctx, str], tuple[float, float]]
    higher_better: bool = False
    unit: str = "s"
    guard: bool = True  #: a guard rail (within 10 %); else only reported


MEASURE_TABLE = {
    "png0": Measure("png0", "Kestrel first PNG, no AA (start to exit)", m_png(0)),
    "png4": Measure("png4", "Kestrel first PNG, 4x MSAA (start to exit)", m_png(4)),
    "check": Measure("check", f"`check`, {CHECK_SHIPS}-ship pack (start to exit)", m_check),
    "snapshot": Measure("snapshot", "`snapshot record`, demo fleet (start to exit)", m_snapshot),
    "viewer": Measure("viewer", "viewer frame rate, Kestrel, Xvfb 1280x720", m_viewer, True, "fps"),
    "f3d": Measure("f3d", "f3d on Kestrel's .glb, no AA (start to exit)", m_f3d),
    "big0": Measure("big0", "1M-triangle ship first PNG, no AA (start to exit)", m_png(0, True), guard=False),
    "big4": Measure(
        "big4", "1M-triangle ship first PNG, 4x MSAA (start to exit)", m_png(4, True), guard=False
    ),
}

_BIG = """
import big_ship
print(big_ship.make_big_ship(sys.argv[1], int(sys.argv[2])))
"""


# ---- preparation -----------------------------------------------------------------------------


_DESCRIBE = """
import importlib.metadata as md, sys
import madview
print(madview.__file__)
print(sys.version.split()[0])
libs = []
for d in ("numpy", "moderngl", "glcontext", "glfw", "imgui-bundle", "Pillow"):
    try:
        libs.append(f"{d} {md.version(d)}")
    except md.PackageNotFoundError:
        pass
print(", ".join(libs))
"""


def describe(side: Side, ctx: Ctx) -> str:
    """Where the side's madview comes from (it must be its checkout), its commit, its kernels."""
    r = subprocess.run(
        [str(side.python), "-c", _DESCRIBE],
        cwd=side.dir,
        env=side.env(ctx),
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise SystemExit(
            f"bench_guardrails: {side.name}: {side.python} cannot import madview: {r.stderr[-300:]}"
        )
    where, version, libs = r.stdout.strip().split("\n")[:3]
    if not Path(where).resolve().is_relative_to(side.dir.resolve()):
        raise SystemExit(f"bench_guardrails: {side.name}: madview comes from {where}, not from {side.dir}")

    def git(*a: str) -> str:
        g = subprocess.run(["git", "-C", str(side.dir), *a], capture_output=True, text=True)
        return g.stdout.strip() if g.returncode == 0 else "?"

    dirty = git("status", "--porcelain", "--untracked-files=no")
    so = sorted(p.name.split(".")[0] for p in (side.dir / "madview").rglob("*.so"))
    return (
        f"{side.name}: {side.dir} at {git('rev-parse', '--short', 'HEAD')}"
        f"{' (uncommitted changes)' if dirty and dirty != '?' else ''}, python {version} ({side.python}; {libs}), "
        f"compiled modules: {', '.join(so) if so else 'none'}"
    )


def prepare(keys: list[str], sides: list[Side], ctx: Ctx) -> list[str]:
    """Make the inputs the measures need; returns the notes to print (and drops what cannot run)."""
    notes = []
    prefer = sides[::-1]  # "after" first: the generators of the checkout under test, else before's
    if "check" in keys:
        ctx.packs = make_packs(ctx, CHECK_SHIPS)
    if "big0" in keys or "big4" in keys:
        try:
            out, who = side_call(prefer, ctx, _BIG, str(ctx.tmp / "big"), str(BIG_TRIANGLES))
            ctx.big = Path(out.strip().splitlines()[-1])
            notes.append(f"{BIG_TRIANGLES:,}-triangle ship made by {who}'s benchmarks/big_ship.py: {ctx.big}")
        except RunError as e:
            keys[:] = [k for k in keys if k not in ("big0", "big4")]
            notes.append(f"1M-triangle ship: not measured ({e})")
    if "snapshot" in keys:
        try:
            out, who = side_call(prefer, ctx, _SPEC, str(ctx.fleet), str(ctx.tmp / "snap"))
            ctx.spec = Path(out.strip().splitlines()[-1])
            notes.append(f"snapshot SPEC written by {who}'s benchmarks/bench_snapshot.make_pack: {ctx.spec}")
        except RunError as e:
            keys.remove("snapshot")
            notes.append(f"snapshot: cannot write the SPEC ({e})")
    if "f3d" in keys:
        f3d = None
        for s in prefer:
            r = subprocess.run(
                [str(s.python), "-c", "import f3d; print(f3d.__version__)"], capture_output=True, text=True
            )
            if r.returncode == 0:
                f3d = Side("f3d", s.dir, s.python)
                notes.append(f"f3d {r.stdout.strip()} from {s.python}")
                break
        try:
            if f3d is None:
                raise RunError("no side's Python has f3d (pip install f3d)")
            ctx.glb = ctx.tmp / "Kestrel.glb"
            out, who = side_call(
                prefer, ctx, _EXPORT_CAMERA, str(ctx.fleet / "Kestrel.shp"), str(ctx.glb), SIZE
            )
            ctx.camera = out.strip().splitlines()[-1]
            json.loads(ctx.camera)
            ctx.f3d_script, who_s = f3d_script(prefer)
            ctx.f3d = f3d
            notes.append(
                f".glb and camera for f3d made by {who}'s `madview export` and bench_export.madview_camera; "
                f"f3d run by {who_s}'s bench_export._F3D"
            )
        except (RunError, ValueError, IndexError) as e:
            keys.remove("f3d")
            notes.append(f"f3d: not measured ({e})")
    if "viewer" in keys and not os.environ.get("DISPLAY"):
        if shutil.which("Xvfb") is None:
            keys.remove("viewer")
            notes.append("viewer: not measured (no DISPLAY and no Xvfb)")
    return notes


# ---- the run ---------------------------------------------------------------------------------


def spread(v: list[float]) -> float:
    return (max(v) - min(v)) / 2 / statistics.median(v) * 100 if v else float("nan")


def fmt(v: list[float], unit: str) -> str:
    if not v:
        return "—"
    m = statistics.median(v)
    return f"{m:.1f} fps ±{spread(v):.0f} %" if unit == "fps" else f"{m:.3f} s ±{spread(v):.0f} %"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", type=Path, help="the checkout to compare against (default: none)")
    ap.add_argument("--before-python", type=Path, help="its Python (default: DIR/.venv/bin/python)")
    ap.add_argument("--after", type=Path, default=REPO, help="the checkout under test (default: this one)")
    ap.add_argument("--after-python", type=Path, default=Path(sys.executable), help="its Python")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument(
        "--wait-idle",
        type=float,
        default=0.0,
        metavar="S",
        help="before each timed run wait up to S seconds for other processes to use < 0.5 core (default 0: off)",
    )
    ap.add_argument(
        "--only", default=",".join(MEASURES), help=f"comma-separated subset of {','.join(MEASURES)}"
    )
    ap.add_argument(
        "--doc",
        type=Path,
        metavar="FILE",
        help=f"also put the table into FILE between {DOC_BEGIN} and {DOC_END} (docs/performance.md)",
    )
    args = ap.parse_args(argv)
    keys = [k.strip() for k in args.only.split(",") if k.strip()]
    bad = [k for k in keys if k not in MEASURE_TABLE]
    if bad:
        ap.error(f"--only: unknown measure(s) {', '.join(bad)}; expected some of {', '.join(MEASURES)}")
    if "f3d" in keys and "png0" not in keys:
        keys.append("png0")  # f3d is held to madview's no-AA PNG
    sides = []
    if args.before is not None:
        bp = args.before_python or args.before / ".venv" / "bin" / "python"
        sides.append(Side("before", args.before.resolve(), bp.absolute()))
    sides.append(Side("after", args.after.resolve(), args.after_python.absolute()))
    if len(sides) == 2 and sides[0].dir == sides[1].dir:
        ap.error("--before and --after are the same checkout")
    started = time.perf_counter()
    xvfb = None
    with tempfile.TemporaryDirectory(prefix="bench_guardrails_") as tmp_s:
        tmp = Path(tmp_s)
        shutil.copytree(find_fleet(sides[::-1]), tmp / "fleet" / "R1")
        ctx = Ctx(tmp=tmp, fleet=tmp / "fleet" / "R1", display=os.environ.get("DISPLAY"))
        ctx.wait_idle = args.wait_idle
        headers = []
        for s in sides:
            d = describe(s, ctx)
            print(d)
            headers.append(d.split(", python")[0].replace(f"{s.dir} at ", f"`{s.dir.name}` at "))
        notes = prepare(keys, sides, ctx)
        try:
            if "viewer" in keys and not ctx.display:
                from bench_viewer import start_xvfb

                xvfb, ctx.display = start_xvfb()
                notes.append(f"viewer under a private Xvfb on {ctx.display}")
            for n in notes:
                print("  " + n)
            load_start = _report.load_line()
            print(f"{args.rounds} rounds; {load_start} at the start", flush=True)
            res = measure([k for k in RUN_ORDER if k in keys], sides, ctx, max(1, args.rounds))
        finally:
            if xvfb is not None:
                xvfb.terminate()
                xvfb.wait(5)
    load_end = _report.load_line()
    table = report(keys, sides, ctx, res, args.rounds)
    took = time.perf_counter() - started
    print(f"\n({load_end} at the end; the whole run took {took:.0f} s)")
    if args.doc is not None:
        stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
        busy = (
            f"; other processes used a median {statistics.median(ctx.busy):.1f} core(s)" if ctx.busy else ""
        )
        write_doc(
            args.doc,
            f"Measured {stamp} by `benchmarks/bench_guardrails.py --rounds {args.rounds}` "
            f"({took:.0f} s, {load_start} at the start{busy}): "
            + "; ".join(headers)
            + ". Each side: the median of the rounds ± half their range; after/before: the median of the "
            "round-by-round ratios (lower is faster; for fps higher is faster).",
            table,
        )
    return 1 if any(s.failed for s in sides) or (ctx.f3d and ctx.f3d.failed) else 0


def who(key: str, sides: list[Side], ctx: Ctx) -> list[Side]:
    if key == "f3d":
        return [ctx.f3d] if ctx.f3d else []
    return sides


Results = dict[tuple[str, str], list[tuple[float, float]]]


def measure(keys: list[str], sides: list[Side], ctx: Ctx, rounds: int) -> Results:
    res: Results = {}

    def attempt(k: str, s: Side, tag: str) -> tuple[float, float]:
        """One run; a failed run is tried once more (Xvfb refuses a connection now and then), and a
        second failure drops the measure for that side."""
        try:
            return MEASURE_TABLE[k].fn(s, ctx, tag)
        except RunError as e:
            print(f"  {s.name} {k} ({tag}) failed, trying once more: {e}", flush=True)
            return MEASURE_TABLE[k].fn(s, ctx, tag + "-again")

    for k in keys:  # warm-up: page cache, bytecode caches; a failure here drops the measure
        for s in who(k, sides, ctx):
            res[(k, s.name)] = []
            try:
                attempt(k, s, f"{k}-warm")
            except RunError as e:
                s.failed[k] = str(e)
                print(f"  {s.name} {k}: FAILED at warm-up: {e}", flush=True)
    for i in range(rounds):
        line = []
        for k in keys:
            order = who(k, sides, ctx)
            for s in order if i % 2 == 0 else order[::-1]:
                if k in s.failed:
                    continue
                try:
                    res[(k, s.name)].append(attempt(k, s, f"{k}-{i}"))
                    line.append(f"{k} {s.name} {res[(k, s.name)][-1][0]:.3g}")
                except RunError as e:
                    s.failed[k] = str(e)
                    print(f"  {s.name} {k}: FAILED in round {i + 1}: {e}", flush=True)
        print(f"  round {i + 1}: " + ", ".join(line), flush=True)
    return res


def _paired(a: list[float], b: list[float]) -> list[float]:
    """a/b round by round: each pair ran back to back, so a load that drifts between rounds cancels."""
    return [x / y for x, y in zip(a, b, strict=False)]


def _ratio(a: list[float], b: list[float]) -> float:
    """The median of the round-by-round ratios (nan without both)."""
    r = _paired(a, b)
    return statistics.median(r) if r else float("nan")


def _yes(ok: bool | None) -> str:
    return "—" if ok is None else "yes" if ok else "no"


def report(keys: list[str], sides: list[Side], ctx: Ctx, res: Results, rounds: int) -> list[str]:
    """Print the table and the details; returns the table's lines (with its footnote)."""
    table: list[str] = []

    def out(line: str) -> None:
        print(line)
        table.append(line)

    two = len(sides) == 2
    vals = {kn: [v for v, _ in r] for kn, r in res.items()}
    cpus = {kn: [c for _, c in r] for kn, r in res.items()}
    failed = {(k, s.name) for s in [*sides, *([ctx.f3d] if ctx.f3d else [])] for k in s.failed}
    print(
        f"\nguard rails, {rounds} rounds: each side's median ± half the range (max - min) over the median; "
        "after/before: the median of the round-by-round ratios (each pair ran back to back), for a time "
        "< 1 is faster, for the frame rate (fps) > 1 is faster; CPU: the same for the process's own CPU "
        "seconds (all threads and children)\n"
    )
    out("| measure | before | after | after/before | within 10 % | CPU after/before |")
    out("|---|---|---|---|---|---|")
    bench: list[dict] = []
    any_noisy = False
    for k in [k for k in MEASURES if k in keys and k != "f3d"]:
        m = MEASURE_TABLE[k]
        cells = [
            "FAILED" if (k, n) in failed else fmt(vals.get((k, n), []), m.unit) for n in ("before", "after")
        ]
        a, b = vals.get((k, "after"), []), vals.get((k, "before"), [])
        ratio = _ratio(a, b)
        ok = (ratio >= 0.9 if m.higher_better else ratio <= 1.1) if ratio == ratio and m.guard else None
        r_s = (f"{ratio:.2f}" + (" (fps)" if m.higher_better else "")) if ratio == ratio else "—"
        cpu = _ratio(cpus.get((k, "after"), []), cpus.get((k, "before"), []))
        cpu_s = f"{cpu:.2f}" if cpu == cpu and not m.higher_better else "—"
        noisy = ok is not None and spread(_paired(a, b)) > 10
        any_noisy = any_noisy or noisy
        verdict = f"{_yes(ok)}{'*' if noisy else ''}" if m.guard else "no guard rail"
        out(f"| {m.label} | {cells[0]} | {cells[1]} | {r_s} | {verdict} | {cpu_s} |")
        if a:
            bench.append(
                dict(
                    what=f"guard rail: {m.label}" if m.guard else m.label,
                    figure=fmt(a, m.unit),
                    anchor=f"the checkout before: {fmt(b, m.unit)}" if b else "",
                    ratio=f"{r_s} after/before" if b else "",
                    goal="within 10 % of the checkout before" if two and m.guard else "",
                    holds=ok,
                )
            )
    if "f3d" in keys:
        f = vals.get(("f3d", "f3d"), [])
        rat = {n: _ratio(f, vals.get(("png0", n), [])) for n in ("before", "after")}
        cell = {n: f"{r:.2f}x" if r == r else "—" for n, r in rat.items()}
        a_ok = rat["after"] >= 2.0 if rat["after"] == rat["after"] else None
        rr = rat["after"] / rat["before"]
        out(
            f"| f3d's time / madview render's, Kestrel, no AA both (f3d: {fmt(f, 's')}) | {cell['before']} | "
            f"{cell['after']} | {f'{rr:.2f}' if rr == rr else '—'} | after >= 2x: {_yes(a_ok)} | — |"
        )
        if a_ok is not None:
            bench.append(
                dict(
                    what="guard rail: madview render vs f3d, Kestrel, no AA on both, start to exit",
                    figure=fmt(vals[("png0", "after")], "s"),
                    anchor=f"f3d: {fmt(f, 's')}",
                    ratio=_report.times(rat["after"]),
                    goal=">= 2x faster than f3d",
                    holds=a_ok,
                )
            )
    if any_noisy:
        out("")
        out(
            "\\* the round-by-round ratios spread by more than ±10 %: the verdict is within the noise "
            "(rerun with more --rounds, or on a quieter machine)"
        )
    print()
    for row in bench:
        _report.bench(**row, group="guard rails")
    if ctx.busy:
        b = sorted(ctx.busy)
        print(
            f"\nbusy before each timed run (cores other processes used, of {os.cpu_count()}; --wait-idle "
            f"{ctx.wait_idle:g} s): median {statistics.median(b):.2f}, max {b[-1]:.2f}; "
            f"{sum(x >= 0.5 for x in b)} of {len(b)} runs started with >= 0.5 core busy"
        )
    print("\nper round (value / CPU s):")
    for (k, n), r in res.items():
        u = " fps" if MEASURE_TABLE[k].unit == "fps" else " s"
        print(f"  {k:8s} {n:6s} " + "  ".join(f"{v:.3f}{u} / {c:.2f}" for v, c in r))
    if two:
        print("noise check: after/before round by round, ± their spread; the ratio of the medians; min/min:")
        for k in [k for k in MEASURES if k in keys and k != "f3d"]:
            a, b = vals.get((k, "after"), []), vals.get((k, "before"), [])
            if not a or not b:
                continue
            pairs = _paired(a, b)
            best = max(a) / max(b) if MEASURE_TABLE[k].higher_better else min(a) / min(b)
            print(
                f"  {k:8s} " + " ".join(f"{p:.2f}" for p in pairs) + f" (±{spread(pairs):.0f} %); "
                f"median/median {statistics.median(a) / statistics.median(b):.2f}; "
                f"{'max/max' if MEASURE_TABLE[k].higher_better else 'min/min'} {best:.2f}"
            )
    for s in [*sides, *([ctx.f3d] if ctx.f3d else [])]:
        for k, e in s.failed.items():
            print(f"  FAILED {s.name} {k}: {e}")
    return table


def write_doc(doc: Path, header: str, table: list[str]) -> None:
    """Put the table between docs/performance.md's guard-rails markers (nothing else changes)."""
    text = doc.read_text()
    i, j = text.find(DOC_BEGIN), text.find(DOC_END)
    if i < 0 or j < i:
        raise SystemExit(f"bench_guardrails: {doc}: no {DOC_BEGIN} ... {DOC_END} markers")
    doc.write_text(text[: i + len(DOC_BEGIN)] + "\n" + "\n".join([header, "", *table]) + "\n" + text[j:])
    print(f"wrote the table into {doc}")


if __name__ == "__main__":
    raise SystemExit(main())
