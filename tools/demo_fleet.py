"""The demo fleet: four original ships that exercise every kind of mesh animation.

``python -m tools.demo_fleet --out assets/ships`` (``make assets``) writes, in the game's layout::

    R1/Kestrel.shp .lod .mad   R1/Kestrel/Rl0/LOD0/Kestrel.geo + textures   fighter, folding wings (Dock)
    R1/Halberd.*               R1/Halberd/Rl0/LOD0, LOD1                    frigate, three gun turrets (Gun)
    R1/Bastion.*               R1/Bastion/Rl0/LOD0, LOD1                    carrier, clamshell hangar door
    R1/Lantern.*               R1/Lantern/Rl0/LOD0                          probe, spinning dish (Special, loop)

Everything here is original content made procedurally (no Homeworld data) and the
output is deterministic: every run writes byte-identical files.

How the animations are authored (PLAYBACK.md §6):

* each object's rest (GEO) matrix is given as a :class:`Pose` (game-frame translation and
  the h, p, b angles) and written as ``[Rx(-h) Rz(p) Ry(-b) | t]``, so a MAD key with the
  channels ``(x, y, z) = (-tz, tx, ty)`` and the same angles reproduces it exactly;
* the rest pose is the *open* state for Gun, Dock and Special (open clips end on it, close
  clips start on it) and the *closed* state for the hangar door (open starts on it, close
  ends on it);
* clips sit on one timeline, windows one frame apart, every participating track keyed at
  every window's start and end; :func:`madview.formats.mad.build` adds the padding keys.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt
from tools import meshgen as mg
from tools.meshgen import Mesh

FPS = 30
RACE = "R1"
LOD_SCALE = 0.6  # the game's default lodScaleFactor: the .lod values are d² / 0.6
SHIP_NAMES = ("Kestrel", "Halberd", "Bastion", "Lantern")
PI = math.pi

# material flags (FORMATS.md)
SMOOTH, FLAT, TWO_SIDED = geo_fmt.MAT_SMOOTH, geo_fmt.MAT_ALLOW_FLAT, geo_fmt.MAT_TWO_SIDED
BASE_TEAM, STRIPE_TEAM, SELF_ILLUM = geo_fmt.MAT_BASE_TEAM, geo_fmt.MAT_STRIPE_TEAM, geo_fmt.MAT_SELF_ILLUM
# LIF flags
LIF_ALPHA, LIF_TEAM0, LIF_TEAM1 = lif_fmt.FLAG_ALPHA, lif_fmt.FLAG_TEAM0, lif_fmt.FLAG_TEAM1


# =========================================================================== model


@dataclass(frozen=True)
class Pose:
    """An object's local transform in the game frame: translation t = (tx, ty, tz), angles h, p, b.

    The matrix is ``[Rx(-h) Rz(p) Ry(-b) | t]`` (PLAYBACK.md §2), so the MAD channels are
    ``(x, y, z, h, p, b) = (-tz, tx, ty, h, p, b)``.
    """

    t: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hpb: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def channels(self) -> np.ndarray:
        tx, ty, tz = self.t
        return np.array([-tz, tx, ty, *self.hpb], np.float32)

    def moved(self, dx=0.0, dy=0.0, dz=0.0, dh=0.0, dp=0.0, db=0.0) -> Pose:
        tx, ty, tz = self.t
        h, p, b = self.hpb
        return Pose((tx + dx, ty + dy, tz + dz), (h + dh, p + dp, b + db))


def _stable(normals: np.ndarray) -> np.ndarray:
    """Unit normals as float32, rounded to 1e-6 with -0.0 made +0.0.

    numpy's float64 math differs by an ulp between releases; rounding first keeps the
    generated files byte-identical whichever numpy wrote them.
    """
    return (np.round(normals, 6) + 0.0).astype(np.float32)


def local_matrix(channels) -> np.ndarray:
    """float32 (4, 4) from channels (x, y, z, h, p, b): ``[Rx(-h) Rz(p) Ry(-b) | (y, z, -x)]``."""
    x, y, z, h, p, b = (float(v) for v in np.asarray(channels, np.float32))
    m = mg.rot_x(-h) @ mg.rot_z(p) @ mg.rot_y(-b)
    m[:3, 3] = (y, z, -x)
    return m.astype(np.float32)


@dataclass
class Part:
    """One mesh object: a shaded mesh in its own frame, hung under ``parent`` at ``rest``."""

    name: str
    mesh: Mesh
    rest: Pose = Pose()
    parent: str | None = None
    instance_of: str | None = None  # an earlier part with the very same mesh (shared lists)


@dataclass
class Key:
    frame: int  # offset from the clip's start
    pose: Pose
    tcb: tuple[float, float, float] | str = (1.0, 0.0, 0.0)  # or "lin_start" / "lin_end"


@dataclass
class Clip:
    name: str
    length: int  # frames
    keys: dict[str, list[Key]]  # object name -> keys (offsets 0 and length included)
    loop: bool = False


@dataclass
class Material:
    name: str
    flags: int
    texture: str | None
    diffuse: tuple[int, int, int] = (235, 235, 235)
    ambient: tuple[int, int, int] = (110, 110, 110)
    specular: tuple[int, int, int] = (90, 90, 90)


@dataclass(eq=False)
class Texture:
    """A .lif in the making: paletted (``palette`` set) or RGBA (``data`` (h, w, 4))."""

    name: str
    data: np.ndarray
    palette: np.ndarray | None = None
    team0: np.ndarray | None = None
    team1: np.ndarray | None = None

    @property
    def flags(self) -> int:
        f = 0 if self.palette is not None else LIF_ALPHA
        if self.team0 is not None:
            f |= LIF_TEAM0
        if self.team1 is not None:
            f |= LIF_TEAM1
        return f


@dataclass
class ShipModel:
    name: str
    lods: list[list[Part]]  # LOD0 first
    materials: list[Material]
    textures: list[Texture]
    clips: list[Clip]
    shp_lines: list[str]
    lod_extra: list[str] = field(default_factory=list)
    lod_ranges: list[tuple[float, float]] = field(default_factory=list)
    base_scalar: float = 1.0
    stripe_scalar: float = 1.0

    def part(self, name: str, lod: int = 0) -> Part:
        for p in self.lods[lod]:
            if p.name == name:
                return p
        raise KeyError(name)


# =========================================================================== small helpers


def _outward(m: Mesh) -> Mesh:
    """Closed primitive: make sure its faces point out."""
    return m.flipped() if m.signed_volume() < 0 else m


def _axes(src: str) -> np.ndarray:
    """A rotation taking a primitive built along (a, b, c) to the world axes named in ``src``.

    ``_axes("zxy")`` maps the builder's x to world z, y to world x, z to world y.
    """
    m = np.zeros((4, 4))
    m[3, 3] = 1.0
    for col, ax in enumerate(src):
        m["xyz".index(ax), col] = 1.0
    if np.linalg.det(m[:3, :3]) < 0:
        raise ValueError(f"_axes({src!r}) mirrors")
    return m


ALONG_X = mg.rot_y(PI / 2)  # builder +z -> world +x (a lathe "up")
ALONG_Y = mg.rot_x(-PI / 2)  # builder +z -> world +y
ALONG_MY = mg.rot_x(PI / 2)  # builder +z -> world -y


def _super_ring(n: int, rx: float, ry: float, xc: float, z: float, power: float = 2.0, yc: float = 0.0):
    a = PI + 2.0 * PI * np.arange(n) / n  # start at the keel, counter-clockwise seen from +z
    c, s = np.cos(a), np.sin(a)
    e = 2.0 / power
    x = xc + rx * np.sign(c) * np.abs(c) ** e
    y = yc + ry * np.sign(s) * np.abs(s) ** e
    return np.column_stack([x, y, np.full(n, z)])


def _ellipsoid(rx, ry, rz, center, n_seg=16, n_ring=8, mat=0, rect=(0.0, 0.0, 1.0, 1.0)) -> Mesh:
    prof = [(-math.cos(PI * i / n_ring), math.sin(PI * i / n_ring)) for i in range(n_ring + 1)]
    prof[0] = (-1.0, 0.0)
    prof[-1] = (1.0, 0.0)
    m = mg.lathe(prof, n_seg, mat, rect=rect)
    return m.transform(mg.translate(*center) @ mg.scale(rx, ry, rz))


def _hexagon_section(span_y, z_le, chord, thick, x_off=0.0):
    """A flat-sided airfoil ring (6 points) at span ``span_y``; in the (x, z) plane."""
    z_te = z_le - chord
    t2 = thick / 2
    pts = [
        (x_off, z_le),
        (x_off + t2, z_le - 0.22 * chord),
        (x_off + t2 * 0.8, z_le - 0.70 * chord),
        (x_off, z_te),
        (x_off - t2 * 0.8, z_le - 0.70 * chord),
        (x_off - t2, z_le - 0.22 * chord),
    ]
    return np.array([(x, span_y, z) for x, z in pts])


def _shade(meshes: Sequence[Mesh], crease: float) -> Mesh:
    return Mesh.concat([m.shade(crease) for m in meshes])


# =========================================================================== textures

_M32 = np.uint64(0xFFFFFFFF)


def _hash(*coords, seed: int = 0) -> np.ndarray:
    """Deterministic integer hash of integer grids -> uint32 values (no random generator)."""
    h = np.uint64(seed * 0x9E3779B1 + 0x7F4A7C15) & _M32
    for k, c in enumerate(coords):
        c = np.asarray(c).astype(np.int64).astype(np.uint64) & _M32
        h = (h ^ ((c * np.uint64(0x85EBCA6B + 0x1000193 * k)) & _M32)) & _M32
        h = ((h ^ (h >> np.uint64(15))) * np.uint64(0x2C1B3C6D)) & _M32
        h = ((h ^ (h >> np.uint64(12))) * np.uint64(0x297A2D39)) & _M32
        h = (h ^ (h >> np.uint64(15))) & _M32
    return h.astype(np.uint32)


def _ramp(n: int, c0, c1) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    c = np.asarray(c0, float) * (1 - t) + np.asarray(c1, float) * t
    return np.round(c).astype(np.uint8)


def _palette(ranges: dict[int, np.ndarray]) -> np.ndarray:
    pal = np.zeros((256, 4), np.uint8)
    pal[:, 3] = 255
    for start, cols in ranges.items():
        pal[start : start + len(cols), :3] = cols
    return pal


# palette layout shared by every hull texture
P_PLATE, P_PLATE_DARK, P_LINE, P_STRIPE, P_STRIPE_EDGE, P_HAZARD, P_VENT, P_MARK = (
    0,
    32,
    48,
    64,
    80,
    96,
    112,
    128,
)


def hull_texture(name: str, size: int, tint, seed: int, cell: int = 32) -> Texture:
    """Paletted hull plating: panels, panel lines, rivets, two stripe bands and one ring band.

    Palette entries of the plating take the base team colour (team effect 0), the stripe
    bands take the stripe colour (team effect 1); lines, vents and markings keep their own.
    """
    tint = np.asarray(tint, float)
    pal = _palette(
        {
            P_PLATE: _ramp(32, tint * 0.70, np.minimum(255, tint * 1.0)),
            P_PLATE_DARK: _ramp(16, tint * 0.50, tint * 0.64),
            P_LINE: _ramp(16, (38, 40, 44), (70, 72, 78)),
            P_STRIPE: _ramp(16, (170, 170, 170), (235, 235, 235)),
            P_STRIPE_EDGE: _ramp(16, (50, 50, 54), (80, 80, 86)),
            P_HAZARD: np.concatenate(
                [_ramp(8, (200, 160, 30), (235, 190, 50)), _ramp(8, (24, 24, 24), (40, 40, 40))]
            ),
            P_VENT: _ramp(16, (30, 32, 36), (75, 78, 84)),
            P_MARK: _ramp(16, (215, 215, 210), (250, 250, 245)),
        }
    )
    team0 = np.zeros(256, np.uint8)
    team0[P_PLATE : P_PLATE + 32] = 150
    team0[P_PLATE_DARK : P_PLATE_DARK + 16] = 110
    team0[P_LINE : P_LINE + 16] = 40
    team1 = np.zeros(256, np.uint8)
    team1[P_STRIPE : P_STRIPE + 16] = 255
    team1[P_STRIPE_EDGE : P_STRIPE_EDGE + 16] = 70

    n = size
    yy, xx = np.mgrid[0:n, 0:n]
    # panels: a grid of cells, each cut in two (horizontally or vertically) by its hash
    cx, cy = xx // cell, yy // cell
    h = _hash(cx, cy, seed=seed)
    split_v = (h & 1) == 1
    frac = (cell // 4 + (h >> 1) % (cell // 2)).astype(np.int64)
    lx, ly = xx % cell, yy % cell
    sub = np.where(split_v, lx >= frac, ly >= frac).astype(np.int64)
    h2 = _hash(cx, cy, sub, seed=seed + 1)
    shade = (h2 % 24).astype(np.int64) + 4
    img = (P_PLATE + shade).astype(np.int64)
    dark = (h2 >> 8) % 7 == 0
    img = np.where(dark, P_PLATE_DARK + (h2 % 16).astype(np.int64), img)
    # fine noise within panels (a few shades), keeps them from looking flat
    noise = (_hash(xx, yy, seed=seed + 2) % 3).astype(np.int64) - 1
    img = np.clip(img + noise * (img < P_PLATE_DARK), 0, 255)
    # panel lines: cell borders and the cut
    line = (lx == 0) | (ly == 0) | np.where(split_v, lx == frac, ly == frac)
    img = np.where(line, P_LINE + 4 + (_hash(xx, yy, seed=seed + 3) % 6).astype(np.int64), img)
    # rivets along cell borders
    rivet = ((lx == 2) | (ly == 2)) & (((xx + yy) % 6) == 0) & ((h >> 5) % 3 == 0)
    img = np.where(rivet, P_LINE + 12, img)
    # vents: a few cells get slotted grilles
    vent = ((h >> 9) % 11 == 0) & (lx > 4) & (lx < cell - 4) & (ly > 6) & (ly < cell - 6)
    img = np.where(vent, np.where(ly % 4 < 2, P_VENT + 2, P_VENT + 10), img)
    # two stripe bands (rows) and a ring band (columns)
    v = (yy + 0.5) / n
    u = (xx + 0.5) / n

    def band(coord, lo, hi, edge):
        inside = (coord >= lo) & (coord < hi)
        rim = inside & ((coord < lo + edge) | (coord >= hi - edge))
        return inside, rim

    edge = 1.5 / n
    for lo, hi in ((0.22, 0.30), (0.70, 0.78)):
        inside, rim = band(v, lo, hi, edge)
        img = np.where(
            inside, P_STRIPE + 4 + (_hash(xx // 8, yy // 8, seed=seed + 5) % 8).astype(np.int64), img
        )
        img = np.where(rim, P_STRIPE_EDGE + 6, img)
    inside, rim = band(u, 0.30, 0.355, edge)
    img = np.where(inside, P_STRIPE + 10, img)
    img = np.where(rim, P_STRIPE_EDGE + 6, img)
    # hazard chevrons near one corner, white markings (ship number dashes)
    hz = (u > 0.86) & (u < 0.97) & (v > 0.05) & (v < 0.11)
    img = np.where(hz, np.where(((xx + yy) // 4) % 2 == 0, P_HAZARD + 5, P_HAZARD + 12), img)
    mk = (u > 0.52) & (u < 0.66) & (v > 0.46) & (v < 0.53) & (((xx * 8) // n) % 2 == 0)
    img = np.where(mk, P_MARK + 10, img)
    return Texture(name, img.astype(np.uint8), pal, team0, team1)


def trim_texture(name: str, size: int = 128, seed: int = 7) -> Texture:
    """Dark gunmetal with machined grooves and bolt heads; no team colour."""
    pal = _palette(
        {0: _ramp(64, (28, 30, 34), (120, 124, 132)), 64: _ramp(16, (200, 160, 30), (240, 200, 60))}
    )
    yy, xx = np.mgrid[0:size, 0:size]
    base = 26 + (_hash(xx // 16, yy // 16, seed=seed) % 14).astype(np.int64)
    groove = (yy % 16 == 0) | (xx % 32 == 0)
    img = np.where(groove, 6, base)
    hi = (yy % 16 == 1) | (xx % 32 == 1)
    img = np.where(hi, 50, img)
    bolt = ((xx % 32 - 5) ** 2 + (yy % 16 - 8) ** 2) <= 2
    img = np.where(bolt, 58, img)
    img = img + ((_hash(xx, yy, seed=seed + 1) % 3).astype(np.int64) - 1)
    return Texture(name, np.clip(img, 0, 79).astype(np.uint8), pal)


def glow_texture(
    name: str, size: int = 64, hot=(255, 250, 235), mid=(120, 190, 255), cold=(20, 50, 120)
) -> Texture:
    """Engine glow: radial, white-hot centre through the engine colour to a dark rim."""
    pal = _palette({0: np.concatenate([_ramp(128, cold, mid), _ramp(128, mid, hot)])})
    yy, xx = np.mgrid[0:size, 0:size]
    r = np.sqrt(((xx + 0.5) / size - 0.5) ** 2 + ((yy + 0.5) / size - 0.5) ** 2) * 2.0
    val = np.clip(1.0 - r, 0.0, 1.0) ** 0.7
    ring = np.abs(r - 0.55) < 0.04
    img = np.round(val * 255).astype(np.int64)
    img = np.where(ring, np.maximum(img - 40, 0), img)
    return Texture(name, img.astype(np.uint8), pal)


def lights_texture(name: str, size: int = 64, seed: int = 3) -> Texture:
    """Rows of lit windows on a dark band (self-illuminated strips)."""
    pal = _palette({0: _ramp(16, (10, 12, 18), (40, 44, 56)), 16: _ramp(16, (200, 170, 90), (255, 245, 200))})
    yy, xx = np.mgrid[0:size, 0:size]
    win = (xx % 8 >= 2) & (xx % 8 <= 5) & (yy % 16 >= 5) & (yy % 16 <= 10)
    lit = (_hash(xx // 8, yy // 16, seed=seed) % 5) != 0
    img = np.where(win & lit, 16 + 6 + (_hash(xx // 8, yy // 16, seed=seed + 1) % 10).astype(np.int64), 3)
    img = np.where(win & ~lit, 9, img)
    return Texture(name, img.astype(np.uint8), pal)


def panel_texture(name: str, size: int = 64) -> Texture:
    """Solar cells: deep blue squares in a silver frame."""
    pal = _palette(
        {0: _ramp(16, (12, 20, 60), (40, 70, 150)), 16: _ramp(16, (120, 125, 135), (210, 215, 225))}
    )
    yy, xx = np.mgrid[0:size, 0:size]
    grid = (xx % 8 == 0) | (yy % 8 == 0)
    cellv = ((xx % 8) + (7 - yy % 8)) // 2
    img = np.where(grid, 16 + 8, 3 + cellv)
    frame = (xx < 2) | (yy < 2) | (xx >= size - 2) | (yy >= size - 2)
    img = np.where(frame, 16 + 14, img)
    return Texture(name, img.astype(np.uint8), pal)


def glass_texture(name: str, size: int = 64) -> Texture:
    """Cockpit glass (RGBA): tinted, see-through panes with a streak of reflection, opaque frame bars."""
    yy, xx = np.mgrid[0:size, 0:size]
    u = (xx + 0.5) / size
    v = (yy + 0.5) / size
    rgba = np.zeros((size, size, 4), np.float64)
    rgba[..., 0] = 40 + 60 * v
    rgba[..., 1] = 90 + 80 * v
    rgba[..., 2] = 150 + 90 * v
    rgba[..., 3] = 120 + 60 * v
    streak = np.exp(-(((u + 0.6 * v) % 1.0 - 0.55) ** 2) / 0.004)
    rgba[..., :3] += streak[..., None] * 120
    rgba[..., 3] += streak * 60
    bars = (np.abs(v - 0.5) < 0.03) | (np.abs((u * 4) % 1.0 - 0.5) > 0.47)
    rgba[bars] = (46, 48, 54, 255)
    return Texture(name, np.clip(np.round(rgba), 0, 255).astype(np.uint8))


def emblem_texture(name: str, size: int = 64) -> Texture:
    """Squadron emblem decal (RGBA with alpha): a ring and a chevron, painted in the stripe colour.

    Team effect 1 is per pixel here (RGBA LIF): full on the painted shape, none on its outline.
    """
    yy, xx = np.mgrid[0:size, 0:size]
    px = (xx + 0.5) / size * 2 - 1
    py = (yy + 0.5) / size * 2 - 1
    r = np.sqrt(px**2 + py**2)
    ring = (r > 0.78) & (r < 0.92)
    chevron = (np.abs(py - 0.55 * np.abs(px) + 0.15) < 0.16) & (np.abs(px) < 0.62)
    star = np.abs(px) + np.abs(py + 0.42) < 0.2
    shape = ring | chevron | star
    # 1-pixel dark outline around the shape
    pad = np.pad(shape, 1)
    grown = pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:] | shape
    outline = grown & ~shape
    rgba = np.zeros((size, size, 4), np.uint8)
    rgba[shape] = (230, 230, 230, 255)
    rgba[outline] = (20, 20, 24, 220)
    team1 = np.where(shape, 255, 0).astype(np.uint8)
    return Texture(name, rgba, None, None, team1)


# =========================================================================== materials

M_HULL, M_PLATE, M_TRIM, M_GLOW, M_GLASS, M_DECAL, M_LIGHTS, M_PANEL, M_METAL = range(9)


def _materials(prefix: str, with_glass: bool, with_decal: bool, with_lights: bool, with_panel: bool = False):
    """The material table in slot order M_HULL..M_METAL; a mesh writes only the slots it uses."""
    team = BASE_TEAM | STRIPE_TEAM
    mats = [
        Material(f"{prefix}Hull", SMOOTH | team, "Hull"),
        Material(f"{prefix}Plate", FLAT | team, "Hull"),
        Material(f"{prefix}Trim", FLAT, "Trim", diffuse=(200, 200, 205), specular=(160, 160, 170)),
        Material(f"{prefix}Engine", SMOOTH | SELF_ILLUM, "Glow", ambient=(255, 255, 255), specular=(0, 0, 0)),
        Material(
            f"{prefix}Glass", SMOOTH | TWO_SIDED, "Glass" if with_glass else None, specular=(255, 255, 255)
        ),
        Material(f"{prefix}Decal", FLAT | STRIPE_TEAM, "Emblem" if with_decal else None),
        Material(
            f"{prefix}Lights", FLAT | SELF_ILLUM, "Lights" if with_lights else None, ambient=(255, 255, 255)
        ),
        Material(f"{prefix}Panel", FLAT, "Panel" if with_panel else None, specular=(200, 200, 230)),
        Material(f"{prefix}Metal", SMOOTH, "Trim", diffuse=(200, 200, 205), specular=(170, 170, 180)),
    ]
    return mats


# =========================================================================== 1. Kestrel, fighter

K_FOLD = 1.42  # radians the wings swing up to fold
K_ANHEDRAL = 0.06


def _kestrel_wing(detail: int) -> Mesh:
    """The right wing (+y) in its hinge frame: swept, flat-faceted, with a wingtip cannon and a decal."""
    stations = [(0.0, 3.6, 8.6, 0.56), (1.3, 2.7, 7.4, 0.50), (6.9, -1.1, 3.5, 0.24), (7.6, -1.6, 2.8, 0.18)]
    rings = [_hexagon_section(y, zl, c, t) for y, zl, c, t in stations]
    wing = _outward(mg.loft(rings, M_PLATE))
    wing = mg.box_uv(wing)
    seg = 12 if detail == 0 else 7
    pod = mg.lathe([(-4.4, 0.0), (-4.2, 0.22), (0.8, 0.3), (1.9, 0.2), (2.3, 0.0)], seg, M_METAL)
    barrel = mg.cylinder(0.085, 1.8, 4.6, 6, M_METAL)
    pod = pod.transform(mg.translate(0.0, 7.75, 0.0))
    barrel = barrel.transform(mg.translate(0.0, 7.75, 0.0))
    # decal on the upper surface: top x of the wing is linear in span between stations 1 and 2
    y0, y1 = 3.3, 5.5

    def top(y):
        t = 0.50 + (0.24 - 0.50) * (y - 1.3) / (6.9 - 1.3)
        return t / 2 * 0.8 + 0.015

    zc = lambda y: 2.7 + (-1.1 - 2.7) * (y - 1.3) / 5.6 - 0.45 * (7.4 + (3.5 - 7.4) * (y - 1.3) / 5.6)  # noqa: E731
    decal = mg.quad(
        [
            (top(y0), y0, zc(y0) - 1.1),
            (top(y1), y1, zc(y1) - 1.1),
            (top(y1), y1, zc(y1) + 1.1),
            (top(y0), y0, zc(y0) + 1.1),
        ],
        M_DECAL,
    )
    # quad corners go (y0,z-) (y1,z-) (y1,z+) (y0,z+): make sure it faces up (+x)
    if decal.face_normals()[0, 0] < 0:
        decal = decal.flipped()
    return Mesh.concat([wing.shade(22.0), _shade([pod, barrel], 40.0), decal.shade(0.0)])


def _kestrel_body(detail: int) -> Mesh:
    n = 20 if detail == 0 else 12
    st = [
        (-10.4, 0.95, 1.30, 0.15),
        (-9.6, 1.15, 1.55, 0.18),
        (-6.0, 1.30, 1.75, 0.22),
        (-1.0, 1.36, 1.72, 0.25),
        (3.0, 1.26, 1.48, 0.25),
        (6.5, 0.98, 1.08, 0.15),
        (9.4, 0.62, 0.64, 0.0),
        (11.6, 0.30, 0.30, -0.14),
    ]
    rings = [_super_ring(n, rx, ry, xc, z, power=2.6) for z, rx, ry, xc in st]
    rings.append(np.array([[-0.2, 0.0, 12.9]]))
    body = _outward(mg.loft(rings, M_HULL, cap_end=False))
    body = mg.box_uv(body)
    parts = [body.shade(38.0)]
    # cockpit canopy and its frame
    canopy = _ellipsoid(
        0.78, 0.78, 3.1, (1.05, 0.0, 4.0), n_seg=n, n_ring=10 if detail == 0 else 6, mat=M_GLASS
    )
    parts.append(canopy.shade(60.0))
    sill = _ellipsoid(0.5, 0.92, 3.5, (0.95, 0.0, 3.85), n_seg=n, n_ring=8 if detail == 0 else 5, mat=M_METAL)
    parts.append(sill.shade(50.0))
    # twin engines: nozzle bells, glowing cores
    seg = 14 if detail == 0 else 8
    for y in (0.78, -0.78):
        bell = mg.lathe(
            [(-9.6, 0.58), (-10.6, 0.60), (-11.5, 0.72)], seg, M_METAL, cap_start=False, cap_end=False
        )
        inner = mg.lathe(
            [(-9.6, 0.52), (-11.45, 0.66)], seg, M_METAL, cap_start=False, cap_end=False
        ).flipped()
        lip = mg.lathe([(-11.5, 0.72), (-11.5, 0.66)], seg, M_METAL, cap_start=False, cap_end=False)
        core = mg.cylinder(0.56, -10.9, -9.7, seg, M_GLOW, cap_end=False)
        engine = Mesh.concat([bell, inner, lip]).transform(mg.translate(0.2, y, 0.0))
        parts.append(engine.shade(40.0))
        parts.append(core.transform(mg.translate(0.2, y, 0.0)).shade(80.0))
    # intakes under the wing roots
    for y in (1.45, -1.45):
        intake = mg.box(0.75, 0.55, 3.6, (-0.55, y, 1.2), M_TRIM, bevel=0.12)
        mouth = mg.quad(
            [
                (-0.25, y - 0.22, 3.02),
                (-0.25, y + 0.22, 3.02),
                (-0.85, y + 0.22, 3.02),
                (-0.85, y - 0.22, 3.02),
            ],
            M_TRIM,
        )
        if mouth.face_normals()[0, 2] < 0:
            mouth = mouth.flipped()
        parts += [intake.shade(30.0), mouth.shade(0.0)]
    # twin canted tail fins (flat)
    for side in (1, -1):
        outline = np.array([(-10.3, 0.0), (-6.2, 0.0), (-8.4, 2.5), (-10.6, 2.7)])  # (z, x) counter-clockwise
        fin = _outward(mg.prism(outline, -0.07, 0.07, M_PLATE)).transform(_axes("zxy"))
        fin = mg.box_uv(fin)
        fin = fin.transform(mg.translate(1.05, 0.55 * side, 0.0) @ mg.rot_z(0.25 * side))
        parts.append(fin.shade(20.0))
    # nose probe
    probe = mg.cylinder(0.05, 12.6, 14.2, 6, M_METAL).transform(mg.translate(-0.2, 0.0, 0.0))
    parts.append(probe.shade(45.0))
    return Mesh.concat(parts)


def build_kestrel() -> ShipModel:
    lods = []
    for detail in (0, 1):
        wing_r = _kestrel_wing(detail)
        wing_l = wing_r.mirrored(1)
        lods.append(
            [
                Part("Kestrel", _kestrel_body(detail)),
                Part("Wing(1)", wing_r, Pose((0.25, 1.42, -2.0), (0.0, K_ANHEDRAL, 0.0)), "Kestrel"),
                Part("Wing(2)", wing_l, Pose((0.25, -1.42, -2.0), (0.0, -K_ANHEDRAL, 0.0)), "Kestrel"),
            ]
        )
    r1 = lods[0][1].rest
    r2 = lods[0][2].rest
    f1 = r1.moved(dp=-(K_FOLD + K_ANHEDRAL))  # right wing swings up: p towards negative
    f2 = r2.moved(dp=+(K_FOLD + K_ANHEDRAL))

    def half(a: Pose, b: Pose, s: float) -> Pose:
        return Pose(a.t, tuple(x + (y - x) * s for x, y in zip(a.hpb, b.hpb)))

    clips = [
        Clip("Wings_Open", 45, {"Wing(1)": [Key(0, f1), Key(45, r1)], "Wing(2)": [Key(0, f2), Key(45, r2)]}),
        Clip("Wings_Close", 45, {"Wing(1)": [Key(0, r1), Key(45, f1)], "Wing(2)": [Key(0, r2), Key(45, f2)]}),
        # damaged: the left wing's actuator stutters (opens, slips back, jerks on) while the right one is fine
        Clip(
            "Wings_Open_Damaged",
            70,
            {
                "Wing(1)": [Key(0, f1), Key(52, r1), Key(70, r1)],
                "Wing(2)": [
                    Key(0, f2),
                    Key(14, half(f2, r2, 0.38)),
                    Key(19, half(f2, r2, 0.24)),
                    Key(34, half(f2, r2, 0.66)),
                    Key(38, half(f2, r2, 0.55)),
                    Key(58, half(f2, r2, 1.04), (0.0, 0.0, 0.0)),
                    Key(70, r2),
                ],
            },
        ),
        Clip(
            "Wings_Close_Damaged",
            60,
            {
                "Wing(1)": [Key(0, r1), Key(45, f1), Key(60, f1)],
                "Wing(2)": [
                    Key(0, r2),
                    Key(8, r2),
                    Key(22, half(r2, f2, 0.5)),
                    Key(36, half(r2, f2, 0.52)),
                    Key(41, half(r2, f2, 0.9)),
                    Key(44, half(r2, f2, 0.84)),
                    Key(60, f2),
                ],
            },
        ),
    ]
    shp = [
        "; Kestrel.shp - madview demo fleet (original content, not Homeworld data)",
        "; Light interceptor. Its wings fold up to fit the carrier's hangar.",
        "[Kestrel]",
        "; ---- stats ----",
        "maxhealth 350",
        "maxvelocity 1100",
        "thrusterMaxVelocity 700",
        "accelerationAngle 12",
        "mass 55",
        "buildCost 70",
        "buildTime 12",
        "groupSize 5",
        "",
        "; ---- geometry ----",
        "LODFile Kestrel.lod",
        "",
        "; ---- mesh animations ----",
        "BindAnimations TRUE",
        "MadDockAnims 1, Wings_Open, 1, Wings_Close, 1, Wings_Open_Damaged, 1, Wings_Close_Damaged",
        "madWingOpenDamagedHealthThreshold 0.5",
        "; built in a hangar: wings folded (paused at the start of Wings_Open)",
        "MadStartInfo 0 , Wings_Open , 1 , Wings_Open",
    ]
    textures = [
        hull_texture("Hull", 128, (205, 208, 215), seed=11, cell=32),
        trim_texture("Trim", 64, seed=12),
        glow_texture("Glow", 64, mid=(255, 150, 70), cold=(90, 20, 10)),
        glass_texture("Glass", 64),
        emblem_texture("Emblem", 64),
    ]
    return ShipModel(
        "Kestrel",
        lods,
        _materials("Kestrel", True, True, False),
        textures,
        clips,
        shp,
        lod_ranges=[(0.0, 1200.0), (1200.0, 3500.0)],
    )


# =========================================================================== 2. Halberd, frigate


def _hull_ring(z, bot, top, w, wt, wb, ls, us):
    """An eight-sided hull section (keel, lower and upper shoulders, deck), counter-clockwise from +z."""
    pts = [(bot, -wb), (ls, -w), (us, -w), (top, -wt), (top, wt), (us, w), (ls, w), (bot, wb)]
    return np.array([(x, y, z) for x, y in pts], np.float64)


def _side_decal(y: float, x0: float, x1: float, z0: float, z1: float, facing: int) -> Mesh:
    """An emblem quad on a vertical hull side at ``y``, facing +y (1) or -y (-1)."""
    q = mg.quad([(x0, y, z0), (x0, y, z1), (x1, y, z1), (x1, y, z0)], M_DECAL)
    if q.face_normals()[0, 1] * facing < 0:
        q = q.flipped()
    return q


def _halberd_hull(detail: int) -> Mesh:
    st = [
        (-80.0, -8.0, 9.0, 13.0, 7.0, 6.0, -3.0, 4.0),
        (-74.0, -10.0, 11.0, 15.0, 8.0, 7.0, -4.0, 5.0),
        (20.0, -10.0, 11.0, 15.0, 8.0, 7.0, -4.0, 5.0),
        (50.0, -8.0, 9.0, 11.0, 6.0, 5.0, -3.0, 4.0),
        (72.0, -4.5, 5.5, 5.0, 2.5, 2.0, -1.5, 2.5),
        (80.0, -2.0, 3.0, 2.0, 1.0, 0.8, -0.5, 1.2),
    ]
    hull = _outward(mg.loft([_hull_ring(*r) for r in st], M_PLATE))
    hull = mg.box_uv(hull)
    parts = [hull.shade(20.0)]
    plates = [
        mg.box(2.8, 18.0, 20.0, (12.4, 0.0, -18.0), M_PLATE, bevel=1.5),  # barbette of the rear turret
        mg.box(4.5, 16.0, 30.0, (13.25, 0.0, -51.0), M_PLATE, bevel=1.2),  # deckhouse
        mg.box(4.0, 11.0, 16.0, (17.5, 0.0, -52.0), M_PLATE, bevel=1.0),  # bridge
    ]
    parts += [mg.box_uv(b).shade(25.0) for b in plates]
    trim = [
        mg.box(6.0, 3.5, 45.0, (0.0, 16.2, -27.5), M_TRIM, bevel=1.0),  # sponsons
        mg.box(6.0, 3.5, 45.0, (0.0, -16.2, -27.5), M_TRIM, bevel=1.0),
        mg.box(2.5, 5.0, 40.0, (-11.0, 0.0, -50.0), M_TRIM, bevel=0.8),  # keel
        mg.box(1.2, 9.0, 1.2, (28.0, 0.0, -54.0), M_TRIM),  # mast yard
        mg.box(1.6, 3.0, 5.0, (13.8, 0.0, -62.0), M_TRIM, bevel=0.4),  # sensor house
    ]
    parts += [t.shade(30.0) for t in trim]
    seg = 10 if detail == 0 else 6
    mast = mg.cylinder(0.45, 19.5, 31.0, seg, M_METAL).transform(mg.translate(0.0, 0.0, -54.0) @ ALONG_X)
    dome = _ellipsoid(1.4, 1.4, 1.4, (31.6, 0.0, -54.0), n_seg=seg + 2, n_ring=6, mat=M_METAL)
    parts += [mast.shade(45.0), dome.shade(60.0)]
    # the halberd's blade: a ram spike at the prow
    outline = np.array(
        [(-4.0, 74.0), (-6.5, 84.0), (-1.2, 92.0), (0.0, 101.0), (1.2, 92.0), (6.5, 84.0), (4.0, 74.0)]
    )
    blade = _outward(mg.prism(outline[::-1], -0.8, 0.8, M_TRIM))  # outline in (y, z), thickness along x
    blade = blade.transform(mg.translate(-1.0, 0.0, 0.0) @ _axes("yzx"))
    parts.append(mg.box_uv(blade).shade(20.0))
    # engines: three bells with glowing cores
    seg = 16 if detail == 0 else 8
    for (x, y), r in (((1.5, 0.0), 3.8), ((-2.5, 8.2), 3.0), ((-2.5, -8.2), 3.0)):
        bell = mg.lathe(
            [(-79.0, r), (-83.0, r * 1.02), (-86.5, r * 1.22)], seg, M_METAL, cap_start=False, cap_end=False
        )
        inner = mg.lathe(
            [(-79.0, r * 0.9), (-86.3, r * 1.12)], seg, M_METAL, cap_start=False, cap_end=False
        ).flipped()
        lip = mg.lathe([(-86.5, r * 1.22), (-86.5, r * 1.12)], seg, M_METAL, cap_start=False, cap_end=False)
        core = mg.cylinder(r * 0.92, -84.0, -79.5, seg, M_GLOW, cap_end=False)
        tr = mg.translate(x, y, 0.0)
        parts += [Mesh.concat([bell, inner, lip]).transform(tr).shade(40.0), core.transform(tr).shade(80.0)]
    # lit windows: bridge front, sponson portholes
    lights = [
        mg.quad(
            [(16.6, -4.5, -43.95), (16.6, 4.5, -43.95), (18.7, 4.5, -43.95), (18.7, -4.5, -43.95)], M_LIGHTS
        ),
        mg.quad([(0.8, 17.96, -48.0), (0.8, 17.96, -8.0), (2.2, 17.96, -8.0), (2.2, 17.96, -48.0)], M_LIGHTS),
        mg.quad(
            [(0.8, -17.96, -48.0), (2.2, -17.96, -48.0), (2.2, -17.96, -8.0), (0.8, -17.96, -8.0)], M_LIGHTS
        ),
    ]
    want = [(0, 0, 1), (0, 1, 0), (0, -1, 0)]
    for q, w in zip(lights, want):
        q = q if np.dot(q.face_normals()[0], w) > 0 else q.flipped()
        parts.append(q.shade(0.0))
    # emblems on both flanks, forward of the sponsons
    parts.append(_side_decal(15.05, -3.0, 4.0, 2.0, 9.0, 1).shade(0.0))
    parts.append(_side_decal(-15.05, -3.0, 4.0, 2.0, 9.0, -1).shade(0.0))
    return Mesh.concat(parts)


def _turret_ring(detail: int) -> Mesh:
    seg = 24 if detail == 0 else 12
    ring = mg.lathe([(-3.5, 5.0), (0.3, 5.0), (0.8, 4.6)], seg, M_METAL, cap_start=True, cap_end=True)
    return ring.transform(ALONG_X).shade(40.0)


def _turret_body(detail: int) -> Mesh:
    outline = [
        (4.2, -2.2),
        (4.2, 2.2),
        (2.0, 3.4),
        (-3.2, 3.4),
        (-4.0, 2.6),
        (-4.0, -2.6),
        (-3.2, -3.4),
        (2.0, -3.4),
    ]
    bottom = np.array([(0.0, y, z) for z, y in outline])
    top = np.array([(2.8, y * 0.82, z * 0.88 - 0.3) for z, y in outline])
    body = mg.box_uv(_outward(mg.loft([bottom, top], M_PLATE)))
    parts = [body.shade(25.0)]
    parts.append(mg.box(1.9, 4.4, 1.2, (1.35, 0.0, 4.0), M_TRIM, bevel=0.3).shade(30.0))  # mantlet
    if detail == 0:
        parts.append(mg.box(0.7, 1.4, 1.8, (3.1, 1.3, -2.0), M_TRIM, bevel=0.2).shade(30.0))  # sight
        parts.append(mg.box(0.3, 3.0, 0.6, (2.9, 0.0, -3.1), M_TRIM).shade(30.0))  # vent
    return Mesh.concat(parts)


def _barrel(detail: int) -> Mesh:
    seg = 10 if detail == 0 else 6
    tube = mg.cylinder(0.42, -2.0, 8.6, seg, M_METAL)
    sleeve = mg.cylinder(0.62, -0.6, 1.6, seg, M_METAL)
    brake = mg.lathe(
        [(8.2, 0.0), (8.2, 0.64), (9.5, 0.64), (9.5, 0.0)], seg, M_METAL, cap_start=False, cap_end=False
    )
    return _shade([tube, sleeve, brake], 40.0)


H_SCALE = 1.5  # turret assemblies are modelled at unit scale and sized here
H_DROP = 3.0 * H_SCALE  # how far the turret rings sink into the hull when closed
H_RETRACT = 5.5 * H_SCALE  # how far the barrels slide back


def build_halberd() -> ShipModel:
    rings = [
        ("TurretRing(1)", Pose((11.0, 0.0, 12.0)), -H_DROP),
        ("TurretRing(2)", Pose((13.8, 0.0, -18.0)), -H_DROP),
        ("TurretRing(3)", Pose((-10.0, 0.0, -5.0), (0.0, PI, 0.0)), +H_DROP),  # ventral, upside down
    ]
    lods = []
    for detail in (0, 1):
        parts = [Part("Halberd", _halberd_hull(detail))]
        sc = mg.scale(H_SCALE)
        ring_mesh, body_mesh, barrel_mesh = (
            f(detail).transform(sc) for f in (_turret_ring, _turret_body, _barrel)
        )
        for k, (rname, rpose, _drop) in enumerate(rings):
            n = k + 1
            inst = k > 0
            parts.append(Part(rname, ring_mesh, rpose, "Halberd", "TurretRing(1)" if inst else None))
            parts.append(
                Part(
                    f"Turret({n})",
                    body_mesh,
                    Pose((0.8 * H_SCALE, 0.0, 0.0)),
                    rname,
                    "Turret(1)" if inst else None,
                )
            )
            for j, y in enumerate((1.2 * H_SCALE, -1.2 * H_SCALE)):
                b = 2 * k + j + 1
                parts.append(
                    Part(
                        f"Barrel({b})",
                        barrel_mesh,
                        Pose((1.35 * H_SCALE, y, 3.6 * H_SCALE)),
                        f"Turret({n})",
                        None if b == 1 else "Barrel(1)",
                    )
                )
        lods.append(parts)

    def rest(name):
        return next(p.rest for p in lods[0] if p.name == name)

    closed = {}
    for k, (rname, rpose, drop) in enumerate(rings):
        n = k + 1
        closed[rname] = rpose.moved(dx=drop)
        closed[f"Turret({n})"] = rest(f"Turret({n})").moved(dh=PI)
        for b in (2 * k + 1, 2 * k + 2):
            closed[f"Barrel({b})"] = rest(f"Barrel({b})").moved(dz=-H_RETRACT)
    opened = {n: rest(n) for n in closed}

    def mix(name, s):
        a, b = closed[name], opened[name]
        return Pose(
            tuple(x + (y - x) * s for x, y in zip(a.t, b.t)),
            tuple(x + (y - x) * s for x, y in zip(a.hpb, b.hpb)),
        )

    def stage(name, length, moves, start_closed):
        """Keys for one object: ``moves`` = [(frame, openness 0..1)], held at both ends."""
        first = 0.0 if start_closed else 1.0
        last = moves[-1][1] if moves else first
        pts = [(0, first), *moves, (length, last)]
        keys = []
        for f, sv in pts:
            if keys and keys[-1].frame == f:
                continue
            keys.append(Key(f, mix(name, sv)))
        return keys

    def gun_clip(name, length, plan, start_closed):
        keys = {}
        for k in range(3):
            n = k + 1
            ring_m, tur_m, bar_m = plan[k]
            keys[f"TurretRing({n})"] = stage(f"TurretRing({n})", length, ring_m, start_closed)
            keys[f"Turret({n})"] = stage(f"Turret({n})", length, tur_m, start_closed)
            for j, b in enumerate((2 * k + 1, 2 * k + 2)):
                keys[f"Barrel({b})"] = stage(
                    f"Barrel({b})", length, bar_m[j] if isinstance(bar_m[0], list) else bar_m, start_closed
                )
        return Clip(name, length, keys)

    # each entry: (ring moves, turret moves, barrel moves) with (frame, openness)
    normal_open = [
        ([(2, 0.0), (18, 1.0)], [(14, 0.0), (44, 1.0)], [(40, 0.0), (56, 1.0)]),
        ([(6, 0.0), (22, 1.0)], [(18, 0.0), (48, 1.0)], [(44, 0.0), (58, 1.0)]),
        ([(4, 0.0), (20, 1.0)], [(16, 0.0), (46, 1.0)], [(42, 0.0), (57, 1.0)]),
    ]
    normal_close = [
        ([(42, 1.0), (58, 0.0)], [(12, 1.0), (42, 0.0)], [(2, 1.0), (16, 0.0)]),
        ([(38, 1.0), (54, 0.0)], [(8, 1.0), (38, 0.0)], [(0, 1.0), (12, 0.0)]),
        ([(40, 1.0), (56, 0.0)], [(10, 1.0), (40, 0.0)], [(1, 1.0), (14, 0.0)]),
    ]
    # damaged: turret 2's training gear slips and the left barrel of turret 2 sticks, then jerks out
    damaged_open = [
        ([(4, 0.0), (24, 1.0)], [(20, 0.0), (54, 1.0)], [(50, 0.0), (66, 1.0)]),
        (
            [(6, 0.0), (14, 0.55), (17, 0.45), (30, 1.0)],
            [(26, 0.0), (40, 0.45), (44, 0.36), (52, 0.6), (55, 0.52), (70, 1.0)],
            [[(62, 0.0), (72, 1.0)], [(62, 0.0), (66, 0.35), (68, 0.25), (73, 0.6), (74, 0.55), (76, 1.0)]],
        ),
        ([(8, 0.0), (28, 1.0)], [(24, 0.0), (58, 1.0)], [(54, 0.0), (70, 1.0)]),
    ]
    damaged_close = [
        ([(42, 1.0), (58, 0.0)], [(12, 1.0), (42, 0.0)], [(2, 1.0), (16, 0.0)]),
        (
            [(46, 1.0), (50, 0.3), (52, 0.36), (58, 0.0)],
            [(10, 1.0), (24, 0.6), (28, 0.66), (36, 0.2), (44, 0.0)],
            [[(0, 1.0), (12, 0.0)], [(0, 1.0), (5, 0.55), (7, 0.62), (14, 0.0)]],
        ),
        ([(40, 1.0), (56, 0.0)], [(10, 1.0), (40, 0.0)], [(1, 1.0), (14, 0.0)]),
    ]
    clips = [
        gun_clip("Gun_Open", 60, normal_open, True),
        gun_clip("Gun_Close", 60, normal_close, False),
        gun_clip("Gun_Open_Damaged", 80, damaged_open, True),
        gun_clip("Gun_Close_Damaged", 60, damaged_close, False),
    ]
    shp = [
        "; Halberd.shp - madview demo fleet (original content, not Homeworld data)",
        "; Escort frigate: three twin turrets that rise out of the hull to fire.",
        "[Halberd]",
        "; ---- stats ----",
        "maxhealth 9000",
        "maxvelocity 420",
        "thrusterMaxVelocity 300",
        "mass 1400",
        "buildCost 600",
        "buildTime 45",
        "; how far it sees",
        "sightRange 5500",
        "",
        "; ---- geometry ----",
        "LODFile Halberd.lod",
        "",
        "; ---- mesh animations ----",
        "BindAnimations TRUE",
        "MadGunAnims 1, Gun_Open, 1, Gun_Close, 1, Gun_Open_Damaged, 1, Gun_Close_Damaged",
        "madGunOpenDamagedHealthThreshold 0.4",
        "; guns stowed until the frigate goes to battle stations",
        "MadStartInfo 1 , Gun_Open , 1 , Gun_Open",
    ]
    textures = [
        hull_texture("Hull", 256, (200, 196, 186), seed=21, cell=32),
        trim_texture("Trim", 128, seed=22),
        glow_texture("Glow", 64),
        lights_texture("Lights", 64, seed=23),
        emblem_texture("Emblem", 64),
    ]
    return ShipModel(
        "Halberd",
        lods,
        _materials("Halberd", False, True, True),
        textures,
        clips,
        shp,
        lod_ranges=[(0.0, 3000.0), (3000.0, 9000.0)],
    )


# =========================================================================== 3. Bastion, carrier


def _rr_ring(z, h, w, xc, r, n_corner=1, yc=0.0):
    """A chamfered-rectangle hull section (h tall along x, w wide along y) at ``z``."""
    o = mg.rounded_rect(h, w, r, n_corner)
    return np.column_stack([o[:, 0] + xc, o[:, 1] + yc, np.full(len(o), z)])


def _facing(m: Mesh, direction) -> Mesh:
    """Flip an open surface so that its faces point (on average) along ``direction``."""
    d = np.asarray(direction, float)
    return m if float(np.sum(m.face_normals() @ d * m.face_areas())) >= 0 else m.flipped()


B_BOW = 180.0
B_BAY = (26.0, 46.0, -7.0, 3.0)  # bay opening: height, width, centre x, corner chamfer
B_BAY_DEPTH = 75.0


def _bastion_hull(detail: int) -> Mesh:
    st = [
        (-200.0, 40.0, 70.0, 2.0, 8.0),
        (-190.0, 54.0, 86.0, 0.0, 10.0),
        (110.0, 54.0, 86.0, 0.0, 10.0),
        (160.0, 48.0, 78.0, -2.0, 9.0),
        (B_BOW, 42.0, 68.0, -4.0, 8.0),
    ]
    rings = [_rr_ring(*r) for r in st]
    hull = mg.box_uv(mg.loft(rings, M_PLATE, cap_start=True, cap_end=False))
    if float(np.sum(hull.face_normals()[:, 0] * hull.face_areas() * (hull.tri_centres()[:, 0] > 0))) < 0:
        hull = hull.flipped()
    parts = [hull.shade(20.0)]
    bh, bw, bx, br = B_BAY
    inner = _rr_ring(B_BOW, bh, bw, bx, br)
    frame = mg.box_uv(
        _facing(mg.loft([rings[-1], inner], M_PLATE, cap_start=False, cap_end=False), (0, 0, 1))
    )
    parts.append(frame.shade(20.0))
    back = inner.copy()
    back[:, 2] = B_BOW - B_BAY_DEPTH
    bay = mg.loft([inner, back], M_TRIM, cap_start=False, cap_end=True)
    # the bay is seen from inside: walls face the bay's axis, the back wall faces the opening
    centre = np.array([bx, 0.0, 0.0])
    rel = bay.tri_centres() - centre
    rel[:, 2] = 0.0
    if float(np.sum(mg._dot(bay.face_normals(), rel))) > 0:
        bay = bay.flipped()
    parts.append(mg.box_uv(bay).shade(30.0))
    # ceiling light strips and a glowing guide line on the floor
    top, bottom = bx + bh / 2 - 0.15, bx - bh / 2 + 0.15
    for y in (-12.0, 0.0, 12.0):
        q = mg.quad(
            [
                (top, y - 1.2, B_BOW - 70.0),
                (top, y + 1.2, B_BOW - 70.0),
                (top, y + 1.2, B_BOW - 4.0),
                (top, y - 1.2, B_BOW - 4.0),
            ],
            M_LIGHTS,
        )
        parts.append(_facing(q, (-1, 0, 0)).shade(0.0))
    q = mg.quad(
        [
            (bottom, -0.8, B_BOW - 72.0),
            (bottom, 0.8, B_BOW - 72.0),
            (bottom, 0.8, B_BOW - 1.0),
            (bottom, -0.8, B_BOW - 1.0),
        ],
        M_GLOW,
    )
    parts.append(_facing(q, (1, 0, 0)).shade(0.0))
    # dorsal spine and the command tower
    parts.append(mg.box(4.0, 16.0, 130.0, (28.5, 0.0, -40.0), M_PLATE, bevel=1.5).shade(25.0))
    deck = mg.box(6.0, 28.0, 100.0, (30.0, 0.0, 65.0), M_PLATE, bevel=2.5)
    ramp = _outward(mg.prism(np.array([(115.0, 27.0), (138.0, 27.0), (115.0, 33.0)]), -14.0, 14.0, M_PLATE))
    parts += [deck.shade(25.0), mg.box_uv(ramp.transform(_axes("zxy"))).shade(25.0)]
    # hangar blisters along the lower flanks and a keel
    for side in (1, -1):
        blister = mg.box(14.0, 9.0, 240.0, (-18.0, 47.0 * side, -30.0), M_PLATE, bevel=3.0)
        parts.append(blister.shade(25.0))
    parts.append(mg.box(4.0, 20.0, 300.0, (-28.5, 0.0, -20.0), M_TRIM, bevel=1.5).shade(25.0))
    tower_rings = [
        _tower_ring(27.0, 34.0, 52.0, -128.0),
        _tower_ring(40.0, 26.0, 40.0, -126.0),
        _tower_ring(46.0, 22.0, 30.0, -124.0),
        _tower_ring(52.0, 16.0, 22.0, -124.0),
    ]
    tower = mg.box_uv(_outward(mg.loft(tower_rings, M_PLATE)))
    parts.append(tower.shade(20.0))
    for x0, x1, w, z in ((41.0, 44.5, 12.0, -126.0 + 20.0), (47.0, 50.0, 9.0, -124.0 + 15.0)):
        q = mg.quad([(x0, -w, z + 0.05), (x0, w, z + 0.05), (x1, w, z + 0.05), (x1, -w, z + 0.05)], M_LIGHTS)
        parts.append(_facing(q, (0, 0, 1)).shade(0.0))
    seg = 8 if detail == 0 else 5
    for y, hgt in ((-5.0, 18.0), (4.0, 12.0)):
        ant = mg.cylinder(0.6, 52.0, 52.0 + hgt, seg, M_METAL).transform(
            mg.translate(0.0, y, -126.0) @ ALONG_X
        )
        parts.append(ant.shade(45.0))
    # engine pods on pylons
    seg = 24 if detail == 0 else 12
    for side in (1, -1):
        y = 70.0 * side
        pod = mg.lathe(
            [(-204.0, 9.0), (-198.0, 14.0), (-40.0, 14.0), (-15.0, 10.0), (0.0, 4.0), (4.0, 0.0)],
            seg,
            M_HULL,
        )
        pod = mg.box_uv(pod.transform(mg.translate(-2.0, y, 0.0)))
        parts.append(pod.shade(35.0))
        for zp in (-150.0, -70.0):
            pylon = mg.box(8.0, 16.0, 24.0, (-2.0, 50.5 * side, zp), M_PLATE, bevel=1.0)
            parts.append(pylon.shade(25.0))
        parts.append(
            mg.cylinder(14.6, -120.0, -112.0, seg, M_METAL).transform(mg.translate(-2.0, y, 0.0)).shade(40.0)
        )
        parts += _engine(-2.0, y, -204.0, 8.5, seg)
    # main engines in the stern
    for (x, y), r in (((10.0, 16.0), 8.0), ((10.0, -16.0), 8.0), ((-8.0, 16.0), 6.5), ((-8.0, -16.0), 6.5)):
        parts += _engine(x, y, -200.0, r, seg)
    # portholes along both flanks, emblems forward
    for side in (1, -1):
        yw = 43.05 * side
        for k in range(8 if detail == 0 else 4):
            span = 250.0 / (8 if detail == 0 else 4)
            z0 = -160.0 + k * span
            q = mg.quad(
                [
                    (9.0, yw, z0 + 1.0),
                    (9.0, yw, z0 + span - 1.0),
                    (12.0, yw, z0 + span - 1.0),
                    (12.0, yw, z0 + 1.0),
                ],
                M_LIGHTS,
            )
            parts.append(_facing(q, (0, side, 0)).shade(0.0))
        parts.append(_side_decal(yw, -12.0, 6.0, 118.0, 136.0, side).shade(0.0))
    return Mesh.concat(parts)


def _tower_ring(x, w, length, zc):
    """A chamfered (w wide, ``length`` long) rectangle in the horizontal plane at height ``x``."""
    o = mg.rounded_rect(length, w, min(w, length) * 0.18, 1)  # (z, y) counter-clockwise
    return np.column_stack([np.full(len(o), x), o[:, 1], o[:, 0] + zc])


def _engine(x, y, z, r, seg) -> list[Mesh]:
    """A nozzle bell opening towards -z at ``z`` with a glowing core."""
    bell = mg.lathe(
        [(z + 2.0, r), (z - 3.0, r * 1.05), (z - 8.0, r * 1.25)], seg, M_METAL, cap_start=False, cap_end=False
    )
    inner = mg.lathe(
        [(z + 2.0, r * 0.9), (z - 7.8, r * 1.15)], seg, M_METAL, cap_start=False, cap_end=False
    ).flipped()
    lip = mg.lathe([(z - 8.0, r * 1.25), (z - 8.0, r * 1.15)], seg, M_METAL, cap_start=False, cap_end=False)
    core = mg.cylinder(r * 0.92, z - 4.0, z + 1.0, seg, M_GLOW, cap_end=False)
    tr = mg.translate(x, y, 0.0)
    return [Mesh.concat([bell, inner, lip]).transform(tr).shade(40.0), core.transform(tr).shade(80.0)]


def _door(height: float, width: float, below: bool, detail: int) -> Mesh:
    """One half of the clamshell: hinge along y at the origin; hangs below (upper door) or stands above it."""
    sgn = -1.0 if below else 1.0
    x0, x1 = (sgn * height, 0.0) if below else (0.0, height)
    xc = 0.5 * (x0 + x1)
    slab = mg.box(height, width, 1.6, (xc, 0.0, 0.8), M_PLATE, bevel=0.5)
    parts = [slab.shade(25.0)]
    ribs = 5 if detail == 0 else 3
    for k in range(ribs):
        y = -width / 2 + width * (k + 0.5) / ribs
        parts.append(mg.box(height - 1.5, 1.2, 0.8, (xc, y, 1.9), M_TRIM, bevel=0.2).shade(30.0))
    # landing lights on the inner face (point the way in once the ramp is down)
    for y in (-width * 0.3, width * 0.3):
        q = mg.quad(
            [
                (x0 + 1.0, y - 0.6, -0.03),
                (x1 - 1.0, y - 0.6, -0.03),
                (x1 - 1.0, y + 0.6, -0.03),
                (x0 + 1.0, y + 0.6, -0.03),
            ],
            M_GLOW,
        )
        parts.append(_facing(q, (0, 0, -1)).shade(0.0))
    return Mesh.concat(parts)


def build_bastion() -> ShipModel:
    bh, bw, bx, _ = B_BAY
    top, bottom = bx + bh / 2, bx - bh / 2
    meet = bx + 0.1  # the halves meet just above the bay's centre line
    up_rest = Pose((top + 0.3, 0.0, B_BOW))
    lo_rest = Pose((bottom - 0.3, 0.0, B_BOW))
    lods = []
    for detail in (0, 1):
        lods.append(
            [
                Part("Bastion", _bastion_hull(detail)),
                Part("HangarDoor(1)", _door(top + 0.3 - meet, bw + 2.0, True, detail), up_rest, "Bastion"),
                Part(
                    "HangarDoor(2)", _door(meet - (bottom - 0.3), bw + 2.0, False, detail), lo_rest, "Bastion"
                ),
            ]
        )
    up_open = up_rest.moved(db=-1.75)  # swings forward and up like an awning
    lo_open = lo_rest.moved(db=+1.62)  # folds down into a ramp, a little below level
    up_crack = up_rest.moved(db=-0.04)
    lo_crack = lo_rest.moved(db=+0.03)
    clips = [
        Clip(
            "Door_Open",
            75,
            {
                "HangarDoor(1)": [Key(0, up_rest), Key(10, up_crack), Key(75, up_open)],
                "HangarDoor(2)": [Key(0, lo_rest), Key(14, lo_crack), Key(75, lo_open)],
            },
        ),
        Clip(
            "Door_Close",
            75,
            {
                "HangarDoor(1)": [Key(0, up_open), Key(64, up_crack), Key(75, up_rest)],
                "HangarDoor(2)": [Key(0, lo_open), Key(60, lo_crack), Key(75, lo_rest)],
            },
        ),
    ]
    shp = [
        "; Bastion.shp - madview demo fleet (original content, not Homeworld data)",
        "; Fleet carrier. Fighters dock through the clamshell door in its bow.",
        "[Bastion]",
        "; ---- stats ----",
        "maxhealth 60000",
        "maxvelocity 180",
        "thrusterMaxVelocity 120",
        "mass 20000",
        "buildCost 2400",
        "buildTime 120",
        "canDock TRUE",
        "",
        "; ---- geometry ----",
        "LODFile Bastion.lod",
        "",
        "; ---- mesh animations ----",
        "BindAnimations TRUE",
        "MadMothershipDockingAnims 1, Door_Open, 1, Door_Close",
    ]
    textures = [
        hull_texture("Hull", 256, (190, 192, 200), seed=31, cell=32),
        trim_texture("Trim", 128, seed=32),
        glow_texture("Glow", 64, mid=(120, 255, 170), cold=(10, 60, 40)),
        lights_texture("Lights", 64, seed=33),
        emblem_texture("Emblem", 64),
    ]
    return ShipModel(
        "Bastion",
        lods,
        _materials("Bastion", False, True, True),
        textures,
        clips,
        shp,
        lod_ranges=[(0.0, 6000.0), (6000.0, 16000.0)],
    )


# =========================================================================== 4. Lantern, probe

L_SPIN_FRAMES = 120  # one full turn of the dish per loop
L_SPIN_STEP = 15  # a key every half second keeps the turn at constant speed
L_DISH_TILT = 0.5  # radians the dish looks up from the horizon


def _lantern_body(detail: int) -> Mesh:
    seg = 16 if detail == 0 else 10
    prof = [(-3.0, 0.0), (-3.0, 0.75), (-2.6, 1.15), (1.4, 1.15), (2.4, 0.85), (3.0, 0.45), (3.25, 0.0)]
    body = mg.box_uv(mg.lathe(prof, seg, M_HULL, phase=PI / seg))
    parts = [body.shade(35.0)]
    band = mg.lathe([(-0.6, 1.2), (0.2, 1.2)], seg, M_METAL, phase=PI / seg, cap_start=False, cap_end=False)
    parts.append(band.shade(40.0))
    eye = _ellipsoid(0.42, 0.42, 0.3, (0.0, 0.0, 3.05), n_seg=seg, n_ring=6, mat=M_GLASS)
    parts.append(eye.shade(70.0))
    parts += _engine_small(-3.0, seg)
    # solar wings on struts
    for side in (1, -1):
        strut = mg.cylinder(0.09, 1.0, 2.2, 6, M_METAL).transform(ALONG_Y if side > 0 else ALONG_MY)
        parts.append(strut.shade(45.0))
        panel = mg.box(0.07, 3.6, 2.2, (0.0, side * 4.0, 0.0), M_PANEL)
        parts.append(panel.shade(20.0))
        frame = mg.box(0.12, 3.8, 0.12, (0.0, side * 4.0, 1.16), M_TRIM)
        parts.append(frame.shade(20.0))
        frame = mg.box(0.12, 3.8, 0.12, (0.0, side * 4.0, -1.16), M_TRIM)
        parts.append(frame.shade(20.0))
    # antenna whisker at the tail
    whisk = mg.cylinder(0.03, 0.0, 2.4, 5, M_METAL).transform(
        mg.translate(-0.6, 0.0, -3.0) @ mg.rot_x(PI - 0.5)
    )
    parts.append(whisk.shade(45.0))
    return Mesh.concat(parts)


def _engine_small(z: float, seg: int) -> list[Mesh]:
    bell = mg.lathe([(z, 0.5), (z - 0.5, 0.55), (z - 0.9, 0.7)], seg, M_METAL, cap_start=False, cap_end=False)
    inner = mg.lathe([(z, 0.45), (z - 0.88, 0.64)], seg, M_METAL, cap_start=False, cap_end=False).flipped()
    lip = mg.lathe([(z - 0.9, 0.7), (z - 0.9, 0.64)], seg, M_METAL, cap_start=False, cap_end=False)
    core = mg.cylinder(0.47, z - 0.45, z + 0.05, seg, M_GLOW, cap_end=False)
    return [Mesh.concat([bell, inner, lip]).shade(40.0), core.shade(80.0)]


def _lantern_mast(detail: int) -> Mesh:
    seg = 10 if detail == 0 else 6
    collar = mg.cylinder(0.36, 0.0, 0.3, seg, M_METAL).transform(ALONG_X)
    pole = mg.cylinder(0.14, 0.2, 2.0, seg, M_METAL).transform(ALONG_X)
    return _shade([collar, pole], 45.0)


def _lantern_dish(detail: int) -> Mesh:
    """Hub on the mast axis (spins about x), an arm, and a parabolic dish looking forward and up."""
    seg = 24 if detail == 0 else 12
    R, depth, thick = 1.6, 0.42, 0.06
    n = 6 if detail == 0 else 4
    outer = [(depth * (i / n) ** 2 - thick, R * i / n) for i in range(n + 1)]
    inner = [(depth * (i / n) ** 2, R * i / n) for i in range(n, -1, -1)]
    prof = [(outer[0][0], 0.0), *outer[1:], *inner[:-1], (0.0, 0.0)]
    dish = mg.lathe(prof, seg, M_HULL, cap_start=False, cap_end=False)
    dish = _outward(dish)
    focus = R * R / (4 * depth)
    feed = [
        mg.cylinder(0.05, 0.0, focus - 0.15, 6, M_METAL),
        mg.cone(0.14, focus - 0.25, focus + 0.05, 8, M_METAL),
    ]
    tip = _ellipsoid(0.09, 0.09, 0.09, (0.0, 0.0, focus), n_seg=8, n_ring=4, mat=M_GLOW)
    place = mg.translate(0.55, 0.0, 0.25) @ mg.rot_y(L_DISH_TILT) @ mg.translate(0.0, 0.0, 0.35)
    parts = [
        dish.transform(place).shade(50.0),
        _shade(feed, 45.0).transform(place),
        tip.transform(place).shade(80.0),
    ]
    hub = mg.cylinder(0.25, -0.1, 0.5, 10, M_METAL).transform(ALONG_X)
    arm = mg.box(0.16, 0.16, 0.9, (0.45, 0.0, 0.15), M_TRIM)
    parts += [hub.shade(45.0), arm.shade(30.0)]
    return Mesh.concat(parts)


def build_lantern() -> ShipModel:
    mast_rest = Pose((1.08, 0.0, -0.4))
    dish_rest = Pose((2.0, 0.0, 0.0))
    lods = [
        [
            Part("Lantern", _lantern_body(0)),
            Part("Mast", _lantern_mast(0), mast_rest, "Lantern"),
            Part("Dish", _lantern_dish(0), dish_rest, "Mast"),
        ]
    ]
    # one full turn about the mast: h from 0 to 2 pi in equal steps, straight through the
    # window boundaries (see _linear_tcb), so the loop never slows down at its seam
    steps = L_SPIN_FRAMES // L_SPIN_STEP
    spin = []
    for k in range(steps + 1):
        tcb = "lin_start" if k == 0 else "lin_end" if k == steps else (0.0, 0.0, 0.0)
        spin.append(Key(k * L_SPIN_STEP, dish_rest.moved(dh=2.0 * PI * k / steps), tcb))
    # damaged: the bearing catches twice a turn and the dish wobbles on it; still one turn per loop
    wob = [
        (0, 0.0, 0.0),
        (30, 0.30, 0.06),
        (45, 0.33, -0.08),
        (80, 0.55, 0.05),
        (110, 0.80, -0.07),
        (125, 0.83, 0.08),
        (150, 0.95, -0.03),
        (180, 1.0, 0.0),
    ]
    damaged = [Key(f, dish_rest.moved(dh=2.0 * PI * turn, db=tilt), (0.3, 0.0, 0.0)) for f, turn, tilt in wob]
    damaged[0] = Key(0, dish_rest, (1.0, 0.0, 0.0))
    damaged[-1] = Key(180, dish_rest.moved(dh=2.0 * PI), (1.0, 0.0, 0.0))
    clips = [
        Clip("Dish_Spin", L_SPIN_FRAMES, {"Dish": spin}, loop=True),
        Clip("Dish_Spin_Damaged", 180, {"Dish": damaged}, loop=True),
    ]
    shp = [
        "; Lantern.shp - madview demo fleet (original content, not Homeworld data)",
        "; Sensor probe. Its dish sweeps the sky while the probe is deployed.",
        "[Lantern]",
        "; ---- stats ----",
        "maxhealth 80",
        "maxvelocity 2000",
        "thrusterMaxVelocity 1500",
        "mass 10",
        "buildCost 25",
        "buildTime 5",
        "sightRange 9000",
        "",
        "; ---- geometry ----",
        "LODFile Lantern.lod",
        "",
        "; ---- mesh animations ----",
        "BindAnimations TRUE",
        "MadSpecialCaseAnims 1, Dish_Spin, 0, 1, Dish_Spin_Damaged, 0",
        "madGunOpenDamagedHealthThreshold 0.3",
    ]
    textures = [
        hull_texture("Hull", 128, (215, 210, 196), seed=41, cell=16),
        trim_texture("Trim", 64, seed=42),
        glow_texture("Glow", 64, mid=(255, 110, 200), cold=(70, 10, 60)),
        glass_texture("Glass", 64),
        panel_texture("Panel", 64),
    ]
    return ShipModel(
        "Lantern",
        lods,
        _materials("Lantern", True, False, False, True),
        textures,
        clips,
        shp,
        lod_ranges=[(0.0, 1500.0)],
    )


# =========================================================================== writing


def _geo(model: ShipModel, parts: list[Part]):
    """A GeoFile from parts (already in pre-order: every parent before its children)."""

    names = [p.name for p in parts]
    if len(set(names)) != len(names):
        raise ValueError(f"{model.name}: object names must be unique")
    used = sorted({int(s) for p in parts for s in np.unique(p.mesh.mat)})
    remap = np.full(max(used) + 1, -1, np.int64)
    remap[used] = np.arange(len(used))
    materials = []
    for s in used:
        m = model.materials[s]
        materials.append(
            geo_fmt.GeoMaterial(
                name=m.name,
                ambient=(*m.ambient, 255),
                diffuse=(*m.diffuse, 255),
                specular=(*m.specular, 255),
                k_alpha=1.0,
                texture=m.texture,
                flags=m.flags,
            )
        )
    index = {n: i for i, n in enumerate(names)}
    children: dict[int, list[int]] = {i: [] for i in range(len(parts))}
    roots = []
    for i, p in enumerate(parts):
        if p.parent is None:
            roots.append(i)
        else:
            if index[p.parent] >= i:
                raise ValueError(f"{p.name}: parent {p.parent} must come first")
            children[index[p.parent]].append(i)
    objects = []
    for i, p in enumerate(parts):
        m = p.mesh
        if len(m.pos) > 65535:
            raise ValueError(f"{p.name}: too many vertices")
        fn = _stable(m.face_normals())
        nf = len(fn)
        verts = np.zeros(len(m.pos), geo_fmt.VERTEX_DTYPE)
        verts["pos"] = m.pos.astype(np.float32)
        verts["normal"] = nf + np.arange(len(m.pos))
        norms = np.zeros(nf + len(m.pos), geo_fmt.NORMAL_DTYPE)
        norms["n"][:nf] = fn
        norms["n"][nf:] = _stable(m.nrm)
        polys = np.zeros(len(m.tri), geo_fmt.POLYGON_DTYPE)
        polys["face_normal"] = np.arange(nf)
        polys["v"] = m.tri
        polys["material"] = remap[m.mat]
        polys["uv"] = m.uv.astype(np.float32)
        siblings = children[index[p.parent]] if p.parent is not None else roots
        k = siblings.index(i)
        objects.append(
            geo_fmt.GeoObject(
                name=p.name,
                vertices=verts,
                normals=norms,
                n_face_normals=nf,
                polygons=polys,
                local_matrix=local_matrix(p.rest.channels()),
                parent=index[p.parent] if p.parent is not None else -1,
                child=children[i][0] if children[i] else -1,
                sibling=siblings[k + 1] if k + 1 < len(siblings) else -1,
                i_object=i,
                shares=index[p.instance_of] if p.instance_of else -1,
            )
        )
    return geo_fmt.GeoFile(objects, materials, name=model.name)


def timeline(clips: Sequence[Clip]) -> list[tuple[int, int]]:
    """(start, end) frames of each clip: back to back, one frame apart, the first at frame 0."""
    out, at = [], 0
    for c in clips:
        out.append((at, at + c.length))
        at += c.length + 1
    return out


def _mad(model: ShipModel):
    from madview.formats import mad as mad_fmt

    windows = timeline(model.clips)
    anims = [(c.name, s, e, 1 if c.loop else 0) for c, (s, e) in zip(model.clips, windows)]
    pad_end = float(mad_fmt.frame_time(windows[-1][1], FPS)) + 1.0
    names: list[str] = []
    for c in model.clips:
        for n in c.keys:
            if n not in names:
                names.append(n)
    tracks = []
    for n in names:
        frames, values, tcbs, bits = [], [], [], 0
        for i, (c, (s, _e)) in enumerate(zip(model.clips, windows)):
            keys = c.keys.get(n)
            if not keys:
                continue
            offs = [k.frame for k in keys]
            if offs[0] != 0 or offs[-1] != c.length or any(b <= a for a, b in zip(offs, offs[1:])):
                raise ValueError(f"{model.name} {c.name} {n}: keys must run 0 < ... < {c.length}, got {offs}")
            bits |= 1 << i
            for k in keys:
                frames.append(s + k.frame)
                values.append(k.pose.channels())
                tcbs.append(k.tcb)
        times = mad_fmt.frame_time(np.array(frames), FPS).astype(np.float64)
        tcb = np.zeros((len(frames), 3))
        for j, t in enumerate(tcbs):
            if isinstance(t, str):
                tcb[j] = _linear_tcb(t, times, j, pad_end)
            else:
                tcb[j] = t
        tracks.append(
            {
                "name": n,
                "frames": np.array(frames),
                "values": np.array(values, np.float32),
                "tcb": tcb,
                "animation_bits": bits,
            }
        )
    return mad_fmt.build(anims, tracks, fps=FPS)


def _linear_tcb(kind: str, times: np.ndarray, j: int, pad_end: float) -> tuple[float, float, float]:
    """TCB for a window's first ("lin_start") or last ("lin_end") key of a constant-speed motion.

    The spline's tangent at a key mixes the segments on both sides; at a window boundary the
    other side is the stationary gap to the next window (or a padding key), which would slow
    the motion there. Continuity -1 drops that side's term (A0 at a start key, B1 at an end
    key) and the bias scales the remaining one so the tangent equals the chord, as in the
    middle of the clip (PLAYBACK.md §1): start key B0 = 2 (1 - b) = 1 / a0, end key
    A1 = 2 (1 + b) = 1 / a1.
    """
    prev = times[j - 1] if j > 0 else -1.0
    nxt = times[j + 1] if j + 1 < len(times) else pad_end
    if kind == "lin_start":
        a0 = (times[j + 1] - times[j]) / (times[j + 1] - prev)
        b = 1.0 - 1.0 / (2.0 * a0)
    elif kind == "lin_end":
        a1 = (times[j] - times[j - 1]) / (nxt - times[j - 1])
        b = 1.0 / (2.0 * a1) - 1.0
    else:
        raise ValueError(f"unknown key kind {kind!r}")
    if not -1.0 <= b <= 1.0:
        raise ValueError(f"{kind} key {j}: bias {b} out of range; space the keys differently")
    return (0.0, -1.0, float(np.float32(b)))


def _lif(t: Texture):
    import zlib

    from madview.formats import lif as lif_fmt

    h, w = t.data.shape[:2]
    return lif_fmt.LifFile(
        width=w,
        height=h,
        flags=t.flags,
        data=t.data,
        palette=t.palette,
        team0=t.team0,
        team1=t.team1,
        palette_crc=zlib.crc32(t.palette.tobytes()) if t.palette is not None else 0,
        image_crc=zlib.crc32(t.data.tobytes()),
    )


def _text(lines: Sequence[str]) -> bytes:
    """Game scripts are DOS text: CRLF line ends, ASCII."""
    return ("\r\n".join(lines) + "\r\n").encode("ascii")


def _lod_lines(model: ShipModel) -> list[str]:
    """The .lod as Relic's tuning key writes one (PLAYBACK.md §7). ``lod_ranges`` are the distances
    (world units) each level is meant for; the switch values are squared distances divided by the
    scale 0.6: level n + 1 appears beyond √(bOff[n]·0.6) = the end of level n's range, and gives way
    again inside √(bOn[n]·0.6), with bOn = 0.9·bOff for hysteresis. The last level's bOff is
    REALlyBig, so the ship comes back from it (the game tests the last level too). mOn/mOff take
    part in no switch: they keep the ranges, for the reader."""
    n = model.name
    lines = [f"; {n}.lod - levels of detail (madview demo fleet, original content)", ""]
    for i, (m_on, m_off) in enumerate(model.lod_ranges):
        b_off = round(m_off * m_off / LOD_SCALE)
        lines += [
            f"type{i} Mesh",
            f"pMeshFile{i} {n}\\Rl0\\LOD{i}\\{n}.geo",
            f"mOn{i} {m_on:g}",
            f"mOff{i} {m_off:g}",
            f"bOn{i} {round(b_off * 0.9)}",
            f"bOff{i} {b_off}",
            "",
        ]
    k = len(model.lod_ranges)
    last = model.lod_ranges[-1][1]
    lines += [
        f"type{k} SubPixel",
        f"mOn{k} {last:g}",
        f"mOff{k} 1000000",
        f"bOn{k} 9e20",
        f"bOff{k} 10e20",
        "",
        "pointColor 200,200,210",
        f"baseScalar {model.base_scalar:g}",
        f"stripeScalar {model.stripe_scalar:g}",
    ]
    return lines


def ship_files(model: ShipModel) -> dict[str, bytes]:
    """Every file of one ship: relative path (forward slashes, race folder first) -> bytes."""
    from madview.formats import lif as lif_fmt
    from madview.formats import mad as mad_fmt

    n = model.name
    if len(model.lods) != len(model.lod_ranges):
        raise ValueError(f"{n}: {len(model.lods)} meshes but {len(model.lod_ranges)} LOD ranges")
    files = {
        f"{RACE}/{n}.shp": _text(model.shp_lines),
        f"{RACE}/{n}.lod": _text(_lod_lines(model)),
        f"{RACE}/{n}.mad": mad_fmt.write(_mad(model)),
    }
    lifs = {t.name: lif_fmt.write(_lif(t)) for t in model.textures}
    for i, parts in enumerate(model.lods):
        geo = _geo(model, parts)
        d = f"{RACE}/{n}/Rl0/LOD{i}"
        files[f"{d}/{n}.geo"] = geo_fmt.write(geo)
        for tex in sorted({m.texture for m in geo.materials if m.texture}):
            files[f"{d}/{tex.upper()}.lif"] = lifs[tex]
    return files


BUILDERS = {}  # filled in below: name -> builder


def fleet() -> list[ShipModel]:
    return [BUILDERS[n]() for n in SHIP_NAMES if n in BUILDERS]


def fleet_files() -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    for model in fleet():
        out.update(ship_files(model))
    return dict(sorted(out.items()))


#: the example of a LOD mistake (docs/check.md): the Kestrel with its left wing renamed in LOD 1
MISTAKE_SHIP, MISTAKE_PART, MISTAKE_NAME = "Kestrel", "Wing(2)", "wing(2)"


def lod_mistake_files() -> dict[str, bytes]:
    """The Kestrel whose LOD 1 mesh names the left wing 'wing(2)' (the track says 'Wing(2)'): from
    the distance LOD 1 appears at, that wing stands still. Kept out of the fleet, so that
    ``madview check assets/ships`` stays quiet."""
    import dataclasses

    model = BUILDERS[MISTAKE_SHIP]()
    lod1 = [dataclasses.replace(p, name=MISTAKE_NAME) if p.name == MISTAKE_PART else p for p in model.lods[1]]
    return ship_files(dataclasses.replace(model, lods=[model.lods[0], lod1]))


def _write(out: Path, files: dict[str, bytes]) -> list[Path]:
    written = []
    for rel, data in files.items():
        p = out / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if not p.exists() or p.read_bytes() != data:
            p.write_bytes(data)
        written.append(p)
    return written


def generate(out_dir: str | os.PathLike) -> list[Path]:
    """Write the fleet under ``out_dir`` (the folder that holds ``R1``); returns the files written.

    Files of the fleet's own ships that the generator no longer makes are removed; nothing
    else in ``out_dir`` is touched.
    """
    out = Path(out_dir)
    files = fleet_files()
    written = _write(out, files)
    keep = {out / rel for rel in files}
    for n in SHIP_NAMES:
        stale = [out / RACE / f"{n}{ext}" for ext in (".shp", ".lod", ".mad")]
        d = out / RACE / n
        if d.is_dir():
            stale += sorted(q for q in d.rglob("*") if q.is_file())
        for q in stale:
            if q.exists() and q not in keep:
                q.unlink()
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m tools.demo_fleet", description="Build the madview demo fleet."
    )
    ap.add_argument(
        "--out", default="assets/ships", help="folder to write R1/... into (default: assets/ships)"
    )
    ap.add_argument(
        "--lod-mistake",
        metavar="DIR",
        help="also write the example of a LOD mistake (the Kestrel with a wing renamed in LOD 1) under DIR",
    )
    args = ap.parse_args(argv)
    written = generate(args.out)
    if args.lod_mistake:
        shown = _write(Path(args.lod_mistake), lod_mistake_files())
        print(f"wrote {len(shown)} files of the LOD-mistake example under {args.lod_mistake}")
    total = sum(p.stat().st_size for p in written)
    for model in fleet():
        tris = [sum(p.mesh.n_tris for p in parts) for parts in model.lods]
        print(
            f"{model.name:8s} {len(model.lods[0])} objects, {len(model.clips)} animations, triangles per LOD {tris}"
        )
    print(f"wrote {len(written)} files ({total // 1024} KiB) under {args.out}")
    return 0


BUILDERS["Kestrel"] = build_kestrel
BUILDERS["Halberd"] = build_halberd
BUILDERS["Bastion"] = build_bastion
BUILDERS["Lantern"] = build_lantern

if __name__ == "__main__":
    sys.exit(main())
