"""Homeworld ship import/export for Blender, through madview (a Blender extension).

* File > Import > Homeworld ship (.shp): ``madview export SHIP -o TEMP.glb`` then Blender's own
  glTF importer (hierarchy, materials, every .mad animation as an action).
* File > Export > Homeworld ship (.shp): Blender's own glTF exporter (every action) then
  ``madview import TEMP.glb -o DATA --name SHIP --race RACE``; the chosen path
  ``DATA/RACE/SHIP.shp`` says all three.
* View3D sidebar > madview > Preview in madview: the same export into a preview folder, then
  one ``madview view`` on it (started the first time; later presses rewrite the files and the
  running viewer reloads them in place). Optional: preview on every save, and a timeline link
  that moves the viewer to the active action's clip and time as Blender's frame changes (the
  viewer's ``--control`` link: UDP on 127.0.0.1 with a token).

It runs the installed madview (preferences: "madview command", default ``madview`` on PATH, or
the ``MADVIEW_COMMAND`` environment variable); it never imports or copies madview, so madview's
Python and packages stay its own.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import bpy
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper, ImportHelper

ADDON = __package__ or __name__


def madview_command(context=None) -> list[str]:
    """The command that runs madview: the preference, else $MADVIEW_COMMAND, else ``madview``."""
    cmd = ""
    try:
        prefs = (context or bpy.context).preferences.addons[ADDON].preferences
        cmd = prefs.madview_command.strip()
    except (KeyError, AttributeError):
        pass
    cmd = cmd or os.environ.get("MADVIEW_COMMAND", "").strip()
    if cmd:
        return shlex.split(cmd)
    found = shutil.which("madview")
    return [found] if found else [sys.executable, "-m", "madview"]


def run_madview(context, args: list[str]) -> subprocess.CompletedProcess:
    cmd = madview_command(context) + args
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    except OSError as e:
        raise RuntimeError(
            f"cannot run madview ({' '.join(cmd[:1])}): {e}; set the add-on's 'madview command' preference"
        ) from None


def _plain(line: str) -> str:
    """A line of madview's output without its own ``madview:`` prefix (the add-on adds one)."""
    line = line.strip()
    return line[len("madview:") :].strip() if line.startswith("madview:") else line


def _fail(op, what: str, p: subprocess.CompletedProcess):
    msg = (p.stderr or p.stdout).strip().splitlines()
    op.report({"ERROR"}, f"{what}: " + (_plain(msg[-1]) if msg else f"exited with {p.returncode}"))
    return {"CANCELLED"}


def _record(obj) -> dict:
    """An object's ``homeworld`` custom property (what madview's export keeps in node extras)."""
    hw = obj.get("homeworld")
    return hw.to_dict() if hasattr(hw, "to_dict") else {}


def _whole_frames(actions) -> None:
    """Give each imported action its frame range in whole frames: its keys come in at times like
    23.99999 frames, and Blender's exporter would then sample one frame short."""
    for act in actions:
        start, end = act.frame_range
        act.use_frame_range = True
        act.frame_start, act.frame_end = round(start), round(end)


def _tidy(objects) -> None:
    """After Blender's glTF import: the root empty (named after the ship) took the name of the ship's
    hull, which Blender then called ``SHIP.001``. Name the root ``SHIP (game frame)`` and give every
    object its game name where that name is free; hide the other levels of detail (their objects
    repeat the first level's names, so they keep Blender's suffix: madview's import reads the
    game name from the record)."""
    for o in objects:
        ship = _record(o).get("ship")
        if isinstance(ship, str) and o.parent is None:
            o.name = f"{ship} (game frame)"
    levels = [o for o in objects if set(_record(o)) == {"level"}]
    below = set()
    for root in levels:
        below |= {root, *root.children_recursive}
    for o in objects:
        name = _record(o).get("name")
        if o not in below and isinstance(name, str) and o.name != name and name not in bpy.data.objects:
            o.name = name
    for o in below:
        try:
            o.hide_set(True)
        except RuntimeError:  # not in the view layer (another scene): nothing shows it anyway
            pass


class MadviewPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    madview_command: StringProperty(
        name="madview command",
        description="How to run madview, e.g. 'madview' or '/path/to/venv/bin/python -m madview' "
        "(empty: $MADVIEW_COMMAND, else madview on PATH)",
        default="",
    )

    viewer_args: StringProperty(
        name="Viewer options",
        description="Extra options for the preview's 'madview view', e.g. '--size 1600x900 --samples 4' "
        "(empty: $MADVIEW_VIEW_ARGS)",
        default="",
    )

    def draw(self, context):
        self.layout.prop(self, "madview_command")
        self.layout.prop(self, "viewer_args")


def _prefs(context):
    try:
        return (context or bpy.context).preferences.addons[ADDON].preferences
    except (KeyError, AttributeError):
        return None


class IMPORT_SCENE_OT_homeworld_ship(bpy.types.Operator, ImportHelper):
    """Import a Homeworld ship (.shp, or ARCHIVE.big:R1\\Ship.shp typed in) through madview"""

    bl_idname = "import_scene.homeworld_ship"
    bl_label = "Import Homeworld ship"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filename_ext = ".shp"
    filter_glob: StringProperty(default="*.shp", options={"HIDDEN"})
    lod: IntProperty(name="Level of detail", default=0, min=0, max=5, description="LOD level to import")
    fps: FloatProperty(
        name="Sample rate",
        default=0.0,
        min=0.0,
        max=1000.0,
        description="Animation samples per second (0: the .mad's framesPerSecond)",
    )
    data: StringProperty(
        name="Data folder", default="", description="Extra data folder or .big to look in (madview --data)"
    )
    set_scene_fps: BoolProperty(
        name="Set scene frame rate",
        default=True,
        description="Set the scene's frame rate to the animations' rate",
    )

    def execute(self, context):
        tmp = Path(tempfile.mkdtemp(prefix="madview_"))
        glb = tmp / (Path(self.filepath).stem + ".glb")
        args = ["export", self.filepath, "-o", str(glb), "--lod", str(self.lod)]
        if self.fps > 0:
            args += ["--fps", f"{self.fps:g}"]
        if self.data:
            args += ["--data", self.data]
        try:
            p = run_madview(context, args)
            if p.returncode != 0:
                return _fail(self, "madview export", p)
            if self.set_scene_fps:
                context.scene.render.fps = int(round(self.fps)) if self.fps > 0 else 30
                context.scene.render.fps_base = 1.0
            before, actions = set(bpy.data.objects), set(bpy.data.actions)
            bpy.ops.import_scene.gltf(filepath=str(glb))
            _tidy([o for o in bpy.data.objects if o not in before])
            _whole_frames([a for a in bpy.data.actions if a not in actions])
        except RuntimeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        self.report({"INFO"}, f"imported {Path(self.filepath).name} through madview")
        return {"FINISHED"}


class EXPORT_SCENE_OT_homeworld_ship(bpy.types.Operator, ExportHelper):
    """Export the scene as a Homeworld ship: DATA/RACE/SHIP.shp with its .lod, .mad, .geo and .lif"""

    bl_idname = "export_scene.homeworld_ship"
    bl_label = "Export Homeworld ship"
    bl_options = {"REGISTER", "PRESET"}

    filename_ext = ".shp"
    filter_glob: StringProperty(default="*.shp", options={"HIDDEN"})
    fps: FloatProperty(
        name="Frame rate",
        default=0.0,
        min=0.0,
        max=1000.0,
        description=".mad frames per second (0: the scene's)",
    )
    tolerance_units: FloatProperty(
        name="Tolerance (units)",
        default=0.01,
        min=0.0,
        description="Largest translation error the fitted keys may make, game units",
    )
    tolerance_degrees: FloatProperty(
        name="Tolerance (degrees)",
        default=0.1,
        min=0.0,
        description="Largest rotation error the fitted keys may make, degrees",
    )
    kinds: StringProperty(
        name="Kinds file",
        default="",
        subtype="FILE_PATH",
        description="Optional 'CLIP KIND ROLE' lines for clips whose names do not say "
        "(like Wings_Open, Gun_Close_Damaged)",
    )
    use_selection: BoolProperty(name="Selected only", default=False)
    overwrite: BoolProperty(
        name="Overwrite", default=False, description="Replace existing ship files (--force)"
    )
    keep_gltf: BoolProperty(
        name="Keep the glTF", default=False, description="Keep the intermediate .glb beside the .shp"
    )

    def execute(self, context):
        shp = Path(self.filepath)
        race_dir = shp.parent
        data_dir = race_dir.parent
        tmp = Path(tempfile.mkdtemp(prefix="madview_"))
        glb = tmp / f"{shp.stem}.glb"
        fps = self.fps if self.fps > 0 else context.scene.render.fps / (context.scene.render.fps_base or 1.0)
        try:
            bpy.ops.export_scene.gltf(
                filepath=str(glb),
                export_format="GLB",
                use_selection=self.use_selection,
                export_yup=True,
                export_extras=True,
                export_apply=False,
                export_animations=True,
                export_animation_mode="ACTIONS",
                export_force_sampling=True,
                export_optimize_animation_size=False,
                export_anim_slide_to_zero=True,
            )
            args = [
                "import",
                str(glb),
                "-o",
                str(data_dir),
                "--name",
                shp.stem,
                "--race",
                race_dir.name,
                "--fps",
                f"{fps:g}",
                "--tolerance",
                f"{self.tolerance_units:g},{self.tolerance_degrees:g}",
            ]
            if self.kinds:
                args += ["--kinds", bpy.path.abspath(self.kinds)]
            if self.overwrite:
                args.append("--force")
            p = run_madview(context, args)
            PREVIEW["import"] = p
            if self.keep_gltf:
                shutil.copy2(glb, shp.with_suffix(".glb"))
            if p.returncode not in (0, 1):  # 1: written, but a track is out of tolerance
                return _fail(self, "madview import", p)
            for line in (p.stdout + p.stderr).strip().splitlines():
                print("madview:", _plain(line))
            self.report(
                {"WARNING"} if p.returncode else {"INFO"},
                f"wrote {shp.name} and its files under {data_dir}"
                + (" (a track is out of tolerance: see the console)" if p.returncode else ""),
            )
        except RuntimeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return {"FINISHED"}


# -- Preview in madview ---------------------------------------------------------------------------
#: the running preview: the viewer's process, the ship it shows, its control file; the last
#: import's output; the messages the panel shows (import's choices and warnings, check's findings)
PREVIEW: dict = {
    "proc": None,
    "ship": None,
    "control": None,
    "import": None,
    "messages": [],
    "check": None,
    "exporting": False,
    "sent": None,  # the last timeline message sent (a frame change to the same time sends nothing)
}


def preview_ship_path(context) -> Path:
    """Where the preview writes the ship: FOLDER/R1/NAME.shp. NAME: the .blend's, else the ship
    a root object records, else the scene's first root object's; FOLDER: the scene's choice, else one under the system's temporary folder."""
    scene = context.scene
    folder = bpy.path.abspath(scene.madview_preview_dir) if scene.madview_preview_dir else ""
    roots = [o for o in scene.objects if o.parent is None]
    # a ship imported through the add-on: its root records the ship's name ('Kestrel (game frame)')
    recorded = [r for r in (_record(o).get("ship") for o in roots) if isinstance(r, str)]
    first = recorded[0] if recorded else roots[0].name if roots else ""
    stem = Path(bpy.data.filepath).stem if bpy.data.filepath else first
    name = bpy.path.clean_name(stem or "Preview") or "Preview"
    root = Path(folder) if folder else Path(tempfile.gettempdir()) / "madview-preview" / name
    return root / "R1" / f"{name}.shp"


def viewer_running() -> bool:
    proc = PREVIEW["proc"]
    return proc is not None and proc.poll() is None


def _start_viewer(context, shp: Path) -> None:
    control = shp.parent.parent / ".madview-control.json"
    prefs = _prefs(context)
    args = prefs.viewer_args.strip() if prefs is not None else ""
    extra = shlex.split(args or os.environ.get("MADVIEW_VIEW_ARGS", ""))
    cmd = madview_command(context) + ["view", str(shp), "--control", str(control), *extra]
    try:
        PREVIEW["proc"] = subprocess.Popen(cmd)
    except OSError as e:
        raise RuntimeError(
            f"cannot run madview ({' '.join(cmd[:1])}): {e}; set the add-on's 'madview command' preference"
        ) from None
    PREVIEW["ship"], PREVIEW["control"] = shp, control


def _import_messages(p) -> list[str]:
    """What madview import chose or warned about (its output, less the list of files written)."""
    if p is None:
        return []
    lines = [ln.strip() for ln in (p.stdout + "\n" + p.stderr).splitlines() if ln.strip()]
    return [ln for ln in lines if not ln.startswith(("wrote ", "  "))]


def _check_in_background(context, shp: Path) -> threading.Thread:
    """``madview check SHIP --format json`` off Blender's thread; findings above info go to the panel."""
    cmd = madview_command(context) + ["check", str(shp), "--format", "json", "--min-severity", "warning"]

    def work():
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            found = json.loads(p.stdout or "[]")
            msgs = [f"{f['severity']}: {f['code']}: {f['message']}" for f in found]
        except (OSError, ValueError, subprocess.SubprocessError) as e:
            msgs = [f"madview check did not run: {e}"]
        PREVIEW["messages"] = [*PREVIEW["messages"], *msgs]
        for m in msgs:
            print("madview check:", m)

    t = threading.Thread(target=work, name="madview-preview-check", daemon=True)
    t.start()
    PREVIEW["check"] = t
    return t


class MADVIEW_OT_preview(bpy.types.Operator):
    """Export the scene to the preview folder and show it in madview (the viewer reloads on later presses)"""

    bl_idname = "madview.preview"
    bl_label = "Preview in madview"
    bl_options = {"REGISTER"}

    def execute(self, context):
        shp = preview_ship_path(context)
        shp.parent.mkdir(parents=True, exist_ok=True)
        PREVIEW["import"] = None
        PREVIEW["exporting"] = True  # the glTF exporter steps through every frame: no link messages
        try:
            r = bpy.ops.export_scene.homeworld_ship(filepath=str(shp), overwrite=True)
        finally:
            PREVIEW["exporting"] = False
        if r != {"FINISHED"}:
            self.report({"ERROR"}, "Preview in madview: the export failed (see the messages above)")
            return {"CANCELLED"}
        PREVIEW["messages"] = _import_messages(PREVIEW["import"])
        try:
            if not viewer_running() or PREVIEW["ship"] != shp:
                if viewer_running():
                    PREVIEW["proc"].terminate()
                _start_viewer(context, shp)
        except RuntimeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        _check_in_background(context, shp)
        for m in PREVIEW["messages"]:
            print("madview import:", m)
        self.report({"INFO"}, f"previewing {shp.name} in madview ({shp.parent.parent})")
        return {"FINISHED"}


def _active_clip(context):
    """(action name, first frame) of the action the timeline plays: the active object's, else the
    first animated object's; None when nothing is animated."""
    objs = [context.view_layer.objects.active] if context.view_layer.objects.active else []
    objs += list(context.scene.objects)
    for o in objs:
        ad = getattr(o, "animation_data", None)
        if ad is not None and ad.action is not None:
            return ad.action.name, float(ad.action.frame_range[0])
    return None


def send_control(message: dict) -> bool:
    """One datagram to the running viewer's control link (False: no viewer or no control file)."""
    control = PREVIEW["control"]
    if not viewer_running() or control is None:
        return False
    try:
        d = json.loads(Path(control).read_text(encoding="utf-8"))
        port, token = int(d["port"]), str(d["token"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(json.dumps({"token": token, **message}).encode("utf-8"), ("127.0.0.1", port))
    return True


def timeline_message(context) -> dict | None:
    """The control message for Blender's current frame: the active clip at frame / fps."""
    clip = _active_clip(context)
    if clip is None:
        return None
    scene = context.scene
    fps = scene.render.fps / (scene.render.fps_base or 1.0)
    return {"clip": clip[0], "time": (scene.frame_current - clip[1]) / fps}


@persistent
def _on_frame_change(scene, *_):
    if not getattr(scene, "madview_timeline_link", False) or PREVIEW["exporting"] or not viewer_running():
        return
    msg = timeline_message(bpy.context)
    if msg is not None and msg != PREVIEW["sent"]:
        PREVIEW["sent"] = msg
        send_control(msg)


@persistent
def _on_save(*_):
    scene = bpy.context.scene
    if getattr(scene, "madview_preview_on_save", False):
        bpy.ops.madview.preview()


class VIEW3D_PT_madview(bpy.types.Panel):
    bl_label = "madview"
    bl_idname = "VIEW3D_PT_madview"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "madview"

    def draw(self, context):
        col = self.layout.column()
        col.operator(MADVIEW_OT_preview.bl_idname, icon="PLAY")
        col.prop(context.scene, "madview_preview_dir")
        col.prop(context.scene, "madview_preview_on_save")
        col.prop(context.scene, "madview_timeline_link")
        col.label(text="viewer: running" if viewer_running() else "viewer: not started")
        for m in PREVIEW["messages"][-8:]:
            col.label(text=m[:120])


SCENE_PROPS = {
    "madview_preview_dir": StringProperty(
        name="Preview folder",
        subtype="DIR_PATH",
        default="",
        description="Where Preview writes the ship (empty: a folder under the system's temporary folder)",
    ),
    "madview_preview_on_save": BoolProperty(
        name="Preview on save", default=False, description="Preview in madview each time the .blend is saved"
    ),
    "madview_timeline_link": BoolProperty(
        name="Timeline link",
        default=False,
        description="Move the viewer to the active action's clip and time as Blender's frame changes",
    ),
}


def _menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_homeworld_ship.bl_idname, text="Homeworld ship (.shp)")


def _menu_export(self, context):
    self.layout.operator(EXPORT_SCENE_OT_homeworld_ship.bl_idname, text="Homeworld ship (.shp)")


CLASSES = (
    MadviewPreferences,
    IMPORT_SCENE_OT_homeworld_ship,
    EXPORT_SCENE_OT_homeworld_ship,
    MADVIEW_OT_preview,
    VIEW3D_PT_madview,
)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    for name, prop in SCENE_PROPS.items():
        setattr(bpy.types.Scene, name, prop)
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)
    bpy.app.handlers.frame_change_post.append(_on_frame_change)
    bpy.app.handlers.save_post.append(_on_save)


def unregister():
    for h, fn in (
        (bpy.app.handlers.frame_change_post, _on_frame_change),
        (bpy.app.handlers.save_post, _on_save),
    ):
        if fn in h:
            h.remove(fn)
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    for name in SCENE_PROPS:
        delattr(bpy.types.Scene, name)
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
    if viewer_running():
        PREVIEW["proc"].terminate()
