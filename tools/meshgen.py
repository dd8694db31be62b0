"""Procedural mesh building blocks for the demo fleet (original content, no game data).

A :class:`Mesh` is a triangle list with shared vertex positions, per-corner
texture coordinates and a material slot per triangle. Builders (:func:`loft`,
:func:`lathe`, :func:`box`, :func:`prism`, :func:`cylinder`, :func:`cone`,
:func:`quad`) return unshaded meshes; :meth:`Mesh.shade` turns one into a
shaded mesh whose vertices each carry exactly one normal, splitting vertices
along creases (edges sharper than the crease angle) and smoothing elsewhere,
the way a modelling tool's "auto smooth" does. Shaded meshes concatenate and
transform (normals follow with the inverse transpose).

Front faces are counter-clockwise seen from outside, as the .geo format wants.

Everything is deterministic: no random numbers, results depend only on the
arguments. Coordinates are float64 here and become float32 when written.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Mesh",
    "box",
    "box_uv",
    "circle",
    "cone",
    "cylinder",
    "lathe",
    "loft",
    "prism",
    "quad",
    "rounded_rect",
    "rot_x",
    "rot_y",
    "rot_z",
    "scale",
    "translate",
]


# --------------------------------------------------------------------------- matrices


def translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def scale(x: float, y: float | None = None, z: float | None = None) -> np.ndarray:
    y = x if y is None else y
    z = x if z is None else z
    return np.diag([x, y, z, 1.0])


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(4)
    m[i, i] = c
    m[i, j] = -s
    m[j, i] = s
    m[j, j] = c
    return m


def rot_x(a: float) -> np.ndarray:
    """Right-handed rotation about x by ``a`` radians (column vectors)."""
    return _rot(0, a)


def rot_y(a: float) -> np.ndarray:
    return _rot(1, a)


def rot_z(a: float) -> np.ndarray:
    return _rot(2, a)


# --------------------------------------------------------------------------- the mesh


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # written out so the result does not depend on how numpy vectorises np.cross
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(_dot(v, v))
    n = np.where(n > 1e-300, n, 1.0)
    return v / n[..., None]


@dataclass(eq=False)
class Mesh:
    """Triangles over shared positions; per-corner UVs; a material slot per triangle.

    ``nrm`` is None until :meth:`shade`; afterwards it holds one unit normal per vertex.
    """

    pos: np.ndarray  # (n, 3) float64
    tri: np.ndarray  # (m, 3) int64, counter-clockwise from outside
    uv: np.ndarray  # (m, 3, 2) float64
    mat: np.ndarray  # (m,) int64 material slot
    nrm: np.ndarray | None = None  # (n, 3) float64 once shaded

    @property
    def n_tris(self) -> int:
        return int(len(self.tri))

    def copy(self) -> Mesh:
        return Mesh(
            self.pos.copy(),
            self.tri.copy(),
            self.uv.copy(),
            self.mat.copy(),
            None if self.nrm is None else self.nrm.copy(),
        )

    # ----------------------------------------------------------------- geometry ops

    def transform(self, m: np.ndarray) -> Mesh:
        """Apply a 4x4 affine matrix; a mirroring matrix flips the winding to keep faces outward."""
        m = np.asarray(m, np.float64)
        a = m[:3, :3]
        pos = self.pos @ a.T + m[:3, 3]
        tri, uv = self.tri, self.uv
        nrm = None
        if self.nrm is not None:
            nrm = _normalize(self.nrm @ np.linalg.inv(a))  # (A^-T n) as rows
        if np.linalg.det(a) < 0:
            tri = tri[:, ::-1].copy()
            uv = uv[:, ::-1].copy()
        return Mesh(pos, tri.copy(), uv.copy(), self.mat.copy(), nrm)

    def mirrored(self, axis: int = 1) -> Mesh:
        s = [1.0, 1.0, 1.0]
        s[axis] = -1.0
        return self.transform(scale(*s))

    def flipped(self) -> Mesh:
        """Reverse every face (inside becomes outside)."""
        out = self.copy()
        out.tri = out.tri[:, ::-1].copy()
        out.uv = out.uv[:, ::-1].copy()
        if out.nrm is not None:
            out.nrm = -out.nrm
        return out

    def with_material(self, slot: int) -> Mesh:
        out = self.copy()
        out.mat[:] = slot
        return out

    def with_uv(self, uv: np.ndarray) -> Mesh:
        out = self.copy()
        out.uv = np.asarray(uv, np.float64).reshape(-1, 3, 2).copy()
        return out

    @staticmethod
    def concat(meshes: Iterable[Mesh]) -> Mesh:
        meshes = list(meshes)
        if not meshes:
            return Mesh(
                np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 3, 2)), np.zeros(0, np.int64)
            )
        shaded = [m.nrm is not None for m in meshes]
        if any(shaded) and not all(shaded):
            raise ValueError("cannot concatenate shaded and unshaded meshes")
        offs = np.cumsum([0] + [len(m.pos) for m in meshes])
        return Mesh(
            np.concatenate([m.pos for m in meshes]),
            np.concatenate([m.tri + o for m, o in zip(meshes, offs)]),
            np.concatenate([m.uv for m in meshes]),
            np.concatenate([m.mat for m in meshes]),
            np.concatenate([m.nrm for m in meshes]) if all(shaded) else None,
        )

    def __add__(self, other: Mesh) -> Mesh:
        return Mesh.concat([self, other])

    # ----------------------------------------------------------------- analysis

    def face_normals(self) -> np.ndarray:
        p = self.pos[self.tri]
        return _normalize(_cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))

    def tri_centres(self) -> np.ndarray:
        return self.pos[self.tri].mean(axis=1)

    def face_areas(self) -> np.ndarray:
        p = self.pos[self.tri]
        c = _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        return 0.5 * np.sqrt(_dot(c, c))

    def signed_volume(self) -> float:
        """Positive for a closed mesh whose faces point outward."""
        p = self.pos[self.tri]
        return float(np.sum(_dot(p[:, 0], _cross(p[:, 1], p[:, 2]))) / 6.0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.pos.min(axis=0), self.pos.max(axis=0)

    # ----------------------------------------------------------------- shading

    def shade(self, crease_deg: float = 35.0) -> Mesh:
        """Vertex normals with auto smoothing.

        Each triangle corner gets the corner-angle-weighted mean of the normals of
        the triangles around its vertex that meet its own triangle at less than
        ``crease_deg`` (0: flat facets, 180: everything smooth). Vertices are then
        split so that every vertex has one normal. Degenerate triangles are dropped.
        """
        mesh = self._drop_degenerate()
        p = mesh.pos[mesh.tri]  # (m, 3, 3)
        fn = _normalize(_cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
        # corner angles
        ang = np.zeros((len(mesh.tri), 3))
        for j in range(3):
            a = p[:, (j + 1) % 3] - p[:, j]
            b = p[:, (j + 2) % 3] - p[:, j]
            cosang = _dot(_normalize(a), _normalize(b))
            ang[:, j] = np.arccos(np.clip(cosang, -1.0, 1.0))
        cos_thr = math.cos(math.radians(crease_deg)) - 1e-9
        nv = len(mesh.pos)
        corner_v = mesh.tri.reshape(-1)  # corner c = 3 f + j
        corner_f = np.repeat(np.arange(len(mesh.tri)), 3)
        order = np.argsort(corner_v, kind="stable")
        starts = np.searchsorted(corner_v[order], np.arange(nv + 1))
        corner_n = np.zeros((len(corner_v), 3))
        for v in range(nv):
            cs = order[starts[v] : starts[v + 1]]
            if len(cs) == 0:
                continue
            fs = corner_f[cs]
            w = ang.reshape(-1)[cs]
            fnv = fn[fs]
            similar = _dot(fnv[:, None, :], fnv[None, :, :]) >= cos_thr  # (k, k)
            acc = (similar[:, :, None] * (w[None, :, None] * fnv[None, :, :])).sum(axis=1)
            corner_n[cs] = _normalize(acc)
        # split vertices: one per (position index, normal)
        q = np.round(corner_n * 1e6).astype(np.int64)
        keys = np.concatenate([corner_v[:, None], q], axis=1)
        uniq, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        # keep the vertex order of first appearance (stable, readable files)
        rank = np.argsort(first, kind="stable")
        remap = np.empty(len(uniq), np.int64)
        remap[rank] = np.arange(len(uniq))
        new_index = remap[inverse.reshape(-1)]
        src_corner = first[rank]
        pos = mesh.pos[corner_v[src_corner]]
        nrm = corner_n[src_corner]
        return Mesh(pos, new_index.reshape(-1, 3), mesh.uv.copy(), mesh.mat.copy(), nrm)

    def _drop_degenerate(self) -> Mesh:
        t = self.tri
        keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
        keep &= self.face_areas() > 1e-12
        if keep.all():
            return self
        return Mesh(self.pos, self.tri[keep], self.uv[keep], self.mat[keep], self.nrm)


# --------------------------------------------------------------------------- UVs


def box_uv(mesh: Mesh, lo=None, hi=None, rect=(0.0, 0.0, 1.0, 1.0)) -> Mesh:
    """Box (tri-planar) mapping: each face is projected along its dominant normal axis.

    Coordinates are scaled by the box ``lo``..``hi`` (default: the mesh bounds) into
    ``rect`` = (u0, v0, u1, v1). Sides (normal along y) see (z, x); top and bottom
    (normal along x) see (z, y); front and back (normal along z) see (y, x).
    """
    lo = np.asarray(mesh.pos.min(axis=0) if lo is None else lo, np.float64)
    hi = np.asarray(mesh.pos.max(axis=0) if hi is None else hi, np.float64)
    ext = np.where(hi - lo > 1e-9, hi - lo, 1.0)
    rel = (mesh.pos[mesh.tri] - lo) / ext  # (m, 3, 3) in 0..1
    fn = mesh.face_normals()
    dom = np.argmax(np.abs(fn), axis=1)
    uaxis = np.array([2, 2, 1])[dom]
    vaxis = np.array([1, 0, 0])[dom]
    idx = np.arange(len(mesh.tri))
    u = rel[idx[:, None], np.arange(3)[None, :], uaxis[:, None]]
    v = rel[idx[:, None], np.arange(3)[None, :], vaxis[:, None]]
    u0, v0, u1, v1 = rect
    uv = np.stack([u0 + u * (u1 - u0), v0 + v * (v1 - v0)], axis=-1)
    return mesh.with_uv(np.clip(uv, 0.0, 1.0))


# --------------------------------------------------------------------------- 2D outlines


def circle(n: int, rx: float = 1.0, ry: float | None = None, phase: float = 0.0) -> np.ndarray:
    """``n`` points counter-clockwise on an ellipse in the plane, starting at angle ``phase``."""
    ry = rx if ry is None else ry
    a = phase + 2.0 * math.pi * np.arange(n) / n
    return np.stack([rx * np.cos(a), ry * np.sin(a)], axis=1)


def rounded_rect(w: float, h: float, r: float, n_corner: int = 3) -> np.ndarray:
    """Counter-clockwise outline of a w x h rectangle with chamfered/rounded corners (radius r)."""
    pts = []
    centers = [
        (w / 2 - r, h / 2 - r),
        (-w / 2 + r, h / 2 - r),
        (-w / 2 + r, -h / 2 + r),
        (w / 2 - r, -h / 2 + r),
    ]
    for k, (cx, cy) in enumerate(centers):
        for i in range(n_corner + 1):
            a = (k + i / n_corner) * math.pi / 2
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    return np.array(pts)


# --------------------------------------------------------------------------- builders


def loft(
    rings: Sequence[np.ndarray],
    mat: int = 0,
    cap_start: bool = True,
    cap_end: bool = True,
    rect=(0.0, 0.0, 1.0, 1.0),
) -> Mesh:
    """Skin a sequence of closed rings (each (k, 3), or (1, 3) for a pole).

    Rings should run counter-clockwise when seen from the direction the sequence
    advances towards (then faces point outward). UVs: u runs around the ring, v
    along the sequence, both scaled into ``rect``. Caps are fans from the ring's
    centre with planar UVs.
    """
    rings = [np.asarray(r, np.float64).reshape(-1, 3) for r in rings]
    k = max(len(r) for r in rings)
    if any(len(r) not in (1, k) for r in rings):
        raise ValueError("rings must all have the same point count (or be poles)")
    u0, v0, u1, v1 = rect
    pos, tri, uv = [], [], []
    base = []
    n = 0
    for r in rings:
        base.append(n)
        pos.append(r)
        n += len(r)
    centres = np.array([r.mean(axis=0) for r in rings])
    seg = np.sqrt(_dot(np.diff(centres, axis=0), np.diff(centres, axis=0)))
    along = np.concatenate([[0.0], np.cumsum(seg)])
    vs = along / along[-1] if along[-1] > 0 else np.linspace(0.0, 1.0, len(rings))
    vs = v0 + vs * (v1 - v0)
    us = u0 + (u1 - u0) * np.arange(k + 1) / k
    for i in range(len(rings) - 1):
        a, b = rings[i], rings[i + 1]
        ba, bb = base[i], base[i + 1]
        for j in range(k):
            j1 = (j + 1) % k
            ua, ub = us[j], us[j + 1]
            if len(a) == 1 and len(b) == 1:
                continue
            if len(a) == 1:  # pole at the start: one triangle
                um = 0.5 * (ua + ub)
                tri.append((ba, bb + j1, bb + j))
                uv.append(((um, vs[i]), (ub, vs[i + 1]), (ua, vs[i + 1])))
            elif len(b) == 1:
                um = 0.5 * (ua + ub)
                tri.append((ba + j, ba + j1, bb))
                uv.append(((ua, vs[i]), (ub, vs[i]), (um, vs[i + 1])))
            else:
                tri.append((ba + j, ba + j1, bb + j1))
                uv.append(((ua, vs[i]), (ub, vs[i]), (ub, vs[i + 1])))
                tri.append((ba + j, bb + j1, bb + j))
                uv.append(((ua, vs[i]), (ub, vs[i + 1]), (ua, vs[i + 1])))
    mesh = Mesh(
        np.concatenate(pos),
        np.array(tri, np.int64).reshape(-1, 3),
        np.array(uv, np.float64).reshape(-1, 3, 2),
        np.full(len(tri), mat, np.int64),
    )
    caps = []
    if cap_start and len(rings[0]) > 2:
        caps.append(_fan(rings[0], reverse=True, mat=mat, rect=rect))
    if cap_end and len(rings[-1]) > 2:
        caps.append(_fan(rings[-1], reverse=False, mat=mat, rect=rect))
    return Mesh.concat([mesh, *caps])


def _fan(ring: np.ndarray, reverse: bool, mat: int, rect) -> Mesh:
    k = len(ring)
    c = ring.mean(axis=0)
    pos = np.concatenate([ring, c[None]])
    j = np.arange(k)
    j1 = (j + 1) % k
    tri = np.stack([np.full(k, k), j, j1], axis=1)
    if reverse:
        tri = tri[:, [0, 2, 1]]
    # planar UV in the ring's own plane
    e1 = _normalize(ring[0] - c)
    nrm = _normalize(_cross(ring[0] - c, ring[k // 4 if k >= 4 else 1] - c))
    e2 = _cross(nrm, e1)
    d = pos - c
    pu, pv = _dot(d, e1), _dot(d, e2)
    span = max(float(np.abs(pu).max()), float(np.abs(pv).max()), 1e-9)
    u0, v0, u1, v1 = rect
    uu = u0 + (pu / span * 0.5 + 0.5) * (u1 - u0)
    vv = v0 + (pv / span * 0.5 + 0.5) * (v1 - v0)
    puv = np.stack([uu, vv], axis=1)
    return Mesh(pos, tri, puv[tri], np.full(k, mat, np.int64))


def lathe(
    profile: Sequence[tuple[float, float]],
    segments: int = 16,
    mat: int = 0,
    rect=(0.0, 0.0, 1.0, 1.0),
    phase: float = 0.0,
    cap_start: bool = True,
    cap_end: bool = True,
) -> Mesh:
    """Surface of revolution about +z: ``profile`` is a list of (z, radius).

    A radius of 0 makes a pole. Open ends with a radius are capped (flat discs)
    unless told otherwise. Profiles running towards +z with the radius outside give
    outward faces.
    """
    circ = circle(segments, phase=phase)
    rings = []
    for z, r in profile:
        if r <= 1e-12:
            rings.append(np.array([[0.0, 0.0, z]]))
        else:
            rings.append(np.column_stack([circ * r, np.full(segments, z)]))
    return loft(rings, mat=mat, cap_start=cap_start, cap_end=cap_end, rect=rect)


def cylinder(radius: float, z0: float, z1: float, segments: int = 16, mat: int = 0, **kw) -> Mesh:
    """Capped cylinder along +z from ``z0`` to ``z1``."""
    return lathe([(z0, radius), (z1, radius)], segments, mat, **kw)


def cone(radius: float, z0: float, z1: float, segments: int = 16, mat: int = 0, **kw) -> Mesh:
    """Cone along +z: base of ``radius`` at ``z0``, apex at ``z1``."""
    return lathe([(z0, radius), (z1, 0.0)], segments, mat, **kw)


def prism(outline: np.ndarray, z0: float, z1: float, mat: int = 0, rect=(0.0, 0.0, 1.0, 1.0)) -> Mesh:
    """Extrude a counter-clockwise 2D outline (in x, y) along z from ``z0`` to ``z1``."""
    outline = np.asarray(outline, np.float64)
    r0 = np.column_stack([outline, np.full(len(outline), z0)])
    r1 = np.column_stack([outline, np.full(len(outline), z1)])
    return loft([r0, r1], mat=mat, rect=rect)


def box(sx: float, sy: float, sz: float, center=(0.0, 0.0, 0.0), mat: int = 0, bevel: float = 0.0) -> Mesh:
    """Axis-aligned box (sizes along x, y, z), optionally with chamfered long edges; box-mapped UVs."""
    if bevel > 0:
        b = min(bevel, 0.45 * min(sx, sy))
        o = np.array(
            [
                (sx / 2, sy / 2 - b),
                (sx / 2 - b, sy / 2),
                (-sx / 2 + b, sy / 2),
                (-sx / 2, sy / 2 - b),
                (-sx / 2, -sy / 2 + b),
                (-sx / 2 + b, -sy / 2),
                (sx / 2 - b, -sy / 2),
                (sx / 2, -sy / 2 + b),
            ]
        )
    else:
        o = np.array([(sx / 2, sy / 2), (-sx / 2, sy / 2), (-sx / 2, -sy / 2), (sx / 2, -sy / 2)])
    m = prism(o, -sz / 2, sz / 2, mat=mat).transform(translate(*center))
    return box_uv(m)


def quad(corners: Sequence[Sequence[float]], mat: int = 0, rect=(0.0, 0.0, 1.0, 1.0)) -> Mesh:
    """One counter-clockwise quad (two triangles) with corner UVs (u0,v0) (u1,v0) (u1,v1) (u0,v1)."""
    p = np.asarray(corners, np.float64).reshape(4, 3)
    u0, v0, u1, v1 = rect
    c = np.array([(u0, v0), (u1, v0), (u1, v1), (u0, v1)])
    tri = np.array([[0, 1, 2], [0, 2, 3]])
    return Mesh(p, tri, c[tri], np.full(2, mat, np.int64))
