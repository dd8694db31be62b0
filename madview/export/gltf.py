"""glTF 2.0 export: the ship's hierarchy, meshes, materials, team-coloured textures and animations.

How the pieces are made
-----------------------
The glTF JSON and its binary buffer are written here directly, with numpy and the json module
(no trimesh or pygltflib round trip: the time and memory are linear in objects, triangles and
keys, so a 20,000-deep object chain exports in seconds):

* **Mesh data** comes from :class:`madview.model.SceneData` (the renderer's own indexed
  triangles, smooth/flat normals and UVs): one primitive per (object, material) batch, its
  vertices equal in position, normal and UV merged; indices ``uint32``, the rest ``float32``,
  each accessor with its bounds. Identical data shares one accessor (a chain of one repeated
  part stores the part once).
* One **node** per object (Homeworld's hierarchy and names, rest matrices as
  translation/rotation/scale), one **mesh** per object with triangles, one **material** per GEO
  material used (a PBR material: diffuse as base colour, self-illumination as emissive;
  Homeworld's name, the GEO colours and flags kept in ``extras.homeworld``), one embedded **PNG**
  (Pillow) and texture per team-coloured ``.lif`` used, named after it.
* **The ship record** (:mod:`madview.gltfrecord`) in node extras: on the root, the .shp groups,
  thresholds and MadStartInfo, the .lod levels, the .mad's clips, fps and keys; on each object,
  its game name, exact rest matrix and pre-order place. ``madview import`` restores them.
* **Every other mesh level** under a root of its own (``SHIP LODn``, turned like the first),
  all in a second glTF scene: viewers show the default one, import rebuilds each level.
* **Animations are sampled** from :func:`madview.scenario.frames` — the same evaluation
  ``madview pose`` prints, never a re-interpretation of the TCB spline — at the file's
  framesPerSecond (or ``fps``), times from 0 (seconds since the animation's start; the last key is
  the animation's end), LINEAR interpolation, rotations as unit quaternions kept on one hemisphere
  from key to key. Only objects whose track takes part in an animation get channels; every other
  node keeps its rest pose, as in the game.

The buffer holds the mesh data, then the images (``.glb`` only; a ``.gltf`` gets them as side
files ``STEM_TEXTURE.png`` and its buffer as ``STEM.bin``), then the animation data.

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
import struct
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import MadviewError, UsageError
from madview.formats import geo as geo_fmt
from madview.gltfmath import decompose, quat_from_matrix, trs_matrix
from madview.safefile import check_targets, write_files

if TYPE_CHECKING:
    import trimesh

    from madview.ship import Ship

__all__ = [
    "GAME_TO_GLTF",
    "ROOT_ROTATION",
    "AnimationInfo",
    "ExportResult",
    "ValidationReport",
    "build_gltf",
    "export_gltf",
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

FLAG_NAMES = geo_fmt.MAT_FLAG_NAMES

_FLOAT = 5126
_UINT = 5125
_ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963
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
    levels: list[tuple[int, int]] = field(default_factory=list)  # other mesh levels: (level, triangles)
    warnings: list[str] = field(default_factory=list)
    validation: ValidationReport | None = None

    @property
    def bytes(self) -> int:
        return sum(p.stat().st_size for p in self.files if p.exists())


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


# ---------------------------------------------------------------------------- trimesh (OBJ/STL)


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


# ---------------------------------------------------------------------------- the glTF document


def _prune(d: dict) -> dict:
    """Drop keys whose value is None or empty (lists, dicts, strings), recursively, in place."""
    for k, v in list(d.items()):
        if v is None or (isinstance(v, (list, dict, str, tuple)) and len(v) == 0):
            del d[k]
        elif isinstance(v, dict):
            _prune(v)
            if not v:
                del d[k]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                if isinstance(item, dict):
                    _prune(item)
    return d


#: JSON text of one value, compact, strict (no NaN): json's C encoder
_ENC = json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode


class _Raw(list):
    """A JSON array kept as its elements' JSON texts (encoded when made: a 20,000-node hierarchy
    holds 20,000 short strings rather than 20,000 dicts of lists)."""


def _json_text(doc: dict, lines: bool) -> bytes:
    """``doc`` as JSON: compact (``.glb``), or (``lines``, ``.gltf``) one line per top-level entry
    and per element of a top-level array, each written by the C encoder (Python's indenting
    encoder is ~10x slower and holds a string per token)."""
    items = []
    for k, v in doc.items():
        if isinstance(v, list) and v:
            elems = v if isinstance(v, _Raw) else [_ENC(x) for x in v]
            sep, open_, close = (",\n  ", "[\n  ", "\n ]") if lines else (",", "[", "]")
            items.append(f"{_ENC(k)}:{open_}{sep.join(elems)}{close}")
        else:
            items.append(f"{_ENC(k)}:{_ENC(v)}")
    text = "{\n " + ",\n ".join(items) + "\n}\n" if lines else "{" + ",".join(items) + "}"
    return text.encode("utf-8")


class _Doc:
    """A glTF being assembled: its JSON and the bytes of each bufferView.

    ``views[i]`` is ``[data, target]``; accessors (kept as JSON text) refer to them by index. The
    images' PNG bytes are kept apart: a ``.glb`` stores them in views after all the others, a
    ``.gltf`` writes them as side files, so no other index changes between the two.
    :meth:`glb` and :meth:`gltf` lay the views out in one buffer (4-byte aligned) and write the
    ``buffers``/``bufferViews`` arrays.
    """

    def __init__(self):
        self.json: dict = {}
        self.accessors = _Raw()
        self.views: list[list] = []
        self.images: list[tuple[str, bytes]] = []  # (name, PNG)
        self._mesh_views: dict[bytes, int] = {}
        self._mesh_accessors: dict[tuple, int] = {}

    def view(self, data: bytes, target: int | None = None) -> int:
        self.views.append([data, target])
        return len(self.views) - 1

    def _accessor(self, acc: dict) -> int:
        self.accessors.append(_ENC(acc))
        return len(self.accessors) - 1

    def mesh_accessor(self, data: np.ndarray, component: int, kind: str, target: int, role: str) -> int:
        """An accessor of vertex or index data with its bounds.

        Identical data in the same role (the parts of a chain of one repeated part) shares one
        accessor; identical bytes share one bufferView.
        """
        raw = data.tobytes()
        key = (raw, component, kind, role)
        got = self._mesh_accessors.get(key)
        if got is not None:
            return got
        v = self._mesh_views.get(raw)
        if v is None:
            v = self._mesh_views[raw] = self.view(raw, target)
        elif self.views[v][1] != target:
            self.views[v][1] = None  # one view read both ways: no target hint
        flat = data.reshape(data.shape[0], -1) if data.ndim > 1 else data.reshape(-1, 1)
        acc = {
            "bufferView": v,
            "byteOffset": 0,
            "componentType": component,
            "normalized": False,
            "count": int(data.size if kind == "SCALAR" else flat.shape[0]),
            "type": kind,
            "max": [float(x) for x in flat.max(0)],
            "min": [float(x) for x in flat.min(0)],
        }
        self._mesh_accessors[key] = self._accessor(acc)
        return self._mesh_accessors[key]

    def float_accessor(self, data: np.ndarray, kind: str, with_bounds: bool = False) -> int:
        """An accessor of float32 data in a view of its own (animation keys and values)."""
        data = np.ascontiguousarray(data, np.float32)
        acc = {
            "bufferView": self.view(data.tobytes()),
            "byteOffset": 0,
            "componentType": _FLOAT,
            "normalized": False,
            "count": int(data.shape[0]),
            "type": kind,
        }
        if with_bounds:
            flat = data.reshape(data.shape[0], -1)
            acc["max"] = [float(v) for v in flat.max(0)]
            acc["min"] = [float(v) for v in flat.min(0)]
        return self._accessor(acc)

    @staticmethod
    def _layout(pieces: list[tuple[bytes, int | None]]) -> tuple[bytes, list[dict]]:
        parts: list[bytes] = []
        size = 0
        out: list[dict] = []
        for data, target in pieces:
            pad = (-size) % 4
            if pad:
                parts.append(b"\0" * pad)
                size += pad
            bv = {"buffer": 0, "byteOffset": size, "byteLength": len(data)}
            if target is not None:
                bv["target"] = target
            out.append(bv)
            parts.append(data)
            size += len(data)
        parts.append(b"\0" * ((-size) % 4))
        return b"".join(parts), out

    def _document(self, blob: bytes, views: list[dict], images: list[dict], uri=None) -> dict:
        """The JSON: empty and None entries left out. ``nodes``, ``meshes`` and the accessors are made
        without any (and are the big arrays of a deep hierarchy), so only the rest is pruned."""
        big = {k: v for k, v in self.json.items() if isinstance(v, _Raw)}
        doc = _prune({k: v for k, v in self.json.items() if k not in big})
        if self.accessors:
            doc["accessors"] = self.accessors
        if images:
            doc["images"] = images
        if blob:
            doc["buffers"] = [{"byteLength": len(blob), "uri": uri} if uri else {"byteLength": len(blob)}]
            doc["bufferViews"] = views
        return {**doc, **{k: v for k, v in big.items() if v}}

    def glb(self) -> bytes:
        n = len(self.views)
        blob, views = self._layout([(d, t) for d, t in self.views] + [(png, None) for _n, png in self.images])
        images = [
            {"bufferView": n + i, "mimeType": "image/png", "name": name}
            for i, (name, _png) in enumerate(self.images)
        ]
        text = _json_text(self._document(blob, views, images), lines=False)
        text += b" " * ((-len(text)) % 4)
        chunks = [struct.pack("<II", len(text), 0x4E4F534A), text]
        if blob:
            chunks += [struct.pack("<II", len(blob), 0x004E4942), blob]
        body = b"".join(chunks)
        return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body

    def gltf(self, path: Path) -> dict[Path, bytes]:
        """``.gltf`` + ``.bin`` + one PNG per image beside it (named ``STEM_IMAGE.png``)."""
        out: dict[Path, bytes] = {}
        stem = path.stem
        images = []
        for i, (im_name, png) in enumerate(self.images):
            name = _side_name(stem, im_name, i, ".png")
            while path.with_name(name) in out:
                name = _side_name(stem, f"{im_name}_{i}", i, ".png")
            out[path.with_name(name)] = png
            images.append({"uri": name, "name": im_name})
        blob, views = self._layout([(d, t) for d, t in self.views])
        bin_name = f"{stem}.bin"
        files = {path: _json_text(self._document(blob, views, images, uri=bin_name), lines=True), **out}
        if blob:
            files[path.with_name(bin_name)] = blob
        return files


def _flags_text(flags: int) -> list[str]:
    return [n for b, n in FLAG_NAMES.items() if flags & b]


def hemisphere_continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) — or (N, K, 4): K tracks — each flipped to the side of the one before it."""
    q = np.array(q, np.float64)
    if q.shape[0] < 2:
        return q
    d = np.einsum("i...k,i...k->i...", q[1:], q[:-1])
    if (d == 0).any():  # a flip at exactly 90 degrees restarts the sign: do it key by key
        for i in range(1, q.shape[0]):
            flip = np.einsum("...k,...k->...", q[i], q[i - 1]) < 0
            q[i] = np.where(flip[..., None], -q[i], q[i])
        return q
    sign = np.cumprod(np.where(d < 0, -1.0, 1.0), axis=0)
    q[1:] *= sign[..., None]
    return q


class _Batches:
    """Every batch with triangles, its vertices merged: :meth:`items` yields ``(object, material,
    positions, normals, uvs, indices)`` one at a time, slices of one array each (no SceneData kept).

    Vertices equal in position, normal and UV are merged, batch by batch, in the order their
    triangles first use them; normals are made unit length in float64. One sort over all batches
    (a deep chain has one batch per object).
    """

    def __init__(self, sd):
        bs = [b for b in sd.meshes if b.count]
        self.objects = [b.object for b in bs]
        self.materials = [b.material for b in bs]
        self.triangles = sum(b.triangle_count for b in bs)
        if bs:
            self._arrays = _merge_vertices(bs)

    def items(self):
        if not self.objects:
            return
        pos, nrm, uv, faces, vb, tri_start = self._arrays
        for i, (o, m) in enumerate(zip(self.objects, self.materials)):
            v0, v1 = int(vb[i]), int(vb[i + 1])
            f = (faces[tri_start[i] : tri_start[i + 1]] - v0).astype(np.uint32)
            yield o, m, pos[v0:v1], nrm[v0:v1], uv[v0:v1], f


def _merge_vertices(bs):
    """The merged vertices (positions, normals, UVs), corners and each batch's starts; see :class:`_Batches`."""
    nv = np.array([b.n_vertices for b in bs], np.int64)
    vstart = np.concatenate([[0], np.cumsum(nv)])
    n = int(vstart[-1])
    rows = np.empty((n, 10), np.float32)  # batch id (as two float32 words of int64), pos, normal, uv
    for i, b in enumerate(bs):
        r = rows[vstart[i] : vstart[i + 1]]
        r[:, 2:5] = b.vertices
        r[:, 5:8] = b.vertex_normals
        r[:, 8:10] = b.vertex_uvs
    rows[:, 2:] += np.float32(0.0)  # -0.0 and 0.0 are one value
    rows[:, :2].view(np.int64)[:, 0] = np.repeat(np.arange(len(bs), dtype=np.int64), nv)
    key = np.ascontiguousarray(rows).view(np.dtype((np.void, rows.dtype.itemsize * rows.shape[1])))
    _, first_row, value = np.unique(key.reshape(-1), return_index=True, return_inverse=True)
    value = value.reshape(-1)
    nc = np.array([b.indices.size for b in bs], np.int64)
    tri_start = np.concatenate([[0], np.cumsum(nc)])
    corners = np.concatenate([b.indices.reshape(-1) for b in bs]).astype(np.int64)
    corners += np.repeat(vstart[:-1], nc)
    cv = value[corners]  # each corner's distinct vertex
    n_val = first_row.size
    first_use = np.full(n_val, corners.size, np.int64)
    first_use[cv[::-1]] = np.arange(corners.size - 1, -1, -1)
    used = np.flatnonzero(first_use < corners.size)
    order = used[np.argsort(first_use[used], kind="stable")]  # batch by batch: corners come so
    rank = np.full(n_val, -1, np.int64)
    rank[order] = np.arange(order.size)
    faces = rank[cv]
    src = first_row[order]
    pos = rows[src, 2:5]
    nrm = rows[src, 5:8].astype(np.float64)
    ln = np.sqrt((nrm * nrm).sum(1))
    nrm = (nrm / np.where(ln > 0, ln, 1.0)[:, None]).astype(np.float32)
    uv = rows[src, 8:10]
    batch_of = rows[src, :2].copy().view(np.int64)[:, 0]
    vb = np.searchsorted(batch_of, np.arange(len(bs) + 1))
    return pos, nrm, uv, faces, vb, tri_start


def _png(arr: np.ndarray) -> bytes:
    """A texture as PNG (RGBA where some alpha < 255, else RGB), as Pillow writes it."""
    import io

    a = np.ascontiguousarray(arr, np.uint8)
    buf = io.BytesIO()
    _pil(a, bool((a[..., 3] < 255).any())).save(buf, format="png")
    return buf.getvalue()


def _material_json(dm, m: int, texture: int | None) -> dict:
    """One GEO material as a glTF PBR material: diffuse as base colour, self-illumination as emissive."""
    diffuse = [float(c) for c in dm.diffuse[:3]]
    base = (np.clip(np.nan_to_num(np.asarray(diffuse + [1.0])) * 255, 0, 255).round() / 255).tolist()
    spec = float(np.mean(dm.specular[:3]))
    pbr: dict = {
        "baseColorFactor": base,
        "metallicFactor": 0.0,
        "roughnessFactor": float(np.clip(1.0 - 0.5 * spec, 0.3, 1.0)),
    }
    out: dict = {
        "name": dm.name or f"material{m}",
        "pbrMetallicRoughness": pbr,
        "emissiveFactor": [0.0, 0.0, 0.0],
        "alphaMode": "BLEND" if dm.translucent else "OPAQUE",
        "doubleSided": bool(dm.two_sided),
    }
    if texture is not None:
        pbr["baseColorTexture"] = {"index": texture, "texCoord": 0}
    if dm.self_illum:
        if texture is not None:
            out["emissiveTexture"] = {"index": texture, "texCoord": 0}
            out["emissiveFactor"] = [1.0, 1.0, 1.0]
        else:
            out["emissiveFactor"] = diffuse
    out["extras"] = {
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
    return out


class _Looks:
    """The materials, textures and images of every level exported, each stored once."""

    def __init__(self, doc: _Doc):
        self.doc = doc
        self.materials: list[dict] = []
        self.tex_names: list[str] = []
        self._material: dict[str, int] = {}
        self._texture: dict[tuple[str, bytes], int] = {}

    def level(self, sd, used: list[int]) -> dict[int, int]:
        """glTF material index of each GEO material ``used`` by one level's SceneData."""
        out = {}
        for m in used:
            dm = sd.materials[m]
            tex = None
            k = dm.texture
            if k is not None and k in sd.textures:
                name = dm.texture_name or k
                png = _png(sd.textures[k])
                tex = self._texture.get((name, png))
                if tex is None:
                    tex = self._texture[(name, png)] = len(self.tex_names)
                    self.tex_names.append(name)
                    self.doc.images.append((name, png))
            mj = _material_json(dm, m, tex)
            key = _ENC(mj)
            if key not in self._material:
                self._material[key] = len(self.materials)
                self.materials.append(mj)
            out[m] = self._material[key]
        return out


def _level_meshes(doc: _Doc, looks: _Looks, meshes: _Raw, sd, batches: _Batches, names) -> dict[int, int]:
    """One mesh per object of one level (its material batches as primitives), appended to
    ``meshes``; returns each object's mesh index."""
    mat_index = looks.level(sd, sorted(set(batches.materials)))
    mesh_of_obj: dict[int, int] = {}
    mesh_prims: list[list[dict]] = []
    prims: dict[tuple, dict] = {}  # identical primitives (a chain of one part) share one dict
    for o, m, pos, nrm, uv, faces in batches.items():
        ind = doc.mesh_accessor(faces.reshape(-1), _UINT, "SCALAR", _ELEMENT_ARRAY_BUFFER, "indices")
        p = doc.mesh_accessor(pos, _FLOAT, "VEC3", _ARRAY_BUFFER, "POSITION")
        t = doc.mesh_accessor(uv, _FLOAT, "VEC2", _ARRAY_BUFFER, "TEXCOORD_0")
        nm = doc.mesh_accessor(nrm, _FLOAT, "VEC3", _ARRAY_BUFFER, "NORMAL")
        key = (ind, p, t, nm, mat_index[m])
        prim = prims.get(key)
        if prim is None:
            prim = prims[key] = {
                "attributes": {"POSITION": p, "NORMAL": nm, "TEXCOORD_0": t},
                "indices": ind,
                "mode": 4,
                "material": mat_index[m],
            }
        if o not in mesh_of_obj:
            mesh_of_obj[o] = len(meshes) + len(mesh_prims)
            mesh_prims.append([])
        mesh_prims[mesh_of_obj[o] - len(meshes)].append(prim)
    obj_of_mesh = sorted(mesh_of_obj, key=mesh_of_obj.__getitem__)
    meshes.extend(
        _ENC({"name": names[o], "primitives": pr} if names[o] else {"primitives": pr})
        for o, pr in zip(obj_of_mesh, mesh_prims)
    )
    return mesh_of_obj


def _rest_record(name: str, rest: np.ndarray | None, index: int) -> dict:
    """An object node's ``extras``: the game name, its place in the hierarchy's pre-order (a tool
    may sort siblings by name) and, where given, the rest matrix (each number the shortest
    decimal of its float32 value, the .geo's own precision)."""
    from madview import gltfrecord

    rec: dict = {"name": name, "index": index}
    if rest is not None:
        m = np.asarray(rest, np.float32).reshape(4, 4)
        rec["rest"] = [[float(str(v)) for v in row] for row in m]
    return {gltfrecord.KEY: rec}


def _level_nodes(
    nodes: _Raw, ship, node_local: np.ndarray, mesh_of_obj: dict[int, int], targeted, warnings, what: str
) -> tuple[list[int], np.ndarray]:
    """Append one node per object of ``ship``'s shown level (pre-order, so a parent comes first),
    holding ``node_local`` as TRS (or an exact matrix where shear needs one and no animation moves
    it). Returns the node indices of its top objects and each object's scale."""
    first = len(nodes)
    n_obj = len(ship.objects)
    trs = decompose(node_local)
    tr, rot, sc, shear, err = trs.translation, trs.rotation, trs.scale, trs.shear, trs.error
    scale_ref = np.maximum(1.0, np.abs(node_local).max(axis=(1, 2), initial=0.0))
    bad = (shear > 0) | (err > 1e-4 * scale_ref)
    for p in np.flatnonzero(bad).tolist():
        if targeted[p]:
            warnings.append(
                f"object {ship.objects[p]!r}: its {what} matrix has shear {shear[p]:.2g}, "
                f"which glTF's translation/rotation/scale cannot hold; it is animated (glTF animates TRS "
                f"only), so its rest pose is written as the nearest rotation and scale "
                f"(largest matrix error {err[p]:.2g})"
            )
        else:
            warnings.append(
                f"object {ship.objects[p]!r}: its {what} matrix has shear {shear[p]:.2g}; "
                "written as an exact matrix (no animation moves it)"
            )
    as_matrix = (bad & ~np.asarray(targeted, bool)).tolist()  # the exact matrix; else TRS
    t32, q32, s32 = (np.asarray(a, np.float32) for a in (tr, rot, sc))
    has_t = np.any(t32 != 0, axis=1).tolist()  # each left out where it is the default
    has_q = (~((q32[:, 3] == 1) & ~np.any(q32[:, :3] != 0, axis=1))).tolist()
    has_s = np.any(np.abs(s32 - 1) > 1e-7, axis=1).tolist()
    # the rest matrix goes into the record where the node's own numbers, as import reads them back
    # in float32, are not exactly it: a node an animation moves (a tool may write its pose), a
    # static pose, rotations that do not come back to the bit
    q_w = np.where(np.asarray(has_q)[:, None], q32, np.array([0, 0, 0, 1], np.float32))
    back = trs_matrix(
        np.where(np.asarray(has_t)[:, None], t32, 0), q_w, np.where(np.asarray(has_s)[:, None], s32, 1)
    ).astype(np.float32)
    back[as_matrix] = np.asarray(node_local, np.float32)[as_matrix]
    rest32 = np.asarray(ship.rest, np.float32).reshape(-1, 4, 4)
    keep_rest = (~np.all(back == rest32, axis=(1, 2)) | np.asarray(targeted, bool)).tolist()
    children: list[list[int]] = [[] for _ in range(n_obj + 1)]
    for p, par in enumerate(np.asarray(ship.parents, np.int64).tolist()):
        children[par + 1 if par >= 0 else 0].append(first + p)
    for p, name in enumerate(ship.objects):
        nd: dict = {"name": name} if name else {}
        mi = mesh_of_obj.get(p)
        if mi is not None:
            nd["mesh"] = mi
        if as_matrix[p]:
            nd["matrix"] = np.asarray(node_local[p], np.float32).T.reshape(-1).tolist()
        else:
            if has_t[p]:
                nd["translation"] = t32[p].tolist()
            if has_q[p]:
                nd["rotation"] = q32[p].tolist()
            if has_s[p]:
                nd["scale"] = s32[p].tolist()
        if children[p + 1]:
            nd["children"] = children[p + 1]
        if not ship.markers_only:
            nd["extras"] = _rest_record(name, ship.rest[p] if keep_rest[p] else None, p)
        nodes.append(_ENC(nd))
    return children[0], sc


def _sampled_animation(
    ship: Ship, rig, anim_index: int, fps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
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
    """The export as a :class:`_Doc` (JSON + bufferView bytes), plus an :class:`ExportResult` sketch.

    ``anims``: names (case-insensitive) to export, default every animation of the .mad;
    ``fps``: sampling rate (default the .mad's framesPerSecond); ``base``/``stripe``: team colours
    (0..255 RGB, default the renderer's); ``pose``: ``(anim or None, seconds)`` for one static pose
    instead of animations. Linear in the objects, triangles and keys: nothing is looked up per
    node beyond its own entries (a 20,000-deep chain is as cheap per node as a ship).
    """
    from madview.anim.player import resolve_animation
    from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData
    from madview.ship import use_level

    base = tuple(base) if base is not None else DEFAULT_BASE_COLOR
    stripe = tuple(stripe) if stripe is not None else DEFAULT_STRIPE_COLOR
    warnings: list[str] = []
    sd = SceneData.from_ship(ship, base=base, stripe=stripe, warn=warnings.append)
    n_obj = len(ship.objects)
    if sd.object_names != list(ship.objects):  # SceneData follows ship.objects; be loud if not
        raise MadviewError(f"{ship.name}: mesh objects and ship objects disagree; cannot export")

    # ---- animations to export, and which nodes they target
    if fps is not None and not (math.isfinite(float(fps)) and 0 < float(fps) <= 1000):
        raise UsageError(f"--fps {fps}: expected a rate above 0 and at most 1000 frames per second")
    mad = ship.mad
    fps_used = 0.0  # the rate animations are sampled at, where any are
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
    samples: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]] = []
    if wanted:
        from madview.scenario import rig_for

        rig = rig_for(ship)
        for ai in wanted:
            samples.append((ai, *_sampled_animation(ship, rig, ai, fps_used)))
    targeted = np.zeros(n_obj, bool)
    for _ai, _t, _l, moved, _d, _inv in samples:
        targeted |= moved

    # ---- the local matrices the nodes hold: rest, or the static pose
    node_local = np.asarray(ship.rest, np.float64).reshape(-1, 4, 4).copy()
    pose_label = None
    if pose is not None:
        from madview.scenario import Scenario, frames

        anim_name, t = pose
        if anim_name is not None and mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so no animation {anim_name!r} for --pose")
        fr = frames(ship, Scenario(anim=anim_name), [float(t)])[0]
        node_local = np.asarray(fr.pose.local, np.float64).reshape(-1, 4, 4)
        pose_label = f"{fr.animation}@{t:g}" if fr.animation else "rest"

    doc = _Doc()
    looks = _Looks(doc)
    meshes = _Raw()
    batches = _Batches(sd)
    triangles = sd.triangle_count
    mesh_of_obj = _level_meshes(doc, looks, meshes, sd, batches, ship.objects)
    del sd, batches  # their data is in the views now: a deep hierarchy's peak memory

    # ---- one node per object, under a root that turns the game frame into glTF's; the root holds
    # the ship record (madview.gltfrecord), each object its game name and exact rest matrix
    from madview import gltfrecord

    root: dict = {
        "rotation": list(ROOT_ROTATION),
        "extras": {
            "madview": "game frame (x up, y right, z forward) -> glTF (+Y up, +Z forward)",
            gltfrecord.KEY: gltfrecord.record_of(ship).to_json(),
        },
    }
    if ship.name:
        root["name"] = ship.name
    nodes = _Raw([""])  # the root's, written once all its children are known
    top, sc = _level_nodes(
        nodes, ship, node_local, mesh_of_obj, targeted, warnings, "pose" if pose else "rest"
    )

    # ---- every other mesh level under a root of its own ("SHIP LODn", turned like the first root),
    # all in a second scene: viewers show the default scene, and import rebuilds every level
    levels: list[tuple[int, int]] = []  # (level, triangles) of each one written
    level_roots: list[int] = []
    for level in ship.lod_levels:
        other = copy.copy(ship)
        if level == ship.lod_index or not use_level(other, level):
            continue
        lsd = SceneData.from_ship(other, base=base, stripe=stripe, warn=warnings.append)
        lb = _Batches(lsd)
        levels.append((int(level), lsd.triangle_count))
        l_mesh = _level_meshes(doc, looks, meshes, lsd, lb, other.objects)
        del lsd, lb
        group = len(nodes)
        nodes.append("")
        l_top, _ = _level_nodes(
            nodes,
            other,
            np.asarray(other.rest, np.float64).reshape(-1, 4, 4),
            l_mesh,
            np.zeros(len(other.objects), bool),
            warnings,
            f"LOD {level} rest",
        )
        nodes[group] = _ENC(
            {
                "name": f"{ship.name} LOD{level}",
                "rotation": list(ROOT_ROTATION),
                "children": l_top,
                "extras": {gltfrecord.KEY: {"level": int(level)}},
            }
        )
        level_roots.append(group)
    if top:
        root["children"] = top
    nodes[0] = _ENC(root)
    materials = looks.materials
    textures = [{"sampler": 0, "source": i, "name": name} for i, name in enumerate(looks.tex_names)]

    # ---- the animations, after the mesh data and images
    animations: list[dict] = []
    infos: list[AnimationInfo] = []
    for ai, times, local, moved, duration, invalid in samples:
        a = mad.animations[ai]
        channels: list[dict] = []
        samplers: list[dict] = []
        t_acc = doc.float_accessor(times, "SCALAR", with_bounds=True)
        objs = []
        mv = np.flatnonzero(moved)
        if mv.size:
            m = local[:, mv]  # (N, K, 4, 4)
            tr_k = m[..., :3, 3]
            s_k = np.linalg.norm(m[..., :3, :3], axis=-2)
            q_k = hemisphere_continuous(quat_from_matrix(m[..., :3, :3] / s_k[..., None, :]))
            scaled = np.any(np.abs(s_k - 1) > 1e-6, axis=(0, 2)) | np.any(np.abs(sc[mv] - 1) > 1e-6, axis=1)
        for j, o in enumerate(mv.tolist()):
            chans = [("translation", tr_k[:, j], "VEC3"), ("rotation", q_k[:, j], "VEC4")]
            if scaled[j]:
                chans.append(("scale", s_k[:, j], "VEC3"))
            for path, values, kind in chans:
                samplers.append(
                    {"input": t_acc, "interpolation": "LINEAR", "output": doc.float_accessor(values, kind)}
                )
                channels.append({"sampler": len(samplers) - 1, "target": {"node": o + 1, "path": path}})
            objs.append(ship.objects[o])
        bad_objs = [ship.objects[o] for o in np.flatnonzero(invalid)]
        if bad_objs:
            warnings.append(
                f"animation {a.name!r}: the game's spline gives no value for {', '.join(bad_objs)} at some "
                "times (madview's fallback was sampled; see madview check)"
            )
        loop = bool(int(a.flags) & 1)
        if channels:
            animations.append(
                {
                    "name": a.name,
                    "channels": channels,
                    "samplers": samplers,
                    "extras": {
                        "homeworld": {
                            "start": float(np.float32(a.start)),
                            "end": float(np.float32(a.end)),
                            "loop": loop,
                            "fps": fps_used,
                            "index": int(ai),
                        }
                    },
                }
            )
        else:
            warnings.append(f"animation {a.name!r} moves no mesh object: not exported")
        infos.append(AnimationInfo(a.name, int(times.shape[0]), float(duration), float(fps_used), objs, loop))

    from madview import __version__

    doc.json = {
        "asset": {"generator": f"madview {__version__}", "version": "2.0"},
        "scene": 0,
        "scenes": [{"name": ship.name, "nodes": [0]}]
        + ([{"name": f"{ship.name} levels of detail", "nodes": level_roots}] if level_roots else []),
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "textures": textures,
        "samplers": (
            [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR, "wrapS": _REPEAT, "wrapT": _REPEAT}]
            if textures
            else []
        ),
        "animations": animations,
        "extras": {
            "homeworld": {
                "ship": ship.name,
                "source": ship.source,
                "lod": int(getattr(ship, "lod_index", 0)),
                "teamColors": {"base": list(base), "stripe": list(stripe)},
            }
        },
    }
    res = ExportResult(
        path=Path(),
        files=[],
        format="glb",
        nodes=len(nodes),
        meshes=len(meshes),
        materials=len(materials),
        textures=len(textures),
        triangles=triangles,
        animations=infos,
        pose=pose_label,
        levels=levels,
        warnings=warnings,
    )
    return doc, res


# ---------------------------------------------------------------------------- writing


_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


def _side_name(stem: str, name: str | None, i: int, ext: str) -> str:
    n = _SAFE.sub("_", name or "") or f"image{i}"
    return f"{stem}_{n}{ext}"


def serialize(doc: _Doc, path: Path) -> dict[Path, bytes]:
    """The files a document becomes at ``path``: one ``.glb``, or ``.gltf`` + ``.bin`` + one PNG per image."""
    path = Path(path)
    if path.suffix.lower() == ".glb":
        return {path: doc.glb()}
    return doc.gltf(path)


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

    Refuses to overwrite any file it would write unless ``force`` (:class:`madview.safefile.OutputExistsError`,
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
    node = shutil.which("node")
    if np_ is None or node is None:
        raise MadviewError("the Khronos glTF validator is not installed (npm install -g gltf-validator)")
    env = dict(os.environ)
    env["NODE_PATH"] = np_ + (os.pathsep + env["NODE_PATH"] if env.get("NODE_PATH") else "")
    p = subprocess.run(
        [node, "-e", _VALIDATE_JS, str(Path(path).resolve())],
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
