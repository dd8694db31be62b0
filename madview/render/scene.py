"""Draw data for a ship: neutral CPU-side batches (:class:`SceneData`) and their GPU copy (:class:`GpuScene`).

:class:`SceneData` knows nothing of file formats beyond the ``GeoFile`` contract it is
built from (``docs/INTERFACES.md``): it holds triangles per (object, material) with
positions, normals (smooth or flat, per the material's smoothing flag), texture
coordinates, the materials' colours and flags, and team-coloured RGBA textures.

:class:`GpuScene` uploads it once: ONE vertex buffer for the whole ship, sorted by
material, with an object index per vertex. Each frame only the objects' world matrices
change; they live in a float texture (one row of 8 RGBA32F texels per object: the four
columns of the world matrix, then the three columns of its normal matrix) that the
vertex shaders read with ``texelFetch``. The shaded pass issues one draw call per
material range (``draw_mode="material"``), or, for comparison, one per
(object, material) batch (``draw_mode="object"``).

Object order is the ship's pre-order (``GeoFile.preorder()``), the order of
``Ship.objects`` and of the animation core's world matrices.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from madview.errors import UsageError
from madview.formats import geo as geo_fmt

__all__ = [
    "DEFAULT_BASE_COLOR",
    "DEFAULT_STRIPE_COLOR",
    "FLAG_SMOOTH",
    "FLAG_TWO_SIDED",
    "FLAG_SELF_ILLUM",
    "DrawMaterial",
    "DrawMesh",
    "GpuScene",
    "SceneData",
    "hex_color",
    "parse_team_colors",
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


def parse_team_colors(text: str) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
    """``"BASE,STRIPE"`` as hex (``"#c0c0c8,2848a0"`` or ``"c0c0c8,2848a0"``) -> two (r, g, b) 0..255 tuples."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2:
        raise UsageError(f"--team-colors wants BASE,STRIPE as hex colours (like c0c0c8,2848a0), not {text!r}")
    out = []
    for p in parts:
        rgb = hex_color(p)
        if rgb is None:
            raise UsageError(f"--team-colors: {p!r} is not a hex colour like 2848a0")
        out.append(rgb)
    return out[0], out[1]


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
    lifs: Mapping[str, object | None],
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
    or be -1; anything else is treated as a root.
    """
    local = np.asarray(local, dtype=np.float32)
    world = local.copy()
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    for i, p in enumerate(parents):
        if 0 <= p < i:
            world[..., i, :, :] = world[..., p, :, :] @ local[..., i, :, :]
    return world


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


@dataclass(eq=False)
class DrawMesh:
    """Triangles of one object in one material, unrolled (3 vertices per triangle)."""

    object: int  # index into SceneData.object_names
    material: int  # index into SceneData.materials
    positions: np.ndarray  # float32 (n, 3), object space
    normals: np.ndarray  # float32 (n, 3), unit, object space
    uvs: np.ndarray  # float32 (n, 2)

    @property
    def count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def object_index(self) -> np.ndarray:
        """int32 (n,): the object index of every vertex."""
        return np.full(self.count, self.object, dtype=np.int32)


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
                    lo, hi = m.positions.min(0), m.positions.max(0)
                    cur = lb[m.object]
                    lb[m.object, 0] = np.fmin(cur[0], lo)
                    lb[m.object, 1] = np.fmax(cur[1], hi)
            self.local_bounds = lb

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

    def objects_without_mesh(self) -> np.ndarray:
        """bool (O,): objects with no triangles (bare .mad tracks, dummies): drawn as markers."""
        return ~np.isfinite(self.local_bounds[:, 0, 0])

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
            lb = self.local_bounds[has].astype(np.float64)  # (k, 2, 3)
            sel = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
            corners = np.stack([lb[:, sel[:, 0], 0], lb[:, sel[:, 1], 1], lb[:, sel[:, 2], 2]], axis=-1)  # (k, 8, 3)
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
        ship,
        base=DEFAULT_BASE_COLOR,
        stripe=DEFAULT_STRIPE_COLOR,
        warn: Warn | None = None,
    ) -> SceneData:
        """Draw data for a loaded ``Ship`` (``madview.ship``): its current LOD's mesh, team-coloured
        textures (the .lod's scalars), objects in ``ship.objects`` order. A bare .mad (no mesh)
        gives markers at the tracks' pivots. Missing textures are not warned again: the loader
        reports them (TEXTURE_MISSING).
        """
        geo = getattr(ship, "geo", None)
        if geo is None or getattr(ship, "markers_only", False):
            return cls.from_objects(ship.objects, ship.parents, ship.rest)
        textures = team_textures(ship.textures, base, stripe, ship.base_scalar, ship.stripe_scalar)
        order = [int(i) for i in getattr(ship, "geo_index", [])] or None
        return cls.from_geo(geo, textures, warn, order=order, looked_for=getattr(ship, "texture_files", None),
                            warn_missing_textures=False)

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
        """Build draw data from a ``GeoFile`` (the ``docs/INTERFACES.md`` contract).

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
        order = [i for i in order if 0 <= i < len(objects) and not (i in seen or seen.add(i))]
        dropped = [i for i in range(len(objects)) if i not in seen]
        if dropped:
            say(f"{len(dropped)} object(s) not reachable from the root chain, not drawn: "
                + ", ".join(repr(getattr(objects[i], "name", i)) for i in dropped[:8]))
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
                        where = (looked_for or {}).get(tname) or (looked_for or {}).get(key or "") or f"{tname}.lif"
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
        for p, fi in enumerate(order):
            obj = objects[fi]
            name = names[p]
            try:
                verts = np.asarray(obj.vertices)
                polys = np.asarray(obj.polygons)
                normals_arr = np.asarray(obj.normals)
                pos = np.asarray(verts["pos"], dtype=np.float64).reshape(-1, 3)
                vnorm_idx = np.asarray(verts["normal"], dtype=np.int64).reshape(-1)
                nrm = np.asarray(normals_arr["n"], dtype=np.float64).reshape(-1, 3) if normals_arr.size else np.zeros((0, 3))
                vidx = np.asarray(polys["v"], dtype=np.int64).reshape(-1, 3) if polys.size else np.zeros((0, 3), np.int64)
                pmat = np.asarray(polys["material"], dtype=np.int64).reshape(-1) if polys.size else np.zeros(0, np.int64)
                fidx = np.asarray(polys["face_normal"], dtype=np.int64).reshape(-1) if polys.size else np.zeros(0, np.int64)
                uv = np.asarray(polys["uv"], dtype=np.float64).reshape(-1, 3, 2) if polys.size else np.zeros((0, 3, 2))
            except Exception as exc:
                say(f"object {name!r}: mesh data unreadable ({type(exc).__name__}: {exc}), not drawn")
                continue
            nv, npoly = pos.shape[0], vidx.shape[0]
            if npoly == 0:
                empty.append(name)
                continue
            bad_index = (vidx < 0).any(1) | (vidx >= nv).any(1)
            tri = pos[np.clip(vidx, 0, max(nv - 1, 0))] if nv else np.full((npoly, 3, 3), np.nan)
            nonfinite = ~np.isfinite(tri).all((1, 2)) & ~bad_index
            with np.errstate(invalid="ignore", over="ignore"):
                cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
                area2 = np.linalg.norm(cross, axis=1)
                finite_pos = pos[np.isfinite(pos).all(1)]
                scale = float(np.abs(finite_pos).max()) if finite_pos.size else 1.0
                scale = scale if scale > 0 else 1.0
                zero_area = ~bad_index & ~nonfinite & ~(area2 > 1e-12 * scale * scale)
            keep = ~(bad_index | nonfinite | zero_area)
            skipped = int(npoly - keep.sum())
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
                if skipped:
                    say(f"object {name!r}: no drawable triangles left")
                continue
            tri, cross, area2 = tri[keep], cross[keep], area2[keep]
            vidx, pmat, fidx, uv = vidx[keep], pmat[keep], fidx[keep], uv[keep]

            bad_mat = (pmat < 0) | (pmat >= n_mat)
            if bad_mat.any():
                if fallback_material is None:
                    fallback_material = len(materials)
                    materials.append(DrawMaterial(name="(default)"))
                say(f"object {name!r}: {int(bad_mat.sum())} triangles name a material index outside 0..{n_mat - 1}; "
                    "drawn in a default grey")
                pmat = np.where(bad_mat, fallback_material, pmat)

            # flat: the stored face normal when usable, else the geometric one
            computed = cross / area2[:, None]
            face = computed
            nn = nrm.shape[0]
            if nn:
                ok = (fidx >= 0) & (fidx < nn)
                stored = nrm[np.clip(fidx, 0, nn - 1)]
                with np.errstate(invalid="ignore"):
                    slen = np.linalg.norm(stored, axis=1)
                ok &= np.isfinite(slen) & (slen > 1e-12)
                face = np.where(ok[:, None], stored / np.where(ok, slen, 1.0)[:, None], computed)
            corner = np.repeat(face[:, None, :], 3, axis=1)  # (k, 3, 3)
            smooth_mat = np.array([m.smooth for m in materials], dtype=bool)
            smooth = smooth_mat[pmat]
            if smooth.any() and nn and vnorm_idx.size == nv:
                ci = vnorm_idx[vidx]  # (k, 3)
                ok = (ci >= 0) & (ci < nn)
                vn = nrm[np.clip(ci, 0, nn - 1)]
                with np.errstate(invalid="ignore"):
                    vlen = np.linalg.norm(vn, axis=2)
                ok &= np.isfinite(vlen) & (vlen > 1e-12) & smooth[:, None]
                corner = np.where(ok[..., None], vn / np.where(ok, vlen, 1.0)[..., None], corner)
            uv = np.where(np.isfinite(uv), uv, 0.0)

            for m in np.unique(pmat):
                sel = pmat == m
                meshes.append(DrawMesh(
                    object=p,
                    material=int(m),
                    positions=np.ascontiguousarray(tri[sel].reshape(-1, 3), dtype=np.float32),
                    normals=np.ascontiguousarray(corner[sel].reshape(-1, 3), dtype=np.float32),
                    uvs=np.ascontiguousarray(uv[sel].reshape(-1, 2), dtype=np.float32),
                ))
        if empty and len(empty) == len(order):
            say(f"mesh has no triangles in any of its {len(order)} objects: drawing pivot markers only")
        elif empty:
            say(f"{len(empty)} object(s) without triangles, drawn as markers: " + ", ".join(map(repr, empty[:8]))
                + (" ..." if len(empty) > 8 else ""))
        return cls(
            object_names=names, parents=parents, rest=rest, meshes=meshes, materials=materials,
            textures=tex_out, warnings=warnings,
        )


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


# ---------------------------------------------------------------------------- GPU side

VERTEX_DTYPE = np.dtype([("pos", "<f4", (3,)), ("normal", "<f4", (3,)), ("uv", "<f4", (2,)), ("obj", "<i4")])
MATRIX_TEXELS = 8  # per object: 4 world columns, 3 normal-matrix columns, 1 spare


def pack_matrices(world: np.ndarray) -> np.ndarray:
    """(O, 4, 4) world matrices -> float32 (O, 8, 4) texel rows: world columns, normal-matrix columns."""
    w = np.asarray(world, dtype=np.float32)
    n = w.shape[0]
    out = np.zeros((max(1, n), MATRIX_TEXELS, 4), np.float32)
    if n == 0:
        return out
    out[:n, 0:4, :] = w.transpose(0, 2, 1)
    m3 = w[:, :3, :3].astype(np.float64)
    det = np.linalg.det(m3)
    ok = np.isfinite(det) & (np.abs(det) > 1e-30)
    safe = np.where(ok[:, None, None], m3, np.eye(3))
    nrm = np.linalg.inv(safe).transpose(0, 2, 1)  # inverse transpose
    out[:n, 4:7, :3] = nrm.transpose(0, 2, 1).astype(np.float32)
    return out


class GpuScene:
    """A :class:`SceneData` on the GPU: one vertex buffer, textures, and the per-frame matrix texture."""

    def __init__(self, ctx, scene: SceneData):
        import moderngl

        self.ctx = ctx
        self.scene = scene
        self.n_objects = scene.n_objects
        mats = scene.materials
        # draw order: opaque materials, then translucent ones; within a material, by object
        mat_rank = {i: (1 if m.translucent else 0, i) for i, m in enumerate(mats)}
        batches = sorted(scene.meshes, key=lambda b: (mat_rank.get(b.material, (0, b.material)), b.object))
        total = sum(b.count for b in batches)
        data = np.zeros(total, VERTEX_DTYPE)
        self.batch_ranges: list[tuple[int, int, int, int]] = []  # (object, material, first, count)
        self.material_ranges: list[tuple[int, int, int]] = []  # (material, first, count)
        first = 0
        for b in batches:
            sl = slice(first, first + b.count)
            data["pos"][sl] = b.positions
            data["normal"][sl] = b.normals
            data["uv"][sl] = b.uvs
            data["obj"][sl] = b.object
            self.batch_ranges.append((b.object, b.material, first, b.count))
            if self.material_ranges and self.material_ranges[-1][0] == b.material:
                m, f, c = self.material_ranges[-1]
                self.material_ranges[-1] = (m, f, c + b.count)
            else:
                self.material_ranges.append((b.material, first, b.count))
            first += b.count
        self.vertex_count = total
        self._vertex_data = data
        self.vbo = ctx.buffer(data.tobytes()) if total else None

        # per-object static helpers: pivot axes (obj, axis, end) and marker octahedra (obj, offset)
        n = self.n_objects
        piv = np.zeros((n * 6,), np.dtype([("obj", "<i4"), ("axis", "<i4"), ("end", "<f4")]))
        if n:
            piv["obj"] = np.repeat(np.arange(n), 6)
            piv["axis"] = np.tile([0, 0, 1, 1, 2, 2], n)
            piv["end"] = np.tile([0.0, 1.0], 3 * n)
        self.pivot_vbo = ctx.buffer(piv.tobytes()) if n else None
        octa = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float32)
        edges = [(a, b) for a in range(6) for b in range(a + 1, 6) if a // 2 != b // 2]  # 12 edges
        seg = octa[np.array(edges).reshape(-1)]  # (24, 3)
        no_mesh = np.flatnonzero(scene.objects_without_mesh())
        mk = np.zeros((len(no_mesh) * 24,), np.dtype([("obj", "<i4"), ("offset", "<f4", (3,))]))
        if len(no_mesh):
            mk["obj"] = np.repeat(no_mesh, 24)
            mk["offset"] = np.tile(seg, (len(no_mesh), 1))
        self.marker_vbo = ctx.buffer(mk.tobytes()) if len(no_mesh) else None
        self.marker_count = int(mk.shape[0])
        self._normals_vbo = None

        self._world: np.ndarray | None = None
        self.matrix_texture = ctx.texture((MATRIX_TEXELS, max(1, n)), 4, dtype="f4")
        self.matrix_texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.matrix_texture.repeat_x = False
        self.matrix_texture.repeat_y = False
        self.set_matrices(scene.rest_world() if n else np.zeros((0, 4, 4), np.float32))

        self.textures: dict[str, object] = {}
        for key, arr in scene.textures.items():
            h, w = arr.shape[:2]
            tex = ctx.texture((w, h), 4, np.ascontiguousarray(arr).tobytes(), alignment=1)
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = True
            tex.repeat_y = True
            self.textures[key] = tex
        self._vaos: dict[tuple[int, str], tuple[object, object]] = {}

    @property
    def draw_calls_per_material(self) -> int:
        return len(self.material_ranges)

    @property
    def draw_calls_per_object(self) -> int:
        return len(self.batch_ranges)

    def set_matrices(self, world: np.ndarray) -> None:
        """Upload this frame's world matrices (O, 4, 4): the only per-frame upload."""
        w = np.asarray(world, dtype=np.float32)
        if w.shape != (self.n_objects, 4, 4):
            from madview.errors import RenderError

            raise RenderError(
                f"render: got world matrices of shape {tuple(w.shape)}, the scene has {self.n_objects} objects"
            )
        if self._world is not None and np.array_equal(self._world, w):
            return  # the same pose as the last upload (a still frame): nothing to send
        self._world = w.copy()  # a copy: a caller may change its array in place for the next pose
        self.matrix_texture.write(pack_matrices(w).tobytes())

    @property
    def world(self) -> np.ndarray | None:
        return self._world

    def normals_vbo(self):
        """Line pairs (start, end flag) along every vertex normal, built on first use."""
        if self._normals_vbo is None and self.vertex_count:
            d = self._vertex_data
            lines = np.zeros(self.vertex_count * 2, np.dtype([("pos", "<f4", (3,)), ("normal", "<f4", (3,)),
                                                             ("obj", "<i4"), ("end", "<f4")]))
            for k in ("pos", "normal", "obj"):
                lines[k][0::2] = d[k]
                lines[k][1::2] = d[k]
            lines["end"][1::2] = 1.0
            self._normals_vbo = self.ctx.buffer(lines.tobytes())
        return self._normals_vbo

    def vao(self, program, kind: str = "mesh"):
        """A vertex array binding one of this scene's buffers to ``program`` (cached)."""
        key = (id(program), kind)
        hit = self._vaos.get(key)
        if hit is not None and hit[0] is program:  # the entry holds the program, so its id is not reused
            return hit[1]
        if kind == "mesh":
            if self.vbo is None:
                return None
            wanted = [("in_position", "3f"), ("in_normal", "3f"), ("in_uv", "2f"), ("in_object", "1i")]
            v = self._make_vao(program, self.vbo, wanted)
        elif kind == "normals":
            buf = self.normals_vbo()
            if buf is None:
                return None
            v = self._make_vao(program, buf, [("in_position", "3f"), ("in_normal", "3f"), ("in_object", "1i"),
                                              ("in_end", "1f")])
        elif kind == "pivots":
            if self.pivot_vbo is None:
                return None
            v = self._make_vao(program, self.pivot_vbo, [("in_object", "1i"), ("in_axis", "1i"), ("in_end", "1f")])
        elif kind == "markers":
            if self.marker_vbo is None:
                return None
            v = self._make_vao(program, self.marker_vbo, [("in_object", "1i"), ("in_offset", "3f")])
        else:
            raise ValueError(kind)
        if hit is not None:
            hit[1].release()
        self._vaos[key] = (program, v)
        return v

    def _make_vao(self, program, buffer, wanted):
        # attributes the linker optimised away become padding ("x" bytes), so one layout fits all programs
        fmt, names = [], []
        for name, f in wanted:
            if name in program:
                fmt.append(f)
                names.append(name)
            else:
                fmt.append(f"{int(f[0]) * 4}x")
        return self.ctx.vertex_array(program, [(buffer, " ".join(fmt), *names)])

    def release(self) -> None:
        for _, v in self._vaos.values():
            v.release()
        self._vaos.clear()
        for b in (self.vbo, self.pivot_vbo, self.marker_vbo, self._normals_vbo, self.matrix_texture):
            if b is not None:
                b.release()
        for t in self.textures.values():
            t.release()
        self.textures.clear()
