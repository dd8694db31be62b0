"""The ship as the renderer and the exporters see it: numpy only, no GL (:class:`SceneData`).

:class:`SceneData` knows nothing of file formats beyond the ``GeoFile`` contract it is
built from (``docs/api.md``): it holds triangles per (object, material) as indexed
meshes (:class:`DrawMesh`: unique vertices with their position, normal (smooth or flat, per
the material's smoothing flag) and texture coordinate, and three indices per triangle), the
materials' colours and flags, and team-coloured RGBA textures. ``madview.render.scene``
uploads it to the GPU; ``madview.export`` writes it out.

Object order is the ship's pre-order (``GeoFile.preorder()``), the order of
``Ship.objects`` and of the animation core's world matrices.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt

if TYPE_CHECKING:
    from madview.ship import Ship

__all__ = [
    "DEFAULT_BASE_COLOR",
    "DEFAULT_STRIPE_COLOR",
    "FLAG_SMOOTH",
    "FLAG_TWO_SIDED",
    "FLAG_SELF_ILLUM",
    "DrawMaterial",
    "DrawMesh",
    "SceneData",
    "hex_color",
    "team_textures",
    "world_from_local",
]

# GEO material flags: defined once, in madview.formats.geo
FLAG_SMOOTH = geo_fmt.MAT_SMOOTH
FLAG_ALLOW_FLAT = geo_fmt.MAT_ALLOW_FLAT
FLAG_TWO_SIDED = geo_fmt.MAT_TWO_SIDED
FLAG_BASE_TEAM = geo_fmt.MAT_BASE_TEAM
FLAG_STRIPE_TEAM = geo_fmt.MAT_STRIPE_TEAM
FLAG_SELF_ILLUM = geo_fmt.MAT_SELF_ILLUM

#: default team colours (0..255): a pale grey hull with a deep blue stripe, close to the game's
#: first player colour scheme
DEFAULT_BASE_COLOR = (190, 190, 196)
DEFAULT_STRIPE_COLOR = (40, 72, 160)

Warn = Callable[[str], None]


def _noop_warn(msg: str) -> None:
    pass


def hex_color(text: str) -> tuple[int, int, int] | None:
    """``"2848a0"``, ``"#2848a0"`` or ``"28a"`` (surrounding spaces allowed) -> (r, g, b) 0..255; None if not hex."""
    h = text.strip()
    h = h[1:] if h.startswith("#") else h
    if len(h) == 3:
        h = "".join(c * 2 for c in h)
    if len(h) != 6 or any(c not in "0123456789abcdefABCDEF" for c in h):
        return None
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


def team_textures(
    lifs: Mapping[str, lif_fmt.LifFile | None],
    base=DEFAULT_BASE_COLOR,
    stripe=DEFAULT_STRIPE_COLOR,
    base_scalar: float = 1.0,
    stripe_scalar: float = 1.0,
) -> dict[str, np.ndarray | None]:
    """``{name: LifFile | None}`` (``Ship.textures``) -> ``{name: RGBA uint8 (h, w, 4) | None}``, team-coloured.

    Uses ``LifFile.to_rgba(base, stripe, base_scalar, stripe_scalar)`` (the contract); a
    texture that fails to convert becomes None (drawn in its material's colour).
    """
    out: dict[str, np.ndarray | None] = {}
    for name, lif in lifs.items():
        if lif is None:
            out[name] = None
            continue
        try:
            out[name] = np.ascontiguousarray(
                lif.to_rgba(base=base, stripe=stripe, base_scalar=base_scalar, stripe_scalar=stripe_scalar),
                dtype=np.uint8,
            )
        except Exception:  # a broken texture must not stop a render
            out[name] = None
    return out


def world_from_local(parents: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World matrices from local ones: ``world[i] = world[parent[i]] @ local[i]`` (parents -1 = root).

    ``local`` is (O, 4, 4) or (N, O, 4, 4); a parent index must precede its child (pre-order)
    or be -1; anything else is treated as a root. The work is :func:`madview.anim.pose.world_matrices`
    (one batched product per depth level).
    """
    from madview.anim.pose import world_matrices

    local = np.asarray(local, dtype=np.float32)
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    idx = np.arange(parents.shape[0])
    parents = np.where((parents >= 0) & (parents < idx), parents, -1)
    return world_matrices(parents, local)


def _rgba01(value, default=(1.0, 1.0, 1.0, 1.0)) -> tuple[float, float, float, float]:
    try:
        vals = [float(v) for v in value]
    except Exception:
        return default
    if len(vals) == 3:
        vals.append(255.0)
    if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
        return default
    return tuple(min(1.0, max(0.0, v / 255.0)) for v in vals)  # type: ignore[return-value]


@dataclass
class DrawMaterial:
    """A material as the renderer uses it: colours as RGBA floats 0..1, GEO flags, a texture key."""

    name: str | None
    ambient: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    diffuse: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    specular: tuple[float, float, float, float] = (0.2, 0.2, 0.2, 1.0)
    flags: int = 0
    texture_name: str | None = None  # as the GEO names it
    texture: str | None = None  # key into SceneData.textures when the texture is loaded, else None
    translucent: bool = False  # the texture has alpha < 255 somewhere: drawn blended, after opaque ones

    @property
    def smooth(self) -> bool:
        return bool(self.flags & FLAG_SMOOTH)

    @property
    def two_sided(self) -> bool:
        return bool(self.flags & FLAG_TWO_SIDED)

    @property
    def self_illum(self) -> bool:
        return bool(self.flags & FLAG_SELF_ILLUM)

    @property
    def textured(self) -> bool:
        return self.texture is not None


def _rows(a, dtype, width: int) -> np.ndarray:
    """``a`` as a C-contiguous (n, width) array of ``dtype``; ``a`` itself when it already is one (no
    view objects to keep per mesh: a ship can have tens of thousands)."""
    a = np.ascontiguousarray(a, dtype=dtype)
    return a if a.ndim == 2 and a.shape[1] == width else a.reshape(-1, width)


class DrawMesh:
    """Triangles of one object in one material, indexed: unique vertices and three indices per triangle.

    A vertex is a distinct (position, normal, UV) of the object's corners in this material;
    ``indices`` (k, 3) uint32 point into ``vertices``/``vertex_normals``/``vertex_uvs`` in the
    GEO's triangle order. ``positions``/``normals``/``uvs`` give the unrolled per-corner arrays
    (3 per triangle) for code that wants them; they are built on each call.

    ``DrawMesh(object, material, positions, normals, uvs)`` (per-corner arrays, 3 per triangle)
    still works: each corner becomes its own vertex.
    """

    __slots__ = ("object", "material", "vertices", "vertex_normals", "vertex_uvs", "indices")

    def __init__(
        self,
        object: int,
        material: int,
        positions=None,
        normals=None,
        uvs=None,
        *,  # noqa: A002
        vertices=None,
        vertex_normals=None,
        vertex_uvs=None,
        indices=None,
    ):
        self.object = int(object)  # index into SceneData.object_names
        self.material = int(material)  # index into SceneData.materials
        if vertices is None:  # per-corner form
            vertices, vertex_normals, vertex_uvs = positions, normals, uvs
            n = 0 if vertices is None else len(vertices)
            indices = np.arange(n - n % 3, dtype=np.uint32).reshape(-1, 3)
        self.vertices = _rows(vertices, np.float32, 3)  # object space
        self.vertex_normals = _rows(vertex_normals, np.float32, 3)  # unit
        self.vertex_uvs = _rows(vertex_uvs, np.float32, 2)
        self.indices = _rows(indices, np.uint32, 3)

    @property
    def count(self) -> int:
        """Corners (3 per triangle): what an unindexed draw would send."""
        return int(self.indices.size)

    @property
    def triangle_count(self) -> int:
        return int(self.indices.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def positions(self) -> np.ndarray:
        """float32 (count, 3): the corners' positions, triangle by triangle."""
        return self.vertices[self.indices.reshape(-1)]

    @property
    def normals(self) -> np.ndarray:
        return self.vertex_normals[self.indices.reshape(-1)]

    @property
    def uvs(self) -> np.ndarray:
        return self.vertex_uvs[self.indices.reshape(-1)]

    @property
    def object_index(self) -> np.ndarray:
        """int32 (count,): the object index of every corner."""
        return np.full(self.count, self.object, dtype=np.int32)


def _unique_corners(pmat, vc, corner_id, uv_bits, nv: int, n_ids: int):
    """Distinct corners by (material, vertex, normal id, UV bits), numbered material by material.

    Returns (a corner of each distinct vertex, the vertex of each corner). A table over
    (material, vertex) takes every group whose corners agree in normal and UV (a smooth mesh
    between its seams) without sorting; only the corners of groups that disagree are sorted.
    """
    n = vc.size
    n_mat = int(pmat.max(initial=0)) + 1
    pm = np.repeat(pmat, 3)
    v = vc.reshape(-1)
    cid = corner_id.reshape(-1)
    size = n_mat * nv
    if size > 4 * n + 65536:  # a table would be mostly empty: sort everything
        return _sorted_unique(pm, v, cid, uv_bits, nv, n_ids)
    dense = pm * nv + v
    rep = np.full(size, -1, np.int64)
    rep[dense] = np.arange(n)  # some corner of each (material, vertex)
    r = rep[dense]
    bad = (cid[r] != cid) | (uv_bits[r] != uv_bits)
    del r
    mixed = None
    if bad.any():
        group_bad = np.zeros(size, bool)
        group_bad[dense[bad]] = True
        mixed = np.flatnonzero(group_bad[dense])  # corners of groups that disagree
        rep[group_bad] = -1
    used = rep >= 0
    slot = np.cumsum(used) - 1
    inverse = slot[dense]
    first = rep[used]
    if mixed is None:
        return first, inverse
    f2, inv2 = _sorted_unique(pm[mixed], v[mixed], cid[mixed], uv_bits[mixed], nv, n_ids)
    inverse[mixed] = first.size + inv2
    first = np.concatenate([first, mixed[f2]])
    order = np.argsort(pm[first], kind="stable")  # material by material
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return first[order], rank[inverse]


def _sorted_unique(pm, v, cid, uv_bits, nv: int, n_ids: int):
    n_mat = int(pm.max(initial=0)) + 1
    if n_mat * nv * n_ids < 2**62:
        key = (pm * nv + v) * n_ids + cid
        ukey, inverse = np.unique(key, return_inverse=True)
        inverse = inverse.reshape(-1)
        first = _first_of(inverse, ukey.size)
        if (uv_bits[first][inverse] == uv_bits).all():
            return first, inverse
    rec = np.empty(v.size, np.dtype([("m", "<i8"), ("v", "<i8"), ("c", "<i8"), ("uv", "<u8")]))
    rec["m"], rec["v"], rec["c"], rec["uv"] = pm, v, cid, uv_bits
    _, first, inverse = np.unique(rec, return_index=True, return_inverse=True)
    return first, inverse.reshape(-1)


def _first_of(inverse: np.ndarray, n_unique: int) -> np.ndarray:
    """For each distinct value, one corner that has it (the first, as assignment keeps the last write)."""
    first = np.empty(n_unique, np.int64)
    first[inverse[::-1]] = np.arange(inverse.size - 1, -1, -1)
    return first


@dataclass(eq=False)
class SceneData:
    """Everything the renderer draws, independent of file formats."""

    object_names: list[str]
    parents: np.ndarray  # int (O,), -1 = root, indices into object_names
    rest: np.ndarray  # float32 (O, 4, 4) rest-pose local matrices (math convention)
    meshes: list[DrawMesh] = field(default_factory=list)
    materials: list[DrawMaterial] = field(default_factory=list)
    textures: dict[str, np.ndarray] = field(default_factory=dict)  # RGBA uint8 (h, w, 4), team-coloured
    local_bounds: np.ndarray | None = None  # float32 (O, 2, 3): min, max per object; NaN = no triangles
    warnings: list[str] = field(default_factory=list)

    def __post_init__(self):
        n = len(self.object_names)
        self.parents = np.asarray(self.parents, dtype=np.int32).reshape(n)
        self.rest = np.asarray(self.rest, dtype=np.float32).reshape(n, 4, 4)
        if self.local_bounds is None:
            lb = np.full((n, 2, 3), np.nan, dtype=np.float32)
            for m in self.meshes:
                if m.count:
                    cols = np.ascontiguousarray(m.vertices.T)  # (3, n): fast 1-D reductions
                    lo, hi = cols.min(1), cols.max(1)
                    cur = lb[m.object]
                    lb[m.object, 0] = np.fmin(cur[0], lo)
                    lb[m.object, 1] = np.fmax(cur[1], hi)
            self.local_bounds = lb

    def _local_bounds(self) -> np.ndarray:
        assert self.local_bounds is not None  # __post_init__ always fills it
        return self.local_bounds

    # ------------------------------------------------------------------ queries
    @property
    def n_objects(self) -> int:
        return len(self.object_names)

    @property
    def vertex_count(self) -> int:
        return sum(m.count for m in self.meshes)

    @property
    def triangle_count(self) -> int:
        return self.vertex_count // 3

    @property
    def unique_vertex_count(self) -> int:
        """Vertices after merging equal corners (what the GPU holds)."""
        return sum(m.n_vertices for m in self.meshes)

    def objects_without_mesh(self) -> np.ndarray:
        """bool (O,): objects with no triangles (bare .mad tracks, dummies): drawn as markers."""
        return ~np.isfinite(self._local_bounds()[:, 0, 0])

    def rest_world(self) -> np.ndarray:
        """World matrices (O, 4, 4) of the rest pose."""
        return world_from_local(self.parents, self.rest)

    def bounds(self, world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world bounds (min, max) of the ship at a pose, or the union over poses.

        ``world`` is (O, 4, 4) or (N, O, 4, 4). Each object's local box is transformed
        (its 8 corners); object origins always count, so a mesh-less scene has bounds too.
        Never empty: a scene with nothing finite gives a unit cube about the origin.
        """
        w = np.asarray(world, dtype=np.float64)
        if w.ndim == 3:
            w = w[None]
        n = self.n_objects
        if n == 0 or w.shape[1] != n:
            return np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
        pts = [w[:, :, :3, 3].reshape(-1, 3)]
        has = ~self.objects_without_mesh()
        if has.any():
            lb = self._local_bounds()[has].astype(np.float64)  # (k, 2, 3)
            sel = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
            corners = np.stack(
                [lb[:, sel[:, 0], 0], lb[:, sel[:, 1], 1], lb[:, sel[:, 2], 2]], axis=-1
            )  # (k, 8, 3)
            m = w[:, has]  # (N, k, 4, 4)
            wc = np.einsum("nkij,kcj->nkci", m[..., :3, :3], corners) + m[:, :, None, :3, 3]
            pts.append(wc.reshape(-1, 3))
        allp = np.concatenate(pts)
        allp = allp[np.isfinite(allp).all(1)]
        if allp.size == 0:
            return np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
        lo, hi = allp.min(0), allp.max(0)
        # a single point (one bare track): give it some size
        pad = np.where(hi - lo > 0, 0.0, max(1.0, float(np.abs(allp).max()) * 0.1))
        return (lo - pad).astype(np.float32), (hi + pad).astype(np.float32)

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_objects(cls, names, parents=None, rest=None) -> SceneData:
        """A scene with objects but no triangles: a bare .mad's tracks, drawn as markers at their pivots."""
        names = [str(n) for n in names]
        n = len(names)
        parents = np.full(n, -1, np.int32) if parents is None else parents
        rest = np.broadcast_to(np.eye(4, dtype=np.float32), (n, 4, 4)).copy() if rest is None else rest
        return cls(object_names=names, parents=parents, rest=rest)

    @classmethod
    def from_ship(
        cls,
        ship: Ship,
        base=DEFAULT_BASE_COLOR,
        stripe=DEFAULT_STRIPE_COLOR,
        warn: Warn | None = None,
    ) -> SceneData:
        """Draw data for a loaded ``Ship`` (``madview.ship``): its current LOD's mesh, team-coloured
        textures (the .lod's scalars), objects in ``ship.objects`` order. A bare .mad (no mesh)
        gives markers at the tracks' pivots. Missing textures are not warned again: the loader
        reports them (TEXTURE_MISSING).
        """
        geo = ship.geo
        if geo is None or ship.markers_only:
            return cls.from_objects(ship.objects, ship.parents, ship.rest)
        textures = team_textures(ship.textures, base, stripe, ship.base_scalar, ship.stripe_scalar)
        order = [int(i) for i in ship.geo_index] or None
        return cls.from_geo(
            geo, textures, warn, order=order, looked_for=ship.texture_files, warn_missing_textures=False
        )

    @classmethod
    def from_geo(
        cls,
        geo,
        textures: Mapping[str, np.ndarray | None] | None = None,
        warn: Warn | None = None,
        *,
        order: list[int] | None = None,
        looked_for: Mapping[str, str] | None = None,
        warn_missing_textures: bool = True,
    ) -> SceneData:
        """Build draw data from a ``GeoFile`` (the ``docs/api.md`` contract).

        ``textures``: ``{texture name: RGBA uint8 (h, w, 4) or None}``, already team-coloured
        (see :func:`team_textures`); names match case-insensitively. A material whose texture
        is missing is drawn in its own colour, with one warning per texture naming the file
        looked for (``looked_for[name]`` if given, else ``NAME.lif``).
        ``warn``: called with one line per problem (also kept in ``.warnings``).
        ``order``: GeoFile object indices in draw order (default ``geo.preorder()``).
        ``warn_missing_textures=False`` when the loader has already reported them.

        Degenerate data is skipped with a warning, never raised: objects without
        triangles, triangles with out-of-range vertex indices or NaN/infinite vertices,
        zero-area triangles, out-of-range material indices (drawn in a default grey).
        """
        warnings: list[str] = []

        def say(msg: str) -> None:
            warnings.append(msg)
            (warn or _noop_warn)(msg)

        objects = list(getattr(geo, "objects", None) or [])
        if order is None:
            try:
                order = [int(i) for i in geo.preorder()]
            except Exception:
                order = list(range(len(objects)))
        seen: set[int] = set()
        kept: list[int] = []
        for i in order:
            if 0 <= i < len(objects) and i not in seen:
                seen.add(i)
                kept.append(i)
        order = kept
        dropped = [i for i in range(len(objects)) if i not in seen]
        if dropped:
            say(
                f"{len(dropped)} object(s) not reachable from the root chain, not drawn: "
                + ", ".join(repr(getattr(objects[i], "name", i)) for i in dropped[:8])
            )
        pos_of = {fi: p for p, fi in enumerate(order)}

        names: list[str] = []
        parents = np.full(len(order), -1, np.int32)
        rest = np.zeros((len(order), 4, 4), np.float32)
        for p, fi in enumerate(order):
            obj = objects[fi]
            names.append(str(getattr(obj, "name", f"object{fi}")))
            par = int(getattr(obj, "parent", -1))
            parents[p] = pos_of.get(par, -1) if par >= 0 else -1
            if parents[p] >= p:  # parent after child: not a tree in pre-order; treat as root
                parents[p] = -1
            m = np.asarray(getattr(obj, "local_matrix", np.eye(4)), dtype=np.float32)
            rest[p] = m if m.shape == (4, 4) and np.isfinite(m).all() else np.eye(4, dtype=np.float32)
            if not (m.shape == (4, 4) and np.isfinite(m).all()):
                say(f"object {names[-1]!r}: local matrix is not a finite 4x4, using identity")

        # ---- materials and textures
        tex_in = dict(textures or {})
        tex_by_fold = {str(k).casefold(): k for k in tex_in}
        tex_out: dict[str, np.ndarray] = {}
        missing_warned: set[str] = set()
        materials: list[DrawMaterial] = []
        for gm in list(getattr(geo, "materials", None) or []):
            flags = int(getattr(gm, "flags", 0) or 0)
            tname = getattr(gm, "texture", None)
            mat = DrawMaterial(
                name=getattr(gm, "name", None),
                ambient=_rgba01(getattr(gm, "ambient", (128, 128, 128, 255))),
                diffuse=_rgba01(getattr(gm, "diffuse", (180, 180, 180, 255))),
                specular=_rgba01(getattr(gm, "specular", (50, 50, 50, 255))),
                flags=flags,
                texture_name=tname or None,
            )
            if tname:
                key = tex_by_fold.get(str(tname).casefold())
                arr = tex_in.get(key) if key is not None else None
                arr = _as_rgba(arr)
                if arr is None:
                    fold = str(tname).casefold()
                    if warn_missing_textures and fold not in missing_warned:
                        missing_warned.add(fold)
                        where = (
                            (looked_for or {}).get(tname)
                            or (looked_for or {}).get(key or "")
                            or f"{tname}.lif"
                        )
                        say(f"texture {tname!r} not found (looked for {where}): drawing its material colour")
                else:
                    tkey = str(key)
                    tex_out[tkey] = arr
                    mat.texture = tkey
                    mat.translucent = bool((arr[..., 3] < 255).any())
            materials.append(mat)
        n_mat = len(materials)
        fallback_material: int | None = None

        # ---- triangles
        meshes: list[DrawMesh] = []
        empty: list[str] = []
        smooth_of = np.array([m.smooth for m in materials] + [False], dtype=bool)  # + the fallback grey
        outcomes = (
            _object_meshes(p, names[p], objects[fi], n_mat, smooth_of, say, meshes)
            for p, fi in enumerate(order)
        )
        for p, (no_triangles, used_fallback) in enumerate(outcomes):
            if no_triangles:
                empty.append(names[p])
            if used_fallback and fallback_material is None:
                fallback_material = len(materials)
                materials.append(DrawMaterial(name="(default)"))
        if not order:
            say("mesh has no objects: nothing to draw")
        elif empty and len(empty) == len(order):
            say(f"mesh has no triangles in any of its {len(order)} objects: drawing pivot markers only")
        elif empty:
            say(
                f"{len(empty)} object(s) without triangles, drawn as markers: "
                + ", ".join(map(repr, empty[:8]))
                + (" ..." if len(empty) > 8 else "")
            )
        return cls(
            object_names=names,
            parents=parents,
            rest=rest,
            meshes=meshes,
            materials=materials,
            textures=tex_out,
            warnings=warnings,
        )


def _object_meshes(
    p: int, name: str, obj, n_mat: int, smooth_of: np.ndarray, say: Warn, meshes: list[DrawMesh]
) -> tuple[bool, bool]:
    """One object of :meth:`SceneData.from_geo`: appends its meshes, says its warnings; returns
    (no triangles, uses the fallback grey ``materials[n_mat]``)."""
    try:
        verts = np.asarray(obj.vertices)
        polys = np.asarray(obj.polygons)
        normals_arr = np.asarray(obj.normals)
        pos32 = np.asarray(verts["pos"], dtype=np.float32).reshape(-1, 3)
        vnorm_idx = np.asarray(verts["normal"], dtype=np.int64).reshape(-1)
        nrm = (
            np.asarray(normals_arr["n"], dtype=np.float64).reshape(-1, 3)
            if normals_arr.size
            else np.zeros((0, 3))
        )
        vidx = (
            np.asarray(polys["v"], dtype=np.int64).reshape(-1, 3)
            if polys.size
            else np.zeros((0, 3), np.int64)
        )
        pmat = (
            np.asarray(polys["material"], dtype=np.int64).reshape(-1) if polys.size else np.zeros(0, np.int64)
        )
        fidx = (
            np.asarray(polys["face_normal"], dtype=np.int64).reshape(-1)
            if polys.size
            else np.zeros(0, np.int64)
        )
        uv = (
            np.asarray(polys["uv"], dtype=np.float32).reshape(-1, 3, 2)
            if polys.size
            else np.zeros((0, 3, 2), np.float32)
        )
    except Exception as exc:
        say(f"object {name!r}: mesh data unreadable ({type(exc).__name__}: {exc}), not drawn")
        return False, False
    nv, npoly = pos32.shape[0], vidx.shape[0]
    if npoly == 0:
        return True, False
    pos = pos32.astype(np.float64)
    none: np.ndarray = np.zeros(npoly, bool)
    if nv and vidx.min() >= 0 and vidx.max() < nv:
        bad_index, vc = none, vidx
    else:
        bad_index = np.asarray((vidx < 0).any(1) | (vidx >= nv).any(1))  # (P,) bool
        vc = np.clip(vidx, 0, max(nv - 1, 0))
    if nv:
        fin = np.isfinite(pos32)
        vfinite = fin[:, 0] & fin[:, 1] & fin[:, 2]
        del fin
        nonfinite = none if vfinite.all() else ~vfinite[vc].all(1) & ~bad_index
        p0 = pos[vc[:, 0]]
        e1, e2 = pos[vc[:, 1]] - p0, pos[vc[:, 2]] - p0
        del p0
        with np.errstate(invalid="ignore", over="ignore"):
            # np.cross and np.linalg.norm written out: the same float64 operations in the same order
            cx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
            cy = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
            cz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
            del e1, e2
            area2 = np.sqrt(cx * cx + cy * cy + cz * cz)
            finite_pos = np.abs(pos[vfinite])
            scale = float(finite_pos.max()) if finite_pos.size else 1.0
            scale = scale if scale > 0 else 1.0
            zero_area = ~(area2 > 1e-12 * scale * scale)
            if bad_index is not none or nonfinite is not none:
                zero_area &= ~bad_index & ~nonfinite
        cross = (cx, cy, cz)
    else:
        nonfinite = zero_area = none
        cross = (np.full(npoly, np.nan),) * 3
        area2 = np.full(npoly, np.nan)
    keep = ~(bad_index | nonfinite | zero_area)
    skipped = int(npoly - np.count_nonzero(keep))
    if skipped:
        why = []
        for count, what in (
            (int(bad_index.sum()), "out-of-range vertex indices"),
            (int(nonfinite.sum()), "NaN/infinite vertices"),
            (int(zero_area.sum()), "zero area"),
        ):
            if count:
                why.append(f"{count} {what}")
        say(f"object {name!r}: skipped {skipped} of {npoly} triangles ({', '.join(why)})")
        if not keep.any():
            say(f"object {name!r}: no drawable triangles left")
            return False, False
        cross, area2 = (cross[0][keep], cross[1][keep], cross[2][keep]), area2[keep]
        vc, pmat, fidx, uv = vc[keep], pmat[keep], fidx[keep], uv[keep]
    k = vc.shape[0]

    bad_mat = (pmat < 0) | (pmat >= n_mat)
    used_fallback = bool(bad_mat.any())
    if used_fallback:
        say(
            f"object {name!r}: {int(bad_mat.sum())} triangles name a material index outside 0..{n_mat - 1}; "
            "drawn in a default grey"
        )
        pmat = np.where(bad_mat, n_mat, pmat)  # the fallback grey: materials[n_mat]

    # unit normals of the object's normal table, and which entries are usable
    nn = nrm.shape[0]
    with np.errstate(invalid="ignore", over="ignore"):
        nlen = np.sqrt(
            nrm[:, 0] * nrm[:, 0] + nrm[:, 1] * nrm[:, 1] + nrm[:, 2] * nrm[:, 2]
        )  # as np.linalg.norm
    nok = np.isfinite(nlen) & (nlen > 1e-12)
    unit = (nrm / np.where(nok, nlen, 1.0)[:, None]).astype(np.float32)
    # flat: the stored face normal when usable, else the geometric one. Every corner gets a
    # normal id: a table entry (< nn) or nn + the triangle's index (its computed normal)
    tri_ids = np.arange(k, dtype=np.int64)
    if nn:
        fok = (fidx >= 0) & (fidx < nn)
        fok &= nok[np.where(fok, fidx, 0)]
        face_id = np.where(fok, fidx, nn + tri_ids)
    else:
        fok = np.zeros(k, bool)
        face_id = nn + tri_ids
    corner_id = np.repeat(face_id[:, None], 3, axis=1)
    smooth = smooth_of[pmat]
    if smooth.any() and nn and vnorm_idx.size == nv:
        ci = vnorm_idx[vc]  # (k, 3)
        ok = (ci >= 0) & (ci < nn)
        ok &= nok[np.where(ok, ci, 0)] & smooth[:, None]
        corner_id = np.where(ok, ci, corner_id)
    fin = np.isfinite(uv)
    if not fin.all():
        uv = np.where(fin, uv, np.float32(0.0))
    del fin

    # unique vertices per (material, position, normal, uv): a key sorted by material first,
    # so each material's vertices are one run of the object's vertex table
    order_t = np.argsort(pmat, kind="stable")
    if not (order_t == tri_ids).all():
        vc, pmat, corner_id, uv = vc[order_t], pmat[order_t], corner_id[order_t], uv[order_t]
    n_ids = nn + k
    uv_bits = np.ascontiguousarray(uv).view(np.uint64).reshape(-1)  # (u, v) float32 bits as one word
    first, inverse = _unique_corners(pmat, vc, corner_id, uv_bits, max(nv, 1), n_ids)
    cid = corner_id.reshape(-1)[first]
    vpos = pos32[vc.reshape(-1)[first]]
    vnrm = np.empty((first.shape[0], 3), np.float32)
    from_table = cid < nn
    if from_table.all():
        vnrm[:] = unit[cid]
    else:
        vnrm[from_table] = unit[cid[from_table]]
        t = cid[~from_table] - nn  # kept triangles whose computed normal is used
        vnrm[~from_table] = (np.stack([c[t] for c in cross], 1) / area2[t][:, None]).astype(np.float32)
    vuv = uv.reshape(-1, 2)[first]
    umat = pmat[first // 3]
    tri_idx = inverse.reshape(-1, 3)
    mats_here, tri_starts = np.unique(pmat, return_index=True)
    v_starts = np.searchsorted(umat, mats_here)
    tri_ends = np.append(tri_starts[1:], k)
    v_ends = np.append(v_starts[1:], first.shape[0])
    if len(mats_here) == 1:  # one material (most objects): the arrays themselves, no views to keep
        meshes.append(
            DrawMesh(
                object=p,
                material=int(mats_here[0]),
                vertices=vpos,
                vertex_normals=vnrm,
                vertex_uvs=vuv,
                indices=tri_idx.astype(np.uint32),
            )
        )
        return False, used_fallback
    for m, t0, t1, v0, v1 in zip(
        mats_here.tolist(), tri_starts.tolist(), tri_ends.tolist(), v_starts.tolist(), v_ends.tolist()
    ):
        meshes.append(
            DrawMesh(
                object=p,
                material=int(m),
                vertices=vpos[v0:v1],
                vertex_normals=vnrm[v0:v1],
                vertex_uvs=vuv[v0:v1],
                indices=(tri_idx[t0:t1] - v0).astype(np.uint32),
            )
        )
    return False, used_fallback


def _as_rgba(arr) -> np.ndarray | None:
    if arr is None:
        return None
    try:
        a = np.asarray(arr)
    except Exception:
        return None
    if a.ndim != 3 or a.shape[0] < 1 or a.shape[1] < 1 or a.shape[2] not in (3, 4):
        return None
    if a.dtype != np.uint8:
        if not np.issubdtype(a.dtype, np.number):
            return None
        a = np.clip(np.nan_to_num(a), 0, 255).astype(np.uint8)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.full(a.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return np.ascontiguousarray(a)
