"""Run by tests/blender/test_preview.py under Blender's Python (bpy), never imported by pytest.

    python bl_preview.py ADDON_DIR SHIP FOLDER EVENTS OUT.json

Imports SHIP through the add-on, presses "Preview in madview" (the viewer starts, with
$MADVIEW_VIEW_ARGS, which the test points at EVENTS), moves Blender's timeline with the
timeline link on, asks the viewer for its state and a screenshot (over the control link),
changes a key, presses Preview again and asks for both again. Writes what happened, with monotonic times.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import bpy
from bpy_extras import anim_utils

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bl_script  # noqa: E402


def events(path):
    out = []
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError:
        return out
    for line in text.splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            pass
    return out


def wait_event(path, pred, timeout=60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for e in events(path):
            if pred(e):
                return e
        time.sleep(0.005)
    raise SystemExit(f"no such event in {path} within {timeout} s: {events(path)[-5:]}")


def shot_and_state(mod, ev, stem: str) -> dict:
    """The viewer's screenshot and state (the script events, asked for over the control link)."""
    folder = Path(ev).parent
    png, state = folder / f"{stem}.png", folder / f"{stem}.json"
    t = time.monotonic()
    assert mod.send_control({"state": str(state), "screenshot": str(png)})
    wait_event(ev, lambda e: e["event"] == "control" and e["t"] >= t and e.get("screenshot") == str(png))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (png.exists() and state.exists()):
        time.sleep(0.05)
    time.sleep(0.3)  # written whole before the next frame
    return {"png": str(png), "state": json.loads(state.read_text())}


def link_to(scene, ev, frame):
    """Set Blender's frame; the control message the viewer took for it, and the time to its frame."""
    t = time.monotonic()
    scene.frame_set(frame)
    want = frame / 30.0
    c = wait_event(
        ev, lambda e: e["event"] == "control" and e["t"] >= t and abs(e.get("time", -1) - want) < 1e-9
    )
    f = wait_event(ev, lambda e: e["event"] == "frame" and e.get("control") == c["control"])
    return c, f["t"] - t


def main(*args):
    try:
        run(*args)
    finally:
        import madview_homeworld

        proc = madview_homeworld.PREVIEW["proc"]
        if proc is not None and proc.poll() is None:
            proc.terminate()
            proc.wait(10)


def run(addon, ship, folder, ev, out):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    mod = bl_script.load_addon(addon)
    assert bpy.ops.import_scene.homeworld_ship(filepath=ship) == {"FINISHED"}
    scene = bpy.context.scene
    scene.madview_preview_dir = folder
    doc: dict = {}

    t0 = time.monotonic()
    assert bpy.ops.madview.preview() == {"FINISHED"}
    doc["press1_returned"] = time.monotonic() - t0
    ready = wait_event(ev, lambda e: e["event"] == "ready")
    doc["press1_to_ready"] = ready["t"] - t0
    shp = mod.preview_ship_path(bpy.context)
    doc["shp"] = str(shp)
    shutil.copytree(shp.parent.parent, Path(folder + "-first"), ignore=shutil.ignore_patterns(".madview-*"))

    # the timeline link: Blender's frame 30 of Wings_Open -> the viewer at 1.0 s of that clip
    scene.madview_timeline_link = True
    for o in scene.objects:
        if o.animation_data is not None and o.animation_data.action is not None:
            o.animation_data.action = bpy.data.actions["Wings_Open"]
    doc["control1"], doc["frame_change_to_frame"] = link_to(scene, ev, 30)
    doc["shot1"] = shot_and_state(mod, ev, "before")

    # change a key: Wing(1) of Wings_Open moves 2 units up (Blender's z) from frame 20 on
    act = bpy.data.actions["Wings_Open"]
    slot = next(s for s in act.slots if s.identifier == "OBWing(1)")
    for fc in anim_utils.action_get_channelbag_for_slot(act, slot).fcurves:
        if fc.data_path == "location" and fc.array_index == 2:
            for k in fc.keyframe_points:
                if k.co[0] >= 20:
                    k.co[1] += 2.0
                    k.handle_left[1] += 2.0
                    k.handle_right[1] += 2.0
            fc.update()
    t2 = time.monotonic()
    assert bpy.ops.madview.preview() == {"FINISHED"}
    doc["press2_returned"] = time.monotonic() - t2
    first = wait_event(ev, lambda e: e["event"] == "frame" and e.get("generation", 0) >= 1)
    time.sleep(1.5)  # a reload that began while files were still being written is followed by another
    frames = [e for e in events(ev) if e["event"] == "frame" and e.get("generation", 0) >= 1]
    doc["press2_to_first_frame"] = first["t"] - t2
    doc["press2_to_last_frame"] = frames[-1]["t"] - t2
    doc["reloads"] = len(frames)
    doc["reload_errors"] = [e for e in events(ev) if e["event"] == "reload_done" and not e["ok"]]
    scene.frame_set(31)
    doc["control2"], _ = link_to(scene, ev, 30)  # the link moves the viewer to the same time again
    doc["shot2"] = shot_and_state(mod, ev, "after")
    if mod.PREVIEW["check"] is not None:
        mod.PREVIEW["check"].join(120)
    doc["messages"] = list(mod.PREVIEW["messages"])
    doc["events"] = events(ev)
    json.dump(doc, open(out, "w"), indent=1)
    return mod


if __name__ == "__main__":
    main(*sys.argv[1:])
