"""Headless render benchmark: per demo ship at 1280x720, on the headless backend (EGL by default).

Prints, per ship:

* median milliseconds per frame (pose + draw + read-back) over one clip, with 4x MSAA and
  without, drawing one call per material (madview's choice) and one per (object, material)
  batch, interleaved frame by frame so both see the same machine load;
* frames per second of a whole-clip render to GIF and to MP4 (``render_frames``: context,
  upload, every pose, draw, read-back and encoding);

and once: the time from process start to a written PNG (``madview render`` when the command
exists, else the same library calls in a fresh ``python -c``). Figures only; asserts nothing.

    python benchmarks/bench_render.py [--size 1280x720] [--frames N] [--backend egl] [SHIP.shp ...]

Ships: those named, else the demo fleet in assets/ships, else one generated into a temporary
folder with ``python -m tools.demo_fleet``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _report  # noqa: E402  (BENCH lines for benchmarks/perf_table.py)

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402


def demo_ships(tmp: Path) -> list[Path]:
    ships = sorted((REPO / "assets" / "ships" / "R1").glob("*.shp"))
    if ships:
        return ships
    from tools import demo_fleet as demo

    demo.generate(tmp / "fleet")
    return sorted((tmp / "fleet" / "R1").glob("*.shp"))


def clip_poses(ship, rig, max_frames: int | None):
    """(animation name, world matrices (N, O, 4, 4), fps) of the ship's first animation at the file's fps."""
    if rig is None or not ship.mad.animations:
        return "rest", None, 30.0
    a = ship.mad.animations[0]
    fps = float(ship.mad.fps) if ship.mad.fps and ship.mad.fps > 0 else 30.0
    n = max(2, int(round((a.end - a.start) * fps)) + 1)
    if max_frames:
        n = min(n, max_frames)
    taus = [rig.tau_at(0, i / fps) for i in range(n)]
    return a.name, np.asarray(taus), fps


def bench_frames(ctx, gpu, rig, taus, world_rest, size, samples):
    from madview.render.camera import OrbitCamera
    from madview.render.renderer import Renderer, RenderOptions

    r = Renderer(ctx, size, samples=samples)
    scene = gpu.scene
    poses = rig.pose_batch(0, taus) if rig is not None else world_rest[None]
    bounds = scene.bounds(poses)
    cam = OrbitCamera().frame_bounds(*bounds, aspect=r.aspect)
    modes = {"material": RenderOptions(draw_mode="material"), "object": RenderOptions(draw_mode="object")}
    times = {m: [] for m in modes}
    calls = {}
    for m, opts in modes.items():  # warm up: shader variants, first-use allocations
        r.render(gpu, poses[0], cam, opts, bounds=bounds)
        calls[m] = r.last_draw_calls
    seq = list(taus) if rig is not None else [None] * 30
    for _rep in range(2):
        for tau in seq:
            for m, opts in modes.items():
                t0 = time.perf_counter()
                world = rig.pose(0, tau).world if tau is not None else world_rest
                r.render(gpu, world, cam, opts, bounds=bounds)
                times[m].append((time.perf_counter() - t0) * 1000.0)
    r.release()
    return {m: statistics.median(v) for m, v in times.items()}, calls


#: anti-aliasing of a whole-clip render: (MSAA samples, FXAA). "msaa" is the anchor (what clips
#: used before), "fxaa" what 'madview render' now uses for clips, "none" the floor.
CLIP_AA = {"msaa": (4, False), "fxaa": (0, True), "none": (0, False)}


def bench_clip(scene, rig, taus, out: Path, size, fps, backend, aa: str = "msaa"):
    from madview.render.capture import render_frames

    samples, fxaa = CLIP_AA[aa]
    t0 = time.perf_counter()
    poses = rig.pose_batch(0, taus) if rig is not None else None
    res = render_frames(
        scene,
        poses,
        out,
        size=size,
        fps=fps,
        backend=backend,
        force=True,
        progress=False,
        samples=samples,
        fxaa=fxaa,
    )
    dt = time.perf_counter() - t0
    return res.frames, dt


def bench_clips(scene, rig, taus, tmp: Path, size, fps, backend, flip: bool) -> dict:
    """frames/s of whole-clip GIF and MP4 renders per anti-aliasing, the modes interleaved (their
    order reversed every other ship, so none always runs first on a cold cache)."""
    out = {}
    modes = list(CLIP_AA)[::-1] if flip else list(CLIP_AA)
    for kind in ("gif", "mp4"):
        for aa in modes:
            n, dt = bench_clip(scene, rig, taus, tmp / f"clip.{kind}", size, fps, backend, aa)
            out[(kind, aa)] = n / dt
    return out


_FIRST_PNG = r"""
import sys
from madview.ship import load_ship
from madview.model import SceneData
from madview.render.capture import render_frames
ship = load_ship(sys.argv[1])
w, h = (int(v) for v in sys.argv[3].split("x"))
render_frames(SceneData.from_ship(ship), None, sys.argv[2], size=(w, h), backend=sys.argv[4], force=True,
              progress=False)
"""


def time_to_png(ship_path: Path, out: Path, size, backend) -> tuple[str, float]:
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    sz = f"{size[0]}x{size[1]}"
    if importlib.util.find_spec("madview.commands.render") is not None:
        how = "madview render"
        cmd = [
            sys.executable,
            "-m",
            "madview",
            "render",
            str(ship_path),
            "-o",
            str(out),
            "--size",
            sz,
            "--backend",
            backend,
            "--force",
        ]
    else:
        how = "python -c (load_ship + render_frames; `madview render` not wired yet)"
        cmd = [sys.executable, "-c", _FIRST_PNG, str(ship_path), str(out), sz, backend]
    best = float("inf")
    for _ in range(3):
        out.unlink(missing_ok=True)
        t0 = time.perf_counter()
        r = subprocess.run(cmd, env=env, capture_output=True, text=True)
        dt = time.perf_counter() - t0
        if r.returncode != 0 or not out.exists():
            return how + f" FAILED: {(r.stderr or r.stdout).strip().splitlines()[-1:]}", float("nan")
        best = min(best, dt)
    return how, best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ships", nargs="*", type=Path)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--frames", type=int, default=None, help="at most this many frames per clip")
    ap.add_argument("--backend", default="egl")
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))

    from madview.anim.pose import Rig
    from madview.model import SceneData
    from madview.render.context import create_context
    from madview.render.scene import GpuScene
    from madview.ship import load_ship

    ctx = create_context(args.backend)
    print(f"renderer: {ctx.info['GL_RENDERER']} ({args.backend}), {os.cpu_count()} CPUs, {size[0]}x{size[1]}")
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        ships = args.ships or demo_ships(tmp)
        print(
            f"{'ship':9s} {'tris':>5s} {'objs':>4s} {'clip':18s} {'frames':>6s} | ms/frame (pose+draw+read)      "
            f"| draw calls | whole clip, frames/s: GIF msaa fxaa none | MP4 msaa fxaa none"
        )
        print(
            f"{'':9s} {'':>5s} {'':>4s} {'':18s} {'':>6s} | 4xMSAA mat  obj | noMSAA mat  obj | mat  obj   |"
        )
        clip_rows = []
        for k, sp in enumerate(ships):
            ship = load_ship(sp)
            scene = SceneData.from_ship(ship)
            rig = Rig.from_ship(ship) if ship.mad is not None and len(ship.objects) else None
            name, taus, fps = clip_poses(ship, rig, args.frames)
            gpu = GpuScene(ctx, scene)
            rest = scene.rest_world()
            msaa, calls = bench_frames(ctx, gpu, rig, taus if taus is not None else None, rest, size, 4)
            plain, _ = bench_frames(ctx, gpu, rig, taus if taus is not None else None, rest, size, 0)
            gpu.release()
            n = len(taus) if taus is not None else 1
            clip = bench_clips(scene, rig, taus, tmp, size, fps, ctx, flip=bool(k % 2))
            clip_rows.append((ship.name, n, clip))
            print(
                f"{ship.name:9s} {scene.triangle_count:5d} {scene.n_objects:4d} {name[:18]:18s} {n:6d} | "
                f"{msaa['material']:6.1f} {msaa['object']:5.1f} | {plain['material']:6.1f} {plain['object']:5.1f}"
                f" | {calls['material']:3d} {calls['object']:4d}   | "
                + " ".join(f"{clip[('gif', a)]:5.1f}" for a in CLIP_AA)
                + " | "
                + " ".join(f"{clip[('mp4', a)]:5.1f}" for a in CLIP_AA)
            )
            _report.bench(
                f"render {ship.name} {size[0]}x{size[1]}, pose+draw+read-back",
                f"{msaa['material']:.1f} ms 4x MSAA, {plain['material']:.1f} ms none",
                f"one draw call per object: {msaa['object']:.1f} / {plain['object']:.1f} ms",
                f"{msaa['object'] / msaa['material']:.2f}x",
                "",
                None,
                group="render",
            )
            gif, mp4 = clip[("gif", "fxaa")], clip[("mp4", "fxaa")]
            _report.bench(
                f"whole clip {ship.name} to GIF / MP4, {size[0]}x{size[1]}, FXAA (the clip default)",
                f"{gif:.1f} / {mp4:.1f} frames/s",
                f"4x MSAA: {clip[('gif', 'msaa')]:.1f} / {clip[('mp4', 'msaa')]:.1f} frames/s",
                f"{gif / clip[('gif', 'msaa')]:.2f}x / {mp4 / clip[('mp4', 'msaa')]:.2f}x",
                ">= 30 frames/s",
                min(gif, mp4) >= 30,
                group="render",
            )
        how, secs = time_to_png(ships[0], tmp / "first.png", size, args.backend)
        print(
            f"process start -> PNG written ({ships[0].stem}, {size[0]}x{size[1]}, 4x MSAA): {secs:.2f} s "
            f"best of 3, via {how}"
        )
        print(
            "ms/frame: median over the clip, twice through, both draw modes interleaved; "
            "draw calls include grid and axes passes"
        )
        print(
            "whole clip: render_frames from poses to the file written (context, upload, draw, read-back, "
            "encoding on a second thread); anti-aliasing interleaved per ship; anchor: 4x MSAA"
        )
        for aa in ("fxaa", "none"):
            for kind in ("gif", "mp4"):
                r = [c[(kind, aa)] / c[(kind, "msaa")] for _, _, c in clip_rows]
                print(
                    f"  {kind.upper()} {aa} vs 4x MSAA: {statistics.median(r):.2f}x the frames/s (median over "
                    f"{len(r)} ships, {min(r):.2f}..{max(r):.2f})"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
