"""Viewer benchmark: frames per second of the window (1280x720, panel shown) per demo ship,
and the time from launch to the first frame. Prints figures; asserts nothing about time.

    python benchmarks/bench_viewer.py [--seconds 3] [--size 1280x720] [--samples N] [--compare] [SHIP ...]

``--compare`` also measures, in the same window and interleaved in blocks of 10 frames, the
old way of showing a changing scene (``App.direct_scene = False``: drawn offscreen, then the
window target cleared and the scene copied in) against drawing it straight into the target,
and prints the ratio; then a plain RGBA8 window target (``Window.window_layout = False``: the
blit to the window flips and swizzles) against one stored like the window's buffer (the blit
is a copy), and the time of one blit each way.

Runs under the DISPLAY it is given, or starts a private Xvfb. Ships: those named, else the
demo fleet in assets/ships, else a fleet generated into a temporary folder
(``python -m tools.demo_fleet``), else the tests' tiny ship.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _report  # noqa: E402  (BENCH lines for benchmarks/perf_table.py)

if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def start_xvfb():
    exe = shutil.which("Xvfb")
    if exe is None:
        raise SystemExit("bench_viewer: no DISPLAY and Xvfb is not installed")
    r, w = os.pipe()
    proc = subprocess.Popen(
        [exe, "-displayfd", str(w), "-screen", "0", "1920x1080x24", "-nolisten", "tcp"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        number = fh.readline().decode().strip()
    if not number:
        proc.kill()
        raise SystemExit("bench_viewer: Xvfb did not start")
    return proc, f":{number}"


def find_ships(args_ships, tmp: Path) -> list[Path]:
    if args_ships:
        return [Path(s) for s in args_ships]
    fleet = sorted((REPO / "assets" / "ships").glob("*/*.shp"))
    if fleet:
        return fleet
    out = tmp / "fleet"
    r = subprocess.run(
        [sys.executable, "-m", "tools.demo_fleet", "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    fleet = sorted(out.glob("*/*.shp")) if r.returncode == 0 else []
    if fleet:
        return fleet
    sys.path.insert(0, str(REPO / "tests" / "ui"))
    from conftest import write_tiny_ship  # noqa: E402

    return [write_tiny_ship(tmp / "tiny")]


FIRST_FRAME_CHILD = r"""
import sys, time
from madview.ui.app import App
app = App(sys.argv[1], size=(int(sys.argv[2]), int(sys.argv[3])), vsync=False, watch=False)
app.frame()
print("FIRST_FRAME", time.time(), app.stats.launch_to_first_frame, flush=True)
app.close()
"""


def launch_to_first_frame(ship: Path, size) -> tuple[float, float]:
    """(seconds from spawning the process to its first frame, of which after App() began)."""
    t0 = time.time()
    r = subprocess.run(
        [sys.executable, "-c", FIRST_FRAME_CHILD, str(ship), str(size[0]), str(size[1])],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    for line in r.stdout.splitlines():
        if line.startswith("FIRST_FRAME"):
            _, t, inner = line.split()
            return float(t) - t0, float(inner)
    raise RuntimeError(f"first-frame child failed: {r.stderr.strip()[-500:]}")


def fps(ship: Path, size, seconds: float, samples: int | None) -> dict:
    from madview.ui.app import App

    app = App(ship, size=size, vsync=False, watch=False, samples=samples)
    try:
        rows = app.state.animation_rows()
        if rows:  # the longest clip, looping: the pose changes every frame
            longest = max(rows, key=lambda r: r.end - r.start)
            app.state.select_animation(longest.name)
            app.state.set_loop_mode("loop")
        app.run(max_frames=10)  # warm up (shaders, textures, first check)
        n0 = len(app.stats.intervals)
        t0 = time.perf_counter()
        frames = 0
        while time.perf_counter() - t0 < seconds:
            app.frame()
            frames += 1
        dt = time.perf_counter() - t0
        iv = sorted(app.stats.intervals[n0 + 1 :])
        return {
            "fps": frames / dt,
            "mean_ms": statistics.fmean(iv) * 1000 if iv else float("nan"),
            "p95_ms": iv[int(0.95 * (len(iv) - 1))] * 1000 if iv else float("nan"),
            "triangles": app.gpu.scene.triangle_count if app.gpu else 0,
            "samples": app.samples,
            "renderer": app.ctx.info.get("GL_RENDERER", "?"),
        }
    finally:
        app.close()


def _interleaved(
    ship: Path, size, seconds: float, samples: int | None, set_mode, orbit: bool = False
) -> tuple[float, float]:
    """(fps with set_mode(app, False), fps with set_mode(app, True)), interleaved in blocks of
    10 frames in one window so both see the same machine load; the longest clip loops."""
    from madview.ui.app import App

    app = App(ship, size=size, vsync=False, watch=False, samples=samples)
    try:
        rows = app.state.animation_rows()
        if rows:
            longest = max(rows, key=lambda r: r.end - r.start)
            app.state.select_animation(longest.name)
            app.state.set_loop_mode("loop")
        app.run(max_frames=10)
        spent = {False: 0.0, True: 0.0}
        count = {False: 0, True: 0}
        t_end = time.perf_counter() + 2 * seconds
        while time.perf_counter() < t_end:
            for mode in (False, True):
                set_mode(app, mode)
                app.frame()  # the switch frame is not counted
                t0 = time.perf_counter()
                for _ in range(10):
                    if orbit:
                        app.mouse.apply_drag("left", 3, 0)
                    app.frame()
                spent[mode] += time.perf_counter() - t0
                count[mode] += 10
        return count[False] / spent[False], count[True] / spent[True]
    finally:
        app.close()


def compare_ui_cache(ship: Path, size, seconds: float, samples: int | None, orbit: bool = False):
    """(fps drawing the UI every frame, fps with the cached UI layer), interleaved; the longest
    clip loops (``orbit``: the camera turns a little every frame instead, the clip held)."""

    def set_mode(app, mode):
        app.window.ui_cache = mode
        if orbit and app.camera is not None:
            app.state.set_speed(0.0)
            app.mouse.apply_drag("left", 3, 0)

    return _interleaved(ship, size, seconds, samples, set_mode, orbit=orbit)


def compare_direct(ship: Path, size, seconds: float, samples: int | None) -> tuple[float, float]:
    """(fps drawing offscreen then copying, fps drawing straight into the window target)."""
    return _interleaved(ship, size, seconds, samples, lambda app, mode: setattr(app, "direct_scene", mode))


def compare_present(ship: Path, size, seconds: float, samples: int | None) -> tuple[float, float] | None:
    """(fps with a plain RGBA8 window target, fps with the target stored like the window's buffer,
    so the blit to the window is a copy); None where the driver cannot store it so."""

    def set_mode(app, mode):
        app.window.window_layout = mode

    from madview.ui.app import App

    probe = App(ship, size=size, vsync=False, watch=False, samples=samples)
    try:
        if probe.window._layout is None:
            return None
    finally:
        probe.close()
    return _interleaved(ship, size, seconds, samples, set_mode)


def time_blits(size, n: int = 200) -> dict:
    """ms per blit of a size-sized target to the window (glFinish'd), each target layout, and
    per copy between two plain targets; the window is not swapped in between."""
    from madview.ui.window import Window

    win = Window(size, visible=True, vsync=False)
    try:
        ctx, out = win.ctx, {}
        for mode in (False, True):
            if mode and win._layout is None:
                continue
            win.window_layout = mode
            win._ensure_target()
            win.target.use()
            ctx.clear(0.2, 0.3, 0.4, 1.0)
            win._blit_to_screen()
            ctx.finish()
            t0 = time.perf_counter()
            for _ in range(n):
                win._blit_to_screen()
            ctx.finish()
            out["window layout" if mode else "plain RGBA8"] = (time.perf_counter() - t0) / n * 1000
        a = ctx.framebuffer([ctx.texture(win._target_size, 4)])
        b = ctx.framebuffer([ctx.texture(win._target_size, 4)])
        ctx.copy_framebuffer(b, a)
        ctx.finish()
        t0 = time.perf_counter()
        for _ in range(n):
            ctx.copy_framebuffer(b, a)
        ctx.finish()
        out["RGBA8 -> RGBA8 target"] = (time.perf_counter() - t0) / n * 1000
        return out
    finally:
        win.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ships", nargs="*")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--samples", type=int, default=None, help="MSAA samples (default: the viewer's choice)")
    ap.add_argument(
        "--ui",
        action="store_true",
        help="compare drawing the ImGui UI every frame with the cached UI layer (interleaved), "
        "with the clip playing and with the camera orbiting",
    )
    ap.add_argument(
        "--compare",
        action="store_true",
        help="also compare drawing offscreen + copy (old) with drawing straight into the window target, "
        "and a plain window target with one stored like the window's buffer",
    )
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    xvfb = None
    if not os.environ.get("DISPLAY"):
        xvfb, display = start_xvfb()
        os.environ["DISPLAY"] = display
    try:
        with tempfile.TemporaryDirectory() as tmp:
            ships = find_ships(args.ships, Path(tmp))
            print(
                f"viewer benchmark: {size[0]}x{size[1]}, panel shown, vsync off, DISPLAY={os.environ['DISPLAY']}"
                f"{' (private Xvfb)' if xvfb else ''}, {os.cpu_count()} CPU(s)"
            )
            header = (
                f"{'ship':<12} {'tris':>7} {'msaa':>4} {'fps':>7} {'mean ms':>8} {'p95 ms':>7} "
                f"{'launch->1st frame':>18} {'(App->1st)':>10}"
            )
            print(header)
            print("-" * len(header))
            renderer = None
            for ship in ships:
                r = fps(ship, size, args.seconds, args.samples)
                renderer = r["renderer"]
                first, inner = launch_to_first_frame(ship, size)
                print(
                    f"{ship.stem:<12} {r['triangles']:>7} {r['samples']:>4} {r['fps']:>7.1f} {r['mean_ms']:>8.2f} "
                    f"{r['p95_ms']:>7.2f} {first:>16.2f} s {inner:>8.2f} s"
                )
                _report.bench(
                    f"viewer under Xvfb, {size[0]}x{size[1]}, panel shown, {ship.stem}",
                    f"{r['fps']:.0f} fps ({r['samples']}x MSAA)",
                    _report.load_line(),
                    "",
                    ">= 60 fps",
                    r["fps"] >= 60,
                    group="viewer",
                )
                _report.bench(
                    f"viewer launch -> first frame, {ship.stem}",
                    f"{first:.2f} s",
                    "",
                    "",
                    "",
                    None,
                    group="viewer",
                )
            print(f"GL renderer: {renderer}")
            if args.ui:
                print(
                    "panel: ImGui drawn every frame (old) vs a cached UI layer composited (new), interleaved"
                )
                for what, orbit in (("clip playing", False), ("camera orbiting", True)):
                    for ship in ships:
                        old, new = compare_ui_cache(ship, size, args.seconds, args.samples, orbit=orbit)
                        print(
                            f"{ship.stem:<12} {what:<16} old {old:7.1f} fps  new {new:7.1f} fps  "
                            f"{new / old:5.2f}x"
                        )
            if args.compare:
                print(
                    "changing scene: offscreen + copy (old) vs straight into the window target (new), "
                    "interleaved"
                )
                for ship in ships:
                    old, new = compare_direct(ship, size, args.seconds, args.samples)
                    print(f"{ship.stem:<12} old {old:7.1f} fps  new {new:7.1f} fps  {new / old:5.2f}x")
                print(
                    "present: plain RGBA8 target, blit converts (old) vs target stored like the window's "
                    "buffer, blit copies (new), interleaved"
                )
                for ship in ships:
                    r = compare_present(ship, size, args.seconds, args.samples)
                    if r is None:
                        print(f"{ship.stem:<12} (no GL_MESA_framebuffer_flip_y: one layout only)")
                        break
                    old, new = r
                    print(f"{ship.stem:<12} old {old:7.1f} fps  new {new:7.1f} fps  {new / old:5.2f}x")
                blits = time_blits(size)
                print("blit to the window, ms each: " + ", ".join(f"{k} {v:.2f}" for k, v in blits.items()))
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(5)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
