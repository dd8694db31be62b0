"""Run by tests/blender/test_blender.py under Blender's Python (bpy), never imported by pytest.

    python bl_script.py ADDON_DIR MODE ARGS... OUT.json

MODE ``import SHP``: File > Import > Homeworld ship through the add-on; writes object names and
parents, action names and each object's world matrix at the frames asked for.
MODE ``author SHP``: builds a small animated scene in Blender (Bezier keys, two clips), records
the world matrices Blender shows at every frame of each clip, then File > Export > Homeworld ship.
MODE ``roundtrip SHP OUT_SHP``: File > Import, then File > Export straight away.
MODE ``fail SHP``: File > Import of a ship that cannot be read; writes the operator's message.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys

import bpy


def load_addon(folder):
    spec = importlib.util.spec_from_file_location(
        "madview_homeworld", f"{folder}/__init__.py", submodule_search_locations=[folder]
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules["madview_homeworld"] = mod
    spec.loader.exec_module(mod)
    mod.register()
    return mod


def mat(m):
    return [list(map(float, row)) for row in m]


def use_action(obj, act):
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = act
    slots = [s for s in getattr(act, "slots", []) if s.identifier == "OB" + obj.name]
    if slots:
        ad.action_slot = slots[0]


def do_import(shp, frames_spec, out):
    r = bpy.ops.import_scene.homeworld_ship(filepath=shp)
    assert r == {"FINISHED"}, r
    scene = bpy.context.scene
    doc = {
        "objects": {o.name: (o.parent.name if o.parent else None) for o in bpy.data.objects},
        "actions": sorted(a.name for a in bpy.data.actions),
        "fps": scene.render.fps,
        "poses": {},
    }
    for spec in frames_spec.split(";"):
        act_name, frames = spec.split("@")
        act = bpy.data.actions[act_name]
        for o in bpy.data.objects:
            ad = o.animation_data
            if ad is None:
                continue
            for t in ad.nla_tracks:
                t.mute = True
            if any(s.identifier == "OB" + o.name for s in act.slots):
                use_action(o, act)
            else:
                ad.action = None
        for f in map(float, frames.split(",")):
            scene.frame_set(int(math.floor(f)), subframe=f - math.floor(f))
            doc["poses"][f"{act_name}@{f:g}"] = {o.name: mat(o.matrix_world) for o in bpy.data.objects}
    json.dump(doc, open(out, "w"))


def do_author(shp, out):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 30
    mesh = bpy.data.meshes.new("box")
    import bmesh

    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bm.to_mesh(mesh)
    bm.free()

    def obj(name, parent=None, loc=(0, 0, 0)):
        o = bpy.data.objects.new(name, mesh)
        scene.collection.objects.link(o)
        o.parent = parent
        o.location = loc
        return o

    base = obj("Hull")
    gun = obj("Gun", base, (0.0, 2.0, 1.0))
    barrel = obj("Barrel", gun, (0.0, 1.5, 0.0))
    rest = {o.name: (tuple(o.location), tuple(o.rotation_euler)) for o in (base, gun, barrel)}
    # rest = open (the game's rule): Gun_Open ends on the rest pose, Gun_Close starts on it
    clips = {
        "Gun_Open": {
            gun: [(0, (-1.4, 0.3, 3.0)), (10, (-0.6, 0.1, 1.0)), (24, (0.0, 0.0, 0.0))],
            barrel: [(0, (0.0, 0.0, -0.5)), (24, (0.0, 0.0, 0.0))],
        },
        "Gun_Close": {gun: [(0, (0.0, 0.0, 0.0)), (15, (-1.0, 0.2, -2.5)), (30, (-1.4, 0.3, 3.0))]},
    }
    doc = {"poses": {}, "fps": 30}
    stash = []
    for name, per_obj in clips.items():
        act = bpy.data.actions.new(name)
        last = 0
        for o, keys in per_obj.items():
            use_action(o, act)
            for f, val in keys:
                if o is gun:
                    o.rotation_euler = val
                    o.keyframe_insert("rotation_euler", frame=f)
                else:
                    o.location = (rest[o.name][0][0], rest[o.name][0][1] + val[2], rest[o.name][0][2])
                    o.keyframe_insert("location", frame=f)
                last = max(last, f)
        for f in range(0, last + 1):
            scene.frame_set(f)
            doc["poses"][f"{name}@{f}"] = {o.name: mat(o.matrix_world) for o in (base, gun, barrel)}
        for o in per_obj:  # back to the rest pose before the next clip is recorded
            o.animation_data.action = None
            o.location, o.rotation_euler = rest[o.name]
            stash.append((o, act))
    for o, act in stash:  # every clip as an NLA strip, as Blender's glTF exporter expects
        tr = o.animation_data.nla_tracks.new()
        tr.name = act.name
        tr.strips.new(act.name, 0, act)
    r = bpy.ops.export_scene.homeworld_ship(filepath=shp, fps=30.0)
    assert r == {"FINISHED"}, r
    doc["actions"] = sorted(a.name for a in bpy.data.actions)
    json.dump(doc, open(out, "w"))


def do_roundtrip(shp, out_shp, out):
    """File > Import a Homeworld ship, then straight away File > Export it: madview -> Blender -> madview."""
    assert bpy.ops.import_scene.homeworld_ship(filepath=shp) == {"FINISHED"}
    assert bpy.ops.export_scene.homeworld_ship(filepath=out_shp) == {"FINISHED"}
    json.dump({"objects": sorted(o.name for o in bpy.data.objects)}, open(out, "w"))


def do_fail(shp, out):
    """File > Import of a ship madview cannot read: the operator cancels with one message."""
    try:
        r = sorted(bpy.ops.import_scene.homeworld_ship(filepath=shp))
        msg = ""
    except RuntimeError as e:  # bpy.ops raises the operator's error report
        r, msg = ["CANCELLED"], str(e)
    json.dump({"result": r, "message": msg}, open(out, "w"))


def do_extension(zip_path, out):
    """Install the add-on's zip the way a user does (Get Extensions > Install from Disk)."""
    import addon_utils

    r = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True
    )
    mods = [m.__name__ for m in addon_utils.modules() if m.__name__.endswith("madview_homeworld")]
    enabled = [m for m in mods if m in bpy.context.preferences.addons]
    prefs = bpy.context.preferences.addons[enabled[0]].preferences if enabled else None
    json.dump(
        {
            "result": sorted(r),
            "modules": mods,
            "enabled": enabled,
            "import_op": hasattr(bpy.ops.import_scene, "homeworld_ship"),
            "export_op": hasattr(bpy.ops.export_scene, "homeworld_ship"),
            "pref": hasattr(prefs, "madview_command"),
        },
        open(out, "w"),
    )


if __name__ == "__main__":
    addon, mode, *rest, out = sys.argv[1:]
    if mode == "extension":
        do_extension(rest[0], out)
        raise SystemExit(0)
    load_addon(addon)
    if mode == "import":
        bpy.ops.wm.read_factory_settings(use_empty=True)
        do_import(rest[0], rest[1], out)
    elif mode == "roundtrip":
        bpy.ops.wm.read_factory_settings(use_empty=True)
        do_roundtrip(rest[0], rest[1], out)
    elif mode == "author":
        do_author(rest[0], out)
    elif mode == "fail":
        bpy.ops.wm.read_factory_settings(use_empty=True)
        do_fail(rest[0], out)
    else:
        raise SystemExit(f"unknown mode {mode}")
