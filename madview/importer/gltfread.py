"""Read a glTF 2.0 scene (.glb or .gltf with side files / data URIs) into numpy data.

The JSON is read with the standard library (a .glb's chunks split here); accessors, images
and animations are decoded with numpy. Animation
channels are sampled with glTF's own rules (glTF 2.0 §3.11 "Interpolation"): STEP holds,
LINEAR lerps translation/scale and slerps rotation, CUBICSPLINE is the Hermite spline with
in/out tangents scaled by the key interval. Nothing here knows the game.
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import stat
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path, PureWindowsPath
from urllib.parse import unquote

import numpy as np

from madview.errors import FormatError, MadviewError
from madview.gltfmath import decompose, trs_matrix
from madview.importer.validate import validate

_COMPONENT = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_NORM_DIV = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0, 5125: 4294967295.0}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: the largest image file read beside a scene, and the most pixels an image may decode to
MAX_IMAGE_BYTES = 64 << 20
_F32_MAX = float(np.finfo(np.float32).max)
MAX_IMAGE_PIXELS = 1 << 26  # 8192 x 8192; the game's textures are at most 4096 wide (RGBA: 256 MiB)


@dataclass(slots=True)
class GNode:
    index: int
    name: str
    parent: int  # glTF node index, -1 = a scene root
    children: list[int]
    translation: np.ndarray  # (3,) rest TRS (from the matrix when the node gives one)
    rotation: np.ndarray  # (4,) x, y, z, w
    scale: np.ndarray  # (3,)
    matrix: np.ndarray  # (4, 4) float64 rest local matrix, math convention
    mesh: int | None
    extras: dict = field(default_factory=dict)
    skinned: bool = False


@dataclass(slots=True)
class GPrimitive:
    positions: np.ndarray  # float64 (n, 3)
    normals: np.ndarray | None  # float64 (n, 3)
    uv: np.ndarray | None  # float64 (n, 2) TEXCOORD_0, glTF convention (origin top-left)
    triangles: np.ndarray  # int64 (m, 3)
    material: int | None


@dataclass
class GMaterial:
    name: str
    base_color: tuple  # RGBA 0..1
    image: int | None  # base colour texture's image
    double_sided: bool
    emissive: tuple  # RGB 0..1
    emissive_image: int | None
    alpha_mode: str
    extras: dict = field(default_factory=dict)


@dataclass
class GImage:
    name: str  # the image's name, else its uri's stem, else image<i>
    rgba: np.ndarray | None  # uint8 (h, w, 4), None when it cannot be decoded (reported)


@dataclass
class GChannel:
    node: int
    path: str  # translation, rotation, scale (weights are skipped)
    times: np.ndarray  # float64 (k,)
    values: np.ndarray  # float64 (k, w) or (k, 3, w) for CUBICSPLINE (in-tangent, value, out-tangent)
    interpolation: str


@dataclass
class GAnimation:
    index: int
    name: str
    channels: list[GChannel]
    extras: dict = field(default_factory=dict)

    @property
    def t0(self) -> float:
        return min((float(c.times[0]) for c in self.channels if len(c.times)), default=0.0)

    @property
    def t1(self) -> float:
        return max((float(c.times[-1]) for c in self.channels if len(c.times)), default=0.0)


@dataclass
class GltfScene:
    path: Path
    nodes: list[GNode]
    roots: list[int]
    meshes: list[list[GPrimitive]]
    mesh_names: list[str]
    materials: list[GMaterial]
    images: list[GImage]
    animations: list[GAnimation]
    extras: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------- sampling


def _slerp(q0: np.ndarray, q1: np.ndarray, u: np.ndarray) -> np.ndarray:
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    u = u[..., None]
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-9
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(small, 1 - u, np.sin((1 - u) * theta) / np.where(small, 1, sin))
        b = np.where(small, u, np.sin(u * theta) / np.where(small, 1, sin))
    q = a * q0 + b * q1
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-300)


def sample_channel(ch: GChannel, t) -> np.ndarray:
    """The channel's value at times ``t`` (N,) -> (N, w), by glTF's rules (held before/after the ends)."""
    t = np.asarray(t, np.float64).reshape(-1)
    times = ch.times
    k = times.shape[0]
    cubic = ch.interpolation == "CUBICSPLINE"
    vals = ch.values[:, 1] if cubic else ch.values
    if k == 1:
        out = np.repeat(vals[:1], t.shape[0], axis=0)
        return _norm_rot(ch, out)
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, k - 2)
    t0, t1 = times[i], times[i + 1]
    dt = t1 - t0
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.clip(np.where(dt > 0, (t - t0) / np.where(dt > 0, dt, 1), 1.0), 0.0, 1.0)
    u = np.where(t >= times[-1], 1.0, np.where(t <= times[0], 0.0, u))
    if ch.interpolation == "STEP":
        j = np.where(u >= 1.0, i + 1, i)
        out = vals[j]
    elif cubic:
        p0, p1 = ch.values[i, 1], ch.values[i + 1, 1]
        m0 = ch.values[i, 2] * dt[:, None]  # out-tangent of key i
        m1 = ch.values[i + 1, 0] * dt[:, None]  # in-tangent of key i+1
        u2 = u * u
        u3 = u2 * u
        out = (
            (2 * u3 - 3 * u2 + 1)[:, None] * p0
            + (u3 - 2 * u2 + u)[:, None] * m0
            + (-2 * u3 + 3 * u2)[:, None] * p1
            + (u3 - u2)[:, None] * m1
        )
    elif ch.path == "rotation":
        out = _slerp(vals[i], vals[i + 1], u)
    else:
        out = vals[i] * (1 - u)[:, None] + vals[i + 1] * u[:, None]
    return _norm_rot(ch, out)


def _norm_rot(ch: GChannel, out: np.ndarray) -> np.ndarray:
    if ch.path == "rotation":
        out = out / np.maximum(np.linalg.norm(out, axis=-1, keepdims=True), 1e-300)
    return out


def sample_local(scene: GltfScene, anim: GAnimation, node: int, t) -> np.ndarray:
    """(N, 4, 4) local matrices of ``node`` at times ``t`` in ``anim`` (unanimated paths: the rest TRS)."""
    t = np.asarray(t, np.float64).reshape(-1)
    nd = scene.nodes[node]
    tr = np.broadcast_to(nd.translation, (t.shape[0], 3))
    rot = np.broadcast_to(nd.rotation, (t.shape[0], 4))
    sc = np.broadcast_to(nd.scale, (t.shape[0], 3))
    for ch in anim.channels:
        if ch.node != node:
            continue
        v = sample_channel(ch, t)
        if ch.path == "translation":
            tr = v
        elif ch.path == "rotation":
            rot = v
        elif ch.path == "scale":
            sc = v
    return trs_matrix(tr, rot, sc)


# ---------------------------------------------------------------------------- loading

_SCHEME = re.compile(r"[A-Za-z][A-Za-z0-9+.-]*:")


def read_beside(scene: Path, name: str, limit: int, what: str) -> bytes:
    """At most ``limit`` bytes of the file ``name`` (a relative file name: a glTF URI once its
    percent-encoding is decoded) in ``scene``'s folder. Only a regular file inside that folder is opened: a URI that is absolute,
    names a drive or a scheme, climbs with ``..``, or leads out through a symbolic link is refused,
    and so is a device, FIFO or folder (opened without blocking, then looked at: a FIFO never
    stalls the read). A :class:`FormatError` naming ``what`` (a JSON path) says why."""

    def refuse(why: str) -> FormatError:
        return FormatError(str(scene), None, f"{what}:", f"{name[:200]!r} {why}")

    if "\0" in name:
        raise refuse("holds a NUL character")
    if _SCHEME.match(name) or PureWindowsPath(name).drive:
        raise refuse("is not a relative file name (only data: URIs and files beside the scene are read)")
    if name.startswith(("/", "\\")):
        raise refuse("is an absolute path (only files beside the scene are read)")
    if ".." in re.split(r"[/\\]", name):
        raise refuse("climbs out of the scene's folder ('..')")
    base = scene.parent.resolve()
    try:
        real = (base / name).resolve()
    except (OSError, RuntimeError) as e:  # a link loop
        raise refuse(f"cannot be resolved ({e})") from None
    if not real.is_relative_to(base):
        raise refuse(f"leads outside the scene's folder (a symbolic link to {str(real)!r})")
    flags = os.O_RDONLY | getattr(os, "O_BINARY", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(real, flags)
    except OSError as e:
        raise refuse(f"cannot be read ({e.strerror or e})") from None
    try:
        regular = stat.S_ISREG(os.fstat(fd).st_mode)
    except OSError:
        regular = False
    if not regular:
        os.close(fd)
        raise refuse("is not a regular file (a folder, device or FIFO)")
    with os.fdopen(fd, "rb") as fh:
        return fh.read(limit)


def decode_image(raw: bytes, what: str, scene: Path, warn: Callable[[str], object]) -> np.ndarray | None:
    """RGBA pixels of an encoded image (PNG, JPEG...), or None after ``warn`` says why."""
    from PIL import Image

    try:
        with Image.open(io.BytesIO(raw)) as pim:
            w, h = pim.size
            if w * h > MAX_IMAGE_PIXELS:
                warn(
                    f"{scene.name}: {what} is {w}x{h} pixels, more than madview decodes "
                    f"({MAX_IMAGE_PIXELS:,}); the material is drawn in its colour"
                )
                return None
            return np.asarray(pim.convert("RGBA"), np.uint8).copy()
    except Exception as e:  # a third-party decoder: PIL raises many kinds on a bad image
        warn(
            f"{scene.name}: {what} cannot be decoded ({type(e).__name__}: {e}); "
            "the material is drawn in its colour"
        )
        return None


class _Loader:
    def __init__(self, path: Path):
        self.path = path
        self.buffers: dict[int, bytes] = {}

    def err(self, field_name: str, message: str) -> FormatError:
        """``FILE: FIELD: MESSAGE`` (FIELD: a JSON path such as ``accessors[3]``)."""
        return FormatError(str(self.path), None, f"{field_name}:", message)

    def uri_bytes(self, uri: str, what: str, limit: int) -> bytes:
        """A data: URI's bytes, or at most ``limit`` bytes of the file ``uri`` names (:func:`read_beside`)."""
        if uri.startswith("data:"):
            head, _, data = uri.partition(",")
            try:
                raw = base64.b64decode(data) if head.endswith(";base64") else unquote(data).encode("latin-1")
            except (ValueError, UnicodeEncodeError) as e:
                raise self.err(what, f"data URI cannot be decoded ({e})") from None
            return raw[:limit]
        return read_beside(self.path, unquote(uri), limit, what)

    def buffer(self, g, i: int) -> bytes:
        if i in self.buffers:
            return self.buffers[i]
        b = g.buffers[i]  # the index and byteLength are checked (validate)
        if b.uri is None:
            data = g.glb_bin or b""
        else:
            data = self.uri_bytes(b.uri, f"buffers[{i}].uri", b.byteLength)
        if len(data) < b.byteLength:
            raise self.err(f"buffers[{i}]", f"holds {len(data)} bytes, expected byteLength {b.byteLength}")
        self.buffers[i] = data
        return data

    def view_bytes(self, g, i: int) -> tuple[bytes, int, int | None]:
        v = g.bufferViews[i]  # in range, and inside its buffer's byteLength (validate)
        return self.buffer(g, v.buffer), v.byteOffset or 0, v.byteStride

    def accessor(self, g, i: int) -> np.ndarray:
        """Accessor ``i`` decoded, (count, width); its fields, its use and its byte range are
        checked (validate)."""
        a = g.accessors[i]
        dt = np.dtype(_COMPONENT[a.componentType]).newbyteorder("<")
        w = _WIDTH[a.type]
        n = int(a.count)
        if a.bufferView is None:
            out = np.zeros((n, w), dt)
        else:
            data, off, stride = self.view_bytes(g, a.bufferView)
            off += a.byteOffset or 0
            elem = dt.itemsize * w
            stride = stride or elem
            need = off + (stride * (n - 1) + elem if n else 0)  # <= len(data): validate
            if stride == elem:
                out = np.frombuffer(data, dt, n * w, off).reshape(n, w)
            else:
                out = np.lib.stride_tricks.as_strided(
                    np.frombuffer(data, np.uint8, need - off, off).view(np.uint8), (n, elem), (stride, 1)
                )
                out = np.ascontiguousarray(out).view(dt).reshape(n, w)
        out = out.astype(np.float64) if a.componentType == 5126 else out
        if a.normalized and a.componentType in _NORM_DIV:
            out = np.maximum(out.astype(np.float64) / _NORM_DIV[a.componentType], -1.0)
        return out

    def image(self, g, i: int, warnings: list[str]) -> GImage:
        im = g.images[i]
        name = im.name or ""
        if not name and im.uri and not im.uri.startswith("data:"):
            name = Path(unquote(im.uri)).stem
        name = name or f"image{i}"
        try:
            if im.bufferView is not None:
                data, off, _ = self.view_bytes(g, im.bufferView)
                v = g.bufferViews[im.bufferView]
                raw = data[off : off + v.byteLength]
            elif im.uri:
                raw = self.uri_bytes(im.uri, f"images[{i}].uri", MAX_IMAGE_BYTES + 1)
                if len(raw) > MAX_IMAGE_BYTES:
                    raise self.err(f"images[{i}].uri", f"names a file over {MAX_IMAGE_BYTES >> 20} MiB")
            else:
                raise self.err(f"images[{i}]", "has neither a uri nor a bufferView")
        except FormatError as e:
            warnings.append(f"{e} (the material is drawn in its colour)")
            return GImage(name, None)
        return GImage(name, decode_image(raw, f"images[{i}] {name!r}", self.path, warnings.append))


_LISTS = {
    "nodes",
    "meshes",
    "materials",
    "images",
    "textures",
    "animations",
    "accessors",
    "bufferViews",
    "buffers",
    "scenes",
    "samplers",
    "channels",
    "primitives",
    "children",
}


class _O(dict):
    """A JSON object with attribute access: missing keys read as None (lists as [])."""

    __slots__ = ()

    def __getattr__(self, k):
        v = self.get(k)
        if v is None and k in _LISTS:
            return []
        return v


def _parse(path: Path):
    raw = path.read_bytes()
    glb_bin = None
    if raw[:4] == b"glTF":
        if len(raw) < 20:
            raise FormatError(
                str(path), len(raw), "GLB header", "is cut short (expected 12 bytes and a chunk)"
            )
        version, total = struct.unpack_from("<II", raw, 4)
        if version != 2:
            raise FormatError(str(path), 4, "GLB version", f"is {version}, expected 2")
        off, json_bytes = 12, None
        while off + 8 <= min(total, len(raw)):
            n, kind = struct.unpack_from("<II", raw, off)
            if off + 8 + n > len(raw):
                raise FormatError(str(path), off, "GLB chunk", f"of {n} bytes runs past the end of the file")
            chunk = raw[off + 8 : off + 8 + n]
            if kind == 0x4E4F534A and json_bytes is None:
                json_bytes = chunk
            elif kind == 0x004E4942 and glb_bin is None:
                glb_bin = chunk
            off += 8 + n
        if json_bytes is None:
            raise FormatError(str(path), 12, "GLB JSON chunk", "is missing")
    else:
        json_bytes = raw
    try:
        doc = json.loads(json_bytes.decode("utf-8"), object_hook=_O)
    except (UnicodeDecodeError, ValueError) as e:
        raise FormatError(
            str(path), None, "", f"is not a glTF 2.0 file: its JSON does not parse ({e})"
        ) from None
    except RecursionError:
        raise FormatError(
            str(path), None, "", "is not a glTF 2.0 file: its JSON nests too deep to parse"
        ) from None
    validate(doc, path, glb_bin)  # every field that is read, before anything is read
    doc["glb_bin"] = glb_bin
    return doc


def load(path) -> GltfScene:
    """Read ``path`` (.glb or .gltf). Errors are one-line :class:`FormatError`s naming the file."""
    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        raise MadviewError(f"{path}: expected a .glb or .gltf scene")
    if not path.is_file():
        raise MadviewError(f"{path}: no such file")
    try:
        g = _parse(path)
    except OSError as e:
        raise MadviewError(f"{path}: cannot read ({e.strerror or e})") from None
    return _load(g, path)


def _load(g, path: Path) -> GltfScene:
    """The scene of a validated document (:func:`madview.importer.validate.validate`): what is left
    to check is in the buffers' bytes (index values, key times, NaNs)."""
    ld = _Loader(path)
    warnings: list[str] = []

    # ---- nodes and the scene's roots
    n = len(g.nodes)
    parent = [-1] * n
    for i, nd in enumerate(g.nodes):
        for c in nd.children or []:  # in range, one parent each, not the node itself (validate)
            parent[c] = i
    if g.scenes:
        si = g.scene if g.scene is not None else 0
        roots = list(g.scenes[si].nodes or [])
    else:
        roots = [i for i in range(n) if parent[i] == -1]
    # the JSON's node and mesh objects are let go as they are read (the doc is this call's own:
    # load() parsed it), so a 20,000-node file does not hold its JSON and its scene at once
    nodes = []
    for i, nd in enumerate(g.nodes):
        g.nodes[i] = None
        with np.errstate(all="ignore"):  # a huge value is refused below, without numpy's warnings
            if nd.matrix is not None:
                m = np.asarray(nd.matrix, np.float64).reshape(4, 4).T
                trs = decompose(m)
                t, q, s = trs.translation, trs.rotation, trs.scale
            else:
                t = np.asarray(nd.translation if nd.translation is not None else [0, 0, 0], np.float64)
                q = np.asarray(nd.rotation if nd.rotation is not None else [0, 0, 0, 1], np.float64)
                s = np.asarray(nd.scale if nd.scale is not None else [1, 1, 1], np.float64)
                q = q / max(np.linalg.norm(q), 1e-300)
                m = trs_matrix(t, q, s)
            fits = all(np.isfinite(x).all() for x in (m, t, q, s)) and float(np.abs(m).max()) <= _F32_MAX
        if not fits:  # 1e300 is a finite JSON number, but the game's matrices are 32-bit floats
            raise ld.err(
                f"nodes[{i}]", f"{nd.name!r}: its transform is not finite or does not fit in 32-bit floats"
            )
        extras = nd.extras if isinstance(nd.extras, dict) else {}
        nodes.append(
            GNode(
                i,
                nd.name or f"node{i}",
                parent[i],
                list(nd.children or []),
                t,
                q,
                s,
                m,
                nd.mesh,
                extras,
                nd.skin is not None,
            )
        )
        if nd.skin is not None:
            warnings.append(
                f"node {nd.name!r}: skinning is not supported (Homeworld animates rigid parts); "
                "the mesh is taken at its bind pose"
            )

    # ---- meshes
    meshes: list[list[GPrimitive]] = []
    mesh_names = []
    # primitives that name the same accessors (an exporter that writes each distinct array once)
    # share one set of read-only arrays
    decoded: dict[tuple, tuple[np.ndarray, np.ndarray | None, np.ndarray | None, np.ndarray]] = {}
    for mi, mesh in enumerate(g.meshes):
        g.meshes[mi] = None
        prims = []
        for pi, pr in enumerate(mesh.primitives):
            mode = 4 if pr.mode is None else pr.mode
            attrs = pr.attributes
            if attrs.POSITION is None:
                continue
            if mode not in (4, 5, 6):
                warnings.append(f"mesh {mesh.name!r} primitive {pi}: mode {mode} is not triangles; skipped")
                continue
            key = (attrs.POSITION, attrs.NORMAL, attrs.TEXCOORD_0, pr.indices, mode)
            shareable = all(type(k) is int for k in key if k is not None)  # hashable indices
            if shareable and key in decoded:
                prims.append(GPrimitive(*decoded[key], pr.material))
                continue
            pos = ld.accessor(g, attrs.POSITION)[:, :3].astype(np.float64)
            nrm = ld.accessor(g, attrs.NORMAL)[:, :3].astype(np.float64) if attrs.NORMAL is not None else None
            uv = (
                ld.accessor(g, attrs.TEXCOORD_0)[:, :2].astype(np.float64)
                if attrs.TEXCOORD_0 is not None
                else None
            )
            idx = (
                ld.accessor(g, pr.indices).reshape(-1).astype(np.int64)
                if pr.indices is not None
                else np.arange(pos.shape[0], dtype=np.int64)
            )
            if idx.size and (idx.min() < 0 or idx.max() >= pos.shape[0]):
                bad = int(idx.max()) if idx.max() >= pos.shape[0] else int(idx.min())
                raise ld.err(
                    f"meshes[{mi}].primitives[{pi}].indices",
                    f"accessors[{pr.indices}] holds vertex index {bad}, but POSITION has {pos.shape[0]}",
                )
            if mode == 4:
                tri = idx[: idx.size // 3 * 3].reshape(-1, 3)
            elif mode == 5:  # strip
                k = np.arange(max(0, idx.size - 2))
                tri = np.stack([idx[k], idx[k + 1 + (k % 2)], idx[k + 2 - (k % 2)]], 1)
            else:  # fan
                k = np.arange(1, max(1, idx.size - 1))
                tri = (
                    np.stack([np.full(k.size, idx[0]), idx[k], idx[k + 1]], 1)
                    if idx.size >= 3
                    else np.zeros((0, 3), np.int64)
                )
            arrays = (pos, nrm, uv, tri)
            for a in arrays:
                if a is not None:
                    a.flags.writeable = False
            if shareable:
                decoded[key] = arrays
            prims.append(GPrimitive(*arrays, pr.material))
        meshes.append(prims)
        mesh_names.append(mesh.name or f"mesh{mi}")

    # ---- materials and images
    images = [ld.image(g, i, warnings) for i in range(len(g.images))]

    def tex_image(info):  # indices checked (validate)
        return None if info is None else g.textures[info.index].source

    materials = []
    for i, m in enumerate(g.materials):
        pbr = m.pbrMetallicRoughness
        base = tuple(pbr.baseColorFactor) if pbr is not None and pbr.baseColorFactor else (1.0, 1.0, 1.0, 1.0)
        img = tex_image(pbr.baseColorTexture) if pbr is not None else None
        materials.append(
            GMaterial(
                m.name or f"material{i}",
                tuple(float(c) for c in base),
                img,
                bool(m.doubleSided),
                tuple(float(c) for c in (m.emissiveFactor or (0.0, 0.0, 0.0))),
                tex_image(m.emissiveTexture),
                m.alphaMode or "OPAQUE",
                m.extras if isinstance(m.extras, dict) else {},
            )
        )

    # ---- animations
    anims = []
    for ai, a in enumerate(g.animations):
        chans = []
        for c in a.channels:
            tgt = c.target
            if tgt is None or tgt.node is None or tgt.path not in ("translation", "rotation", "scale"):
                if tgt is not None and tgt.path == "weights":
                    warnings.append(f"animation {a.name!r}: morph-target weights are not supported; skipped")
                continue
            # the sampler, its accessors' types and counts against this path: checked (validate)
            s = a.samplers[c.sampler]
            spath = f"animations[{ai}].samplers[{c.sampler}]"
            times = ld.accessor(g, s.input).reshape(-1).astype(np.float64)
            vals = ld.accessor(g, s.output).astype(np.float64)
            interp = s.interpolation or "LINEAR"
            if interp == "CUBICSPLINE":
                vals = vals.reshape(times.shape[0], 3, -1)
            if not np.isfinite(times).all() or np.any(np.diff(times) < 0):
                raise ld.err(
                    f"{spath}.input", f"accessors[{s.input}]: key times must be finite and increasing"
                )
            if not np.isfinite(vals).all():
                raise ld.err(f"{spath}.output", f"accessors[{s.output}] holds a NaN or infinite value")
            chans.append(GChannel(int(tgt.node), tgt.path, times, vals, interp))
        anims.append(
            GAnimation(ai, a.name or f"Anim{ai}", chans, a.extras if isinstance(a.extras, dict) else {})
        )
    extras = g.extras if isinstance(g.extras, dict) else {}
    return GltfScene(path, nodes, roots, meshes, mesh_names, materials, images, anims, extras, warnings)


_SAFE = re.compile(r"[^A-Za-z0-9_]+")


def safe_name(name: str, fallback: str) -> str:
    """A name the game's scripts and file names take: ASCII letters, digits and ``_`` only."""
    s = _SAFE.sub("_", name or "").strip("_")
    return s or fallback
