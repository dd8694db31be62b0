"""Homeworld ship import/export for Blender, through madview (a Blender extension).

* File > Import > Homeworld ship (.shp): ``madview export SHIP -o TEMP.glb`` then Blender's own
  glTF importer (hierarchy, materials, every .mad animation as an action).
* File > Export > Homeworld ship (.shp): Blender's own glTF exporter (every action) then
  ``madview import TEMP.glb -o DATA --name SHIP --race RACE``; the chosen path
  ``DATA/RACE/SHIP.shp`` says all three.

It runs the installed madview (preferences: "madview command", default ``madview`` on PATH, or
the ``MADVIEW_COMMAND`` environment variable); it never imports or copies madview, so madview's
Python and packages stay its own.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import bpy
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


def _fail(op, what: str, p: subprocess.CompletedProcess):
    msg = (p.stderr or p.stdout).strip().splitlines()
    op.report({"ERROR"}, f"{what}: " + (msg[-1] if msg else f"madview exited with {p.returncode}"))
    return {"CANCELLED"}


class MadviewPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    madview_command: StringProperty(
        name="madview command",
        description="How to run madview, e.g. 'madview' or '/path/to/venv/bin/python -m madview' "
        "(empty: $MADVIEW_COMMAND, else madview on PATH)",
        default="",
    )

    def draw(self, context):
        self.layout.prop(self, "madview_command")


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
            bpy.ops.import_scene.gltf(filepath=str(glb))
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
            if self.keep_gltf:
                shutil.copy2(glb, shp.with_suffix(".glb"))
            if p.returncode not in (0, 1):  # 1: written, but a track is out of tolerance
                return _fail(self, "madview import", p)
            for line in (p.stdout + p.stderr).strip().splitlines()[-3:]:
                print("madview:", line)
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


def _menu_import(self, context):
    self.layout.operator(IMPORT_SCENE_OT_homeworld_ship.bl_idname, text="Homeworld ship (.shp)")


def _menu_export(self, context):
    self.layout.operator(EXPORT_SCENE_OT_homeworld_ship.bl_idname, text="Homeworld ship (.shp)")


CLASSES = (MadviewPreferences, IMPORT_SCENE_OT_homeworld_ship, EXPORT_SCENE_OT_homeworld_ship)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(_menu_import)
    bpy.types.TOPBAR_MT_file_export.append(_menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(_menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(_menu_import)
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
