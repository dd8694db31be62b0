"""Export a ship to other tools: glTF 2.0 (``.glb``/``.gltf``) with every animation, or OBJ/STL of one pose.

* :func:`madview.export.gltf.export_gltf` — the hierarchy, meshes, materials, team-coloured
  textures and animations sampled from the game's own evaluation (``madview.scenario.frames``).
* :func:`madview.export.mesh.export_pose_mesh` — one pose as OBJ (+ MTL + PNG) or STL, through trimesh.

Both write in glTF's frame (+Y up, +Z forward, -X right); see ``madview.export.gltf`` for the
game-to-glTF conversion. Nothing heavy is imported here: the CLI imports this module to parse.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from madview.errors import UsageError

__all__ = ["GLTF_EXTS", "MESH_EXTS", "export_ship", "output_format", "parse_pose"]

GLTF_EXTS = (".glb", ".gltf")
MESH_EXTS = (".obj", ".stl")


def output_format(path: str | os.PathLike) -> str:
    """``"glb"``, ``"gltf"``, ``"obj"`` or ``"stl"`` from an output name; UsageError otherwise."""
    ext = Path(path).suffix.lower()
    if ext in GLTF_EXTS + MESH_EXTS:
        return ext[1:]
    raise UsageError(f"output {str(path)!r}: the name must end in .glb, .gltf, .obj or .stl")


def parse_pose(text: str) -> tuple[str | None, float]:
    """``"ANIM@T"`` (T seconds since the animation's start) -> ``(ANIM, T)``; ``"rest"`` -> ``(None, 0.0)``."""
    s = str(text).strip()
    if s.lower() == "rest":
        return None, 0.0
    name, sep, t = s.rpartition("@")
    if not sep or not name.strip():
        raise UsageError(f"--pose wants ANIM@SECONDS (like Wings_Open@0.5) or 'rest', not {text!r}")
    try:
        tv = float(t)
    except ValueError:
        raise UsageError(f"--pose {text!r}: {t!r} is not a time in seconds") from None
    if not math.isfinite(tv) or tv < 0:
        raise UsageError(f"--pose {text!r}: the time must be a finite number of seconds >= 0")
    return name.strip(), tv


def export_ship(ship, path, **kwargs):
    """Write ``ship`` to ``path`` in the format its extension names; returns an ``ExportResult``.

    ``.glb``/``.gltf``: :func:`madview.export.gltf.export_gltf` (``anims``, ``fps``, ``base``, ``stripe``,
    ``pose``, ``force``, ``validate``); ``.obj``/``.stl``: :func:`madview.export.mesh.export_pose_mesh`
    (``pose``, ``base``, ``stripe``, ``force``).
    """
    fmt = output_format(path)
    if fmt in ("glb", "gltf"):
        from madview.export.gltf import export_gltf

        return export_gltf(ship, path, **kwargs)
    from madview.export.mesh import export_pose_mesh

    for k, flag in (("anims", "--anim"), ("fps", "--fps"), ("validate", "--validate")):
        if kwargs.pop(k, None):
            raise UsageError(f"{flag} is for glTF output; .{fmt} holds one pose (use --pose ANIM@T)")
    return export_pose_mesh(ship, path, **kwargs)
