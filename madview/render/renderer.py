"""Draw a :class:`~madview.render.scene.GpuScene` at a pose into an offscreen (MSAA) framebuffer.

::

    ctx = create_context("auto")
    gpu = GpuScene(ctx, SceneData.from_geo(geo, textures))
    r = Renderer(ctx, (1280, 720), samples=4)
    cam = OrbitCamera().frame_bounds(*gpu.scene.bounds(world), aspect=r.aspect)
    rgba = r.render(gpu, world, cam, RenderOptions(wireframe=True))   # (720, 1280, 4) uint8, top row first

Passes, in order: ground grid (the ship's y-z plane, below it: +x is up), shaded
triangles (opaque, then translucent), wireframe overlay, vertex normals, object pivots,
markers for objects without triangles (bare .mad tracks), and a world-axes gizmo in the
bottom-left corner (x red = up, y green = right, z blue = forward). Output is
deterministic: the same inputs give the same bytes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import RenderError
from madview.render.camera import OrbitCamera
from madview.render.options import RenderOptions
from madview.render.scene import GpuScene
from madview.resources import shader_source

if TYPE_CHECKING:
    import moderngl

__all__ = [
    "DEFAULT_LIGHT",
    "LIGHT_PRESETS",
    "Ghost",
    "Light",
    "Lighting",
    "RenderOptions",
    "Renderer",
    "grid_lines",
    "light_preset",
]


def _unit(v) -> tuple[float, float, float]:
    a = np.asarray(v, np.float64)
    return tuple((a / np.linalg.norm(a)).tolist())  # type: ignore[return-value]


@dataclass(frozen=True)
class Light:
    """A directional light: ``direction`` points towards the light, in view space (x right, y up,
    z towards the viewer: it turns with the camera) or, with ``world=True``, in the ship's frame
    (+x up, +z the nose: it stays put while the camera orbits)."""

    direction: tuple[float, float, float]
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    specular: float = 1.0  # weight of its highlight
    world: bool = False


MAX_LIGHTS = 4  # shaders/mesh.vert


@dataclass(frozen=True)
class Lighting:
    """A light rig: up to :data:`MAX_LIGHTS` directional lights, the ambient light (times each
    material's ambient colour, as the game's fixed-function lighting did) and an ambient term on
    the diffuse colour, so a face no light reaches is dim, never black.

    The presets (:data:`LIGHT_PRESETS`, :func:`light_preset`): ``studio`` (the default: a warm key
    above-left, a cool fill from the right, a rim light from behind, all turning with the camera),
    ``headlight`` (one light at the camera, what a viewer in the dark shows) and ``key`` (one
    sun fixed on the ship, above its nose and left: a turntable shows its shading move).
    """

    lights: tuple[Light, ...] = ()
    ambient: tuple[float, float, float] = (0.30, 0.30, 0.33)
    ambient_term: float = 0.16
    shininess: float = 24.0
    name: str = "custom"

    def __post_init__(self):
        if len(self.lights) > MAX_LIGHTS:
            raise RenderError(f"render: a light rig has at most {MAX_LIGHTS} lights, not {len(self.lights)}")

    def view_lights(self, view: np.ndarray) -> list[Light]:
        """The lights with every direction in view space (world ones turned by ``view``)."""
        out = []
        rot = np.asarray(view, np.float64)[:3, :3]
        for lt in self.lights:
            d = (
                rot @ np.asarray(lt.direction, np.float64)
                if lt.world
                else np.asarray(lt.direction, np.float64)
            )
            out.append(Light(_unit(d), lt.color, lt.specular, False))
        return out


def _studio() -> Lighting:
    return Lighting(
        lights=(
            Light(_unit((-0.5, 0.6, 0.62)), (0.95, 0.91, 0.85), 1.0),  # key: above left, warm
            Light(_unit((0.75, -0.2, 0.5)), (0.40, 0.44, 0.52), 0.0),  # fill: right, low, cool
            Light(_unit((0.25, 0.55, -0.8)), (0.45, 0.50, 0.60), 0.4),  # rim: behind, above
        ),
        ambient=(0.30, 0.30, 0.33),
        ambient_term=0.16,
        name="studio",
    )


def _headlight() -> Lighting:
    return Lighting(
        lights=(Light((0.0, 0.0, 1.0), (0.92, 0.92, 0.92), 0.8),),
        ambient=(0.25, 0.25, 0.27),
        ambient_term=0.10,
        name="headlight",
    )


def _key() -> Lighting:
    # above the ship (+x), in front of its nose (+z) and to its left (-y): ship space, so it stays
    return Lighting(
        lights=(Light(_unit((0.75, -0.35, 0.55)), (1.0, 0.96, 0.9), 1.0, world=True),),
        ambient=(0.22, 0.22, 0.25),
        ambient_term=0.08,
        name="key",
    )


LIGHT_PRESETS = {"studio": _studio, "headlight": _headlight, "key": _key}
_PRESET_RIGS: dict[str, Lighting] = {}
DEFAULT_LIGHT = "studio"


def light_preset(name: str = DEFAULT_LIGHT, ambient: float | None = None) -> Lighting:
    """The named rig (``studio``, ``headlight``, ``key``); ``ambient`` replaces its ambient term
    (0 = none: unlit faces show only the material's ambient colour)."""
    from madview.errors import UsageError

    key = str(name).lower()
    make = LIGHT_PRESETS.get(key)
    if make is None:
        raise UsageError(f"--light {name!r}: expected one of {', '.join(LIGHT_PRESETS)}")
    rig = _PRESET_RIGS.get(key)
    if rig is None:  # rigs are frozen: one of each, built on first use (the viewer asks every frame)
        rig = _PRESET_RIGS[key] = make()
    if ambient is not None:
        if not (math.isfinite(ambient) and 0.0 <= ambient <= 1.0):
            raise UsageError(f"--ambient {ambient:g}: expected a number from 0 to 1")
        rig = replace(rig, ambient_term=float(ambient))
    return rig


@dataclass(frozen=True)
class Ghost:
    """An onion-skin ghost: the scene at another pose (``world`` (O, 4, 4)), only the objects in
    ``objects`` (bool (O,); the moving ones), drawn tinted with ``color`` (RGB 0..1) at ``alpha``."""

    world: np.ndarray
    objects: np.ndarray
    color: tuple[float, float, float] = (0.35, 0.7, 1.0)
    alpha: float = 0.3


def _nice_step(x: float) -> float:
    """1, 2 or 5 times a power of ten, >= x."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    e = math.floor(math.log10(x))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0**e >= x * (1 - 1e-9):
            return m * 10.0**e
    return 10.0 ** (e + 1)


def grid_lines(bounds_min, bounds_max) -> tuple[np.ndarray, np.ndarray]:
    """Ground grid in the ship's y-z plane, just below the ship (x = bounds_min.x).

    Returns (positions (n, 3), colours (n, 4)) float32 line vertex pairs. Lines lie on
    multiples of a 1-2-5 step, every fifth brighter; the line along the forward axis (y = 0)
    is tinted blue, the one across the wings (z = 0) green.
    """
    lo = np.asarray(bounds_min, np.float64)
    hi = np.asarray(bounds_max, np.float64)
    size = max(float(hi[1] - lo[1]), float(hi[2] - lo[2]), 1e-3)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all() and math.isfinite(size * 2.0)):
        # a hostile mesh spread over float32's whole range: no grid fits it
        return np.zeros((0, 3), np.float32), np.zeros((0, 4), np.float32)
    step = _nice_step(size / 8.0)
    pad = 0.35 * size
    y0, y1 = math.floor((lo[1] - pad) / step), math.ceil((hi[1] + pad) / step)
    z0, z1 = math.floor((lo[2] - pad) / step), math.ceil((hi[2] + pad) / step)
    x = float(lo[0]) - 0.01 * size
    minor, major = (0.20, 0.22, 0.26, 1.0), (0.33, 0.35, 0.40, 1.0)
    pos, col = [], []
    for k in range(y0, y1 + 1):  # lines running along z (forward)
        y = k * step
        pos += [(x, y, z0 * step), (x, y, z1 * step)]
        c = (0.25, 0.45, 0.85, 1.0) if k == 0 else (major if k % 5 == 0 else minor)
        col += [c, c]
    for k in range(z0, z1 + 1):  # lines running along y (across the wings)
        z = k * step
        pos += [(x, y0 * step, z), (x, y1 * step, z)]
        c = (0.30, 0.70, 0.35, 1.0) if k == 0 else (major if k % 5 == 0 else minor)
        col += [c, c]
    return np.asarray(pos, np.float32), np.asarray(col, np.float32)


def _gl(m: np.ndarray) -> bytes:
    """A math-convention matrix as OpenGL's column-major bytes."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()


def _set(prog, name, value) -> None:
    if name in prog:
        prog[name].value = value


_AXES_POS = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 0], [0, 0, 1]], np.float32)
_AXES_COL = np.array(
    [[1, 0.25, 0.2, 1]] * 2 + [[0.3, 0.95, 0.3, 1]] * 2 + [[0.3, 0.55, 1, 1]] * 2, np.float32
)
_FLIP = np.diag([1.0, -1.0, 1.0, 1.0]).astype(np.float32)
_AXES_ORTHO = np.diag([1 / 1.15, 1 / 1.15, -1 / 1.15, 1.0]).astype(np.float32)


#: the renderer's programs: name -> (vertex shader, fragment shader) in shaders/; the mesh
#: program is compiled per kind of material and rig (its key: :func:`_mesh_key`)
_PROGRAMS = {
    "mesh": ("mesh.vert", "mesh.frag"),
    "wire": ("mesh.vert", "flat.frag"),
    "lines": ("lines.vert", "color.frag"),
    "normals": ("normals.vert", "color.frag"),
    "pivots": ("pivots.vert", "color.frag"),
    "markers": ("markers.vert", "flat.frag"),
}


def _mesh_key(lighting: Lighting, two_sided: bool) -> tuple[str, int, bool]:
    """The key of the mesh program that draws a one- or two-sided material lit by ``lighting``:
    the shader is compiled with the rig's number of lights and the sidedness (mesh.vert's
    ``LIGHT_COUNT`` and ``TWO_SIDED``). On llvmpipe, a one-sided program and a fixed count
    cut a 1M-triangle frame by about a fifth."""
    return ("mesh", len(lighting.lights), bool(two_sided))


def _with_defines(source: str, defines: dict[str, int]) -> str:
    """``source`` with a ``#define NAME value`` line for each of ``defines`` after its ``#version`` line."""
    if not defines:
        return source
    head, sep, rest = source.partition("\n")
    if not head.startswith("#version"):
        head, sep, rest = "", "", source
    lines = "".join(f"#define {k} {int(v)}\n" for k, v in defines.items())
    return f"{head}{sep}{lines}{rest}"


class _Lazy(dict):
    """A dict whose missing entries are made on first use by ``make(key)``."""

    def __init__(self, make):
        super().__init__()
        self._make = make

    def __missing__(self, key):
        value = self[key] = self._make(key)
        return value


class _Uniforms:
    """A program's uniforms by name, written only when the value differs from the last one
    written (uniform values live in the program between draws; only this renderer writes them)."""

    def __init__(self, prog, mgl):
        self._members = {name: prog[name] for name in prog if isinstance(prog[name], mgl.Uniform)}
        self._last: dict = {}

    def __contains__(self, name: str) -> bool:
        return name in self._members

    def length(self, name: str) -> int:
        """How many elements the uniform array ``name`` has in the compiled program (a compiler
        may drop the elements no code reads); 0 when the program has no such uniform."""
        u = self._members.get(name)
        return 0 if u is None else int(u.array_length)

    def set(self, name: str, value) -> None:
        u = self._members.get(name)
        if u is not None and self._last.get(name) != value:
            u.value = value
            self._last[name] = value

    def write(self, name: str, data: bytes) -> None:
        u = self._members.get(name)
        if u is not None and self._last.get(name) != data:
            u.write(data)
            self._last[name] = data


class _Lines:
    """A line-vertex buffer (position, colour) that is rewritten only when its key changes."""

    def __init__(self):
        self.key = None
        self.vbo: moderngl.Buffer | None = None
        self.vao: moderngl.VertexArray | None = None
        self.cap = 0
        self.n = 0

    def update(self, ctx, prog, key, build) -> None:
        if key == self.key and self.vao is not None:
            return
        pos, col = build()
        n = int(pos.shape[0])
        data = np.concatenate(
            [np.asarray(pos, np.float32).reshape(n, 3), np.asarray(col, np.float32).reshape(n, 4)], axis=1
        )
        if self.vbo is None or n > self.cap:
            self.release()
            self.cap = max(n, 64)
            self.vbo = ctx.buffer(reserve=self.cap * 28)
            self.vao = ctx.vertex_array(prog, [(self.vbo, "3f 4f", "in_position", "in_color")])
        if n:
            self.vbo.write(data.tobytes())
        self.n, self.key = n, key

    def release(self) -> None:
        if self.vao is not None:
            self.vao.release()
        if self.vbo is not None:
            self.vbo.release()
        self.vao = self.vbo = None
        self.key = None


class Renderer:
    """Offscreen renderer: an MSAA colour + depth framebuffer, a resolve target and the draw passes."""

    def __init__(self, ctx, size: tuple[int, int] = (1280, 720), samples: int = 4, fxaa: bool = False):
        """``samples``: MSAA samples (0/1: none); ``fxaa``: without MSAA, smooth edges with a
        post-process pass instead (what clips use: a fraction of MSAA's cost on a software GL)."""
        import moderngl

        self._mgl = moderngl
        self.ctx = ctx
        self.size = (0, 0)
        self.samples = 0
        self.fxaa = bool(fxaa)
        self._fbos: list = []
        self.last_draw_calls = 0
        # programs are compiled the first time they draw (a plain render: the grid's, and a mesh
        # program for each sidedness among its materials); the default rig's one-sided mesh
        # program now, so a shader that does not compile is reported at once
        self._progs = _Lazy(self._compile)
        self._uni = _Lazy(self._uniforms_of)
        self._progs[_mesh_key(light_preset(), False)]
        self._fullscreen: dict[str, moderngl.VertexArray] = {}  # "backdrop", "fxaa": compiled on first use
        self._grid = _Lines()  # rebuilt only when the bounds it is laid out for change
        self._axes = _Lines()  # built once
        # per mesh program: (rig, view rotation if a light is in ship space) its uniforms hold
        self._light_keys: dict[tuple, tuple] = {}
        self._frame: tuple = ()  # the frame being drawn: (lighting, view, GL view, GL projection)
        self._cam_key: tuple[float, float, float, float, float, bytes, float, bool] | None = None
        self._cam_mats: tuple[np.ndarray, np.ndarray, np.ndarray, bytes, bytes, bytes] | None = None
        self.resize(size, samples, fxaa)

    # ------------------------------------------------------------------ setup
    def _compile(self, key):
        """The program for ``key``: a name in :data:`_PROGRAMS`, or a mesh program's
        :func:`_mesh_key` (the wireframe's shares the mesh's vertex shader, with no lights)."""
        if isinstance(key, tuple):
            name, lights, two_sided = key
            return self._program(
                *_PROGRAMS[name], defines={"LIGHT_COUNT": lights, "TWO_SIDED": int(two_sided)}
            )
        if key == "wire":
            return self._program(*_PROGRAMS[key], defines={"LIGHT_COUNT": 0, "TWO_SIDED": 0})
        return self._program(*_PROGRAMS[key])

    def _uniforms_of(self, name) -> _Uniforms:
        u = _Uniforms(self._progs[name], self._mgl)
        u.set("u_matrices", 0)
        u.set("u_texture", 1)
        return u

    def _program(self, vs: str, fs: str, defines: dict[str, int] | None = None):
        try:
            return self.ctx.program(
                vertex_shader=_with_defines(shader_source(vs), defines or {}),
                fragment_shader=_with_defines(shader_source(fs), defines or {}),
            )
        except FileNotFoundError as exc:
            raise RenderError(f"render: shader file missing ({exc})") from None
        except Exception as exc:
            first = " ".join(str(exc).split())[:300]
            raise RenderError(f"render: shaders {vs}+{fs} do not compile: {first}") from None

    def resize(self, size: tuple[int, int], samples: int | None = None, fxaa: bool | None = None) -> None:
        """Set the image size, MSAA samples and the FXAA post-process (only without MSAA)."""
        w, h = int(size[0]), int(size[1])
        if w < 1 or h < 1 or w > 16384 or h > 16384:
            raise RenderError(f"render: image size {w}x{h} is outside 1..16384")
        samples = self.samples if samples is None else int(samples)
        if samples < 0:
            raise RenderError(f"render: samples must be >= 0, not {samples}")
        max_samples = int(getattr(self.ctx, "max_samples", 4) or 0)
        if samples > 1:
            samples = min(samples, max_samples) if max_samples > 1 else 0
        else:
            samples = 0
        fxaa = self.fxaa if fxaa is None else bool(fxaa)
        fxaa = fxaa and not samples
        if (w, h) == self.size and samples == self.samples and fxaa == self.fxaa and self._fbos:
            return
        ctx = self.ctx
        old = self._fbos
        self.size, self.samples, self.fxaa = (w, h), samples, fxaa
        self._resolve_color = ctx.renderbuffer((w, h), 4)
        if fxaa:  # draw into a texture, filter it into the renderbuffer that is read
            self._scene_tex = ctx.texture((w, h), 4)
            self._scene_tex.filter = (self._mgl.LINEAR, self._mgl.LINEAR)
            self._scene_tex.repeat_x = self._scene_tex.repeat_y = False
            self._depth = ctx.depth_renderbuffer((w, h))
            self._draw_fbo = ctx.framebuffer([self._scene_tex], self._depth)
            self._read_fbo = ctx.framebuffer([self._resolve_color])
            self._fbos = [self._draw_fbo, self._read_fbo, self._scene_tex, self._depth, self._resolve_color]
        elif samples:
            self._msaa_color = ctx.renderbuffer((w, h), 4, samples=samples)
            self._msaa_depth = ctx.depth_renderbuffer((w, h), samples=samples)
            self._draw_fbo = ctx.framebuffer([self._msaa_color], self._msaa_depth)
            self._read_fbo = ctx.framebuffer([self._resolve_color])
            self._fbos = [
                self._draw_fbo,
                self._read_fbo,
                self._msaa_color,
                self._msaa_depth,
                self._resolve_color,
            ]
        else:
            self._depth = ctx.depth_renderbuffer((w, h))
            self._draw_fbo = ctx.framebuffer([self._resolve_color], self._depth)
            self._read_fbo = self._draw_fbo
            self._fbos = [self._draw_fbo, self._depth, self._resolve_color]
        # never leave a released framebuffer bound: moderngl re-binds "the current one" after
        # creating the next, which is a GL error if it is gone
        self._draw_fbo.use()
        for obj in old:
            obj.release()

    @property
    def aspect(self) -> float:
        return self.size[0] / self.size[1]

    # ------------------------------------------------------------------ drawing
    def render(
        self,
        gpu_scene: GpuScene,
        world: np.ndarray | None,
        camera: OrbitCamera,
        options: RenderOptions | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        ghosts=(),
        visible: np.ndarray | None = None,
        components: int = 4,
    ) -> np.ndarray:
        """One frame: RGBA uint8 (h, w, 4) (or RGB with ``components=3``), top row first.

        ``world``: (O, 4, 4) world matrices in the scene's object order (None: rest pose).
        ``bounds``: (min, max) the ground grid is laid out for (default: the ship at this
        pose); pass the bounds of a whole clip so the grid holds still while it plays.
        ``ghosts``: :class:`Ghost` onion skins drawn over the frame; ``visible``: bool (O,),
        draw only those objects' triangles (``--isolate``).
        """
        self.draw(gpu_scene, world, camera, options, bounds, flip_y=True, ghosts=ghosts, visible=visible)
        return self.read(flipped=True, components=components)

    @property
    def framebuffer(self):
        """The framebuffer :meth:`draw` draws into by default (multisampled when ``samples``);
        a window blits it (``ctx.copy_framebuffer(window_fbo, renderer.framebuffer)`` resolves MSAA)."""
        return self._draw_fbo

    def read(self, flipped: bool = False, components: int = 4) -> np.ndarray:
        """Resolve the last frame and read it back: RGBA uint8 (h, w, 4), top row first
        (``components=3``: RGB (h, w, 3), read so by GL: no copy to drop the alpha).

        ``flipped``: the frame was drawn with ``flip_y=True`` (GL's bottom row holds the image's
        top row), so no flip is needed after reading.
        """
        w, h = self.size
        if self.samples:
            self.ctx.copy_framebuffer(self._read_fbo, self._draw_fbo)
        elif self.fxaa:
            self._fxaa_pass()
        out = np.empty((h, w, components), np.uint8)
        self._read_fbo.read_into(out, components=components, alignment=1)
        return out if flipped else np.ascontiguousarray(out[::-1])

    def draw(
        self,
        gpu_scene: GpuScene,
        world: np.ndarray | None,
        camera: OrbitCamera,
        options: RenderOptions | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        framebuffer=None,
        flip_y: bool = False,
        size: tuple[int, int] | None = None,
        ghosts=(),
        visible: np.ndarray | None = None,
    ) -> None:
        """Draw a frame into ``framebuffer`` (default: the offscreen MSAA one; a window passes its own).

        ``size``: draw into the (w, h) pixels at the framebuffer's origin only (default: all
        of it); the whole framebuffer is still cleared to the background. A window drawing
        straight into its target (scene left of the panel) passes the scene's size.
        ``flip_y`` draws upside down (GL row 0 = the image's top row), so a read-back needs no
        flip; the picture is the same, faces keep their sidedness.
        ``ghosts``: :class:`Ghost` onion skins (translucent, tinted, over the shaded ship);
        ``visible``: bool (O,) objects whose triangles are drawn (None: all).
        """
        mgl = self._mgl
        ctx = self.ctx
        opt = options or RenderOptions()
        scene = gpu_scene.scene
        if world is None:
            world = scene.rest_world()
        gpu_scene.set_matrices(world)
        world = gpu_scene.world
        assert world is not None  # uploaded just above
        fbo = framebuffer if framebuffer is not None else self._draw_fbo
        if size is not None:
            w, h = int(size[0]), int(size[1])
        else:
            w, h = fbo.size if framebuffer is not None else self.size
        aspect = w / h
        view, proj, view_proj, gl_view, gl_proj, gl_view_proj = self._camera_matrices(camera, aspect, flip_y)
        if bounds is None:
            bounds = scene.bounds(world)
        lo, hi = (np.asarray(b, np.float64) for b in bounds)
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
        uni = self._uni
        if visible is not None:
            visible = np.asarray(visible, bool).reshape(-1)
            if visible.shape != (scene.n_objects,):
                raise RenderError(
                    f"render: visible has {visible.shape[0]} flags, the scene has {scene.n_objects} objects"
                )

        fbo.use()
        ctx.viewport = (0, 0, w, h)
        fbo.depth_mask = True
        fbo.clear(*opt.background, depth=1.0)
        ctx.wireframe = False
        ctx.depth_func = "<"
        ctx.front_face = "cw" if flip_y else "ccw"  # a y flip mirrors the winding
        ctx.cull_face = "back"
        calls = 0
        if opt.background_bottom is not None:
            ctx.enable_only(mgl.NOTHING)
            vao, u = self._fullscreen_pass("backdrop")
            u.set("u_top", tuple(float(c) for c in opt.background))
            u.set("u_bottom", tuple(float(c) for c in opt.background_bottom))
            u.set("u_flip", bool(flip_y))
            vao.render(mgl.TRIANGLES, vertices=3)
            calls += 1
        gpu_scene.matrix_texture.use(0)

        # ---- ground grid
        if opt.grid:
            ctx.enable_only(mgl.DEPTH_TEST)
            self._grid.update(
                ctx, self._progs["lines"], (lo.tobytes(), hi.tobytes()), lambda: grid_lines(lo, hi)
            )
            calls += self._draw_lines(self._grid, gl_view_proj)

        # ---- shaded
        self._frame = (opt.lighting, view, gl_view, gl_proj)
        if opt.shaded and gpu_scene.vbo is not None:
            if visible is not None:
                ranges = [(m, f, c) for o, m, f, c in gpu_scene.batch_ranges if visible[o]]
            elif opt.draw_mode != "object":
                ranges = gpu_scene.material_ranges
            else:
                ranges = [(m, f, c) for _, m, f, c in gpu_scene.batch_ranges]
            calls += self._draw_ranges(gpu_scene, fbo, ranges)
            fbo.depth_mask = True
            ghosts = list(ghosts or ())
            if ghosts:
                calls += self._draw_ghosts(gpu_scene, fbo, ghosts, visible)
                gpu_scene.set_matrices(world)  # the overlays below draw at this frame's pose

        # ---- wireframe overlay (x-ray when not shaded)
        wire_vao = gpu_scene.vao(self._progs["wire"], "mesh") if opt.wireframe else None
        if wire_vao is not None:
            u = uni["wire"]
            u.write("u_view", gl_view)
            u.write("u_proj", gl_proj)
            u.set("u_depth_bias", 2e-4 if opt.shaded else 0.0)
            u.set("u_color", tuple(opt.wire_color))
            ctx.enable_only(mgl.DEPTH_TEST if opt.shaded else mgl.NOTHING)
            ctx.depth_func = "<="
            ctx.wireframe = True
            if visible is None:
                wire_vao.render(mgl.TRIANGLES, vertices=gpu_scene.vertex_count)
            else:  # --isolate: only those objects' edges
                for o, _m, first, count in gpu_scene.batch_ranges:
                    if visible[o]:
                        wire_vao.render(mgl.TRIANGLES, vertices=count, first=first)
            ctx.wireframe = False
            ctx.depth_func = "<"
            calls += 1

        # ---- vertex normals, object pivots (on top of everything), markers for objects without triangles
        marker_size = opt.pivot_size * camera.pixel_size(h) * h / 2.0
        if opt.normals:
            calls += self._line_overlay(
                gpu_scene,
                "normals",
                gl_view_proj,
                depth=True,
                u_length=float(opt.normal_length * radius),
                u_color=tuple(opt.normal_color),
            )
        if opt.pivots:
            calls += self._line_overlay(
                gpu_scene, "pivots", gl_view_proj, depth=False, u_size=float(marker_size)
            )
        if opt.markers:
            calls += self._line_overlay(
                gpu_scene,
                "markers",
                gl_view_proj,
                depth=True,
                u_size=float(marker_size * 0.6),
                u_color=tuple(opt.marker_color),
            )

        # ---- world axes gizmo, bottom-left corner
        if opt.axes:
            s = max(24, int(round(0.13 * min(w, h))))
            m = max(2, s // 8)
            ctx.viewport = (m, h - m - s if flip_y else m, s, s)
            rot = np.eye(4, dtype=np.float32)
            rot[:3, :3] = view[:3, :3]
            ctx.enable_only(mgl.NOTHING)
            self._axes.update(ctx, self._progs["lines"], "axes", lambda: (_AXES_POS, _AXES_COL))
            calls += self._draw_lines(
                self._axes, _gl((_FLIP @ _AXES_ORTHO @ rot) if flip_y else (_AXES_ORTHO @ rot))
            )
            ctx.viewport = (0, 0, w, h)

        ctx.enable_only(mgl.NOTHING)
        ctx.wireframe = False
        ctx.front_face = "ccw"
        ctx.depth_func = "<"
        self.last_draw_calls = calls

    def _fullscreen_pass(self, name: str):
        """(vertex array, uniforms) of a full-screen triangle program (``backdrop``, ``fxaa``),
        compiled the first time it is drawn: a plain render never pays for them."""
        if name not in self._fullscreen:
            prog = self._program("backdrop.vert", f"{name}.frag")
            self._progs[name] = prog
            self._uni[name] = _Uniforms(prog, self._mgl)
            self._fullscreen[name] = self.ctx.vertex_array(prog, [])
        return self._fullscreen[name], self._uni[name]

    def _fxaa_pass(self) -> None:
        """Filter the drawn texture into the read-back renderbuffer (the FXAA post-process)."""
        mgl = self._mgl
        w, h = self.size
        self._read_fbo.use()
        self.ctx.viewport = (0, 0, w, h)
        self.ctx.enable_only(mgl.NOTHING)
        self._scene_tex.use(2)
        vao, u = self._fullscreen_pass("fxaa")
        u.set("u_image", 2)
        vao.render(mgl.TRIANGLES, vertices=3)

    def _mesh_pass(self, gpu_scene, two_sided: bool):
        """(vertex array, uniforms) of the mesh program for a one- or two-sided material in this
        frame's rig, its per-frame uniforms (camera, lights) set."""
        lighting, view, gl_view, gl_proj = self._frame
        key = _mesh_key(lighting, two_sided)
        prog, u = self._progs[key], self._uni[key]
        u.write("u_view", gl_view)
        u.write("u_proj", gl_proj)
        u.set("u_depth_bias", 0.0)
        u.set("u_ghost", (0.0, 0.0, 0.0, 0.0))
        self._set_lighting(key, u, lighting, view)
        return gpu_scene.vao(prog, "mesh"), u

    def _set_lighting(self, key: tuple, u, lighting: Lighting, view: np.ndarray) -> None:
        rig = (lighting, view[:3, :3].tobytes() if any(lt.world for lt in lighting.lights) else None)
        if self._light_keys.get(key) == rig:  # the uniforms already hold this rig in this view
            return
        self._light_keys[key] = rig
        lights = lighting.view_lights(view)
        unlit = Light((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0)

        def per_light(name: str, value) -> None:
            # LIGHT_COUNT elements, or fewer where the compiler dropped what no code reads; a
            # driver that keeps all MAX_LIGHTS gets unlit padding (one element is no array to moderngl)
            n = u.length(name)
            every = [value(lt) for lt in (lights + [unlit] * max(0, n - len(lights)))[:n]]
            if every:
                u.set(name, every[0] if n == 1 else tuple(every))

        per_light("u_light_dir", lambda lt: tuple(float(x) for x in lt.direction))
        per_light("u_light_color", lambda lt: tuple(float(x) for x in lt.color))
        per_light("u_light_specular", lambda lt: float(lt.specular))
        u.set("u_light_ambient", tuple(float(x) for x in lighting.ambient))
        u.set("u_ambient_term", float(lighting.ambient_term))
        u.set("u_shininess", float(lighting.shininess))

    def _use_material(self, gpu_scene, fbo, mat, u, ghost: bool = False) -> None:
        mgl = self._mgl
        ctx = self.ctx
        if ghost:  # ghosts: front faces only, blended over the frame, writing no depth
            ctx.enable_only(mgl.DEPTH_TEST | mgl.CULL_FACE | mgl.BLEND)
            ctx.blend_func = (mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA, mgl.ONE, mgl.ONE_MINUS_SRC_ALPHA)
            fbo.depth_mask = False
        else:
            flags = mgl.DEPTH_TEST | (0 if mat.two_sided else mgl.CULL_FACE)
            if mat.translucent:
                ctx.enable_only(flags | mgl.BLEND)
                ctx.blend_func = (mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA, mgl.ONE, mgl.ONE_MINUS_SRC_ALPHA)
                fbo.depth_mask = False
            else:
                ctx.enable_only(flags)
                fbo.depth_mask = True
        u.set("u_ambient", tuple(mat.ambient))
        u.set("u_diffuse", tuple(mat.diffuse))
        u.set("u_specular", tuple(mat.specular))
        u.set("u_self_illum", bool(mat.self_illum))
        u.set("u_translucent", bool(mat.translucent))
        tex = gpu_scene.textures.get(mat.texture) if mat.texture else None
        u.set("u_textured", tex is not None)
        if tex is not None:
            tex.use(1)

    def _draw_ranges(self, gpu_scene, fbo, ranges, ghost: tuple | None = None) -> int:
        """Draw (material, first, count) vertex ranges, switching material state only when it
        changes, and the program only between one- and two-sided materials. ``ghost``: the
        (r, g, b, opacity) of an onion skin (front faces only: always the one-sided program)."""
        calls = 0
        current = None
        sided = None
        vao = u = None
        for mat_index, first, count in ranges:
            if mat_index != current:
                current = mat_index
                mat = gpu_scene.scene.materials[mat_index]
                two = bool(mat.two_sided) and ghost is None
                if two is not sided:
                    sided = two
                    vao, u = self._mesh_pass(gpu_scene, two)
                    if ghost is not None:
                        u.set("u_ghost", ghost)
                self._use_material(gpu_scene, fbo, mat, u, ghost is not None)
            assert vao is not None  # the first range always sets the program
            vao.render(self._mgl.TRIANGLES, vertices=count, first=first)
            calls += 1
        return calls

    def _draw_ghosts(self, gpu_scene, fbo, ghosts, visible) -> int:
        """Onion skins: each ghost's objects at its pose, tinted and translucent, depth-tested
        against the frame but writing no depth (a ghost behind the hull stays hidden)."""
        calls = 0
        self.ctx.depth_func = "<="
        for g in ghosts:
            mask = np.asarray(g.objects, bool).reshape(-1)
            if visible is not None:
                mask = mask & visible
            ranges = [(m, f, c) for o, m, f, c in gpu_scene.batch_ranges if mask[o]]
            if not ranges:
                continue
            gpu_scene.set_matrices(g.world)
            tint = (*(float(c) for c in g.color[:3]), float(g.alpha))
            calls += self._draw_ranges(gpu_scene, fbo, ranges, ghost=tint)
        self.ctx.depth_func = "<"
        fbo.depth_mask = True
        return calls

    def _draw_lines(self, lines: _Lines, gl_mvp: bytes) -> int:
        if lines.n == 0 or lines.vao is None:
            return 0
        self._uni["lines"].write("u_mvp", gl_mvp)
        lines.vao.render(self._mgl.LINES, vertices=lines.n)
        return 1

    def _camera_matrices(self, camera: OrbitCamera, aspect: float, flip_y: bool):
        """(view, proj, view_proj) and their GL bytes, recomputed only when the camera moves."""
        key = (
            camera.azimuth,
            camera.elevation,
            camera.distance,
            camera.fov_y,
            camera.radius,
            np.asarray(camera.target, np.float64).tobytes(),
            aspect,
            bool(flip_y),
        )
        if key != self._cam_key:
            view = camera.view_matrix()
            proj = camera.projection_matrix(aspect)
            if flip_y:
                proj = _FLIP @ proj
            view_proj = proj @ view
            self._cam_mats = (view, proj, view_proj, _gl(view), _gl(proj), _gl(view_proj))
            self._cam_key = key
        return self._cam_mats

    # ------------------------------------------------------------------ helpers
    def _line_overlay(self, gpu_scene, name: str, gl_view_proj: bytes, depth: bool, **values) -> int:
        """One GL_LINES overlay pass (program and vertex array both called ``name``); returns draw calls."""
        mgl = self._mgl

        vao = gpu_scene.vao(self._progs[name], name)
        if vao is None:
            return 0
        u = self._uni[name]
        u.write("u_view_proj", gl_view_proj)
        for k, v in values.items():
            u.set(k, v)
        self.ctx.enable_only(mgl.DEPTH_TEST if depth else mgl.NOTHING)
        vao.render(mgl.LINES)
        return 1

    def project(self, points: np.ndarray, camera: OrbitCamera) -> tuple[np.ndarray, np.ndarray]:
        """World points (n, 3) -> pixel coordinates (n, 2) (x right, y down, top-left origin) and a visible mask.

        For the UI's object-name labels at their anchor points (``world[:, :3, 3]``).
        """
        w, h = self.size
        p = np.asarray(points, np.float64).reshape(-1, 3)
        clip = (camera.view_projection(self.aspect).astype(np.float64) @ np.c_[p, np.ones(len(p))].T).T
        wv = clip[:, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :3] / wv[:, None]
        px = np.c_[(ndc[:, 0] + 1) * 0.5 * w, (1 - ndc[:, 1]) * 0.5 * h]
        visible = (wv > 0) & (np.abs(ndc) <= 1).all(1)
        return px.astype(np.float32), visible

    def release(self) -> None:
        try:
            self.ctx.detect_framebuffer(0).use()  # unbind ours before deleting them (see resize)
        except Exception:
            pass
        for obj in self._fbos:
            obj.release()
        self._fbos = []
        self._grid.release()
        self._axes.release()
        for vao in self._fullscreen.values():
            vao.release()
        self._fullscreen.clear()
        for p in self._progs.values():
            p.release()
