"""Levels of detail as the game plays them (PLAYBACK.md §7): which level the camera's distance
picks, and which objects each mesh level's animation binding moves.

This module is the one owner of both facts; ``pose``, ``render``, snapshot, export, check and
the viewer all ask it.

**The pick.** A ship keeps the level it showed last (a new ship: 0). Each frame, with
``d² = |eye − ship position|²`` and ``s`` the scale (``lodScaleFactor``, 0.6 by default):

- if ``d² > bOff[cur]·s``: step out (``cur + 1``) while ``d² > bOff[cur]·s``, stopping at the
  last level; the test is made at the last level too, so a last level whose ``bOff`` is below
  the camera's distance never steps back in;
- otherwise: step in (``cur − 1``) while ``cur > 0`` and ``d² < bOn[cur − 1]·s``.

The comparisons are made in float32, as the game's ``real32`` values. ``mOn``/``mOff`` take
part in no switch.

**Unset keys.** The game keeps one static table of switch distances: a ``bOn``/``bOff`` that a
``.lod`` does not set keeps the value the previous ``.lod`` the game read left there (0 when
none did). :class:`Memory` plays that table; :meth:`Table.of` with no memory gives 0.

**Binding per level.** Only Mesh levels animate. In each one, every object binds to the first
track whose name matches its own exactly (case-sensitive); an object with no such track keeps
its rest matrix at that level (:func:`object_tracks`, :func:`still_parts`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from madview.formats.lod import LodFile

__all__ = [
    "DEFAULT_SCALE",
    "REALLY_BIG",
    "Level",
    "Table",
    "Memory",
    "Pick",
    "Picker",
    "StillPart",
    "step",
    "pick",
    "dolly",
    "object_tracks",
    "near_name",
    "still_parts",
]

#: the game's default ``lodScaleFactor`` (``LOD_ScaleFactor``)
DEFAULT_SCALE = 0.6
#: what Relic's tuning key gives a last (SubPixel) level's ``bOff``: "never step out of it"
REALLY_BIG = 10e20
#: level types as the JSON rows and messages name them (from ``formats.lod.LEVEL_TYPES``)
TYPE_NAMES = {
    "Mesh": "mesh",
    "TinySprite": "tinysprite",
    "SubPixel": "subpixel",
    "Function": "function",
    "NULL": "null",
}

_F32 = np.float32


def _f32(x: float) -> float:
    if abs(x) > 3.4e38:  # beyond float32: the game's value is infinite
        return math.copysign(math.inf, x)
    return float(_F32(x))


@dataclass(frozen=True)
class Level:
    """One level as the game uses it: its type and the switch values it ends up with."""

    index: int
    type: str  # one of TYPE_NAMES' values: "mesh", "tinysprite", "subpixel", "function", "null"
    b_on: float  # float32 value the game compares with (inherited or 0.0 when the file does not set it)
    b_off: float
    b_on_set: bool = True  # whether the .lod itself sets bOnN
    b_off_set: bool = True
    mesh_file: str | None = None  # as the .lod writes it (Mesh levels)
    line: int | None = None  # the .lod line of typeN

    @property
    def is_mesh(self) -> bool:
        return self.type == "mesh"


@dataclass(frozen=True)
class Table:
    """The levels of one ship, with the switch values the game compares with."""

    levels: tuple[Level, ...]
    file: str | None = None

    @classmethod
    def of(cls, lod: LodFile | None, memory: Memory | None = None) -> Table:
        """The table for a parsed ``.lod`` (``None``: a bare mesh, one level that never switches).

        ``memory``: the game's static table as earlier ``.lod`` files left it (it is updated, as
        the game's is); without it, unset values are 0.0, as in a game that read no other .lod.
        """
        if lod is None:
            return cls((Level(0, "mesh", 0.0, math.inf),))
        mem = memory if memory is not None else Memory()
        return mem.read(lod)

    @property
    def n(self) -> int:
        return len(self.levels)

    def out_distance(self, n: int, scale: float = DEFAULT_SCALE) -> float:
        """The distance beyond which level ``n + 1`` replaces level ``n``: √(bOff[n]·s)."""
        return _root(self.levels[n].b_off, scale)

    def in_distance(self, n: int, scale: float = DEFAULT_SCALE) -> float:
        """The distance inside which level ``n`` replaces level ``n + 1`` again: √(bOn[n]·s)."""
        return _root(self.levels[n].b_on, scale)

    def appears_at(self, n: int, scale: float = DEFAULT_SCALE) -> float:
        """The nearest distance at which a camera closing out from level 0 sees level ``n``."""
        if n <= 0:
            return 0.0
        return max(self.out_distance(k, scale) for k in range(n))

    def mesh_levels(self) -> list[int]:
        return [lv.index for lv in self.levels if lv.is_mesh]


def _root(value: float, scale: float) -> float:
    prod = float(_F32(value) * _F32(scale))
    return math.sqrt(prod) if prod > 0 else 0.0


class Memory:
    """The game's one static table of switch values, carried from one ``.lod`` to the next."""

    def __init__(self, size: int = 6) -> None:
        self.b_on = [0.0] * size
        self.b_off = [0.0] * size

    def read(self, lod: LodFile) -> Table:
        levels = []
        for lv in lod.levels:
            i = lv.index
            if lv.b_on is not None:
                self.b_on[i] = _f32(lv.b_on)
            if lv.b_off is not None:
                self.b_off[i] = _f32(lv.b_off)
            levels.append(
                Level(
                    index=i,
                    type=TYPE_NAMES.get(lv.type, lv.type.lower()),
                    b_on=self.b_on[i],
                    b_off=self.b_off[i],
                    b_on_set=lv.b_on is not None,
                    b_off_set=lv.b_off is not None,
                    mesh_file=lv.mesh_file,
                    line=lv.line,
                )
            )
        return Table(tuple(levels), lod.path)


def step(table: Table, current: int, d2: float, scale: float = DEFAULT_SCALE) -> int:
    """The level the game shows at squared distance ``d2`` after showing ``current`` (one frame)."""
    n = table.n
    if n == 0:
        return 0
    cur = min(max(int(current), 0), n - 1)
    d = _F32(d2)
    s = _F32(scale)
    lv = table.levels
    if d > _F32(lv[cur].b_off) * s:
        while True:
            cur += 1
            if cur >= n:
                return n - 1
            if not d > _F32(lv[cur].b_off) * s:
                return cur
    while cur > 0 and d < _F32(lv[cur - 1].b_on) * s:
        cur -= 1
    return cur


@dataclass(frozen=True)
class Pick:
    """One pick: the level shown, from which level, at what distance, and why (one line)."""

    level: int
    type: str
    previous: int
    distance: float
    scale: float
    reason: str

    def as_json(self) -> dict:
        return {"lod": self.level, "lod_type": self.type, "distance": self.distance}


def _g(x: float) -> str:
    if math.isinf(x):
        return "inf"
    return f"{x:.4g}" if abs(x) < 1e6 else f"{x:.3g}"


def _reason(table: Table, previous: int, level: int, distance: float, scale: float, d2: float) -> str:
    s, d, last = f"{scale:g}", _g(distance), table.n - 1
    if 0 < last == level and _F32(d2) > _F32(table.levels[last].b_off) * _F32(scale):
        return (
            f"LOD {level} (d = {d} > √(bOff{last} · {s}) = {_g(table.out_distance(last, scale))}: the last "
            "level, which the game never steps back in from)"
        )
    if level > previous:
        k = level - 1
        return f"LOD {level} (d = {d} > √(bOff{k} · {s}) = {_g(table.out_distance(k, scale))})"
    if level < previous:
        return f"LOD {level} (d = {d} < √(bOn{level} · {s}) = {_g(table.in_distance(level, scale))})"
    why = f"d = {d} ≤ √(bOff{level} · {s}) = {_g(table.out_distance(level, scale))}"
    if level > 0:
        why += f", ≥ √(bOn{level - 1} · {s}) = {_g(table.in_distance(level - 1, scale))}"
    return f"LOD {level} ({why})"


class Picker:
    """The level one ship shows as its camera distance changes (the viewer's, a dolly's)."""

    def __init__(self, table: Table, scale: float = DEFAULT_SCALE, start: int = 0) -> None:
        self.table = table
        self.scale = float(scale)
        self.current = int(start)

    def update(self, distance: float) -> Pick:
        distance = float(distance)
        d2 = _f32(distance * distance)
        prev = self.current
        self.current = step(self.table, prev, d2, self.scale)
        lv = self.table.levels[self.current] if self.table.n else Level(0, "mesh", 0.0, math.inf)
        return Pick(
            self.current,
            lv.type,
            prev,
            distance,
            self.scale,
            _reason(self.table, prev, self.current, distance, self.scale, d2),
        )


def pick(table: Table, distance: float, scale: float = DEFAULT_SCALE, start: int = 0) -> Pick:
    """The level a ship showing ``start`` (a new ship: 0) shows at ``distance``."""
    return Picker(table, scale, start).update(distance)


def dolly(
    table: Table, distances: Iterable[float], scale: float = DEFAULT_SCALE, start: int = 0
) -> list[Pick]:
    """One pick per distance, each starting from the level the one before it left."""
    p = Picker(table, scale, start)
    return [p.update(d) for d in distances]


# ---- binding per level

_INSTANCE = re.compile(r"\(\d+\)$")


def object_tracks(track_names: Sequence[str], object_names: Sequence[str]) -> np.ndarray:
    """For each object, the index of the first track with exactly its name, else -1."""
    first: dict[str, int] = {}
    for t, name in enumerate(track_names):
        first.setdefault(name, t)
    return np.array([first.get(n, -1) for n in object_names], np.int64)


def near_name(name: str, candidates: Iterable[str]) -> str | None:
    """A candidate that differs from ``name`` only in case or a ``(n)`` instance suffix, else None;
    one that differs only in case first (``wing(2)`` for ``Wing(2)``, not ``Wing(1)``)."""

    def key(s: str) -> str:
        return _INSTANCE.sub("", s).strip().casefold()

    cands = [c for c in candidates if c != name]
    folded = name.casefold()
    for c in cands:
        if c.casefold() == folded:
            return c
    k = key(name)
    for c in cands:
        if key(c) == k:
            return c
    return None


@dataclass(frozen=True)
class StillPart:
    """A track that moves an object at the nearest mesh level but no object at ``level``."""

    track: str
    level: int
    animations: tuple[str, ...]  # the animations the track takes part in
    near: str | None  # the level's object that differs only in case or (n) suffix
    distance: float  # from this camera distance on (at the scale asked), the part stands still


def still_parts(
    table: Table,
    tracks: Sequence[tuple[str, Sequence[str]]],
    level_objects: dict[int, Sequence[str]],
    scale: float = DEFAULT_SCALE,
) -> list[StillPart]:
    """Tracks (name, animations it takes part in) that move an object at the first mesh level
    of ``level_objects`` but bind to nothing at a later mesh level, level by level."""
    levels = sorted(level_objects)
    if not levels:
        return []
    base = set(level_objects[levels[0]])
    out: list[StillPart] = []
    for lv in levels[1:]:
        names = level_objects[lv]
        have = set(names)
        for track, anims in tracks:
            if not anims or track not in base or track in have:
                continue
            dist = table.appears_at(lv, scale) if lv < table.n else 0.0
            out.append(StillPart(track, lv, tuple(anims), near_name(track, names), dist))
    return out
