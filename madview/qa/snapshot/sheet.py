"""Contact sheets: labelled tiles of any sizes, packed tightly row by row.

Each image is scaled down (never up) to fit :data:`MAX_TILE`; a row is as tall as its own
tallest tile (not the sheet's), and as wide as its tiles. A missing image (None) is a red
placeholder the size of the row's other tiles.
"""

from __future__ import annotations

import numpy as np

from madview.qa.snapshot.spec import Shot, ViewSpec, time_label

MAX_TILE = (400, 240)
BACKGROUND = (24, 24, 28, 255)
LABEL_H = 18
PAD = 6
_PLACEHOLDER = (160, 90)


def _scaled(img: np.ndarray):
    """An RGBA PIL image scaled down to fit MAX_TILE."""
    from PIL import Image

    from madview.qa.imagecompare import _rgba

    h, w = img.shape[:2]
    s = min(MAX_TILE[0] / w, MAX_TILE[1] / h, 1.0)
    im = Image.fromarray(np.ascontiguousarray(_rgba(img)), "RGBA")
    if s < 1.0:
        im = im.resize((max(1, round(w * s)), max(1, round(h * s))), Image.Resampling.LANCZOS)
    return im


def _placeholder(size: tuple[int, int], text: str):
    from PIL import Image, ImageDraw

    im = Image.new("RGBA", size, (48, 16, 20, 255))
    ImageDraw.Draw(im).text((8, size[1] // 2 - 6), text, fill=(255, 140, 140, 255))
    return im


def layout(
    sizes: list[tuple[int, int] | None], columns: int = 3
) -> tuple[list[tuple[int, int, int, int]], tuple[int, int]]:
    """Where each tile goes: (x, y, w, h) of its image (its label is the LABEL_H above it), and
    the sheet's (width, height). ``sizes``: each tile's (w, h) or None (a placeholder as tall
    as the row's tallest real tile, as wide as its widest)."""
    boxes: list[tuple[int, int, int, int]] = []
    y = PAD
    width = PAD
    for r0 in range(0, len(sizes), columns):
        row = sizes[r0 : r0 + columns]
        real = [s for s in row if s is not None]
        ph = (max(s[0] for s in real), max(s[1] for s in real)) if real else _PLACEHOLDER
        filled = [s if s is not None else ph for s in row]
        x = PAD
        for w, h in filled:
            boxes.append((x, y + LABEL_H, w, h))
            x += w + PAD
        width = max(width, x)
        y += LABEL_H + max(h for _, h in filled) + PAD
    return boxes, (width, y)


def sheet(tiles: list[tuple[str, np.ndarray | None]], columns: int = 3) -> np.ndarray:
    """A contact sheet (RGBA) of (label, image or None) tiles of any sizes, packed tightly."""
    from PIL import Image, ImageDraw

    if not tiles:
        return np.zeros((8, 8, 4), np.uint8)
    ims = [_scaled(img) if img is not None else None for _, img in tiles]
    boxes, (w, h) = layout([im.size if im is not None else None for im in ims], columns)
    out = Image.new("RGBA", (w, h), BACKGROUND)
    draw = ImageDraw.Draw(out)
    for (label, _), im, (x, y, bw, bh) in zip(tiles, ims, boxes):
        out.paste(im if im is not None else _placeholder((bw, bh), "no image"), (x, y))
        draw.text((x + 2, y - LABEL_H + 3), label, fill=(230, 230, 235, 255))
    return np.asarray(out)


def tile_label(view: ViewSpec, shot: Shot, seconds: float) -> str:
    t = shot.label if not isinstance(shot.time, str) else f"{shot.label} ({seconds:.2f}s)"
    return f"{view.name}  {view.scenario.label()}  {t}"


def entry_tile_label(e: dict) -> str:
    """The label :func:`tile_label` wrote for a manifest entry (kept from an earlier record)."""
    sc_raw = e.get("scenario")
    sc = sc_raw if isinstance(sc_raw, dict) else {}
    t, secs = e.get("time"), e.get("seconds")
    num = isinstance(t, int | float) and not isinstance(t, bool)
    label = t if isinstance(t, str) else time_label(t) if num and isinstance(t, int | float) else "?"
    if isinstance(t, str) and isinstance(secs, int | float):
        label += f" ({secs:.2f}s)"
    return f"{e.get('view', '?')}  {sc.get('label', '')}  {label}"
