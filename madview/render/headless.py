"""Headless images of ships in memory: one GL context for many ships and views.

Used by ``make demo`` (GIF + contact sheet), ``madview snapshot`` and the
pytest plugin. :class:`Headless` is the ship-level front of
:class:`madview.render.offscreen.Offscreen`, the one offscreen pipeline that
``madview render`` (:func:`madview.render.capture.render_frames`) draws through too.

:meth:`Headless.images` frames the ship itself (the default) or renders with a given camera:
a :class:`Framing` (camera and ground-grid box, e.g. one :meth:`Headless.framing` made
earlier and ``madview snapshot`` stored in its manifest) reproduces a picture exactly,
whatever the ship reaches now.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData
from madview.render.offscreen import Offscreen, Shots, frame_clip, object_mask
from madview.scenario import Scenario, frames

if TYPE_CHECKING:
    from madview.render.camera import OrbitCamera
    from madview.ship import Ship


@dataclass
class View:
    """One picture: a scenario at a time, from a camera, at a size."""

    scenario: Scenario
    time: float = 0.0
    size: tuple[int, int] = (640, 360)
    camera: tuple[float, float, float | None] | None = None  # azimuth, elevation, distance
    base: tuple[int, int, int] = DEFAULT_BASE_COLOR
    stripe: tuple[int, int, int] = DEFAULT_STRIPE_COLOR


def _vec3(v, what: str) -> np.ndarray:
    a = np.asarray(v, np.float64)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"{what}: expected 3 finite numbers, not {v!r}")
    return a


def _num(d: dict, key: str) -> float:
    v = d.get(key)
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(float(v)):
        raise ValueError(f"{key}: expected a finite number, not {v!r}")
    return float(v)


@dataclass(frozen=True)
class Framing:
    """Everything about a picture that depends on what the ship reaches: the camera
    (:class:`~madview.render.camera.OrbitCamera`: angles, distance, target, field of view,
    clip radius) and the box the ground grid is laid out for.

    :meth:`Headless.framing` fits one to a ship over some times; passing it back to
    :meth:`Headless.images` renders exactly that view again, whatever the ship now reaches.
    :meth:`json` / :meth:`from_json` round-trip it exactly (floats as JSON's shortest repr).
    """

    camera: OrbitCamera  # imported lazily: no GL, no renderer at import
    bounds: tuple[np.ndarray, np.ndarray]

    def json(self) -> dict:
        c = self.camera
        return {
            "azimuth": float(c.azimuth),
            "elevation": float(c.elevation),
            "distance": float(c.distance),
            "target": [float(x) for x in np.asarray(c.target, np.float64)],
            "fov_y": float(c.fov_y),
            "radius": float(c.radius),
            "bounds": [[float(x) for x in np.asarray(b, np.float64)] for b in self.bounds],
        }

    @classmethod
    def from_json(cls, d) -> Framing:
        """A framing from :meth:`json`'s dict; ValueError naming the bad field."""
        from madview.render.camera import OrbitCamera

        if not isinstance(d, dict):
            raise ValueError(f"expected an object, not {d!r}")
        b = d.get("bounds")
        if not isinstance(b, list) or len(b) != 2:
            raise ValueError(f"bounds: expected [[min x, y, z], [max x, y, z]], not {b!r}")
        lo, hi = _vec3(b[0], "bounds"), _vec3(b[1], "bounds")
        dist, fov, radius = _num(d, "distance"), _num(d, "fov_y"), _num(d, "radius")
        if dist <= 0 or radius <= 0 or not 0 < fov < 180:
            raise ValueError("distance and radius must be positive and fov_y within 0..180")
        cam = OrbitCamera(
            azimuth=_num(d, "azimuth"),
            elevation=_num(d, "elevation"),
            distance=dist,
            target=_vec3(d.get("target"), "target"),
            fov_y=fov,
            radius=radius,
        )
        return cls(cam, (lo, hi))

    def same_as(self, other: Framing | None) -> bool:
        """Exactly the same camera and grid box (what renders the same pixels)."""
        return other is not None and self.json() == other.json()


def _worlds(ship: Ship, scenario: Scenario, times) -> np.ndarray:
    """World matrices (T, O, 4, 4) the game shows at each time."""
    return np.stack([f.pose.world for f in frames(ship, scenario, times)])


def _fit(scene: SceneData, span: np.ndarray, size, camera, focus: str | None = None) -> Framing:
    """The framing of :meth:`Headless.framing` for world matrices ``span`` already evaluated."""
    mask = object_mask(scene, focus) if focus else None
    shots = frame_clip(scene, span, size, angles=camera, focus=mask)
    return Framing(shots.cameras[0], shots.bounds)


class Headless(Offscreen):
    """A headless context and renderer, reused across ships and sizes: the ship-level front of
    :class:`~madview.render.offscreen.Offscreen`, the pipeline ``madview render`` draws through too."""

    def __init__(self, backend: str = "auto", samples: int = 4):
        super().__init__(backend, samples)

    def _renderer_for(self, size):
        return self.renderer_for(size)

    @staticmethod
    def framing(
        ship: Ship,
        scenario: Scenario,
        times,
        size=(640, 360),
        camera=None,
        frame_over_times=None,
        scene: SceneData | None = None,
        focus: str | None = None,
    ) -> Framing:
        """The camera :meth:`images` frames ``ship`` with over ``frame_over_times`` (default:
        ``times``) at ``size``, and the grid box: the union of the ship's bounds over those
        times. ``camera``: None or (azimuth, elevation[, distance]); a given distance replaces
        the fitted one. ``focus``: an object's name: framed on it and its children instead
        (``--focus``). Needs no GL context."""
        scene = scene or SceneData.from_ship(ship)
        over = times if frame_over_times is None else frame_over_times
        return _fit(scene, _worlds(ship, scenario, over), size, camera, focus)

    def images(
        self,
        ship,
        scenario: Scenario,
        times,
        size=(640, 360),
        camera=None,
        options=None,
        base=DEFAULT_BASE_COLOR,
        stripe=DEFAULT_STRIPE_COLOR,
        frame_over_times=None,
        labels: bool = False,
        ghosts=None,
        visible=None,
        focus: str | None = None,
    ) -> list[np.ndarray]:
        """RGBA images of ``ship`` at each time.

        ``camera``:

        - None or (azimuth, elevation[, distance]): the camera frames the ship over
          ``frame_over_times`` (default: the same times), so it holds still across them
          (see :meth:`framing`);
        - a :class:`Framing`: exactly that camera and grid box, whatever the ship reaches now
          (``frame_over_times`` is ignored);
        - an :class:`~madview.render.camera.OrbitCamera`: exactly that camera; the grid is
          laid out for the ship's bounds over ``frame_over_times`` (default: ``times``).

        ``labels``: write each object's name beside its pivot (implies ``options.pivots``).
        ``ghosts`` (per time, a list of :class:`~madview.render.renderer.Ghost`) and ``visible``
        (bool per object) as :meth:`Offscreen.frames` takes them; ``focus``: an object's name, the
        camera framed on it and its children (when it is not a :class:`Framing` or camera).
        """
        from madview.render.camera import OrbitCamera

        scene = SceneData.from_ship(ship, base=base, stripe=stripe)
        poses = _worlds(ship, scenario, times)
        if isinstance(camera, Framing):
            fr = camera
        else:
            span = poses if frame_over_times is None else _worlds(ship, scenario, frame_over_times)
            if isinstance(camera, OrbitCamera):
                fr = Framing(camera, scene.bounds(span))
            else:
                fr = _fit(scene, span, size, camera, focus)
        shots = Shots([fr.camera], fr.bounds)
        return list(
            self.frames(scene, poses, size, shots, options, labels=labels, ghosts=ghosts, visible=visible)
        )


def contact_sheet(tiles: list[tuple[str, np.ndarray]], columns: int = 3, pad: int = 6) -> np.ndarray:
    """Tiles (label, RGBA image of equal size) on a grid with their labels: one RGBA image."""
    from PIL import Image, ImageDraw

    if not tiles:
        return np.zeros((8, 8, 4), np.uint8)
    h, w = tiles[0][1].shape[:2]
    label_h = 18
    rows = (len(tiles) + columns - 1) // columns
    cols = min(columns, len(tiles))
    sheet = Image.new("RGBA", (cols * (w + pad) + pad, rows * (h + label_h + pad) + pad), (24, 24, 28, 255))
    draw = ImageDraw.Draw(sheet)
    for i, (label, img) in enumerate(tiles):
        r, c = divmod(i, columns)
        x = pad + c * (w + pad)
        y = pad + r * (h + label_h + pad)
        sheet.paste(Image.fromarray(np.ascontiguousarray(img), "RGBA"), (x, y + label_h))
        draw.text((x + 2, y + 3), label, fill=(230, 230, 235, 255))
    return np.asarray(sheet)
