"""The animator's live loop, timed end to end to the same end point: the first frame drawn.

    python benchmarks/bench_loop.py [--saves 20] [--presses 5] [--frames 20] [--no-blender]
        [--doc docs/performance.md]

For the demo fighter (Kestrel) and a 10,000-triangle ship made from it (benchmarks/big_ship.py),
one ``madview view SHIP --events FILE --control FILE`` runs under a private Xvfb:

(a) a ``.mad`` rewritten (two versions in turn, a key apart) -> the viewer's first frame with
    the new ship, over ``--saves`` saves: the system's file events (the default);
(d) the same with ``view --poll`` (reading the files' times every 0.25 s, as before file
    events): the anchor;
(b) Blender's "Preview in madview" pressed after a key change -> the first frame with the new
    ship (bpy headless, ``--presses`` presses after the first, which starts the viewer);
(c) a Blender frame change with the timeline link on -> the first frame at that time
    (``--frames`` changes).

``--doc FILE`` puts the table between FILE's ``<!-- live-loop:begin -->`` and
``<!-- live-loop:end -->`` markers, with a line naming the date, the commit and the load.

Times come from ``view --events``: ``time.monotonic()`` in the viewer against the writer's own
``time.monotonic()`` (one system-wide clock). Goals on the 2-core machine: (a) p95 <= 300 ms,
(b) <= 2 s, (c) <= 100 ms. Prints figures (p50, p95) and BENCH lines; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import random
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
from bench_viewer import start_xvfb  # noqa: E402
from big_ship import make_big_ship  # noqa: E402

if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from madview.formats import mad as mad_fmt  # noqa: E402
from madview.ui import journal  # noqa: E402

BPY = REPO / ".venv-blender" / "bin" / "python"


def env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, int(round(q * (len(s) - 1)))))]


def wait_event(path: Path, pred, timeout: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists():
            for e in journal.read(path):
                if pred(e):
                    return e
        time.sleep(0.002)
    raise SystemExit(f"bench_loop: no such event in {path} within {timeout:g} s")


def copy_kestrel(dst: Path) -> Path:
    src = REPO / "assets" / "ships" / "R1"
    race = dst / "R1"
    race.mkdir(parents=True)
    for f in src.glob("Kestrel.*"):
        shutil.copy2(f, race / f.name)
    shutil.copytree(src / "Kestrel", race / "Kestrel")
    return race / "Kestrel.shp"


def mad_versions(mad_path: Path) -> tuple[bytes, bytes]:
    """The .mad as it is and with one key of its first track moved a tenth of a unit."""
    data = mad_path.read_bytes()
    m = mad_fmt.read(data)
    t = m.tracks[0]
    values = t.values.copy()
    values[-1, 1] += 0.1
    m.tracks[0] = mad_fmt.MadTrack(t.name, t.animation_bits, t.times.copy(), t.tcb.copy(), values)
    return data, mad_fmt.write(m)


def saves(shp: Path, n: int, poll: bool, tmp: Path) -> list[float]:
    """(a)/(d): seconds from the start of each .mad write to the first frame with that ship."""
    ev = tmp / f"ev-{shp.stem}-{'poll' if poll else 'events'}.jsonl"
    ev.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "madview", "view", str(shp), "--events", str(ev), "--size", "1280x720"]
    proc = subprocess.Popen(cmd + (["--poll"] if poll else []), env=env(), cwd=tmp)
    try:
        wait_event(ev, lambda e: e["event"] == "ready", 120)
        time.sleep(1.0)  # the first check and the refined still frame are done
        mad_path = shp.with_suffix(".mad")
        versions = mad_versions(mad_path)
        pause = random.Random(29)  # the same pauses in both modes
        out = []
        for i in range(n):
            t0 = time.monotonic()
            mad_path.write_bytes(versions[(i + 1) % 2])
            e = wait_event(ev, lambda e, g=i + 1: e["event"] == "frame" and e.get("generation", 0) >= g)
            out.append(e["t"] - t0)
            # a modder does not save faster than this; the pause varies (a fixed one would meet
            # the 0.25 s polling at one phase every time and flatter the anchor)
            time.sleep(0.4 + pause.random() * 0.25)
        return out
    finally:
        proc.terminate()
        proc.wait(10)


BL_SCRIPT = r"""
import json, sys, time
from pathlib import Path
import bpy
from bpy_extras import anim_utils
sys.path.insert(0, sys.argv[1] + "/../tests/blender")
import bl_script
addon, ship, folder, ev, presses, frames, out = sys.argv[1:8]
presses, frames = int(presses), int(frames)

def events():
    try:
        lines = Path(ev).read_text().splitlines()
    except OSError:
        return []
    res = []
    for ln in lines:
        try:
            res.append(json.loads(ln))
        except ValueError:
            pass
    return res

def wait(pred, timeout=120):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for e in events():
            if pred(e):
                return e
        time.sleep(0.002)
    raise SystemExit("no event")

bpy.ops.wm.read_factory_settings(use_empty=True)
mod = bl_script.load_addon(addon)
try:
    assert bpy.ops.import_scene.homeworld_ship(filepath=ship) == {"FINISHED"}
    scene = bpy.context.scene
    scene.madview_preview_dir = folder
    assert bpy.ops.madview.preview() == {"FINISHED"}
    wait(lambda e: e["event"] == "ready")
    time.sleep(1.0)
    act = bpy.data.actions["Wings_Open"]
    slot = act.slots[0]
    fc = next(f for f in anim_utils.action_get_channelbag_for_slot(act, slot).fcurves if f.data_path == "location")
    doc = {"press": [], "frame": []}
    for i in range(presses):
        fc.keyframe_points[-1].co[1] += 0.05
        fc.update()
        t0 = time.monotonic()
        assert bpy.ops.madview.preview() == {"FINISHED"}
        e = wait(lambda e, g=i + 1: e["event"] == "frame" and e.get("generation", 0) >= g)
        doc["press"].append(e["t"] - t0)
        time.sleep(0.5)
    for o in scene.objects:
        if o.animation_data is not None and o.animation_data.action is not None:
            o.animation_data.action = act
    scene.madview_timeline_link = True
    for i in range(frames):
        f = 1 + (i % 40)
        t0 = time.monotonic()
        scene.frame_set(f)
        c = wait(lambda e, t0=t0: e["event"] == "control" and e["t"] >= t0)
        e = wait(lambda e, n=c["control"]: e["event"] == "frame" and e.get("control") == n)
        doc["frame"].append(e["t"] - t0)
        time.sleep(0.1)
    json.dump(doc, open(out, "w"))
finally:
    p = mod.PREVIEW["proc"]
    if p is not None and p.poll() is None:
        p.terminate()
        p.wait(10)
"""


def blender(shp: Path, presses: int, frames: int, tmp: Path) -> dict:
    """(b)/(c) under bpy: seconds from each press / frame change to the viewer's first frame."""
    script = tmp / "bl_loop.py"
    script.write_text(BL_SCRIPT)
    ev, out = tmp / f"ev-bl-{shp.stem}.jsonl", tmp / f"bl-{shp.stem}.json"
    ev.unlink(missing_ok=True)
    e = dict(
        env(),
        MADVIEW_COMMAND=f"{sys.executable} -m madview",
        MADVIEW_VIEW_ARGS=f"--events {ev} --size 1280x720",
        HOME=str(tmp),
    )
    args = [
        str(REPO / "blender"),
        str(shp),
        str(tmp / f"preview-{shp.stem}"),
        str(ev),
        str(presses),
        str(frames),
    ]
    r = subprocess.run(
        [str(BPY), str(script), *args, str(out)], env=e, capture_output=True, text=True, timeout=1800
    )
    if r.returncode != 0:
        raise SystemExit(f"bench_loop: the Blender run failed:\n{r.stderr[-2000:]}")
    return json.loads(out.read_text())


DOC_BEGIN, DOC_END = "<!-- live-loop:begin -->", "<!-- live-loop:end -->"


def write_doc(doc: Path, md: list[str], args) -> None:
    """Put the table between the page's live-loop markers (nothing else changes)."""
    import datetime

    text = doc.read_text(encoding="utf-8")
    i, j = text.find(DOC_BEGIN), text.find(DOC_END)
    if i < 0 or j < i:
        raise SystemExit(f"bench_loop: {doc}: no {DOC_BEGIN} ... {DOC_END} markers")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True)
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    head = (
        f"Generated by `benchmarks/bench_loop.py --saves {args.saves} --presses {args.presses} "
        f"--frames {args.frames}{' --no-blender' if args.no_blender else ''}` on {when}, commit "
        f"{commit.stdout.strip()}; {_report.load_line()}."
    )
    doc.write_text(
        text[: i + len(DOC_BEGIN)] + "\n" + "\n".join([head, "", *md]) + "\n" + text[j:], encoding="utf-8"
    )
    print(f"wrote the table into {doc}")


def ms(x: float) -> str:
    return f"{x * 1000:.0f} ms"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--saves", type=int, default=20)
    ap.add_argument("--presses", type=int, default=5)
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--no-blender", action="store_true", help="skip (b) and (c)")
    ap.add_argument("--doc", type=Path, help="write the table into this page's live-loop markers")
    args = ap.parse_args()
    xvfb = None
    if not os.environ.get("DISPLAY"):
        xvfb, display = start_xvfb()
        os.environ["DISPLAY"] = display
    try:
        with tempfile.TemporaryDirectory(prefix="bench_loop_") as d:
            tmp = Path(d)
            ships = [copy_kestrel(tmp / "demo")]
            ships.append(make_big_ship(tmp / "big", 10_000))
            print(f"bench_loop: {_report.load_line()}")
            print(f"{'ship':<12} {'step':<44} {'p50':>8} {'p95':>8}")
            md = ["| ship | step | p50 | p95 | goal |", "|---|---|---|---|---|"]
            goals = {"(a)": "p95 <= 300 ms", "(b)": "<= 2 s", "(c)": "<= 100 ms", "(d)": "anchor"}
            for shp in ships:
                label = "Kestrel" if shp.stem == "Kestrel" else "10k tris"
                ev_t = saves(shp, args.saves, False, tmp)
                poll_t = saves(shp, args.saves, True, tmp)
                rows = [
                    ("(a) .mad save -> new frame, file events", ev_t),
                    ("(d) .mad save -> new frame, polling (anchor)", poll_t),
                ]
                bl = None
                if not args.no_blender and BPY.exists():
                    bl = blender(shp, args.presses, args.frames, tmp)
                    rows += [
                        ("(b) Blender Preview -> new frame", bl["press"]),
                        ("(c) Blender frame change -> viewer there", bl["frame"]),
                    ]
                for name, vals in rows:
                    print(f"{label:<12} {name:<44} {ms(pct(vals, 0.5)):>8} {ms(pct(vals, 0.95)):>8}")
                    md.append(
                        f"| {label} | {name} | {ms(pct(vals, 0.5))} | {ms(pct(vals, 0.95))} | {goals[name[:3]]} |"
                    )
                p95 = pct(ev_t, 0.95)
                _report.bench(
                    f"live loop: .mad save to new frame ({label}), p95",
                    ms(p95),
                    f"{ms(pct(poll_t, 0.95))} polling",
                    _report.times(pct(poll_t, 0.95) / p95),
                    "p95 <= 300 ms",
                    p95 <= 0.3,
                    group="loop",
                )
                if bl is not None:
                    b95, c95 = pct(bl["press"], 0.95), pct(bl["frame"], 0.95)
                    _report.bench(
                        f"live loop: Blender Preview to new frame ({label}), p95",
                        ms(b95),
                        "",
                        "",
                        "<= 2 s",
                        b95 <= 2.0,
                        group="loop",
                    )
                    _report.bench(
                        f"live loop: Blender frame change to viewer ({label}), p95",
                        ms(c95),
                        "",
                        "",
                        "<= 100 ms",
                        c95 <= 0.1,
                        group="loop",
                    )
                print(
                    f"{'':<12} (a) mean {ms(statistics.fmean(ev_t))}, (d) mean {ms(statistics.fmean(poll_t))}"
                )
            if args.doc is not None:
                write_doc(args.doc, md, args)
    finally:
        if xvfb is not None:
            xvfb.terminate()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
