"""What the game draws at a camera distance (PLAYBACK.md §7), for ``render --distance``,
``render --lod-strip`` and snapshot's ``distance``.

The level comes from :func:`madview.lod.pick` (a new ship at that distance), the binding from
:func:`madview.ship.use_level`; this module adds only what a picture needs: the camera at that
distance from the ship's origin, the stand-in the game draws for a level without a mesh (a
point or a sprite, labelled), captions, and the strip of every level side by side.

GL-free: the drawing here is on read-back images (Pillow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from madview import lod as lod_model
from madview.errors import MadviewError, UsageError

if TYPE_CHECKING:
    from madview.render.camera import OrbitCamera
    from madview.ship import Ship

__all__ = [
    "DEFAULT_POINT_COLOR",
    "STAND_INS",
    "Shown",
    "caption_band",
    "distance_camera",
    "draw_caption",
    "level_range",
    "pick_level",
    "point_color",
    "stand_in",
    "stand_in_lines",
    "strip_caption",
    "wrap",
]

#: pointColor when the .lod sets none (or sets something unreadable)
DEFAULT_POINT_COLOR = (255, 255, 255)
#: what stands in for each non-mesh level type: (half size in pixels, or None: nothing drawn; words)
STAND_INS: dict[str, tuple[int | None, str]] = {
    "subpixel": (0, "a one-pixel point in pointColor"),
    "tinysprite": (1, "a tiny sprite (3x3 pixels here) in pointColor"),
    "function": (None, "drawn by a function in the game's code (nothing here)"),
    "null": (None, "nothing: the game draws no part of the ship"),
}
TYPE_WORDS = {
    "mesh": "Mesh",
    "tinysprite": "TinySprite",
    "subpixel": "SubPixel",
    "function": "Function",
    "null": "NULL",
}
TEXT = (235, 235, 240)
DIM = (170, 170, 180)
OUTLINE = (12, 12, 16)
LINE_H = 13
#: what the label font (Pillow's default) has no glyph for, written as it can
_PLAIN = str.maketrans({"√": "sqrt", "∞": "inf", "≤": "<=", "≥": ">=", "…": "...", "−": "-"})
_F32_INF = 3.0e38


def check_distance(distance: float, what: str = "--distance") -> float:
    d = float(distance)
    if not (math.isfinite(d) and d > 0):
        raise UsageError(
            f"{what} {distance:g}: expected a distance above 0 (world units from the ship's origin)"
        )
    return d


def check_scale(scale: float, what: str = "--lod-scale") -> float:
    s = float(scale)
    if not (math.isfinite(s) and s > 0):
        raise UsageError(f"{what} {scale:g}: expected a scale above 0 (the game's default is 0.6)")
    return s


@dataclass(frozen=True)
class Shown:
    """The level a picture shows: the pick, and the mesh file when it is a mesh level."""

    pick: lod_model.Pick
    mesh: str | None  # the .lod's pMeshFile of that level (None: not a mesh level)

    @property
    def is_mesh(self) -> bool:
        return self.pick.type == "mesh"

    def line(self) -> str:
        """One line for stdout: which level and why."""
        what = (
            f"a mesh level ({self.mesh})"
            if self.mesh
            else f"a {TYPE_WORDS.get(self.pick.type, self.pick.type)} level"
        )
        if not self.is_mesh:
            what += f", drawn as {STAND_INS.get(self.pick.type, (None, 'nothing'))[1]}"
        return f"{self.pick.reason}: {what}"


def pick_level(ship: Ship, distance: float, scale: float = lod_model.DEFAULT_SCALE) -> Shown:
    """Pick the level a new ship shows at ``distance`` and make ``ship`` show it: a mesh level
    with its own mesh and binding (:func:`madview.ship.use_level`); a non-mesh level leaves the
    ship as it is (the picture draws the stand-in instead). MadviewError when the picked mesh
    level's file did not load."""
    from madview.ship import level_geo, lod_table, use_level

    table = lod_table(ship)
    p = lod_model.pick(table, distance, scale)
    lv = table.levels[p.level] if table.n else None
    if p.type != "mesh":
        return Shown(p, None)
    if ship.lod is not None and level_geo(ship, p.level) is None:
        raise MadviewError(f"{ship.name}: {p.reason} is a mesh level whose mesh did not load")
    if ship.lod is not None:
        use_level(ship, p.level)
    # a bare .geo or .mad (no .lod) has one level that never switches: name its file
    mesh = lv.mesh_file if lv is not None and lv.mesh_file else ship.files.get("geo", ship.files.get("mad"))
    return Shown(p, mesh)


def distance_camera(angles, distance: float, bounds, fov_y: float | None = None) -> OrbitCamera:
    """The camera ``distance`` from the ship's origin, looking at it, from ``angles`` (azimuth,
    elevation; None: the default three-quarter view); its clip planes keep ``bounds`` (and the
    ground grid laid out for them) in view."""
    from dataclasses import replace

    from madview.render.camera import DEFAULT_AZIMUTH, DEFAULT_ELEVATION, OrbitCamera

    az, el = (angles[0], angles[1]) if angles is not None else (DEFAULT_AZIMUTH, DEFAULT_ELEVATION)
    lo, hi = (np.asarray(b, np.float64) for b in bounds)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    r = max(float(np.linalg.norm(corners, axis=1).max()), 1e-3)
    cam = OrbitCamera(azimuth=az, elevation=el, distance=float(distance), target=np.zeros(3), radius=r)
    return replace(cam, fov_y=fov_y) if fov_y is not None else cam


def point_color(ship: Ship) -> tuple[int, int, int]:
    """The .lod's pointColor as 0..255 (what a SubPixel level is drawn in)."""
    raw = ship.lod.point_color if ship.lod is not None else None
    if raw:
        parts = [p.strip() for p in raw.replace(";", ",").split(",")]
        try:
            vals = [int(float(p)) for p in parts]
        except ValueError:
            vals = []
        if len(vals) == 3:
            r, g, b = (min(max(v, 0), 255) for v in vals)
            return r, g, b
    return DEFAULT_POINT_COLOR


# ----------------------------------------------------------------------------- text


def _font():
    from madview.render.labels import _font as font

    return font()


def wrap(text: str, width: int) -> list[str]:
    """``text`` broken at spaces into lines no wider than ``width`` pixels in the label font (a
    word wider than that is cut with an ellipsis)."""
    font = _font()
    lines: list[str] = []
    cur = ""
    for word in text.translate(_PLAIN).split(" "):
        cand = f"{cur} {word}" if cur else word
        if font.getlength(cand) <= width or not cur:
            cur = cand
        else:
            lines.append(cur)
            cur = word
    lines.append(cur)
    out = []
    for ln in lines:
        if font.getlength(ln) > width:
            while ln and font.getlength(ln + "...") > width:
                ln = ln[:-1]
            ln += "..."
        out.append(ln)
    return out


def draw_caption(image: np.ndarray, lines, xy=(4, 3), color=TEXT, outline: bool = True) -> np.ndarray:
    """A copy of ``image`` (h, w, 3|4 uint8) with ``lines`` written from ``xy`` down (light text
    over a 1-pixel dark outline, as the object labels are)."""
    from PIL import Image, ImageDraw

    a = np.ascontiguousarray(np.asarray(image, np.uint8))
    mode = "RGBA" if a.shape[2] == 4 else "RGB"
    img = Image.fromarray(a, mode)
    draw = ImageDraw.Draw(img)
    font = _font()
    ch = len(mode)
    x, y = int(xy[0]), int(xy[1])
    for i, line in enumerate(lines):
        line = line.translate(_PLAIN)
        ty = y + i * LINE_H
        if outline:
            for ox in (-1, 0, 1):
                for oy in (-1, 0, 1):
                    if ox or oy:
                        draw.text((x + ox, ty + oy), line, font=font, fill=(*OUTLINE, 255)[:ch])
        draw.text((x, ty), line, font=font, fill=(*color, 255)[:ch])
    return np.asarray(img).copy()


# ----------------------------------------------------------------------------- the stand-in


def stand_in(image: np.ndarray, camera, level_type: str, color=DEFAULT_POINT_COLOR, lines=None) -> np.ndarray:
    """``image`` (the scene drawn without the ship) with what the game draws for a level of type
    ``level_type`` at the ship's origin (:data:`STAND_INS`), and ``lines`` of caption at the top."""
    from madview.render.labels import project

    h, w = image.shape[:2]
    out = np.array(image, np.uint8, copy=True)
    half = STAND_INS.get(level_type, (None, ""))[0]
    if half is not None:
        px, vis = project(np.zeros((1, 3)), camera, (w, h))
        if vis[0]:
            x, y = int(math.floor(px[0, 0])), int(math.floor(px[0, 1]))
            x0, x1 = max(x - half, 0), min(x + half + 1, w)
            y0, y1 = max(y - half, 0), min(y + half + 1, h)
            out[y0:y1, x0:x1, :3] = color
    return draw_caption(out, lines) if lines else out


def stand_in_lines(shown: Shown, width: int) -> list[str]:
    """The caption of a stand-in: the level, its type, what is drawn, and why it was picked."""
    words = STAND_INS.get(shown.pick.type, (None, "nothing"))[1]
    head = f"LOD {shown.pick.level} {TYPE_WORDS.get(shown.pick.type, shown.pick.type)}: {words}"
    return wrap(head, width - 8) + wrap(shown.pick.reason, width - 8)


# ----------------------------------------------------------------------------- the strip


def _g(x: float) -> str:
    if math.isinf(x) or x > _F32_INF:
        return "inf"
    return f"{x:.4g}" if x < 1e6 else f"{x:.3g}"


def level_range(table: lod_model.Table, n: int, scale: float) -> str:
    """Level ``n``'s distances in world units at ``scale``: from √(bOn[n−1]·s) (inside it the
    level before comes back) to √(bOff[n]·s) (beyond it the next level shows); the last level's
    upper end is where the game stops stepping back in from it."""
    lo = table.in_distance(n - 1, scale) if n > 0 else 0.0
    if n >= table.n - 1:
        if table.n <= 1:
            return f"d {_g(lo)}..inf"
        hi = table.out_distance(n, scale)
        if hi > 1e9:  # REALlyBig (10e20): the game always steps back in
            return f"d {_g(lo)}..inf"
        return f"d {_g(lo)}..inf (stuck here beyond {_g(hi)})"
    return f"d {_g(lo)}..{_g(table.out_distance(n, scale))}"


def strip_caption(
    table: lod_model.Table, n: int, scale: float, still: list[str] | None, loaded: bool = True
) -> list[str]:
    """A strip panel's caption: the level and its type, its distance range, what stands still."""
    lv = table.levels[n]
    lines = [f"LOD {n} {TYPE_WORDS.get(lv.type, lv.type)}", level_range(table, n, scale)]
    if not lv.is_mesh:
        lines.append(f"no animation: {STAND_INS.get(lv.type, (None, 'nothing'))[1]}")
    elif not loaded:
        lines.append("its mesh did not load")
    elif still:
        lines.append("still: " + ", ".join(still))
    else:
        lines.append("still: none")
    return lines


def caption_band(width: int, lines: list[str], n_lines: int, channels: int = 4) -> np.ndarray:
    """A dark band ``width`` wide, ``n_lines`` text lines tall, with ``lines`` wrapped into it."""
    h = n_lines * LINE_H + 8
    band = np.zeros((h, width, channels), np.uint8)
    band[..., :3] = (24, 24, 28)
    if channels == 4:
        band[..., 3] = 255
    return draw_caption(band, lines, xy=(4, 4), outline=False)


def wrapped(lines: list[str], width: int) -> list[str]:
    return [part for line in lines for part in wrap(line, width - 8)]
