"""The GPU copy of a ship's draw data (:class:`GpuScene`), uploaded from :mod:`madview.model`.

:class:`GpuScene` uploads a :class:`~madview.model.SceneData` once: the ship's unique
vertices in attribute buffers and ONE index buffer for the whole ship, sorted by material,
with an object index per vertex. Each frame only the objects' world matrices change; they
live in a float texture (one row of 8 RGBA32F texels per object: the four columns of the
world matrix, then the three columns of its normal matrix) that the vertex shaders read with
``texelFetch``. The shaded pass issues one draw call per material range
(``draw_mode="material"``), or, for comparison, one per (object, material) batch
(``draw_mode="object"``).

The CPU-side model (``SceneData``, ``DrawMesh``, ``DrawMaterial``, team colours) lives in
:mod:`madview.model`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from madview.model import SceneData

if TYPE_CHECKING:
    import moderngl

__all__ = ["GpuScene"]

VERTEX_DTYPE = np.dtype([("pos", "<f4", (3,)), ("normal", "<f4", (3,)), ("uv", "<f4", (2,)), ("obj", "<i4")])
MATRIX_TEXELS = 8  # per object: 4 world columns, 3 normal-matrix columns, 1 spare
_ATTRS = (("pos", 12), ("normal", 12), ("uv", 8), ("obj", 4))  # attribute buffers, bytes per vertex
_MESH_INPUTS = (
    ("pos", "in_position", "3f"),
    ("normal", "in_normal", "3f"),
    ("uv", "in_uv", "2f"),
    ("obj", "in_object", "1i"),
)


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


def mip_chain(rgba: np.ndarray) -> list[np.ndarray]:
    """Levels 1.. of a power-of-two RGBA8 texture, down to 1x1, as Mesa's llvmpipe builds them.

    Each texel is the rounded mean of the two rounded horizontal means of its 2x2 block
    (``((a+b+1)>>1 + (c+d+1)>>1 + 1) >> 1``); a side already 1 texel long is kept. On llvmpipe
    this equals ``glGenerateMipmap`` bit for bit (tests/render/test_mipmaps.py).
    """
    out = []
    a = np.asarray(rgba, np.uint8)
    while a.shape[0] > 1 or a.shape[1] > 1:
        b: np.ndarray = a.astype(np.uint16)
        if b.shape[1] > 1:
            b = (b[:, 0::2] + b[:, 1::2] + 1) >> 1
        if b.shape[0] > 1:
            b = (b[0::2] + b[1::2] + 1) >> 1
        a = np.ascontiguousarray(b, dtype=np.uint8)
        out.append(a)
    return out


_GL_TEXTURE_2D, _GL_RGBA8, _GL_RGBA, _GL_UNSIGNED_BYTE = 0x0DE1, 0x8058, 0x1908, 0x1401


def _upload_mip_chain(ctx, tex, rgba: np.ndarray) -> bool:
    """Give ``tex`` its mip levels computed on the CPU (:func:`mip_chain`) instead of ``build_mipmaps``.

    Mesa's first ``glGenerateMipmap`` in a process compiles a blit shader (130-280 ms on
    llvmpipe, most of a small ship's first image); the CPU chain of a game texture takes
    about a millisecond. Only for power-of-two sizes (a non-power-of-two chain is filtered
    differently by GL) and only when the context hands out ``glTexImage2D`` (moderngl's
    glcontext loader); returns False to fall back to ``build_mipmaps``.
    """
    h, w = rgba.shape[:2]
    if w & (w - 1) or h & (h - 1) or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
        return False
    try:
        import ctypes

        addr = ctx.mglo._context.load("glTexImage2D")
        if not addr:
            return False
        fn = ctypes.CFUNCTYPE(
            None,
            ctypes.c_uint,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_uint,
            ctypes.c_uint,
            ctypes.c_void_p,
        )(addr)
        levels = mip_chain(rgba)
        tex.use(0)  # binds it on unit 0: glTexImage2D writes the bound texture's levels
        for i, lv in enumerate(levels, 1):
            fn(
                _GL_TEXTURE_2D,
                i,
                _GL_RGBA8,
                lv.shape[1],
                lv.shape[0],
                0,
                _GL_RGBA,
                _GL_UNSIGNED_BYTE,
                lv.ctypes.data,
            )
        return ctx.error == "GL_NO_ERROR"
    except Exception:  # any trouble: GL builds them
        return False


class GpuScene:
    """A :class:`SceneData` on the GPU: indexed vertex buffers, textures, and the per-frame matrix texture.

    The ship's unique vertices live in four attribute buffers (position, normal, UV, object
    index), written batch by batch straight from the model's arrays (no interleaved copy), and
    ONE uint32 index buffer holds the triangles sorted by material (opaque first) then object.
    ``material_ranges``/``batch_ranges`` are (first, count) runs of that index buffer, so
    ``vao.render(mode, vertices=count, first=first)`` draws a material. ``indexed=False``
    uploads every corner as its own vertex instead (the old layout; for comparisons: the
    pixels are the same).
    """

    def __init__(self, ctx, scene: SceneData, *, indexed: bool = True):
        import moderngl

        self.ctx = ctx
        self.scene = scene
        self.indexed = bool(indexed)
        self.n_objects = scene.n_objects
        mats = scene.materials
        # draw order: opaque materials, then translucent ones; within a material, by object
        mat_rank = {i: (1 if m.translucent else 0, i) for i, m in enumerate(mats)}
        batches = [
            b
            for b in sorted(scene.meshes, key=lambda b: (mat_rank.get(b.material, (0, b.material)), b.object))
            if b.count
        ]
        self._batches = batches
        total = sum(b.count for b in batches)
        n_verts = sum(b.n_vertices for b in batches) if self.indexed else total
        self.batch_ranges: list[tuple[int, int, int, int]] = []  # (object, material, first, count)
        self.material_ranges: list[tuple[int, int, int]] = []  # (material, first, count)
        self.vertex_count = total  # corners drawn (indices when indexed)
        self.unique_vertex_count = n_verts
        self.vbo: moderngl.Buffer | None = None
        self.ibo: moderngl.Buffer | None = None
        self._attr: dict[str, moderngl.Buffer] = {}
        if total:
            bufs = {name: ctx.buffer(reserve=n_verts * size) for name, size in _ATTRS}
            ibo = ctx.buffer(reserve=total * 4) if self.indexed else None
            first = voff = 0
            for b in batches:
                if self.indexed:
                    assert ibo is not None  # made above when indexed
                    parts = (b.vertices, b.vertex_normals, b.vertex_uvs)
                    nb = b.n_vertices
                    ibo.write(b.indices + np.uint32(voff) if voff else b.indices, offset=first * 4)
                else:
                    parts = (b.positions, b.normals, b.uvs)
                    nb = b.count
                for (name, size), arr in zip(_ATTRS, parts):
                    bufs[name].write(arr, offset=voff * size)
                bufs["obj"].write(np.full(nb, b.object, np.int32), offset=voff * 4)
                self.batch_ranges.append((b.object, b.material, first, b.count))
                if self.material_ranges and self.material_ranges[-1][0] == b.material:
                    m, f, c = self.material_ranges[-1]
                    self.material_ranges[-1] = (m, f, c + b.count)
                else:
                    self.material_ranges.append((b.material, first, b.count))
                first += b.count
                voff += nb
            self._attr = bufs
            self.vbo = bufs["pos"]
            self.ibo = ibo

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

        self.textures: dict[str, moderngl.Texture] = {}
        for key, arr in scene.textures.items():
            h, w = arr.shape[:2]
            arr = np.ascontiguousarray(arr)
            tex = ctx.texture((w, h), 4, arr, alignment=1)
            if not _upload_mip_chain(ctx, tex, arr):
                tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
            tex.repeat_x = True
            tex.repeat_y = True
            self.textures[key] = tex
        self._vaos: dict[tuple[int, str], tuple[moderngl.Program, moderngl.VertexArray]] = {}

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
        """Line pairs (start, end flag) along every vertex normal, built on first use from the model."""
        if self._normals_vbo is None and self.vertex_count:
            indexed = self.indexed
            n = self.unique_vertex_count
            lines = np.zeros(
                n * 2,
                np.dtype([("pos", "<f4", (3,)), ("normal", "<f4", (3,)), ("obj", "<i4"), ("end", "<f4")]),
            )
            at = 0
            for b in self._batches:
                if indexed:  # vertices in the order the corners first use them: the unrolled draw's order
                    idx = b.indices.reshape(-1)
                    _, at_first = np.unique(idx, return_index=True)
                    seen = idx[np.sort(at_first)]
                    pos, nrm = b.vertices[seen], b.vertex_normals[seen]
                else:
                    pos, nrm = b.positions, b.normals
                sl = slice(2 * at, 2 * (at + len(pos)))
                for k, v in (("pos", pos), ("normal", nrm)):
                    lines[k][sl][0::2] = v
                    lines[k][sl][1::2] = v
                lines["obj"][sl] = b.object
                at += len(pos)
            lines["end"][1::2] = 1.0
            self._normals_vbo = self.ctx.buffer(lines)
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
            content = [(self._attr[buf], fmt, name) for buf, name, fmt in _MESH_INPUTS if name in program]
            v = self.ctx.vertex_array(program, content, index_buffer=self.ibo, index_element_size=4)
        elif kind == "normals":
            buf = self.normals_vbo()
            if buf is None:
                return None
            v = self._make_vao(
                program,
                buf,
                [("in_position", "3f"), ("in_normal", "3f"), ("in_object", "1i"), ("in_end", "1f")],
            )
        elif kind == "pivots":
            if self.pivot_vbo is None:
                return None
            v = self._make_vao(
                program, self.pivot_vbo, [("in_object", "1i"), ("in_axis", "1i"), ("in_end", "1f")]
            )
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
        self.vbo = None
        for b in (
            *self._attr.values(),
            self.ibo,
            self.pivot_vbo,
            self.marker_vbo,
            self._normals_vbo,
            self.matrix_texture,
        ):
            if b is not None:
                b.release()
        for t in self.textures.values():
            t.release()
        self.textures.clear()
