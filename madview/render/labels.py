"""Object-name labels at the objects' pivots (their anchor points, ``world[:, :3, 3]``).

:func:`anchor_labels` projects the pivots the way :meth:`Renderer.project
<madview.render.renderer.Renderer.project>` does and keeps the ones in view;
:func:`draw_labels` writes the names onto a read-back image with Pillow (default font,
a 1-pixel dark outline), deterministically. The viewer draws the same positions with
imgui instead.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LABEL_OFFSET", "anchor_labels", "draw_labels", "project"]

#: where a name's top-left corner sits relative to its projected pivot (pixels, y down)
LABEL_OFFSET = (6, -6)
TEXT_RGBA = (235, 235, 240, 255)
HIGHLIGHT_RGBA = (255, 205, 80, 255)
OUTLINE_RGBA = (12, 12, 16, 255)


def project(points, camera, size) -> tuple[np.ndarray, np.ndarray]:
    """World points (n, 3) -> pixels (n, 2) (x right, y down, top-left origin) and a visible mask,
    in an image of ``size`` (w, h): the same as ``Renderer.project`` for a renderer that size."""
    w, h = int(size[0]), int(size[1])
    p = np.asarray(points, np.float64).reshape(-1, 3)
    clip = (camera.view_projection(w / h).astype(np.float64) @ np.c_[p, np.ones(len(p))].T).T
    wv = clip[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[:, :3] / wv[:, None]
    px = np.c_[(ndc[:, 0] + 1) * 0.5 * w, (1 - ndc[:, 1]) * 0.5 * h]
    visible = (wv > 0) & (np.abs(ndc) <= 1).all(1) & np.isfinite(px).all(1)
    return px.astype(np.float32), visible


def anchor_labels(names, world, camera, size) -> list[tuple[str, float, float]]:
    """``[(name, x, y)]`` for each object whose pivot is in front of the camera and in view."""
    world = np.asarray(world, np.float64)
    if world.ndim != 3 or len(world) == 0:
        return []
    px, vis = project(world[:, :3, 3], camera, size)
    return [(str(n), float(x), float(y)) for n, (x, y), v in zip(names, px, vis, strict=False) if v]


_FONT = None


def _font():
    global _FONT
    if _FONT is None:
        from PIL import ImageFont

        _FONT = ImageFont.load_default()
    return _FONT


def draw_labels(image: np.ndarray, labels, highlight: str | None = None) -> np.ndarray:
    """A copy of ``image`` (h, w, 3|4 uint8) with each ``(name, x, y)`` written beside its point.

    Light text (``highlight``'s name in amber) over a 1-pixel dark outline; the same input
    gives the same pixels."""
    from PIL import Image, ImageDraw

    a = np.ascontiguousarray(np.asarray(image, np.uint8))
    if not labels:
        return a.copy()
    mode = "RGBA" if a.shape[2] == 4 else "RGB"
    img = Image.fromarray(a, mode)
    draw = ImageDraw.Draw(img)
    font = _font()
    dx, dy = LABEL_OFFSET
    ch = len(mode)
    for name, x, y in labels:
        tx, ty = int(round(x)) + dx, int(round(y)) + dy
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                if ox or oy:
                    draw.text((tx + ox, ty + oy), name, font=font, fill=OUTLINE_RGBA[:ch])
        fill = HIGHLIGHT_RGBA if highlight is not None and name == highlight else TEXT_RGBA
        draw.text((tx, ty), name, font=font, fill=fill[:ch])
    return np.asarray(img).copy()
