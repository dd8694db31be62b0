"""Rendering snapshot views headless: every GL call of madview.qa.snapshot goes through here.

:class:`SnapshotRenderer` keeps one headless context (made lazily) and the ships loaded in
a run; record, compare, their worker processes and the pytest fixture all render with it.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import MadviewError
from madview.qa.snapshot.spec import MAX_FRAME_SAMPLES, Shot, Spec, ViewSpec

if TYPE_CHECKING:
    from madview.ship import Ship

RENDERER_ENV = "MADVIEW_RENDERER_STRING"


def _clip_samples(ship: Ship, sc) -> list[float]:
    from madview.scenario import clip_duration

    dur = clip_duration(ship, sc)
    if not dur > 0:
        return [0.0]
    fps = float(ship.mad.fps) if ship.mad is not None and ship.mad.fps > 0 else 30.0
    n = int(min(MAX_FRAME_SAMPLES, max(2, round(dur * fps) + 1)))
    return [float(x) for x in np.linspace(0.0, dur, n)]


class SnapshotRenderer:
    """Renders views headless: one GL context (lazily made), ships loaded once per run."""

    def __init__(self, backend: str = "auto", samples: int = 4, headless=None):
        self.backend = backend
        self.samples = samples
        self._hl = headless
        self._own = headless is None
        self._ships: dict = {}

    @property
    def headless(self):
        if self._hl is None:
            from madview.render.headless import Headless

            self._hl = Headless(self.backend, self.samples)
        return self._hl

    def backend_name(self) -> str:
        from madview.render.context import backend_name

        return backend_name(self.headless.ctx)

    def gl_renderer(self) -> str:
        try:
            return str(self.headless.ctx.info.get("GL_RENDERER", ""))
        except Exception:  # pragma: no cover - informational only
            return ""

    def renderer_string(self) -> str:
        """The key per-backend alternates are stored and picked under: the driver's
        ``GL_RENDERER`` (e.g. ``llvmpipe (LLVM 15.0.6, 256 bits)``), or ``MADVIEW_RENDERER_STRING``
        when that is set (a CI that wants one name for several driver builds)."""
        env = os.environ.get(RENDERER_ENV, "").strip()
        return env or self.gl_renderer() or self.backend_name()

    def ship(self, view: ViewSpec):
        """The ship a view shows, loaded once per run: at ``view.lod``, or, with ``view.distance``,
        at the level the game picks there (its own mesh and binding)."""
        return self._load(view)[0]

    def shown(self, view: ViewSpec):
        """With ``view.distance``: the :class:`~madview.render.lodview.Shown` level; else None."""
        return self._load(view)[1]

    def _load(self, view: ViewSpec):
        from madview.ship import load_ship

        key = (view.ship, tuple(view.data), view.lod, view.distance)
        if key not in self._ships:
            # lod 0 (the SPEC's default) is load_ship's default: level 0, or the first mesh level
            ship = load_ship(view.ship, data=view.data, lod=view.lod or None)
            shown = None
            if view.distance is not None:
                from madview.render.lodview import pick_level

                shown = pick_level(ship, view.distance)
            self._ships[key] = (ship, shown)
        return self._ships[key]

    def times(self, ship: Ship, view: ViewSpec) -> list[float]:
        from madview.scenario import clip_duration

        words = [s.time for s in view.shots if isinstance(s.time, str)]
        dur = clip_duration(ship, view.scenario) if words else 0.0
        at = {"start": 0.0, "middle": dur / 2.0, "end": dur}
        return [at[s.time] if isinstance(s.time, str) else float(s.time) for s in view.shots]

    def _plan(self, view: ViewSpec):
        """(ship, scenario shown, times shown, times framed over or None, the view's seconds)."""
        ship = self.ship(view)
        times = self.times(ship, view)
        sc, shown = view.scenario, times
        over = None
        if view.frame == "clip":
            sc, shown = self._as_clip(ship, sc, times)
            over = sorted(set(_clip_samples(ship, sc)) | set(shown))
        return ship, sc, shown, over, times

    def frame(self, view: ViewSpec):
        """The :class:`~madview.render.headless.Framing` (camera and grid box) a fresh render of ``view``
        uses: fitted to the whole clip (``frame = "clip"``) or to the times shown."""
        from madview.render.headless import Headless

        ship, sc, shown, over, _ = self._plan(view)
        if view.distance is not None:  # the camera view.distance from the origin, looking at it
            from madview.model import SceneData
            from madview.render.headless import Framing, _worlds
            from madview.render.lodview import distance_camera

            bounds = SceneData.from_ship(ship).bounds(_worlds(ship, sc, over if over is not None else shown))
            return Framing(distance_camera(view.camera, view.distance, bounds), bounds)
        return Headless.framing(ship, sc, shown, size=view.size, camera=view.camera, frame_over_times=over)

    def render(self, view: ViewSpec, framing=None) -> list[tuple[Shot, float, np.ndarray]]:
        """(shot, seconds, RGBA image) for each time of ``view``; with ``framing`` (a
        :class:`~madview.render.headless.Framing`, e.g. the one recorded) exactly that camera."""
        from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR
        from madview.render.renderer import RenderOptions

        ship, sc, shown, over, times = self._plan(view)
        level = self.shown(view)
        if level is not None and framing is None:
            framing = self.frame(view)
        stand_in = level is not None and not level.is_mesh
        opts = RenderOptions(grid=view.grid, axes=view.axes, wireframe=view.wireframe)
        imgs = self.headless.images(
            ship,
            sc,
            shown,
            size=view.size,
            camera=framing if framing is not None else view.camera,
            options=opts,
            base=view.base or DEFAULT_BASE_COLOR,
            stripe=view.stripe or DEFAULT_STRIPE_COLOR,
            frame_over_times=over,
            visible=np.zeros(len(ship.objects), bool) if stand_in else None,
        )
        if stand_in and level is not None and framing is not None:
            from madview.render import lodview

            color, cam = lodview.point_color(ship), framing.camera
            lines = lodview.stand_in_lines(level, view.size[0])
            imgs = [lodview.stand_in(im, cam, level.pick.type, color, lines) for im in imgs]
        return list(zip(view.shots, times, imgs))

    @staticmethod
    def _as_clip(ship: Ship, sc, times):
        """A start pose is an animation paused at its start or end (MadStartInfo): show it as that
        animation at that time, bit-identical pose, so the camera frames that clip like an anim view
        does. Anything else is returned as it is."""
        from madview.scenario import Scenario, clip_duration, frames

        if not sc.start or sc.anim or sc.action:
            return sc, times
        f = frames(ship, sc, [0.0])[0]
        if not f.animation:
            return sc, times
        alt = Scenario(anim=f.animation)
        for t0 in (0.0, clip_duration(ship, alt)):
            if np.array_equal(frames(ship, alt, [t0])[0].pose.world, f.pose.world):
                return alt, [t0] * len(times)
        return sc, times

    def forget_ships(self) -> None:
        """Drop the ships loaded so far (a retry loads them again from disk)."""
        self._ships.clear()

    def close(self) -> None:
        if self._own and self._hl is not None:
            self._hl.close()
        self._hl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _in_view(spec: Spec | None, view: ViewSpec, e: Exception) -> MadviewError:
    """Name the SPEC and the view in an error raised while loading or rendering it (one line still)."""
    where = f"{spec.path}: " if spec is not None else ""
    return MadviewError(f"{where}view {view.name!r}: {e}")
