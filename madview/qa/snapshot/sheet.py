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
LABEL_H = 18  # a one-line label's band
LINE_H = 12  # each further line of a label wrapped to its tile's width
MAX_LINES = 3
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


def label_height(lines: int) -> int:
    """The height of a label band of ``lines`` lines."""
    return LABEL_H + LINE_H * (max(lines, 1) - 1)


def layout(
    sizes: list[tuple[int, int] | None], columns: int = 3, lines: list[int] | None = None
) -> tuple[list[tuple[int, int, int, int]], tuple[int, int]]:
    """Where each tile goes: (x, y, w, h) of its image (its label is the band above it, as tall
    as the row's longest label: :func:`label_height`), and the sheet's (width, height).
    ``sizes``: each tile's (w, h) or None (a placeholder as tall as the row's tallest real tile,
    as wide as its widest); ``lines``: each tile's label lines (default one)."""
    boxes: list[tuple[int, int, int, int]] = []
    y = PAD
    width = PAD
    for r0 in range(0, len(sizes), columns):
        row = sizes[r0 : r0 + columns]
        band = label_height(max(lines[r0 : r0 + columns]) if lines else 1)
        real = [s for s in row if s is not None]
        ph = (max(s[0] for s in real), max(s[1] for s in real)) if real else _PLACEHOLDER
        filled = [s if s is not None else ph for s in row]
        x = PAD
        for w, h in filled:
            boxes.append((x, y + band, w, h))
            x += w + PAD
        width = max(width, x)
        y += band + max(h for _, h in filled) + PAD
    return boxes, (width, y)


def sheet(tiles: list[tuple[str, np.ndarray | None]], columns: int = 3) -> np.ndarray:
    """A contact sheet (RGBA) of (label, image or None) tiles of any sizes, packed tightly."""
    from PIL import Image, ImageDraw

    if not tiles:
        return np.zeros((8, 8, 4), np.uint8)
    ims = [_scaled(img) if img is not None else None for _, img in tiles]
    sizes = [im.size if im is not None else None for im in ims]
    # a label is wrapped to its own tile's width (a placeholder's: its row's widest tile's), so
    # it never runs into its neighbour's
    first, _ = layout(sizes, columns)
    texts = [_lines(label, bw) for (label, _), (_, _, bw, _) in zip(tiles, first)]
    counts = [len(t) for t in texts]
    boxes, (w, h) = layout(sizes, columns, counts)
    out = Image.new("RGBA", (w, h), BACKGROUND)
    draw = ImageDraw.Draw(out)
    font = _font()
    for i, (text, im, (x, y, bw, bh)) in enumerate(zip(texts, ims, boxes)):
        out.paste(im if im is not None else _placeholder((bw, bh), "no image"), (x, y))
        r0 = i - i % columns
        top = y - label_height(max(counts[r0 : r0 + columns]))
        for k, line in enumerate(text):
            draw.text((x + 2, top + 3 + k * LINE_H), line, fill=(230, 230, 235, 255), font=font)
    return np.asarray(out)


def _font():
    from madview.render.labels import _font as font

    return font()


def _lines(label: str, width: int) -> list[str]:
    """``label`` wrapped to ``width`` pixels (less a margin), at most :data:`MAX_LINES` lines (the
    last one cut with "..." when more would be needed)."""
    from madview.render.lodview import wrap

    room = max(width - 4, 8)
    lines = wrap(label, room)
    if len(lines) > MAX_LINES:
        font = _font()
        last = " ".join(lines[MAX_LINES - 1 :])
        while last and font.getlength(last + "...") > room:
            last = last[:-1]
        lines = lines[: MAX_LINES - 1] + [last + "..."]
    return lines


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
