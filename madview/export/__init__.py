"""Export a ship to other tools: glTF 2.0 (``.glb``/``.gltf``) with every animation, or OBJ/STL of one pose.

* :func:`madview.export.gltf.export_gltf` — the hierarchy, meshes, materials, team-coloured
  textures and animations sampled from the game's own evaluation (``madview.scenario.frames``).
* :func:`madview.export.mesh.export_pose_mesh` — one pose as OBJ (+ MTL + PNG) or STL, through trimesh.

Both write in glTF's frame (+Y up, +Z forward, -X right); see ``madview.export.gltf`` for the
game-to-glTF conversion. Nothing heavy is imported here: the CLI imports this module to parse.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from madview.errors import UsageError

if TYPE_CHECKING:
    from madview.ship import Ship

__all__ = [
    "EXPORTERS",
    "GLTF_EXTS",
    "MESH_EXTS",
    "Exporter",
    "export_ship",
    "output_format",
    "register",
]


@dataclass(frozen=True)
class Exporter:
    """One output format: the function that writes it and whether it holds animations.

    ``function`` is ``"module:name"``, imported on first use (the CLI imports this module to
    parse arguments, so nothing heavy is imported here). A new format — Collada ``.dae``, say —
    is one module with ``export_x(ship, path, **options)`` plus one :func:`register` line.
    """

    ext: str
    function: str
    animated: bool  #: True: takes ``anims``/``fps``/``validate``; False: one pose (``--pose``)

    def load(self):
        mod, _, name = self.function.partition(":")
        return getattr(importlib.import_module(mod), name)


EXPORTERS: dict[str, Exporter] = {}


def register(exporter: Exporter) -> Exporter:
    EXPORTERS[exporter.ext] = exporter
    return exporter


register(Exporter(".glb", "madview.export.gltf:export_gltf", animated=True))
register(Exporter(".gltf", "madview.export.gltf:export_gltf", animated=True))
register(Exporter(".obj", "madview.export.mesh:export_pose_mesh", animated=False))
register(Exporter(".stl", "madview.export.mesh:export_pose_mesh", animated=False))

GLTF_EXTS = tuple(e for e, x in EXPORTERS.items() if x.animated)
MESH_EXTS = tuple(e for e, x in EXPORTERS.items() if not x.animated)


def output_format(path: str | os.PathLike) -> str:
    """The output's format name (``"glb"``, ``"gltf"``, ``"obj"``, ``"stl"``...) from its extension."""
    ext = Path(path).suffix.lower()
    if ext in EXPORTERS:
        return ext[1:]
    names = list(EXPORTERS)
    raise UsageError(f"output {str(path)!r}: the name must end in {', '.join(names[:-1])} or {names[-1]}")


def export_ship(ship: Ship, path, **kwargs):
    """Write ``ship`` to ``path`` in the format its extension names; returns an ``ExportResult``.

    ``.glb``/``.gltf``: :func:`madview.export.gltf.export_gltf` (``anims``, ``fps``, ``base``, ``stripe``,
    ``pose``, ``force``, ``validate``); ``.obj``/``.stl``: :func:`madview.export.mesh.export_pose_mesh`
    (``pose``, ``base``, ``stripe``, ``force``).
    """
    fmt = output_format(path)
    exporter = EXPORTERS["." + fmt]
    if not exporter.animated:
        for k, flag in (("anims", "--anim"), ("fps", "--fps"), ("validate", "--validate")):
            if kwargs.pop(k, None):
                raise UsageError(f"{flag} is for glTF output; .{fmt} holds one pose (use --pose ANIM@T)")
    return exporter.load()(ship, path, **kwargs)
