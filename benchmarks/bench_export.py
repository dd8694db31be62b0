"""Export benchmark: glTF export time and file size per demo ship; f3d vs madview render on one frame.

Prints, per ship: triangles, animations and keys, the median milliseconds of ``export_gltf``
(ship already loaded; SceneData, sampling every animation through ``scenario.frames``, the glTF
JSON and buffer written by ``madview.export.gltf``) over ``--repeat`` runs, the ``.glb`` size and
the ``.gltf`` + side files size, and the wall time of a whole ``madview export`` process.

Then, in the same run, one frame (``Wings_Open`` at 0.75 s, ``--size``, default 1280x720) of the
demo fighter (Kestrel, 1.7k triangles) and of big ships made at benchmark time by
``benchmarks/big_ship.py`` (50k, 200k, 1M triangles; ``--big``), each tool in a fresh process:

* **f3d** (PyPI ``f3d``, headless EGL) on the ``.glb`` that ``madview export`` writes for the
  ship: the file added, the animation time set, madview render's default camera (turned into
  glTF's frame), one frame rendered and saved as PNG, nothing more;
* **madview render** ``SHIP --anim Wings_Open --time 0.75 -o PNG``, with its default 4x MSAA and
  with ``--samples 0`` (no anti-aliasing, like f3d's default).

Both are timed the same way: from just before the process is started to the moment the PNG
is written (a time stamp the process prints right after writing it), and also to its exit;
peak memory is the process's own maximum resident set (VmHWM). The two alternate round by
round (who goes first alternates) after one untimed warm-up each (page cache, bytecode
caches), and the medians are compared: the ratio is f3d's time over madview's.

Both PNGs are kept in ``--out`` (default a temporary folder, printed) to look at side by side.
Figures only; asserts nothing.

    python benchmarks/bench_export.py [--repeat 3] [--rounds 5] [--big 50000,200000,1000000] [--size 1280x720]
                                      [--no-export] [--out DIR] [SHIP.shp ...]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _report  # noqa: E402

FIGHTER = "Kestrel"
POSE_ANIM, POSE_T = "Wings_Open", 0.75


def demo_ships(tmp: Path) -> list[Path]:
    ships = sorted((REPO / "assets" / "ships" / "R1").glob("*.shp"))
    if ships:
        return ships
    from tools import demo_fleet as demo

    demo.generate(tmp / "fleet")
    return sorted((tmp / "fleet" / "R1").glob("*.shp"))


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _kib(n: int) -> str:
    return f"{n / 1024:.0f} KiB"


def bench_exports(ships: list[Path], out: Path, repeat: int) -> Path | None:
    from madview.export.gltf import export_gltf
    from madview.ship import load_ship

    print(f"glTF export, median of {repeat} (ship loaded; export_gltf writes the file):")
    print(
        f"  {'ship':<10} {'tris':>6} {'anims':>5} {'keys':>5} {'export ms':>10} {'.glb':>9} "
        f"{'.gltf+side':>11} {'madview export (process)':>25}"
    )
    fighter = None
    for sp in ships:
        ship = load_ship(sp)
        glb = out / f"{sp.stem}.glb"
        times = []
        res = None
        for _ in range(repeat + 1):  # the first run warms imports and caches
            t0 = time.perf_counter()
            res = export_gltf(ship, glb, force=True)
            times.append((time.perf_counter() - t0) * 1000)
        ms = statistics.median(times[1:])
        gl = export_gltf(ship, out / f"{sp.stem}.gltf", force=True)
        t0 = time.perf_counter()
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "madview",
                "export",
                str(sp),
                "-o",
                str(out / f"{sp.stem}_cli.glb"),
                "--force",
            ],
            env=_env(),
            capture_output=True,
            text=True,
        )
        cli = time.perf_counter() - t0
        cli_s = f"{cli:.2f} s" if r.returncode == 0 else f"FAILED rc={r.returncode}"
        keys = sum(a.samples for a in res.animations)
        print(
            f"  {sp.stem:<10} {res.triangles:>6} {len(res.animations):>5} {keys:>5} {ms:>10.0f} "
            f"{_kib(res.bytes):>9} {_kib(gl.bytes):>11} {cli_s:>25}"
        )
        if sp.stem == FIGHTER:
            fighter = sp
    return fighter


_F3D = r"""
import json, sys, time
import f3d
glb, png, size, anim, t = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
cam = json.loads(sys.argv[6])
w, h = (int(v) for v in size.split("x"))
f3d.Log.set_verbose_level(f3d.Log.ERROR)
eng = f3d.Engine.create_egl()
eng.window.size = (w, h)
eng.options["ui.loader_progress"] = False
eng.scene.add(glb)
an = eng.scene.animation
names = list(an.get_names())
if anim in names:
    eng.options["scene.animation.indices"] = [names.index(anim)]
    an.load_time(t)
c = eng.window.camera  # madview render's camera, turned into glTF's frame
c.position, c.focal_point, c.view_up, c.view_angle = cam["eye"], cam["target"], cam["up"], cam["fov"]
eng.window.render_to_image().save(png)
print("PNG_AT", repr(time.time()), flush=True)
print("HWM_KB", next(ln.split()[1] for ln in open("/proc/self/status") if ln.startswith("VmHWM")), flush=True)
"""

# madview's own command line, with the same stamp printed once main() has written the PNG
_MADVIEW = r"""
import sys, time
from madview.cli import main
rc = main(sys.argv[1:])
print("PNG_AT", repr(time.time()), flush=True)
print("HWM_KB", next(ln.split()[1] for ln in open("/proc/self/status") if ln.startswith("VmHWM")), flush=True)
sys.exit(rc)
"""


# madview render once more, with its phases timed from inside (wall seconds since the process
# started, from /proc): where the time to the first PNG goes. Wrapping costs microseconds.
_PHASES = r"""
import json, os, sys, time
def _since_start():
    st = open("/proc/self/stat").read().rsplit(")", 1)[1].split()
    up = float(open("/proc/uptime").read().split()[0])
    return up - int(st[19]) / os.sysconf("SC_CLK_TCK")
T0, B = time.perf_counter(), _since_start()
now = lambda: B + time.perf_counter() - T0
at = {"interpreter": now()}
from madview.cli import main
import numpy  # what every command needs first
at["numpy"] = now()
import madview.commands.render, madview.model as model, madview.render.offscreen as off
import madview.render.renderer as rr, madview.render.png as png, madview.ship as shipm
import madview.render.scene as gs, madview.scenario as scenario
at["imports"] = now()
spent = {}
def wrap(obj, name, key):
    f = getattr(obj, name)
    def g(*a, **k):
        t = now(); r = f(*a, **k); spent[key] = spent.get(key, 0.0) + now() - t; return r
    setattr(obj, name, g)
wrap(shipm, "load_ship", "read files")
fs = model.SceneData.from_ship.__func__
def from_ship(cls, *a, **k):
    t = now(); r = fs(cls, *a, **k); spent["scene"] = now() - t; return r
model.SceneData.from_ship = classmethod(from_ship)
wrap(off.Offscreen, "__init__", "GL context")
wrap(off.Offscreen, "renderer_for", "shaders, framebuffers")
wrap(scenario, "frames", "pose")
wrap(gs.GpuScene, "__init__", "GPU upload")
wrap(rr.Renderer, "render", "draw, read back")
wrap(png, "encode_png", "PNG encoding")
rc = main(sys.argv[1:])
at["PNG written"] = now()
print("PHASES", json.dumps({"at": at, "spent": spent}), flush=True)
sys.exit(rc)
"""


def phase_breakdown(cmd_tail: list[str]) -> dict | None:
    r = subprocess.run(
        [sys.executable, "-c", _PHASES, *cmd_tail], env=_bench_env(), capture_output=True, text=True
    )
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("PHASES ")), None)
    return json.loads(line.split(" ", 1)[1]) if r.returncode == 0 and line else None


def _bench_env() -> dict:
    env = _env()
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's Python caches bytecode: so do both sides here
    return env


def _run_stamped(cmd: list[str], png: Path) -> dict:
    """One process: seconds from just before it starts to its PNG written (its own stamp), to its
    exit, and its peak resident memory (MB: VmHWM of its own address space, which it prints; the
    rusage of a forked child would count the parent's pages from before the exec)."""
    png.unlink(missing_ok=True)
    t0 = time.time()
    p = subprocess.Popen(cmd, env=_bench_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = p.stdout.read(), p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    t_exit = time.time() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    stamp = next((ln.split()[1] for ln in out.splitlines() if ln.startswith("PNG_AT ")), None)
    hwm = next((ln.split()[1] for ln in out.splitlines() if ln.startswith("HWM_KB ")), None)
    if p.returncode != 0 or stamp is None or hwm is None or not png.exists():
        return {"error": (err or out).strip()[-400:] or f"rc={p.returncode}"}
    return {
        "png_s": float(stamp) - t0,
        "exit_s": t_exit,
        "peak_mb": int(hwm) / 1024.0,
        "cpu_s": usage.ru_utime + usage.ru_stime,
    }


def madview_camera(ship_path: Path, size: str) -> str:
    """madview render's default camera for the pose (framed on it), in glTF's frame, as JSON for f3d."""
    import numpy as np

    from madview.export.gltf import GAME_TO_GLTF
    from madview.model import SceneData
    from madview.render.camera import OrbitCamera
    from madview.scenario import Scenario, frames
    from madview.ship import load_ship

    ship = load_ship(ship_path)
    world = frames(ship, Scenario(anim=POSE_ANIM), [POSE_T])[0].pose.world
    w, h = (int(v) for v in size.split("x"))
    cam = OrbitCamera().frame_bounds(*SceneData.from_ship(ship).bounds(world[None]), aspect=w / h)
    c = GAME_TO_GLTF[:3, :3]
    return json.dumps(
        {
            "eye": (c @ cam.eye()).tolist(),
            "target": (c @ cam.target).tolist(),
            "up": (c @ np.array([1.0, 0.0, 0.0])).tolist(),
            "fov": cam.fov_y,
        }
    )


def _triangles(ship_path: Path) -> int:
    from madview.model import SceneData
    from madview.ship import load_ship

    return SceneData.from_ship(load_ship(ship_path)).triangle_count


def bench_to_png(ships: list[Path], out: Path, size: str, rounds: int) -> None:
    """f3d and madview render, each a fresh process, start -> PNG written, interleaved round by round."""
    try:
        import f3d

        f3d_version = f3d.__version__
    except Exception as e:  # pragma: no cover - depends on the machine
        print(f"\nf3d: not available ({type(e).__name__}: {e}); pip install f3d")
        return
    print(
        f"\nprocess start -> PNG written, {size}, {POSE_ANIM} at {POSE_T} s, headless EGL; f3d {f3d_version} on "
        f"the .glb madview exports of the ship, madview render on the ship itself; {rounds} rounds, the two "
        "interleaved (who goes first alternates), after one untimed warm-up each; medians; "
        "peak = the process's maximum resident set (VmHWM):"
    )
    print(f"  ({_report.load_line()} at the start)")
    tools = ("f3d", "madview", "madview0")
    print(
        f"  {'ship':<10} {'tris':>8} | {'f3d':>14} | {'madview (4x MSAA)':>17} | {'madview --samples 0':>19} |"
        " to PNG, f3d's time / madview's"
    )
    print(
        f"  {'':<10} {'':>8} | {'PNG s':>6} {'peak MB':>7} | {'PNG s':>8} {'peak MB':>8} | {'PNG s':>9} "
        f"{'peak MB':>9} |"
    )
    for sp in ships:
        glb = out / f"{sp.stem}_f3d.glb"
        r = subprocess.run(
            [sys.executable, "-m", "madview", "export", str(sp), "-o", str(glb), "--force"],
            env=_bench_env(),
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            print(f"  {sp.stem}: export FAILED: {(r.stderr or r.stdout).strip()[-300:]}")
            continue
        cam = madview_camera(sp, size)
        tris = _triangles(sp)
        pngs = {k: out / f"{sp.stem}_{k}.png" for k in tools}
        mv = [
            sys.executable,
            "-c",
            _MADVIEW,
            "render",
            str(sp),
            "--anim",
            POSE_ANIM,
            "--time",
            str(POSE_T),
            "--size",
            size,
            "--backend",
            "egl",
            "--force",
            "-o",
        ]
        cmds = {
            "f3d": (
                [sys.executable, "-c", _F3D, str(glb), str(pngs["f3d"]), size, POSE_ANIM, str(POSE_T), cam],
                pngs["f3d"],
            ),
            "madview": (mv + [str(pngs["madview"])], pngs["madview"]),
            "madview0": (mv + [str(pngs["madview0"]), "--samples", "0"], pngs["madview0"]),
        }
        res: dict[str, list[dict]] = {k: [] for k in tools}
        failed = None
        for k in tools:  # warm-up: page cache, bytecode caches
            d = _run_stamped(*cmds[k])
            if "error" in d:
                failed = f"{k}: {d['error']}"
        for i in range(rounds):
            for k in tools[i % 3 :] + tools[: i % 3]:  # who goes first rotates
                if failed:
                    break
                d = _run_stamped(*cmds[k])
                if "error" in d:
                    failed = f"{k}: {d['error']}"
                res[k].append(d)
        if failed:
            print(f"  {sp.stem}: FAILED {failed}")
            continue
        med = {
            k: {f: statistics.median(d[f] for d in v) for f in ("png_s", "exit_s", "peak_mb", "cpu_s")}
            for k, v in res.items()
        }
        f, m, m0 = med["f3d"], med["madview"], med["madview0"]
        ratio, ratio0 = f["png_s"] / m["png_s"], f["png_s"] / m0["png_s"]
        print(
            f"  {sp.stem:<10} {tris:>8} | {f['png_s']:>6.2f} {f['peak_mb']:>7.0f} | {m['png_s']:>8.2f} "
            f"{m['peak_mb']:>8.0f} | {m0['png_s']:>9.2f} {m0['peak_mb']:>9.0f} | {_report.times(ratio)} "
            f"(MSAA), {_report.times(ratio0)} (no AA, as f3d)"
        )
        what = f"process start -> PNG, {sp.stem} ({tris:,} triangles), 1280x720"
        anchor = f"f3d {f3d_version} on the exported .glb: {f['png_s']:.2f} s"
        _report.bench(
            what + ", no AA on both sides (f3d's default)",
            f"{m0['png_s']:.2f} s",
            anchor,
            _report.times(ratio0),
            ">= 3x faster than f3d",
            ratio0 >= 3.0,
            group="first image",
        )
        _report.bench(  # not the goal's comparison: madview draws 4 samples a pixel, f3d one
            what + ", 4x MSAA (madview's default; f3d draws no AA)",
            f"{m['png_s']:.2f} s",
            anchor,
            _report.times(ratio),
            group="first image",
        )
        ph = phase_breakdown(mv[3:] + [str(pngs["madview0"]), "--samples", "0"])
        if ph:
            at, spent = ph["at"], ph["spent"]
            start = at["imports"]
            other = at["PNG written"] - start - sum(spent.values())
            parts = [f"start-up (interpreter, numpy, imports) {start:.2f}"] + [
                f"{k} {v:.2f}" for k, v in spent.items()
            ]
            print(
                f"  {sp.stem}: madview --samples 0, where the time to the PNG went (s): "
                + ", ".join(parts)
                + f", the rest {other:.2f}; total {at['PNG written']:.2f}; 3x f3d would need <= {f['png_s'] / 3:.2f}"
            )
            floor = start + spent.get("draw, read back", 0.0) + spent.get("read files", 0.0)
            _report.bench(
                f"where the time to the PNG goes, {sp.stem} ({tris:,} triangles), no AA",
                f"start-up {start:.2f} s + reading {spent.get('read files', 0):.2f} s + scene "
                f"{spent.get('scene', 0):.2f} s + GL context {spent.get('GL context', 0):.2f} s + upload "
                f"{spent.get('GPU upload', 0):.2f} s + draw and read-back {spent.get('draw, read back', 0):.2f} s + PNG {spent.get('PNG encoding', 0):.2f} s",
                f"f3d's time / 3: {f['png_s'] / 3:.2f} s",
                f"start-up + reading + drawing alone: {floor:.2f} s",
                group="first image",
            )
        if sp.stem == FIGHTER:
            # the goal is wall time on an idle machine (make bench runs alone; each process here
            # runs alone too): madview render as a user types it, its default 4x MSAA included.
            # The CPU time (all threads, llvmpipe's too, to exit) is printed beside it: more than
            # the wall time, since llvmpipe rasterises on every core
            print(
                f"  {sp.stem}: madview render used {m['cpu_s']:.2f} s of CPU (to exit), f3d {f['cpu_s']:.2f} s"
            )
            _report.bench(
                f"demo ship ({sp.stem}) process start -> PNG with madview's defaults (4x MSAA), 1280x720",
                f"{m['png_s']:.2f} s ({m['cpu_s']:.2f} s CPU)",
                f"f3d: {f['png_s']:.2f} s ({f['cpu_s']:.2f} s CPU)",
                _report.times(f["png_s"] / m["png_s"]),
                "<= 0.5 s",
                m["png_s"] <= 0.5,
                group="first image",
            )
        peak = max(m["peak_mb"], m0["peak_mb"])
        _report.bench(
            f"peak memory, {sp.stem}",
            f"{peak:.0f} MB",
            f"f3d: {f['peak_mb']:.0f} MB",
            f"{peak / f['peak_mb']:.2f}x f3d's",
            "<= f3d's",
            peak <= f["peak_mb"],
            group="first image",
        )
    print(f"  ({_report.load_line()} at the end)")
    print("  f3d renders without anti-aliasing by default; madview render uses 4x MSAA unless --samples 0.")
    print(f"  images: {out}/*_f3d.png, *_madview.png, *_madview0.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ships", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=3, help="export runs per ship (median)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved f3d/madview rounds per ship")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument(
        "--big",
        default="50000,200000,1000000",
        help="triangle counts of the generated big ships (benchmarks/big_ship.py); '' for none",
    )
    ap.add_argument("--no-export", action="store_true", help="skip the export timings")
    ap.add_argument("--out", type=Path, default=None, help="folder for the exports and the PNGs")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_export_") as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        ships = args.ships or demo_ships(Path(tmp))
        import platform

        print(
            f"python {platform.python_version()}, {os.cpu_count()} CPUs, {platform.machine()}; {_report.load_line()}"
        )
        fighter = bench_exports(ships, out, max(1, args.repeat)) if not args.no_export else None
        if fighter is None:
            fighter = next((s for s in ships if s.stem == FIGHTER), None)
        side = [fighter] if fighter is not None else []
        if not args.ships:
            from big_ship import make_big_ship

            for n in [int(x) for x in args.big.split(",") if x.strip()]:
                t0 = time.perf_counter()
                side.append(make_big_ship(Path(tmp) / "big", n))
                print(
                    f"(made {side[-1].name} with the project's writers in {time.perf_counter() - t0:.1f} s)"
                )
        bench_to_png(side, out, args.size, max(1, args.rounds))
        if args.out is None:
            print("  (temporary folder, removed at exit: pass --out DIR to keep the images)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
