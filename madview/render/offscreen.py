"""The one offscreen pipeline: context, renderer, scene upload, framing, extras, labels, read-back.

``madview render`` (:func:`madview.render.capture.render_frames`), ``madview snapshot``, the
pytest fixture and ``make demo`` (:class:`madview.render.headless.Headless`, a subclass) all draw
through :meth:`Offscreen.frames`::

    with Offscreen("egl") as off:
        shots = frame_clip(scene, poses, (1280, 720))           # cameras + the grid's box
        for rgb in off.frames(scene, poses, (1280, 720), shots, components=3):
            ...

What a frame can carry besides the pose (the pieces the viewer calls too):

- **framing** (:func:`frame_clip`): one camera for the whole clip fitted to every pose, or
  fitted to some objects only (``focus``: :func:`object_mask` of an object and its children),
  or a turntable (``turns``: the camera orbits the up axis ``turns`` times over the clip);
- **up** (:func:`up_matrix`): which ship axis points up on screen (``+x``, the game's, by default);
- **ghosts** (:func:`onion_ghosts`): translucent copies of the moving objects at other times;
- **visible**: draw only some objects' triangles (``--isolate``);
- **labels**: object names at their pivots (:mod:`madview.render.labels`);
- **compare**: a second scene drawn with the same camera, side by side (:func:`side_by_side`).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import UsageError

if TYPE_CHECKING:
    from madview.render.renderer import Renderer

__all__ = [
    "Offscreen",
    "Shots",
    "Up",
    "difference_overlay",
    "focus_radius",
    "frame_clip",
    "moving_objects",
    "object_mask",
    "onion_ghosts",
    "side_by_side",
    "subset_bounds",
    "up_matrix",
]

#: ghost tints: earlier times blue, later times orange
PAST_COLOR = (0.30, 0.62, 1.0)
FUTURE_COLOR = (1.0, 0.55, 0.20)


# ----------------------------------------------------------------------------- up axis

_AXES = {"x": 0, "y": 1, "z": 2}


class Up(enum.Enum):
    """The ship axis shown as up on screen: ``+x`` (the game's up) by default."""

    PLUS_X = "+x"
    MINUS_X = "-x"
    PLUS_Y = "+y"
    MINUS_Y = "-y"
    PLUS_Z = "+z"
    MINUS_Z = "-z"


def up_matrix(up: Up = Up.PLUS_X) -> np.ndarray:
    """A rotation (4, 4) float32 turning the ship axis ``up`` onto +x (what the camera shows as up).

    ``+x`` is the identity. For a ship whose long axis is +x (it stands on its tail), ``--up +y``
    or ``+z`` lays it down. The rotation is the shortest one (a half turn about +y for ``-x``).
    """
    t = up.value
    v = np.zeros(3)
    v[_AXES[t[1]]] = 1.0 if t[0] == "+" else -1.0
    x = np.array([1.0, 0.0, 0.0])
    m = np.eye(4)
    if np.allclose(v, x):
        return m.astype(np.float32)
    if np.allclose(v, -x):
        m[:3, :3] = np.diag([-1.0, 1.0, -1.0])  # half turn about +y
        return m.astype(np.float32)
    axis = np.cross(v, x)
    axis /= np.linalg.norm(axis)
    c, s = float(v @ x), float(np.linalg.norm(np.cross(v, x)))
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    m[:3, :3] = np.eye(3) + s * k + (1 - c) * (k @ k)
    return m.astype(np.float32)


def apply_up(poses: np.ndarray, up: Up = Up.PLUS_X) -> np.ndarray:
    """World matrices (..., O, 4, 4) turned so ``up`` points up on screen."""
    r = up_matrix(up)
    if np.array_equal(r, np.eye(4, dtype=np.float32)):
        return np.asarray(poses, np.float32)
    return np.einsum("ij,...jk->...ik", r, np.asarray(poses, np.float32)).astype(np.float32)


# ----------------------------------------------------------------------------- objects


def object_mask(scene, name: str, children: bool = True, what: str = "--focus") -> np.ndarray:
    """bool (O,): the object called ``name`` and (``children``) everything below it in the hierarchy.

    UsageError naming the objects there are when no object has that name (exact, then any case).
    """
    names = list(scene.object_names)
    if name in names:
        i = names.index(name)
    else:
        folded = [n.lower() for n in names]
        if str(name).lower() not in folded:
            shown = ", ".join(names[:12]) + (" ..." if len(names) > 12 else "")
            raise UsageError(f"{what} {name!r}: no such object (the ship has {shown or 'no objects'})")
        i = folded.index(str(name).lower())
    mask = np.zeros(len(names), bool)
    mask[i] = True
    if children:
        parents = np.asarray(scene.parents)
        changed = True
        while changed:
            grow = (parents >= 0) & mask[np.clip(parents, 0, None)] & ~mask
            changed = bool(grow.any())
            mask |= grow
    return mask


def subset_bounds(scene, poses: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World bounds (min, max) of only the objects in ``mask`` over poses (O, 4, 4) or (N, O, 4, 4):
    their triangles' local boxes, or their pivots when they have none."""
    w = np.asarray(poses, np.float64)
    if w.ndim == 3:
        w = w[None]
    mask = np.asarray(mask, bool)
    pts = [w[:, mask, :3, 3].reshape(-1, 3)]
    lb = np.asarray(scene.local_bounds, np.float64)
    has = mask & np.isfinite(lb[:, 0, 0])
    if has.any():
        sel = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
        b = lb[has]
        corners = np.stack([b[:, sel[:, 0], 0], b[:, sel[:, 1], 1], b[:, sel[:, 2], 2]], axis=-1)
        m = w[:, has]
        wc = np.einsum("nkij,kcj->nkci", m[..., :3, :3], corners) + m[:, :, None, :3, 3]
        pts = [wc.reshape(-1, 3)]  # the triangles' boxes: pivots of mesh-less children aside
        bare = mask & ~np.isfinite(lb[:, 0, 0])
        if bare.any():
            pts.append(w[:, bare, :3, 3].reshape(-1, 3))
    allp = np.concatenate(pts)
    allp = allp[np.isfinite(allp).all(1)]
    if allp.size == 0:
        return np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
    lo, hi = allp.min(0), allp.max(0)
    pad = np.where(hi - lo > 0, 0.0, max(1e-3, float(np.abs(hi - lo).max()) * 0.1 or 0.5))
    return (lo - pad).astype(np.float32), (hi + pad).astype(np.float32)


def moving_objects(poses: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """bool (O,): objects whose world matrix changes anywhere over poses (N, O, 4, 4)."""
    p = np.asarray(poses, np.float64)
    if p.ndim != 4 or p.shape[0] < 2:
        return np.zeros(p.shape[-3] if p.ndim >= 3 else 0, bool)
    return (np.abs(p - p[:1]).reshape(p.shape[0], p.shape[1], -1).max(axis=(0, 2))) > tol


# ----------------------------------------------------------------------------- framing


@dataclass
class Shots:
    """The cameras of a clip (one per frame, or one for all) and the box the ground grid is laid out for."""

    cameras: list  # OrbitCamera per frame (len 1: the same for every frame)
    bounds: tuple[np.ndarray, np.ndarray]

    def camera(self, i: int):
        return self.cameras[i if len(self.cameras) > 1 else 0]


def focus_radius(camera, lo, hi) -> float:
    """A camera radius (sets the clip planes) that keeps the whole box (lo, hi) inside them."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    centre = (lo + hi) / 2.0
    r = float(np.linalg.norm(hi - lo)) / 2.0 + float(np.linalg.norm(centre - np.asarray(camera.target)))
    return max(float(camera.radius), r)


def frame_clip(
    scene,
    poses,
    size,
    angles=None,
    focus: np.ndarray | None = None,
    turns: float = 0.0,
    n_frames: int | None = None,
    also=(),
) -> Shots:
    """Cameras for a clip at ``size`` (w, h) from world matrices ``poses`` (N, O, 4, 4).

    - default: one camera (the three-quarter view, or ``angles`` = (azimuth, elevation[, distance]))
      framed on the bounds of every pose, so camera and grid hold still while the clip plays;
    - ``focus`` (bool (O,), :func:`object_mask`): framed on those objects over the clip instead; the
      grid stays laid out for the whole ship and the clip planes keep all of it;
    - ``turns``: a turntable: the camera orbits the up axis ``turns`` whole turns over the
      ``n_frames`` frames (default: the poses'), at a distance that fits the box from every side;
    - ``also``: more ``(scene, poses)`` the camera and grid must hold too (an A/B compare's B).
    """
    from dataclasses import replace

    from madview.render.camera import OrbitCamera, framed_camera

    p = np.asarray(poses, np.float32)
    if p.ndim == 3:
        p = p[None]
    w, h = int(size[0]), int(size[1])
    aspect = w / h
    bounds = scene.bounds(p)
    for sc_b, p_b in also:
        lo_b, hi_b = sc_b.bounds(np.asarray(p_b, np.float32))
        bounds = (np.minimum(bounds[0], lo_b), np.maximum(bounds[1], hi_b))
    box = subset_bounds(scene, p, focus) if focus is not None else bounds
    box_lo, box_hi = box
    cam = framed_camera(box_lo, box_hi, aspect=aspect, angles=angles)
    if focus is not None:
        cam = replace(cam, radius=focus_radius(cam, *bounds))
    if not turns:
        return Shots([cam], bounds)
    n = int(n_frames or p.shape[0])
    az0 = cam.azimuth
    el = cam.elevation
    given = angles is not None and len(angles) > 2 and angles[2] is not None
    lo, hi = (np.asarray(b, np.float64) for b in box)
    centre = (lo + hi) / 2.0
    r = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
    if given:
        dist = float(angles[2])
    else:  # the box's bounding sphere fits the view from every side of the turn
        tan_v = math.tan(math.radians(cam.fov_y) / 2.0) / 1.05
        half = math.atan(min(tan_v, tan_v * aspect))
        dist = r / math.sin(half)
    base = OrbitCamera(azimuth=az0, elevation=el, distance=dist, target=centre, radius=r)
    if focus is not None:
        base = replace(base, radius=focus_radius(base, *bounds))
    cams = []
    for i in range(n):
        a = az0 + 360.0 * float(turns) * i / max(n, 1)
        cams.append(replace(base, azimuth=(a + 180.0) % 360.0 - 180.0))
    return Shots(cams, bounds)


# ----------------------------------------------------------------------------- onion skin


def onion_ghosts(
    poses_at,
    times: Sequence[float],
    offsets: Sequence[float] | None = None,
    key_times: Sequence[float] | None = None,
    moving: np.ndarray | None = None,
    alpha: float = 0.32,
    span: tuple[float, float] | None = None,
) -> list[list]:
    """Per frame, the :class:`~madview.render.renderer.Ghost` list of an onion skin.

    ``poses_at(ts) -> (len(ts), O, 4, 4)`` evaluates the clip; ``times`` are the frames' times.
    ``offsets``: ghosts at ``t + d`` for each ``d`` (seconds; ±1..N frames); ``key_times``: ghosts at
    every one of those times instead (the keys), the same for every frame. Only ``moving``
    objects (default: those that move over the clip) get ghosts; ``span`` (start, end): the clip's
    times, ghosts are clamped into it (default: the frames' first and last); a ghost that sits exactly where
    the frame's pose is is left out. Earlier ghosts are blue, later ones orange, fainter with distance.
    """
    from madview.render.renderer import Ghost

    times = [float(t) for t in times]
    if not times:
        return []
    current = np.asarray(poses_at(times), np.float32)
    lo, hi = (float(span[0]), float(span[1])) if span is not None else (min(times), max(times))
    if moving is None:
        ends = [lo, hi, min(times), max(times)] + ([min(key_times), max(key_times)] if key_times else [])
        grid = np.linspace(min(ends), max(ends), 24) if max(ends) > min(ends) else np.asarray(ends[:1])
        moving = moving_objects(np.concatenate([current, np.asarray(poses_at(list(grid)), np.float32)]))
    moving = np.asarray(moving, bool)
    out: list[list] = [[] for _ in times]
    if not moving.any():
        return out
    if key_times is not None:
        kt = sorted({float(t) for t in key_times})
        kp = np.asarray(poses_at(kt), np.float32) if kt else np.zeros((0,) + current.shape[1:], np.float32)
        for i, t in enumerate(times):
            for k, tk in enumerate(kt):
                if np.allclose(kp[k][moving], current[i][moving], atol=1e-6):
                    continue
                color = PAST_COLOR if tk < t else FUTURE_COLOR
                out[i].append(Ghost(kp[k], moving, color, alpha))
        return out
    offs = sorted({float(d) for d in (offsets or ()) if d != 0}, key=lambda d: (-abs(d), d))
    if not offs:
        return out
    far = max(abs(d) for d in offs)
    want = [min(max(t + d, lo), hi) for t in times for d in offs]
    gp = np.asarray(poses_at(want), np.float32).reshape(len(times), len(offs), *current.shape[1:])
    for i in range(len(times)):
        for j, d in enumerate(offs):
            if np.allclose(gp[i, j][moving], current[i][moving], atol=1e-6):
                continue
            fade = alpha * (1.0 - 0.6 * (abs(d) - 1e-9) / far) if far > 0 else alpha
            out[i].append(Ghost(gp[i, j], moving, PAST_COLOR if d < 0 else FUTURE_COLOR, float(fade)))
    return out


# ----------------------------------------------------------------------------- A/B


def difference_overlay(a: np.ndarray, b: np.ndarray, threshold: int = 16) -> np.ndarray:
    """``a`` greyed and dimmed, with every pixel where ``a`` and ``b`` differ by more than
    ``threshold`` (largest channel) in magenta: where the two renders disagree."""
    a = np.asarray(a, np.uint8)
    b = np.asarray(b, np.uint8)
    ch = a.shape[2]
    d = np.abs(a[..., :3].astype(np.int16) - b[..., :3].astype(np.int16)).max(axis=2) > threshold
    grey = (a[..., :3].astype(np.uint16).sum(axis=2) // 3 // 3 + 20).astype(np.uint8)
    out = np.empty_like(a)
    out[..., 0] = out[..., 1] = out[..., 2] = grey
    if ch == 4:
        out[..., 3] = 255
    out[d, 0], out[d, 1], out[d, 2] = 255, 40, 200
    return out


def side_by_side(images: Sequence[np.ndarray], gap: int = 0) -> np.ndarray:
    """Images of one height next to each other, left to right (``gap`` black columns between)."""
    h = images[0].shape[0]
    ch = images[0].shape[2]
    parts = []
    for k, im in enumerate(images):
        if k and gap:
            sep = np.zeros((h, gap, ch), np.uint8)
            if ch == 4:
                sep[..., 3] = 255
            parts.append(sep)
        parts.append(np.asarray(im, np.uint8))
    return np.concatenate(parts, axis=1)


# ----------------------------------------------------------------------------- the pipeline


class Offscreen:
    """A headless GL context and one renderer (resized as needed), reused across scenes and sizes.

    ``backend``: ``"auto"``, ``"egl"``, ``"osmesa"`` or a moderngl context (then not released here).
    ``samples``: MSAA samples; ``fxaa``: with no MSAA, the post-process edge filter instead.
    """

    def __init__(self, backend="auto", samples: int = 4, fxaa: bool = False):
        from madview.render.context import create_context

        self._own_ctx = not hasattr(backend, "mglo")
        self.ctx = create_context(backend) if self._own_ctx else backend
        self.samples = samples
        self.fxaa = fxaa
        self._renderer: Renderer | None = None

    def make_current(self) -> None:
        """Make this pipeline's context the current one: another context made in the same process
        (a second pipeline, a viewer's window) takes the thread's current context away from it."""
        self.ctx.__enter__()  # moderngl's make-current; the matching __exit__ would restore the other

    def renderer_for(self, size, samples: int | None = None, fxaa: bool | None = None):
        """The renderer at ``size`` with ``samples`` (default: the pipeline's) and ``fxaa``
        (default: the pipeline's; only without MSAA)."""
        from madview.render.renderer import Renderer

        self.make_current()
        size = (int(size[0]), int(size[1]))
        samples = self.samples if samples is None else samples
        fxaa = self.fxaa if fxaa is None else fxaa
        if self._renderer is None:
            self._renderer = Renderer(self.ctx, size, samples=samples, fxaa=fxaa)
        else:
            self._renderer.resize(size, samples, fxaa)  # nothing happens when all are as they are
        return self._renderer

    def frames(
        self,
        scene,
        poses: np.ndarray,
        size,
        shots: Shots | None = None,
        options=None,
        *,
        labels: bool = False,
        ghosts: Sequence[Sequence] | None = None,
        visible: np.ndarray | None = None,
        components: int = 4,
        samples: int | None = None,
        compare=None,
        diff: bool = False,
    ) -> Iterator[np.ndarray]:
        """Draw ``scene`` at each pose of ``poses`` (N, O, 4, 4); yields uint8 (h, w, components)
        images, top row first.

        ``shots``: cameras and grid box (default: :func:`frame_clip` over all poses). ``ghosts``:
        per frame, a list of :class:`~madview.render.renderer.Ghost`. ``visible``: bool (O,).
        ``compare``: ``(scene_b, poses_b)``, drawn with the same camera and options beside each
        frame (the image is twice as wide; with ``diff`` three times: A, B, the difference overlay).
        """
        from madview.render.options import RenderOptions
        from madview.render.scene import GpuScene

        p = np.asarray(poses, np.float32)
        if p.ndim == 3:
            p = p[None]
        w, h = int(size[0]), int(size[1])
        if shots is None:
            shots = frame_clip(scene, p, (w, h))
        opts = options or RenderOptions()
        if labels and not opts.pivots:
            opts = dataclasses.replace(opts, pivots=True)
        r = self.renderer_for((w, h), samples)
        gpu = GpuScene(self.ctx, scene)
        gpu_b = None
        try:
            if compare is not None:
                scene_b, poses_b = compare
                pb = np.asarray(poses_b, np.float32)
                if pb.ndim == 3:
                    pb = pb[None]
                gpu_b = GpuScene(self.ctx, scene_b)
            for i in range(p.shape[0]):
                self.make_current()
                cam = shots.camera(i)
                g = ghosts[i] if ghosts is not None and i < len(ghosts) else ()
                img = r.render(
                    gpu,
                    p[i],
                    cam,
                    opts,
                    bounds=shots.bounds,
                    ghosts=g,
                    visible=visible,
                    components=components,
                )
                if labels:
                    from madview.render.labels import anchor_labels, draw_labels

                    img = draw_labels(img, anchor_labels(scene.object_names, p[i], cam, (w, h)))
                if gpu_b is not None:
                    j = min(i, pb.shape[0] - 1)
                    img_b = r.render(gpu_b, pb[j], cam, opts, bounds=shots.bounds, components=components)
                    if labels:
                        from madview.render.labels import anchor_labels, draw_labels

                        img_b = draw_labels(img_b, anchor_labels(scene_b.object_names, pb[j], cam, (w, h)))
                    parts = [img, img_b] + ([difference_overlay(img, img_b)] if diff else [])
                    img = side_by_side(parts)
                yield img
        finally:
            gpu.release()
            if gpu_b is not None:
                gpu_b.release()

    def close(self) -> None:
        if self.ctx is not None:
            self.make_current()
        if self._renderer is not None:
            self._renderer.release()
            self._renderer = None
        if self._own_ctx and self.ctx is not None:
            self.ctx.release()
        self.ctx = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
