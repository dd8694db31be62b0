"""glTF 2.0 export: the ship's hierarchy, meshes, materials, team-coloured textures and animations.

How the pieces are made
-----------------------
* **Mesh data** comes from :class:`madview.model.SceneData` (the renderer's own triangles,
  smooth/flat normals and UVs); each (object, material) batch becomes a ``trimesh.Trimesh`` with a
  ``PBRMaterial``, and **trimesh's glTF exporter** writes the meshes, accessors, materials and
  embedded PNG textures.
* **pygltflib** then loads that file and finishes it: one node per mesh object (Homeworld's
  hierarchy and names, rest matrices as translation/rotation/scale), the per-material primitives
  of an object merged into one mesh, one glTF material per GEO material (Homeworld names, the GEO
  colours and flags kept in ``extras.homeworld``), duplicate images folded, and one glTF animation
  per ``.mad`` animation.
* **Animations are sampled** from :func:`madview.scenario.frames` — the same evaluation
  ``madview pose`` prints, never a re-interpretation of the TCB spline — at the file's
  framesPerSecond (or ``fps``), times from 0 (seconds since the animation's start; the last key is
  the animation's end), LINEAR interpolation, rotations as unit quaternions kept on one hemisphere
  from key to key. Only objects whose track takes part in an animation get channels; every other
  node keeps its rest pose, as in the game.

Frames
------
The game frame has x up, y right, z forward (PLAYBACK.md §2). glTF has +Y up, +Z forward and -X
right, both right-handed, so one rotation converts: 90 degrees about z, ``(x, y, z)_game ->
(-y, x, z)_gltf``. It sits on a root node named after the ship (:data:`ROOT_ROTATION`); every
node below keeps the game's own local matrices, so a modder sees the same numbers as
``madview pose`` prints. Units are the game's (one unit = one glTF metre).

Rest matrices with shear cannot be written as TRS. A node that no exported animation targets keeps
its exact ``matrix``; an animated one (glTF animates TRS only) gets the nearest rotation and
scale, and :attr:`ExportResult.warnings` says so with the size of the error.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import MadviewError, UsageError
from madview.formats import geo as geo_fmt
from madview.gltfmath import trs_matrix
from madview.render.capture import (  # as madview render raises: one "use --force" error
    OutputExistsError,
    check_targets,
    write_files,
)

if TYPE_CHECKING:
    import trimesh

    from madview.ship import Ship

__all__ = [
    "GAME_TO_GLTF",
    "ROOT_ROTATION",
    "AnimationInfo",
    "ExportResult",
    "OutputExistsError",
    "ValidationReport",
    "build_gltf",
    "decompose",
    "export_gltf",
    "quat_from_matrix",
    "sample_times",
    "validate_gltf",
    "validator_available",
]

#: game frame -> glTF frame (columns: where game x (up), y (right), z (forward) go)
GAME_TO_GLTF = np.array(
    [[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
#: the root node's rotation (x, y, z, w): 90 degrees about z
ROOT_ROTATION = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))

SHEAR_TOL = 1e-5  # |R^T R - I| above this after removing scale: the matrix has shear
FLAG_NAMES = geo_fmt.MAT_FLAG_NAMES

_FLOAT = 5126
_LINEAR = 9729
_LINEAR_MIPMAP_LINEAR = 9987
_REPEAT = 10497


# ---------------------------------------------------------------------------- results


@dataclass
class AnimationInfo:
    name: str
    samples: int
    duration: float  # seconds
    fps: float
    objects: list[str]  # the nodes it moves
    loop: bool = False


@dataclass
class ValidationReport:
    """What the Khronos glTF validator said (``gltf-validator``, npm)."""

    errors: int
    warnings: int
    infos: int
    hints: int
    messages: list[dict] = field(default_factory=list)  # {code, message, severity, pointer}
    version: str = ""

    @property
    def ok(self) -> bool:
        return self.errors == 0

    def summary(self) -> str:
        s = f"{self.errors} errors, {self.warnings} warnings, {self.infos} infos, {self.hints} hints"
        firsts = [m for m in self.messages if m.get("severity", 9) <= 1][:3]
        if firsts:
            s += ": " + "; ".join(
                f"{m.get('code')} {m.get('message')} ({m.get('pointer', '')})" for m in firsts
            )
        return s


@dataclass
class ExportResult:
    path: Path
    files: list[Path]  # everything written (the file first)
    format: str  # glb, gltf, obj, stl
    nodes: int = 0
    meshes: int = 0
    materials: int = 0
    textures: int = 0
    triangles: int = 0
    animations: list[AnimationInfo] = field(default_factory=list)
    pose: str | None = None  # "ANIM@T" / "rest" for a static pose
    warnings: list[str] = field(default_factory=list)
    validation: ValidationReport | None = None

    @property
    def bytes(self) -> int:
        return sum(p.stat().st_size for p in self.files if p.exists())


# ---------------------------------------------------------------------------- math


def quat_from_matrix(r) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) as glTF stores them: (x, y, z, w), w >= 0.

    Shepperd's method, each branch where its pivot is largest (float64 inside).
    """
    r = np.asarray(r, np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    tr = m00 + m11 + m22
    q = np.empty(r.shape[:-2] + (4,), np.float64)
    piv = np.stack([tr, m00, m11, m22], axis=-1).argmax(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2  # 4w
        cand_w = np.stack(
            [
                (r[..., 2, 1] - r[..., 1, 2]) / s,
                (r[..., 0, 2] - r[..., 2, 0]) / s,
                (r[..., 1, 0] - r[..., 0, 1]) / s,
                0.25 * s,
            ],
            -1,
        )
        s = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2  # 4x
        cand_x = np.stack(
            [
                0.25 * s,
                (r[..., 0, 1] + r[..., 1, 0]) / s,
                (r[..., 0, 2] + r[..., 2, 0]) / s,
                (r[..., 2, 1] - r[..., 1, 2]) / s,
            ],
            -1,
        )
        s = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 1e-300)) * 2  # 4y
        cand_y = np.stack(
            [
                (r[..., 0, 1] + r[..., 1, 0]) / s,
                0.25 * s,
                (r[..., 1, 2] + r[..., 2, 1]) / s,
                (r[..., 0, 2] - r[..., 2, 0]) / s,
            ],
            -1,
        )
        s = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 1e-300)) * 2  # 4z
        cand_z = np.stack(
            [
                (r[..., 0, 2] + r[..., 2, 0]) / s,
                (r[..., 1, 2] + r[..., 2, 1]) / s,
                0.25 * s,
                (r[..., 1, 0] - r[..., 0, 1]) / s,
            ],
            -1,
        )
    for k, cand in enumerate((cand_w, cand_x, cand_y, cand_z)):
        sel = piv == k
        q[sel] = cand[sel]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q *= np.where(q[..., 3:4] < 0, -1.0, 1.0)
    return q


def hemisphere_continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) with signs flipped so that each is on the same side as the one before it."""
    q = np.array(q, np.float64)
    for i in range(1, q.shape[0]):
        if float(np.dot(q[i], q[i - 1])) < 0:
            q[i] = -q[i]
    return q


@dataclass
class TRS:
    translation: np.ndarray  # (3,)
    rotation: np.ndarray  # (4,) x, y, z, w
    scale: np.ndarray  # (3,)
    shear: float  # largest |R^T R - I| left after dividing out the scale (0: none)
    error: float  # largest |T R S - M| of the TRS written

    def matrix(self) -> np.ndarray:
        return trs_matrix(self.translation, self.rotation, self.scale)


def decompose(m) -> TRS:
    """A 4x4 (math convention, affine) -> glTF translation, rotation, scale, with the shear it drops.

    Scale = column lengths (one negative when the matrix mirrors); rotation = the columns divided by
    them, or, when that is not orthonormal (shear), its nearest rotation (polar decomposition).
    """
    m = np.asarray(m, np.float64)
    t = m[:3, 3].copy()
    a = m[:3, :3]
    s = np.linalg.norm(a, axis=0)
    s = np.where(s > 1e-30, s, 1.0)
    if np.linalg.det(a) < 0:
        s[0] = -s[0]
    r = a / s[None, :]
    shear = float(np.abs(r.T @ r - np.eye(3)).max())
    if shear > SHEAR_TOL:
        u, _, vt = np.linalg.svd(r)
        r = u @ vt
        if np.linalg.det(r) < 0:  # keep a proper rotation
            u[:, -1] = -u[:, -1]
            r = u @ vt
    q = quat_from_matrix(r)
    out = TRS(t, q, s, shear if shear > SHEAR_TOL else 0.0, 0.0)
    out.error = float(np.abs(out.matrix() - m).max())
    return out


def sample_times(duration: float, fps: float) -> np.ndarray:
    """float32 key times for an animation ``duration`` seconds long: 0, 1/fps, 2/fps, ... and the end.

    The end is always a key (added when it falls between frames); keys closer than 1e-6 s merge.
    """
    duration = max(0.0, float(duration))
    n = int(math.floor(duration * fps + 1e-6))
    t = [k / fps for k in range(n + 1)]
    if duration - t[-1] > 1e-6:
        t.append(duration)
    else:
        t[-1] = duration if n else t[-1]
    t32 = np.unique(np.asarray(t, np.float32))
    return t32


# ---------------------------------------------------------------------------- trimesh side


def _pil(arr: np.ndarray, keep_alpha: bool):
    from PIL import Image

    a = np.ascontiguousarray(arr, np.uint8)
    return Image.fromarray(a if keep_alpha else a[..., :3], "RGBA" if keep_alpha else "RGB")


def _pbr_material(mat, images: dict):
    """A DrawMaterial -> trimesh PBRMaterial (diffuse as base colour, self-illumination as emissive)."""
    from trimesh.visual.material import PBRMaterial

    img = images.get(mat.texture) if mat.texture is not None else None
    diffuse = [float(c) for c in mat.diffuse[:3]]
    spec = float(np.mean(mat.specular[:3]))
    kw = dict(
        name=mat.name or "material",
        baseColorFactor=diffuse + [1.0],
        metallicFactor=0.0,
        roughnessFactor=float(np.clip(1.0 - 0.5 * spec, 0.3, 1.0)),
        doubleSided=bool(mat.two_sided),
        alphaMode="BLEND" if mat.translucent else "OPAQUE",
    )
    if img is not None:
        kw["baseColorTexture"] = img
    if mat.self_illum:
        if img is not None:
            kw["emissiveTexture"] = img
            kw["emissiveFactor"] = [1.0, 1.0, 1.0]
        else:
            kw["emissiveFactor"] = diffuse
    return PBRMaterial(**kw)


def _geometry_key(obj: int, mat: int) -> str:
    return f"madview_o{obj}_m{mat}"


def trimesh_geometries(scene_data, transforms=None) -> list[tuple[int, int, trimesh.Trimesh]]:
    """``[(object, material, trimesh.Trimesh)]`` for each (object, material) batch of a SceneData.

    ``transforms`` (O, 4, 4) optionally places each object's triangles (positions and normals) in
    another frame; default object space. UVs are passed as trimesh expects (origin bottom-left) so
    that its exporters write the GEO's own (s, t) with t down the image, as the game samples.
    Identical vertices (position, normal and UV) are merged.
    """
    import trimesh

    images = {k: _pil(v, bool((v[..., 3] < 255).any())) for k, v in scene_data.textures.items()}
    mats = [_pbr_material(m, images) for m in scene_data.materials]
    out = []
    for b in scene_data.meshes:
        if not b.count:
            continue
        pos = b.positions.astype(np.float64)
        nrm = b.normals.astype(np.float64)
        if transforms is not None:
            m = np.asarray(transforms[b.object], np.float64)
            pos = pos @ m[:3, :3].T + m[:3, 3]
            nm = np.linalg.inv(m[:3, :3]).T
            nrm = nrm @ nm.T
            nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-30)
        uv = b.uvs.astype(np.float64).copy()
        uv[:, 1] = 1.0 - uv[:, 1]
        mat = copy.copy(mats[b.material])
        # merge corners that agree exactly in position, normal and UV (trimesh's own merge would
        # drop the given normals and recompute them)
        key = np.ascontiguousarray(np.concatenate([pos, nrm, uv], axis=1))
        _, first, inverse = np.unique(
            key.view([("", key.dtype)] * key.shape[1]).reshape(-1), return_index=True, return_inverse=True
        )
        order = np.argsort(first)  # keep first-seen order
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        keep = first[order]
        faces = rank[inverse.reshape(-1)].reshape(-1, 3)
        visual = trimesh.visual.TextureVisuals(uv=uv[keep], material=mat)
        tm = trimesh.Trimesh(
            vertices=pos[keep], faces=faces, vertex_normals=nrm[keep], visual=visual, process=False
        )
        out.append((b.object, b.material, tm))
    return out


def _trimesh_glb(scene_data) -> tuple[bytes, list[tuple[int, int, str]]]:
    """trimesh's GLB of every batch, placed at the rest pose; returns the bytes and (object, material, key)."""
    import trimesh
    from trimesh.exchange.gltf import export_glb

    scene = trimesh.Scene()
    world = scene_data.rest_world() if scene_data.n_objects else np.zeros((0, 4, 4))
    keys = []
    for o, m, tm in trimesh_geometries(scene_data):
        key = _geometry_key(o, m)
        scene.add_geometry(tm, geom_name=key, node_name=key, transform=np.asarray(world[o], np.float64))
        keys.append((o, m, key))
    if not keys:
        return b"", keys
    return export_glb(scene, include_normals=True), keys


# ---------------------------------------------------------------------------- pygltflib side


class _Blob:
    """The binary chunk being assembled: aligned pieces and the bufferViews pointing at them."""

    def __init__(self):
        self.parts: list[bytes] = []
        self.size = 0

    def add(self, data: bytes) -> tuple[int, int]:
        pad = (-self.size) % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        off = self.size
        self.parts.append(bytes(data))
        self.size += len(data)
        return off, len(data)

    def bytes(self) -> bytes:
        out = b"".join(self.parts)
        return out + b"\0" * ((-len(out)) % 4)


def _compact(g, blob: bytes, drop_images: bool = False) -> _Blob:
    """Rewrite the bufferViews so that only those still used remain, packed into a fresh blob."""
    import pygltflib as gl

    used: dict[int, int] = {}
    new_views = []
    nb = _Blob()

    def remap(i):
        if i is None:
            return None
        if i not in used:
            v = g.bufferViews[i]
            off0 = v.byteOffset or 0
            off, ln = nb.add(blob[off0 : off0 + v.byteLength])
            used[i] = len(new_views)
            new_views.append(
                gl.BufferView(
                    buffer=0,
                    byteOffset=off,
                    byteLength=ln,
                    byteStride=v.byteStride,
                    target=v.target,
                    name=v.name,
                )
            )
        return used[i]

    for a in g.accessors:
        a.bufferView = remap(a.bufferView)
    for im in g.images:
        if im.bufferView is not None and not (drop_images and im.uri):
            im.bufferView = remap(im.bufferView)
    g.bufferViews = new_views
    return nb


def _set_view_targets(g) -> None:
    """bufferView.target for vertex data (ARRAY_BUFFER) and indices (ELEMENT_ARRAY_BUFFER)."""
    want: dict[int, set] = {}
    for m in g.meshes:
        for pr in m.primitives:
            for _name, acc in pr.attributes.__dict__.items():
                if isinstance(acc, int) and g.accessors[acc].bufferView is not None:
                    want.setdefault(g.accessors[acc].bufferView, set()).add(34962)
            if pr.indices is not None and g.accessors[pr.indices].bufferView is not None:
                want.setdefault(g.accessors[pr.indices].bufferView, set()).add(34963)
    for v, targets in want.items():
        if len(targets) == 1:
            g.bufferViews[v].target = targets.pop()


def _add_accessor(g, blob: _Blob, data: np.ndarray, kind: str, with_bounds: bool = False) -> int:
    import pygltflib as gl

    data = np.ascontiguousarray(data, np.float32)
    off, ln = blob.add(data.tobytes())
    g.bufferViews.append(gl.BufferView(buffer=0, byteOffset=off, byteLength=ln))
    acc = gl.Accessor(
        bufferView=len(g.bufferViews) - 1, componentType=_FLOAT, count=int(data.shape[0]), type=kind
    )
    if with_bounds:
        flat = data.reshape(data.shape[0], -1)
        acc.min = [float(v) for v in flat.min(0)]
        acc.max = [float(v) for v in flat.max(0)]
    g.accessors.append(acc)
    return len(g.accessors) - 1


def _flags_text(flags: int) -> list[str]:
    return [n for b, n in FLAG_NAMES.items() if flags & b]


def _f32list(v) -> list[float]:
    return [float(x) for x in np.asarray(v, np.float32).reshape(-1)]


def _set_trs(node, trs: TRS) -> None:
    t = np.asarray(trs.translation, np.float32)
    q = np.asarray(trs.rotation, np.float32)
    s = np.asarray(trs.scale, np.float32)
    node.translation = _f32list(t) if np.any(t != 0) else None
    node.rotation = _f32list(q) if not (q[3] == 1 and not np.any(q[:3])) else None
    node.scale = _f32list(s) if np.any(np.abs(s - 1) > 1e-7) else None
    node.matrix = None


def _sampled_animation(ship: Ship, rig, anim_index: int, fps: float):
    """Key times (float32) and local matrices (N, O, 4, 4) from the game's evaluation, and the moved mask."""
    from madview.scenario import Scenario, clip_duration, frames

    mad = ship.mad
    assert mad is not None  # only a ship with a .mad has animations to sample
    a = mad.animations[anim_index]
    sc = Scenario(anim=a.name)
    duration = clip_duration(ship, sc)
    from madview import limits  # before any sampling: endTime 1e9 or fps 1e9 is refused at once

    limits.check_samples(
        duration,
        fps,
        len(ship.objects),
        f"{ship.name}: animation {a.name!r} (endTime {a.end:g} - startTime {a.start:g})",
        "fps (the .mad's framesPerSecond)" if fps == float(mad.fps) else "fps (--fps)",
    )
    times = sample_times(duration, fps)
    fr = frames(ship, sc, [float(t) for t in times], rig=rig)
    local = np.stack([f.pose.local for f in fr]).astype(np.float64)
    moved = np.asarray(fr[0].pose.animated, bool).copy()
    invalid = np.zeros(len(ship.objects), bool)
    for f in fr:
        if f.pose.valid is not None:
            invalid |= ~np.asarray(f.pose.valid, bool) & moved
    return times, local, moved, duration, invalid


def build_gltf(
    ship,
    *,
    anims: list[str] | None = None,
    fps: float | None = None,
    base=None,
    stripe=None,
    pose: tuple[str | None, float] | None = None,
):
    """The export as a ``pygltflib.GLTF2`` with its binary blob set, plus an :class:`ExportResult` sketch.

    ``anims``: names (case-insensitive) to export, default every animation of the .mad;
    ``fps``: sampling rate (default the .mad's framesPerSecond); ``base``/``stripe``: team colours
    (0..255 RGB, default the renderer's); ``pose``: ``(anim or None, seconds)`` for one static pose
    instead of animations.
    """
    import pygltflib as gl

    from madview.anim.player import resolve_animation
    from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData

    base = tuple(base) if base is not None else DEFAULT_BASE_COLOR
    stripe = tuple(stripe) if stripe is not None else DEFAULT_STRIPE_COLOR
    warnings: list[str] = []
    sd = SceneData.from_ship(ship, base=base, stripe=stripe, warn=warnings.append)
    n_obj = len(ship.objects)
    if sd.object_names != list(ship.objects):  # SceneData follows ship.objects; be loud if not
        raise MadviewError(f"{ship.name}: mesh objects and ship objects disagree; cannot export")

    glb, keys = _trimesh_glb(sd)
    g = gl.GLTF2.load_from_bytes(glb) if glb else gl.GLTF2()
    old_blob = g.binary_blob() or b""

    # ---- animations to export, and which nodes they target
    if fps is not None and not (math.isfinite(float(fps)) and 0 < float(fps) <= 1000):
        raise UsageError(f"--fps {fps}: expected a rate above 0 and at most 1000 frames per second")
    mad = ship.mad
    fps_used = None
    wanted: list[int] = []
    if pose is not None:
        if anims:
            raise UsageError("give either --pose or --anim, not both")
    elif mad is not None:
        wanted = [resolve_animation(mad, a) for a in anims] if anims else list(range(len(mad.animations)))
        wanted = list(dict.fromkeys(wanted))
        f = float(fps) if fps is not None else float(getattr(mad, "fps", 30.0) or 30.0)
        if not (math.isfinite(f) and f > 0):
            f = 30.0
        fps_used = f
    elif anims:
        raise UsageError(f"{ship.name}: no .mad loaded, so no animation {anims[0]!r} to export")

    rig = None
    samples = []
    if wanted:
        from madview.scenario import rig_for

        rig = rig_for(ship)
        for ai in wanted:
            samples.append((ai, *_sampled_animation(ship, rig, ai, fps_used)))
    targeted = np.zeros(n_obj, bool)
    for _ai, _t, _l, moved, _d, _inv in samples:
        targeted |= moved

    # ---- the local matrices the nodes hold: rest, or the static pose
    node_local = np.asarray(ship.rest, np.float64).copy()
    pose_label = None
    if pose is not None:
        from madview.scenario import Scenario, frames

        anim_name, t = pose
        if anim_name is not None and mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so no animation {anim_name!r} for --pose")
        fr = frames(ship, Scenario(anim=anim_name), [float(t)])[0]
        node_local = np.asarray(fr.pose.local, np.float64)
        pose_label = f"{fr.animation}@{t:g}" if fr.animation else "rest"

    # ---- materials: one per GEO material used, Homeworld name, GEO data in extras
    prim_of = {m.name: m.primitives[0] for m in g.meshes}
    mat_index: dict[int, int] = {}
    materials = []
    first_prim = {}
    for _o, m, key in keys:
        first_prim.setdefault(m, prim_of[key])
    for m in sorted(first_prim):  # in the GEO's order
        prim = first_prim[m]
        if m not in mat_index:
            src = g.materials[prim.material] if prim.material is not None else gl.Material()
            nm = copy.deepcopy(src)
            dm = sd.materials[m]
            nm.name = dm.name or f"material{m}"
            nm.extras = {
                "homeworld": {
                    "index": m,
                    "flags": int(dm.flags),
                    "flagNames": _flags_text(int(dm.flags)),
                    "ambient": [round(c * 255) for c in dm.ambient],
                    "diffuse": [round(c * 255) for c in dm.diffuse],
                    "specular": [round(c * 255) for c in dm.specular],
                    "texture": dm.texture_name,
                }
            }
            mat_index[m] = len(materials)
            materials.append(nm)
    for _o, m, key in keys:
        prim_of[key].material = mat_index[m]

    # ---- images/textures: one image per distinct PNG, named after the .lif; one texture each
    img_new: dict[int, int] = {}  # old image index -> new
    images: list = []
    by_view: dict[int, int] = {}
    for i, im in enumerate(g.images):
        k = im.bufferView
        if k in by_view:
            img_new[i] = by_view[k]
        else:
            by_view[k] = img_new[i] = len(images)
            images.append(gl.Image(bufferView=k, mimeType=im.mimeType))
    textures: list = []
    tex_of_image: dict[int, int] = {}

    def retex(info, texname):
        if info is None:
            return None
        ni = img_new[g.textures[info.index].source]
        if texname and not images[ni].name:
            images[ni].name = texname
        if ni not in tex_of_image:
            tex_of_image[ni] = len(textures)
            textures.append(gl.Texture(source=ni, sampler=0))
        if texname and not textures[tex_of_image[ni]].name:
            textures[tex_of_image[ni]].name = texname
        info.index = tex_of_image[ni]
        return info

    for nm in materials:
        tname = nm.extras["homeworld"]["texture"]
        if nm.pbrMetallicRoughness is not None:
            nm.pbrMetallicRoughness.baseColorTexture = retex(nm.pbrMetallicRoughness.baseColorTexture, tname)
        nm.emissiveTexture = retex(nm.emissiveTexture, tname)
    g.materials, g.images, g.textures = materials, images, textures
    g.samplers = (
        [gl.Sampler(magFilter=_LINEAR, minFilter=_LINEAR_MIPMAP_LINEAR, wrapS=_REPEAT, wrapT=_REPEAT)]
        if textures
        else []
    )

    # ---- one mesh per object (its material batches as primitives), one node per object
    meshes = []
    mesh_of_obj: dict[int, int] = {}
    for o, _m, key in keys:
        if o not in mesh_of_obj:
            mesh_of_obj[o] = len(meshes)
            meshes.append(gl.Mesh(name=ship.objects[o], primitives=[]))
        meshes[mesh_of_obj[o]].primitives.append(prim_of[key])
    g.meshes = meshes

    root = gl.Node(
        name=ship.name,
        rotation=list(ROOT_ROTATION),
        children=[],
        extras={"madview": "game frame (x up, y right, z forward) -> glTF (+Y up, +Z forward)"},
    )
    nodes = [root]
    for p in range(n_obj):
        nd = gl.Node(name=ship.objects[p], mesh=mesh_of_obj.get(p), children=[])
        trs = decompose(node_local[p])
        if trs.shear > 0 or trs.error > 1e-4 * max(1.0, float(np.abs(node_local[p]).max())):
            if targeted[p]:
                warnings.append(
                    f"object {ship.objects[p]!r}: its {'pose' if pose else 'rest'} matrix has shear {trs.shear:.2g}, "
                    f"which glTF's translation/rotation/scale cannot hold; it is animated (glTF animates TRS "
                    f"only), so its rest pose is written as the nearest rotation and scale "
                    f"(largest matrix error {trs.error:.2g})"
                )
                _set_trs(nd, trs)
            else:
                warnings.append(
                    f"object {ship.objects[p]!r}: its {'pose' if pose else 'rest'} matrix has shear {trs.shear:.2g}; "
                    "written as an exact matrix (no animation moves it)"
                )
                nd.matrix = [float(v) for v in np.asarray(node_local[p], np.float32).T.reshape(-1)]
        else:
            _set_trs(nd, trs)
        nodes.append(nd)
    for p in range(n_obj):
        par = int(ship.parents[p])
        (nodes[par + 1] if par >= 0 else root).children.append(p + 1)
    for nd in nodes:
        if not nd.children:
            nd.children = []
    g.nodes = nodes
    g.scenes = [gl.Scene(name=ship.name, nodes=[0])]
    g.scene = 0

    # ---- pack the mesh data (vertex/index views get their targets), then the animations
    blob = _compact(g, old_blob)
    _set_view_targets(g)
    infos: list[AnimationInfo] = []
    for ai, times, local, moved, duration, invalid in samples:
        a = mad.animations[ai]
        anim = gl.Animation(name=a.name, channels=[], samplers=[])
        t_acc = _add_accessor(g, blob, times, "SCALAR", with_bounds=True)
        objs = []
        for o in np.flatnonzero(moved):
            m = local[:, o]
            tr = m[:, :3, 3]
            s = np.linalg.norm(m[:, :3, :3], axis=1)
            r = m[:, :3, :3] / s[:, None, :]
            q = hemisphere_continuous(quat_from_matrix(r))
            rest_s = decompose(node_local[o]).scale
            chans = [("translation", tr, "VEC3"), ("rotation", q, "VEC4")]
            if np.any(np.abs(s - 1) > 1e-6) or np.any(np.abs(rest_s - 1) > 1e-6):
                chans.append(("scale", s, "VEC3"))
            for path, values, kind in chans:
                out_acc = _add_accessor(g, blob, values, kind)
                anim.samplers.append(gl.AnimationSampler(input=t_acc, output=out_acc, interpolation="LINEAR"))
                anim.channels.append(
                    gl.AnimationChannel(
                        sampler=len(anim.samplers) - 1,
                        target=gl.AnimationChannelTarget(node=int(o) + 1, path=path),
                    )
                )
            objs.append(ship.objects[o])
        bad = [ship.objects[o] for o in np.flatnonzero(invalid)]
        if bad:
            warnings.append(
                f"animation {a.name!r}: the game's spline gives no value for {', '.join(bad)} at some "
                "times (madview's fallback was sampled; see madview check)"
            )
        loop = bool(int(a.flags) & 1)
        anim.extras = {
            "homeworld": {
                "start": float(np.float32(a.start)),
                "end": float(np.float32(a.end)),
                "loop": loop,
                "fps": fps_used,
                "index": int(ai),
            }
        }
        if anim.channels:
            g.animations.append(anim)
        else:
            warnings.append(f"animation {a.name!r} moves no mesh object: not exported")
        infos.append(AnimationInfo(a.name, int(times.shape[0]), float(duration), float(fps_used), objs, loop))

    data = blob.bytes()
    g.buffers = [gl.Buffer(byteLength=len(data))] if data else []
    if not data:
        g.bufferViews = []
    g.set_binary_blob(data)
    from madview import __version__

    g.asset = gl.Asset(version="2.0", generator=f"madview {__version__} (trimesh, pygltflib)")
    g.extras = {
        "homeworld": {
            "ship": ship.name,
            "source": ship.source,
            "lod": int(getattr(ship, "lod_index", 0)),
            "teamColors": {"base": list(base), "stripe": list(stripe)},
        }
    }
    res = ExportResult(
        path=Path(),
        files=[],
        format="glb",
        nodes=len(nodes),
        meshes=len(meshes),
        materials=len(materials),
        textures=len(textures),
        triangles=sd.triangle_count,
        animations=infos,
        pose=pose_label,
        warnings=warnings,
    )
    return g, res


# ---------------------------------------------------------------------------- writing


_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def _side_name(stem: str, name: str | None, i: int, ext: str) -> str:
    n = _SAFE.sub("_", name or "") or f"image{i}"
    return f"{stem}_{n}{ext}"


def serialize(g, path: Path) -> dict[Path, bytes]:
    """The files a GLTF2 becomes at ``path``: one ``.glb``, or ``.gltf`` + ``.bin`` + one PNG per image."""
    import pygltflib as gl

    path = Path(path)
    if path.suffix.lower() == ".glb":
        return {path: b"".join(g.save_to_bytes())}
    g = copy.deepcopy(g)
    blob = g.binary_blob() or b""
    out: dict[Path, bytes] = {}
    stem = path.stem
    for i, im in enumerate(g.images):
        if im.bufferView is None:
            continue
        v = g.bufferViews[im.bufferView]
        data = blob[(v.byteOffset or 0) : (v.byteOffset or 0) + v.byteLength]
        ext = ".png" if (im.mimeType or "").endswith("png") else ".jpg"
        name = _side_name(stem, im.name, i, ext)
        while path.with_name(name) in out:
            name = _side_name(stem, f"{im.name}_{i}", i, ext)
        out[path.with_name(name)] = data
        im.uri = name
        im.mimeType = None
        im.bufferView = None
    nb = _compact(g, blob, drop_images=True)
    data = nb.bytes()
    if data:
        bin_name = f"{stem}.bin"
        g.buffers = [gl.Buffer(byteLength=len(data), uri=bin_name)]
        out[path.with_name(bin_name)] = data
    else:
        g.buffers, g.bufferViews = [], []
    g.destroy_binary_blob()
    text = g.gltf_to_json(indent=1).encode("utf-8")
    return {path: text, **out}


def export_gltf(
    ship,
    path,
    *,
    anims: list[str] | None = None,
    fps: float | None = None,
    base=None,
    stripe=None,
    pose: tuple[str | None, float] | None = None,
    force: bool = False,
    validate: bool = False,
) -> ExportResult:
    """Write ``ship`` as ``.glb`` or ``.gltf`` (+ side files) at ``path``; see :func:`build_gltf`.

    Refuses to overwrite any file it would write unless ``force`` (:class:`OutputExistsError`,
    checked before anything is computed and again before writing). ``validate``: run the Khronos
    validator afterwards (:func:`validate_gltf`); MadviewError when it is not installed.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in (".glb", ".gltf"):
        raise UsageError(f"output {str(path)!r}: glTF export writes .glb or .gltf")
    check_targets([path], force)
    if validate and not validator_available():
        raise MadviewError(
            "--validate needs the Khronos glTF validator: npm install -g gltf-validator "
            "(and node), or set MADVIEW_GLTF_VALIDATOR to its folder"
        )
    g, res = build_gltf(ship, anims=anims, fps=fps, base=base, stripe=stripe, pose=pose)
    contents = serialize(g, path)
    res.files = write_files(contents, force)
    res.path = path
    res.format = ext[1:]
    if validate:
        res.validation = validate_gltf(path)
    return res


# ---------------------------------------------------------------------------- validation

_VALIDATE_JS = r"""
const fs = require('fs'), path = require('path');
const v = require('gltf-validator');
const f = process.argv[1];
const dir = path.dirname(f);
v.validateBytes(new Uint8Array(fs.readFileSync(f)), {
  uri: path.basename(f), maxIssues: 200,
  externalResourceFunction: (uri) => new Promise((res, rej) => {
    fs.readFile(path.join(dir, decodeURIComponent(uri)), (e, d) => e ? rej(e.toString()) : res(new Uint8Array(d)));
  }),
}).then((r) => { process.stdout.write(JSON.stringify(r)); }, (e) => { console.error(String(e)); process.exit(1); });
"""


def _node_path() -> str | None:
    """A NODE_PATH under which ``require('gltf-validator')`` works, or None."""
    node = shutil.which("node")
    if node is None:
        return None
    cands = []
    env = os.environ.get("MADVIEW_GLTF_VALIDATOR")
    if env:
        p = Path(env)
        cands += [p.parent if p.name == "gltf-validator" else p, p / "node_modules"]
    cands += [Path("/usr/lib/node_modules"), Path("/usr/local/lib/node_modules"), Path.cwd() / "node_modules"]
    for c in cands:
        if (c / "gltf-validator" / "package.json").is_file():
            return str(c)
    npm = shutil.which("npm")
    if npm:
        try:
            root = subprocess.run(
                [npm, "root", "-g"], capture_output=True, text=True, timeout=30
            ).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            root = ""
        if root and (Path(root) / "gltf-validator" / "package.json").is_file():
            return root
    return None


def validator_available() -> bool:
    return _node_path() is not None


def validate_gltf(path) -> ValidationReport:
    """Run the Khronos glTF validator (npm ``gltf-validator``, under node) on a .glb/.gltf file."""
    np_ = _node_path()
    if np_ is None:
        raise MadviewError("the Khronos glTF validator is not installed (npm install -g gltf-validator)")
    env = dict(os.environ)
    env["NODE_PATH"] = np_ + (os.pathsep + env["NODE_PATH"] if env.get("NODE_PATH") else "")
    p = subprocess.run(
        [shutil.which("node"), "-e", _VALIDATE_JS, str(Path(path).resolve())],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    if p.returncode != 0:
        raise MadviewError(f"glTF validator failed on {path}: {p.stderr.strip()[:500]}")
    r = json.loads(p.stdout)
    iss = r.get("issues", {})
    try:
        version = json.loads((Path(np_) / "gltf-validator" / "package.json").read_text()).get("version", "")
    except (OSError, ValueError):
        version = ""
    return ValidationReport(
        errors=int(iss.get("numErrors", 0)),
        warnings=int(iss.get("numWarnings", 0)),
        infos=int(iss.get("numInfos", 0)),
        hints=int(iss.get("numHints", 0)),
        messages=list(iss.get("messages", [])),
        version=version,
    )
