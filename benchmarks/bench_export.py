"""Export benchmark: glTF export time and file size per demo ship; f3d vs madview render on one frame.

Prints, per ship: triangles, animations and keys, the median milliseconds of ``export_gltf``
(ship already loaded; SceneData, trimesh's exporter, sampling every animation through
``scenario.frames``, pygltflib assembly, writing) over ``--repeat`` runs, the ``.glb`` size and
the ``.gltf`` + side files size, and the wall time of a whole ``madview export`` process.

Then, in the same run, one frame of the exported demo fighter (Kestrel, ``Wings_Open`` at 0.75 s,
``--size``, default 1280x720) both ways, each in a fresh process so their EGL contexts stay apart:

* **f3d** (PyPI ``f3d``, headless EGL): the exported ``.glb`` loaded, the animation time set,
  madview render's default camera (turned into glTF's frame), one frame rendered and saved as PNG;
  the wall time from process start to the PNG, and inside it the import, the EGL engine, adding
  the file, the first frame (f3d reads the file then), and the median of further frames (the
  animation time set anew each frame);
* **madview render**: ``madview render SHIP --anim Wings_Open --time 0.75`` start to PNG, and
  in-process: first frame and the median per frame (``render_frames`` frame_ms: matrices + draw +
  read-back) of the same pose.

Both PNGs are kept in ``--out`` (default a temporary folder, printed) to look at side by side.
Figures only; asserts nothing.

    python benchmarks/bench_export.py [--repeat 5] [--size 1280x720] [--out DIR] [SHIP.shp ...]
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
    print(f"  {'ship':<10} {'tris':>6} {'anims':>5} {'keys':>5} {'export ms':>10} {'.glb':>9} "
          f"{'.gltf+side':>11} {'madview export (process)':>25}")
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
        r = subprocess.run([sys.executable, "-m", "madview", "export", str(sp), "-o", str(out / f"{sp.stem}_cli.glb"),
                            "--force"], env=_env(), capture_output=True, text=True)
        cli = time.perf_counter() - t0
        cli_s = f"{cli:.2f} s" if r.returncode == 0 else f"FAILED rc={r.returncode}"
        keys = sum(a.samples for a in res.animations)
        print(f"  {sp.stem:<10} {res.triangles:>6} {len(res.animations):>5} {keys:>5} {ms:>10.0f} "
              f"{_kib(res.bytes):>9} {_kib(gl.bytes):>11} {cli_s:>25}")
        if sp.stem == FIGHTER:
            fighter = sp
    return fighter


_F3D = r"""
import json, statistics, sys, time
t0 = time.perf_counter()
import f3d
t_import = time.perf_counter() - t0
glb, png, size, anim, t = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
cam = json.loads(sys.argv[6])
w, h = (int(v) for v in size.split("x"))
f3d.Log.set_verbose_level(f3d.Log.ERROR)
t1 = time.perf_counter()
eng = f3d.Engine.create_egl()
eng.window.size = (w, h)
t_engine = time.perf_counter() - t1
t1 = time.perf_counter()
eng.scene.add(glb)
an = eng.scene.animation
names = list(an.get_names())
eng.options["scene.animation.indices"] = [names.index(anim)]
t_load = time.perf_counter() - t1
t2 = time.perf_counter()
an.load_time(t)
c = eng.window.camera  # madview render's camera, turned into glTF's frame
c.position, c.focal_point, c.view_up, c.view_angle = cam["eye"], cam["target"], cam["up"], cam["fov"]
img = eng.window.render_to_image()
img.save(png)
t_first = time.perf_counter() - t2
steady = []
for i in range(6):
    t3 = time.perf_counter()
    an.load_time(t - 0.05 * ((i + 1) % 2))
    eng.window.render_to_image()
    steady.append((time.perf_counter() - t3) * 1000)
print("RESULT " + json.dumps({"import_s": t_import, "engine_s": t_engine, "load_s": t_load, "first_s": t_first,
                              "steady_ms": statistics.median(steady[1:]), "version": f3d.__version__}))
"""

_MADVIEW = r"""
import json, statistics, sys, time
t0 = time.perf_counter()
import numpy as np
from madview.ship import load_ship
from madview.scenario import Scenario, frames
from madview.render.scene import SceneData
from madview.render.capture import render_frames
ship_path, out_dir, size, anim, t = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
w, h = (int(v) for v in size.split("x"))
ship = load_ship(ship_path)
world = frames(ship, Scenario(anim=anim), [t])[0].pose.world
scene = SceneData.from_ship(ship)
t_load = time.perf_counter() - t0
res = render_frames(scene, np.repeat(world[None], 7, axis=0), out_dir + "/mv_{:02d}.png", size=(w, h),
                    backend="egl", force=True, progress=False)
print("RESULT " + json.dumps({"load_s": t_load, "first_ms": res.frame_ms[0],
                              "steady_ms": statistics.median(res.frame_ms[1:])}))
"""


def _best_wall(cmd: list[str], out: Path, tries: int = 3) -> tuple[float, str]:
    best, err = float("inf"), ""
    for _ in range(tries):
        out.unlink(missing_ok=True)
        t0 = time.perf_counter()
        r = subprocess.run(cmd, env=_env(), capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if r.returncode != 0 or not out.exists():
            return float("nan"), (r.stderr or r.stdout).strip()[-400:]
        best = min(best, dt)
    return best, err


def _result(cmd: list[str]) -> dict:
    r = subprocess.run(cmd, env=_env(), capture_output=True, text=True)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")), None)
    if line is None:
        return {"error": (r.stderr or r.stdout).strip()[-400:]}
    return json.loads(line[len("RESULT "):])


def madview_camera(ship_path: Path, size: str) -> str:
    """madview render's default camera for the pose (framed on it), in glTF's frame, as JSON for f3d."""
    import numpy as np

    from madview.export.gltf import GAME_TO_GLTF
    from madview.render.camera import OrbitCamera
    from madview.render.scene import SceneData
    from madview.scenario import Scenario, frames
    from madview.ship import load_ship

    ship = load_ship(ship_path)
    world = frames(ship, Scenario(anim=POSE_ANIM), [POSE_T])[0].pose.world
    w, h = (int(v) for v in size.split("x"))
    cam = OrbitCamera().frame_bounds(*SceneData.from_ship(ship).bounds(world[None]), aspect=w / h)
    c = GAME_TO_GLTF[:3, :3]
    return json.dumps({"eye": (c @ cam.eye()).tolist(), "target": (c @ cam.target).tolist(),
                       "up": (c @ np.array([1.0, 0.0, 0.0])).tolist(), "fov": cam.fov_y})


def bench_side_by_side(ship_path: Path, out: Path, size: str) -> None:
    glb = out / f"{ship_path.stem}.glb"
    cam = madview_camera(ship_path, size)
    print(f"\none frame of {ship_path.stem} ({POSE_ANIM} at {POSE_T} s), {size}, headless EGL, each in a fresh process:")
    try:
        import f3d  # noqa: F401

        have_f3d = True
    except Exception as e:  # pragma: no cover - depends on the machine
        have_f3d = False
        print(f"  f3d: not available ({type(e).__name__}: {e}); pip install f3d")
    if have_f3d:
        png = out / "f3d.png"
        wall, err = _best_wall([sys.executable, "-c", _F3D, str(glb), str(png), size, POSE_ANIM, str(POSE_T), cam], png)
        if err:
            print(f"  f3d FAILED: {err}")
        else:
            d = _result([sys.executable, "-c", _F3D, str(glb), str(png), size, POSE_ANIM, str(POSE_T), cam])
            print(f"  f3d {d.get('version', '?')}:      start to PNG {wall:.2f} s  (import {d['import_s']:.2f} s, "
                  f"EGL engine {d['engine_s']:.2f} s, add .glb {d['load_s'] * 1000:.0f} ms, "
                  f"first frame {d['first_s'] * 1000:.0f} ms, "
                  f"then {d['steady_ms']:.1f} ms/frame)")
    png = out / "madview.png"
    cmd = [sys.executable, "-m", "madview", "render", str(ship_path), "--anim", POSE_ANIM, "--time", str(POSE_T),
           "-o", str(png), "--size", size, "--backend", "egl", "--force"]
    wall, err = _best_wall(cmd, png)
    if err:
        print(f"  madview render FAILED: {err}")
        return
    d = _result([sys.executable, "-c", _MADVIEW, str(ship_path), str(out), size, POSE_ANIM, str(POSE_T)])
    if "error" in d:
        print(f"  madview render: start to PNG {wall:.2f} s (in-process timing FAILED: {d['error']})")
    else:
        print(f"  madview render: start to PNG {wall:.2f} s  (load ship + scene {d['load_s'] * 1000:.0f} ms, "
              f"first frame {d['first_ms']:.0f} ms, then {d['steady_ms']:.1f} ms/frame)")
    print(f"  images: {out / 'f3d.png'}  {out / 'madview.png'}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ships", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--out", type=Path, default=None, help="folder for the exports and the two PNGs")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_export_") as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        ships = args.ships or demo_ships(Path(tmp))
        import platform

        print(f"python {platform.python_version()}, {os.cpu_count()} CPUs, {platform.machine()}")
        fighter = bench_exports(ships, out, max(1, args.repeat))
        if fighter is None:
            print(f"\n(no {FIGHTER}.shp among the ships: side-by-side skipped)")
        else:
            bench_side_by_side(fighter, out, args.size)
        if args.out is None:
            print("  (temporary folder, removed at exit: pass --out DIR to keep the images)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
