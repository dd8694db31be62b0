"""Headless images of ships in memory: one GL context for many ships and views.

Used by ``make demo`` (GIF + contact sheet), ``madview snapshot`` and the
pytest plugin. ``madview render`` writes files through
:func:`madview.render.capture.render_frames`; both draw with the same
:class:`~madview.render.renderer.Renderer`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from madview.render.scene import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData
from madview.scenario import Scenario, frames


@dataclass
class View:
    """One picture: a scenario at a time, from a camera, at a size."""

    scenario: Scenario
    time: float = 0.0
    size: tuple[int, int] = (640, 360)
    camera: tuple[float, float, float | None] | None = None  # azimuth, elevation, distance
    base: tuple[int, int, int] = DEFAULT_BASE_COLOR
    stripe: tuple[int, int, int] = DEFAULT_STRIPE_COLOR


class Headless:
    """A headless context and renderer, reused across ships and sizes."""

    def __init__(self, backend: str = "auto", samples: int = 4):
        from madview.render.context import create_context

        self.ctx = create_context(backend)
        self.samples = samples
        self._renderer = None

    def _renderer_for(self, size):
        from madview.render.renderer import Renderer

        size = (int(size[0]), int(size[1]))
        if self._renderer is None:
            self._renderer = Renderer(self.ctx, size, samples=self.samples)
        elif tuple(self._renderer.size) != size:
            self._renderer.resize(size)
        return self._renderer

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
    ) -> list[np.ndarray]:
        """RGBA images of ``ship`` at each time. The camera frames the ship over
        ``frame_over_times`` (default: the same times), so it holds still across them."""
        from madview.render.camera import OrbitCamera
        from madview.render.renderer import RenderOptions
        from madview.render.scene import GpuScene

        scene = SceneData.from_ship(ship, base=base, stripe=stripe)
        poses = np.stack([f.pose.world for f in frames(ship, scenario, times)])
        span = poses
        if frame_over_times is not None:
            span = np.stack([f.pose.world for f in frames(ship, scenario, frame_over_times)])
        bounds = scene.bounds(span)
        r = self._renderer_for(size)
        cam = OrbitCamera()
        if camera is not None:
            cam = cam.with_angles(camera[0], camera[1])
        cam = cam.frame_bounds(*bounds, aspect=r.aspect)
        if camera is not None and len(camera) > 2 and camera[2] is not None:
            cam = cam.with_angles(cam.azimuth, cam.elevation, camera[2])
        gpu = GpuScene(self.ctx, scene)
        try:
            opts = options or RenderOptions()
            return [r.render(gpu, p, cam, opts, bounds=bounds) for p in poses]
        finally:
            gpu.release()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.release()
            self._renderer = None
        self.ctx.release()

    def __enter__(self) -> Headless:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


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
