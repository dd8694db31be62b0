"""One pose of a ship as OBJ (+ MTL + PNG textures) or STL, through trimesh, for tools without glTF.

The pose is what :func:`madview.scenario.frames` gives (the same as ``madview pose``): each
object's triangles are moved by its world matrix and then into glTF's frame (+Y up, +Z forward,
:data:`madview.export.gltf.GAME_TO_GLTF`), so OBJ, STL and glTF exports line up in one tool.
OBJ keeps one ``o`` group per (object, material) batch named after the object, vertex normals,
UVs and one MTL material per GEO material with its team-coloured texture; STL is one binary
triangle soup (no materials: the format has none).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import MadviewError, UsageError
from madview.export.gltf import GAME_TO_GLTF, ExportResult, trimesh_geometries
from madview.safefile import check_targets, write_files

if TYPE_CHECKING:
    from madview.ship import Ship

__all__ = ["export_pose_mesh", "pose_world"]


def _placed_scene_class():
    import trimesh

    class PlacedScene(trimesh.Scene):
        """A trimesh Scene of meshes already in place: ``dump()`` hands them over as they are.

        trimesh's own ``dump()`` copies each mesh without its cache, which drops the vertex normals
        we give (the renderer's smooth/flat normals) and makes trimesh recompute its own.
        """

        def __init__(self, meshes):
            super().__init__()
            self._placed = list(meshes)
            for tm in self._placed:
                self.add_geometry(tm, geom_name=tm.metadata.get("name"))

        def dump(self, concatenate: bool = False):
            return list(self._placed)

    return PlacedScene


def _PlacedScene(meshes):  # noqa: N802 - a class made on first use (trimesh is imported lazily)
    return _placed_scene_class()(meshes)


def pose_world(ship: Ship, pose: tuple[str | None, float] | None):
    """World matrices (O, 4, 4) of ``pose`` = (animation or None, seconds since its start), and a label."""
    from madview.scenario import Scenario, frames

    anim, t = pose if pose is not None else (None, 0.0)
    if anim is not None and ship.mad is None:
        raise UsageError(f"{ship.name}: no .mad loaded, so no animation {anim!r} for --pose")
    f = frames(ship, Scenario(anim=anim), [float(t)])[0]
    label = f"{f.animation}@{float(t):g}" if f.animation else "rest"
    return np.asarray(f.pose.world, np.float64), label


def export_pose_mesh(
    ship: Ship, path, *, pose=None, base=None, stripe=None, force: bool = False
) -> ExportResult:
    """Write one pose (default the rest pose) of ``ship`` as ``.obj`` or ``.stl`` at ``path``.

    Refuses to overwrite any file it would write (the OBJ, its MTL and textures) unless ``force``.
    """
    import trimesh

    from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData

    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("obj", "stl"):
        raise UsageError(f"output {str(path)!r}: mesh export writes .obj or .stl")
    check_targets([path], force)
    warnings: list[str] = []
    sd = SceneData.from_ship(
        ship,
        base=tuple(base or DEFAULT_BASE_COLOR),
        stripe=tuple(stripe or DEFAULT_STRIPE_COLOR),
        warn=warnings.append,
    )
    world, label = pose_world(ship, pose)
    place = np.einsum("ij,ojk->oik", GAME_TO_GLTF, world) if len(world) else world
    parts = trimesh_geometries(sd, transforms=place)
    if not parts:
        raise MadviewError(f"{ship.name}: no triangles to write (a bare .mad has no mesh)")
    batches: dict[int, int] = {}
    for o, _m, _tm in parts:
        batches[o] = batches.get(o, 0) + 1
    for o, m, tm in parts:  # group names: the object's, with its material where it has several
        name = ship.objects[o]
        mname = sd.materials[m].name or f"material{m}"
        tm.metadata["name"] = name if batches[o] == 1 else f"{name}_{mname}"

    contents: dict[Path, bytes] = {}
    if fmt == "stl":
        verts, faces, base_index = [], [], 0
        for _o, _m, tm in parts:  # geometry only: STL has no materials or UVs
            verts.append(np.asarray(tm.vertices))
            faces.append(np.asarray(tm.faces) + base_index)
            base_index += len(tm.vertices)
        merged = trimesh.Trimesh(vertices=np.concatenate(verts), faces=np.concatenate(faces), process=False)
        contents[path] = trimesh.exchange.stl.export_stl(merged)
    else:
        from trimesh.exchange.obj import export_obj

        scene = _PlacedScene([tm for _o, _m, tm in parts])
        mtl = f"{path.stem}.mtl"
        text, files = export_obj(
            scene,
            include_normals=True,
            include_texture=True,
            return_texture=True,
            mtl_name=mtl,
            header=f"madview export: {ship.name} {label}",
        )
        contents[path] = text.encode("utf-8")
        # textures take the output's name as a prefix (like .gltf side files), so two exports
        # into one folder never share, or overwrite, each other's textures
        renamed = {n: f"{path.stem}_{n}" for n in files if n != mtl}
        for name, data in files.items():
            if name == mtl:
                lines = data.decode("utf-8").split("\n")
                for i, ln in enumerate(lines):
                    parts_ = ln.split(" ", 1)
                    if parts_[0].startswith("map_") and len(parts_) == 2 and parts_[1].strip() in renamed:
                        lines[i] = f"{parts_[0]} {renamed[parts_[1].strip()]}"
                contents[path.with_name(mtl)] = "\n".join(lines).encode("utf-8")
            else:
                contents[path.with_name(renamed[name])] = data
    res = ExportResult(
        path=path,
        files=[],
        format=fmt,
        nodes=0,
        meshes=len(parts),
        materials=len({m for _o, m, _t in parts}),
        textures=len(sd.textures),
        triangles=sd.triangle_count,
        pose=label,
        warnings=warnings,
    )
    res.files = write_files(contents, force)
    return res
