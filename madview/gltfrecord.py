"""The ship record madview keeps in glTF ``extras``: what the game's files say that glTF cannot.

``madview export`` writes it and ``madview import`` reads it back, so an exported ship imports
with the same ``.shp``, ``.lod``, ``.mad`` and ``.geo`` meaning. It lives in node extras (the
one kind of extras Blender's glTF importer and exporter both keep, as custom properties):

* the **root node** (the one turning the game frame into glTF's) holds ``extras.homeworld``, a
  :class:`ShipRecord`: ``ship``, ``race``, ``fps`` (the ``.mad``'s framesPerSecond), ``level``
  (the level of detail the main hierarchy is), ``clips`` (the ``.mad``'s animations in file
  order: ``name``, ``start``, ``end`` in seconds, ``flags``), ``tracks`` (the ``.mad``'s keys:
  per track ``name``, ``clips`` (the indices of the clips it takes part in), ``times`` (seconds),
  ``values`` (x, y, z, h, p, b) and ``tcb``; the padding keys left out), ``shp`` (``bindAnimations``;
  ``groups``: each ``Mad*Anims`` key present with its groups as the game reads the text (open,
  close, damaged open, damaged close; the door two); ``thresholds``: each damaged-health
  threshold key present and its value; ``startInfo``: MadStartInfo's ``placedFlag``,
  ``placedName``, ``builtFlag``, ``builtName`` and ``fieldsRead``) and ``lod`` (``levels``: per
  level ``level``, ``type`` and each of ``mOn``, ``mOff``, ``bOn``, ``bOff`` that the file sets;
  ``pointColor``, ``baseScalar``, ``stripeScalar`` where set);
* every **object node** holds ``extras.homeworld`` = ``{"name": NAME, "index": I, "rest": 4x4}``:
  its game name (Blender renames a second ``Hull`` to ``Hull.001``), its place in its level's
  pre-order (Blender sorts siblings by name) and, where the node's own transform read back in
  float32 is not exactly it (always for a node an animation moves), its exact rest matrix
  (row-major, translation in the last column, game frame, as ``madview pose`` prints);
* each further **mesh level** is a node ``SHIP LODn`` under the root with ``extras.homeworld`` =
  ``{"level": n}``, that level's objects below it.

A key missing from a record means what a missing key means in the game's file (a ``bOn1`` the
``.lod`` does not set is left out, not written as 0). Only JSON types Blender can hold as custom
properties are used: no nulls, no lists mixing strings and numbers.

:func:`read` checks every field a hostile or hand-edited glTF may get wrong; a field of the wrong
type is dropped with one warning naming its JSON path, never an error.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from madview.ship import Ship

__all__ = [
    "KEY",
    "Clip",
    "LevelRecord",
    "ShipRecord",
    "StartInfo",
    "TrackRecord",
    "level_of_node",
    "node_index",
    "read",
    "read_node",
    "record_of",
]

#: the extras key (materials and the document's own extras use it too)
KEY = "homeworld"
VERSION = 1

_SHP_KEYS = ("MadGunAnims", "MadDockAnims", "MadSpecialCaseAnims", "MadMothershipDockingAnims")
_GROUPS = {"MadGunAnims": 4, "MadDockAnims": 4, "MadSpecialCaseAnims": 4, "MadMothershipDockingAnims": 2}
_THRESHOLDS = ("madGunOpenDamagedHealthThreshold", "madWingOpenDamagedHealthThreshold")
_LEVEL_TYPES = ("Mesh", "TinySprite", "SubPixel", "Function", "NULL")
_SWITCH_KEYS = ("mOn", "mOff", "bOn", "bOff")
#: a name the game's text files can hold as one token: printable latin-1, no blank, no comma
_TOKEN = re.compile(r"[!-+\--~\xa1-\xff]+")
_POINT_COLOR = re.compile(r"[0-9 ,.+-]{1,64}")

Warn = Callable[[str], None]


@dataclass
class Clip:
    name: str
    start: float  # seconds, the .mad's float32 values
    end: float
    flags: int = 0


@dataclass
class TrackRecord:
    """One .mad track's real keys (float32 values, as the file holds them)."""

    name: str
    clips: list[int]  # indices into the record's clips
    times: np.ndarray  # (k,) seconds
    values: np.ndarray  # (k, 6)
    tcb: np.ndarray  # (k, 3)


@dataclass
class StartInfo:
    """MadStartInfo as the game's scanf read it (names None where it stopped before them)."""

    placed_flag: int
    placed_name: str | None
    built_flag: int
    built_name: str | None
    fields_read: int

    def text(self) -> str:
        """The value that scanf reads back to the same fields."""
        parts = [str(self.placed_flag), self.placed_name, str(self.built_flag), self.built_name]
        return " , ".join(str(p) for p in parts[: self.fields_read])


@dataclass
class LevelRecord:
    level: int
    type: str  # the .lod's spelling: Mesh, TinySprite, SubPixel, Function, NULL
    values: dict[str, float] = field(default_factory=dict)  # mOn/mOff/bOn/bOff the file sets


@dataclass
class ShipRecord:
    ship: str = ""
    race: str = ""
    fps: float | None = None
    level: int = 0
    clips: list[Clip] | None = None
    tracks: list[TrackRecord] = field(default_factory=list)
    has_shp: bool = False
    bind: bool = False
    groups: dict[str, list[list[str]]] = field(default_factory=dict)  # .shp key -> groups
    thresholds: dict[str, float] = field(default_factory=dict)  # .shp key -> value
    start: StartInfo | None = None
    levels: list[LevelRecord] | None = None  # None: no .lod recorded
    lod_globals: dict[str, Any] = field(default_factory=dict)  # pointColor, baseScalar, stripeScalar

    def to_json(self) -> dict:
        d: dict[str, Any] = {"version": VERSION, "ship": self.ship, "level": self.level}
        if self.race:
            d["race"] = self.race
        if self.fps is not None:
            d["fps"] = float(self.fps)
        if self.clips is not None:
            d["clips"] = [
                {"name": c.name, "start": float(c.start), "end": float(c.end), "flags": int(c.flags)}
                for c in self.clips
            ]
        if self.tracks:
            d["tracks"] = [
                {
                    "name": tr.name,
                    "clips": list(tr.clips),
                    "times": _floats(tr.times),
                    "values": [_floats(v) for v in tr.values],
                    "tcb": [_floats(v) for v in tr.tcb],
                }
                for tr in self.tracks
            ]
        if self.has_shp:
            shp: dict[str, Any] = {"bindAnimations": self.bind}
            if self.groups:
                shp["groups"] = {k: [list(g) for g in v] for k, v in self.groups.items()}
            if self.thresholds:
                shp["thresholds"] = {k: float(v) for k, v in self.thresholds.items()}
            if self.start is not None:
                s = self.start
                si: dict[str, Any] = {
                    "placedFlag": s.placed_flag,
                    "builtFlag": s.built_flag,
                    "fieldsRead": s.fields_read,
                }
                if s.placed_name is not None:
                    si["placedName"] = s.placed_name
                if s.built_name is not None:
                    si["builtName"] = s.built_name
                shp["startInfo"] = si
            d["shp"] = shp
        if self.levels is not None:
            lod: dict[str, Any] = {
                "levels": [{"level": lv.level, "type": lv.type, **lv.values} for lv in self.levels]
            }
            lod.update(self.lod_globals)
            d["lod"] = lod
        return d


def _f32(x: float) -> float:
    return float(np.float32(x))


def _floats(a) -> list[float]:
    """float32 values as the shortest decimals that read back to them."""
    return [float(str(v)) for v in np.asarray(a, np.float32).reshape(-1)]


def record_of(ship: Ship) -> ShipRecord:
    """The record of a loaded ship: its .shp keys, .lod levels and .mad clips as the files hold them."""
    from madview.formats import shp as shp_fmt
    from madview.ship import lod_table

    rec = ShipRecord(ship=ship.name, race=ship.race, level=int(ship.lod_index))
    mad = ship.mad
    if mad is not None:
        rec.fps = _f32(mad.fps) if mad.fps and math.isfinite(mad.fps) and mad.fps > 0 else None
        rec.clips = [Clip(a.name, _f32(a.start), _f32(a.end), int(a.flags)) for a in mad.animations]
        n = len(mad.animations)
        for tr in mad.tracks:
            if tr.n_keys < 3:  # no real key between the two padding keys
                continue
            rec.tracks.append(
                TrackRecord(
                    tr.name,
                    [i for i in range(n) if tr.takes_part(i)],
                    np.asarray(tr.real_times, np.float32),
                    np.asarray(tr.real_values, np.float32),
                    np.asarray(tr.real_tcb, np.float32),
                )
            )
    shp = ship.shp
    if shp is not None:
        rec.has_shp = True
        rec.bind = bool(shp.bind_animations)
        for kind in shp_fmt.KINDS:
            g = shp.anims.get(kind)
            if g is not None:
                rec.groups[shp_fmt.KIND_KEYS[kind]] = [list(x) for x in g.groups]
        for key, value in (
            (shp_fmt.KEY_GUN_THRESHOLD, shp.gun_threshold),
            (shp_fmt.KEY_WING_THRESHOLD, shp.wing_threshold),
        ):
            if shp.script.get(key) is not None:
                rec.thresholds[key] = _f32(value)
        si = shp.start_info
        if si is not None:
            rec.start = StartInfo(
                int(si.placed_flag), si.placed_name, int(si.built_flag), si.built_name, int(si.fields_read)
            )
    lod = ship.lod
    if lod is not None:
        table = lod_table(ship)
        rec.levels = []
        for lv, tl in zip(lod.levels, table.levels, strict=True):
            values: dict[str, float] = {}
            for key, v in (("mOn", lv.m_on), ("mOff", lv.m_off)):
                if v is not None:
                    values[key] = _f32(v)
            if tl.b_on_set:
                values["bOn"] = _f32(tl.b_on)
            if tl.b_off_set:
                values["bOff"] = _f32(tl.b_off)
            rec.levels.append(LevelRecord(lv.index, lv.type, values))
        script = lod.script
        if lod.point_color is not None:
            rec.lod_globals["pointColor"] = lod.point_color
        for key, value in (("baseScalar", lod.base_scalar), ("stripeScalar", lod.stripe_scalar)):
            if script is not None and script.get(key) is not None:
                rec.lod_globals[key] = _f32(value)
    return rec


# ---------------------------------------------------------------------------- reading


class _Checker:
    """Type checks that warn once per bad field (its JSON path) and give None."""

    def __init__(self, where: str, warn: Warn):
        self.where, self.warn = where, warn

    def bad(self, path: str, expected: str) -> None:
        self.warn(f"{self.where}.{path.lstrip('.')}: expected {expected}; ignored")

    def num(self, d: dict, key: str, path: str, lo: float = -math.inf, hi: float = math.inf) -> float | None:
        if key not in d:
            return None
        v = d[key]
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or not lo <= v <= hi
        ):
            self.bad(f"{path}.{key}", f"a finite number in {lo:g}..{hi:g}")
            return None
        return float(v)

    def int_(self, d: dict, key: str, path: str, lo: int, hi: int) -> int | None:
        v = d.get(key)
        if key not in d:
            return None
        if (
            isinstance(v, bool)
            or not isinstance(v, (int, float))
            or not math.isfinite(v)
            or v != int(v)
            or not lo <= v <= hi
        ):
            self.bad(f"{path}.{key}", f"a whole number in {lo}..{hi}")
            return None
        return int(v)

    def token(self, v: object, path: str) -> str | None:
        if not isinstance(v, str) or len(v) > 255 or not _TOKEN.fullmatch(v):
            self.bad(path, "a name of printable latin-1 characters without blanks or commas")
            return None
        return v

    def dict_(self, d: dict, key: str, path: str) -> dict | None:
        if key not in d:
            return None
        v = d[key]
        if not isinstance(v, dict):
            self.bad(f"{path}.{key}", "an object")
            return None
        return v


def read(extras: object, where: str, warn: Warn) -> ShipRecord | None:
    """The ship record in a root node's ``extras`` (None when it has none). ``where`` names the
    node in messages (``nodes[0].extras.homeworld``)."""
    if not isinstance(extras, dict) or KEY not in extras:
        return None
    d = extras[KEY]
    ck = _Checker(where, warn)
    if not isinstance(d, dict) or "ship" not in d:
        return None
    rec = ShipRecord()
    if isinstance(d.get("ship"), str):
        rec.ship = d["ship"]
    race = d.get("race")
    if isinstance(race, str) and re.fullmatch(r"[A-Za-z0-9_]{1,64}", race):
        rec.race = race
    fps = ck.num(d, "fps", "", 1e-3, 1000.0)
    rec.fps = fps
    lvl = ck.int_(d, "level", "", 0, 5)
    rec.level = lvl or 0
    if "clips" in d:
        rec.clips = _clips(d["clips"], ck)
    if "tracks" in d:
        rec.tracks = _tracks(d["tracks"], ck, len(rec.clips or []))
    shp = ck.dict_(d, "shp", "")
    if shp is not None:
        _shp(rec, shp, ck)
    lod = ck.dict_(d, "lod", "")
    if lod is not None:
        _lod(rec, lod, ck)
    return rec


def _clips(v: object, ck: _Checker) -> list[Clip] | None:
    if not isinstance(v, list) or len(v) > 1024:
        ck.bad("clips", "a list of clips")
        return None
    out = []
    for i, c in enumerate(v):
        p = f"clips[{i}]"
        if not isinstance(c, dict) or not isinstance(c.get("name"), str):
            ck.bad(p, "an object with a name")
            continue
        start, end = ck.num(c, "start", p, -1e9, 1e9), ck.num(c, "end", p, -1e9, 1e9)
        if start is None or end is None or end < start:
            ck.bad(p, "start and end times, start <= end")
            continue
        flags = ck.int_(c, "flags", p, 0, 2**31 - 1) or 0
        out.append(Clip(c["name"], start, end, flags))
    return out


def _array(v: object, width: int, n: int | None) -> np.ndarray | None:
    """A list of ``n`` finite numbers (width 1) or of ``n`` lists of ``width``, as float32; else None."""
    rows = v if isinstance(v, list) else None
    if rows is None or (n is not None and len(rows) != n) or len(rows) > 100_000:
        return None
    flat = rows if width == 1 else [x for r in rows if isinstance(r, list) and len(r) == width for x in r]
    if len(flat) != len(rows) * width:
        return None
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in flat):
        return None
    a = np.asarray(flat, np.float64)
    if np.abs(a).max(initial=0.0) > 3.4e38:
        return None
    a = a.astype(np.float32)
    return a if width == 1 else a.reshape(-1, width)


def _tracks(v: object, ck: _Checker, n_clips: int) -> list[TrackRecord]:
    if not isinstance(v, list) or len(v) > 65_535:
        ck.bad("tracks", "a list of tracks")
        return []
    out = []
    for i, tr in enumerate(v):
        p = f"tracks[{i}]"
        ok = isinstance(tr, dict) and isinstance(tr.get("name"), str) and isinstance(tr.get("clips"), list)
        times = _array(tr.get("times"), 1, None) if ok else None
        n = len(times) if times is not None else 0
        values = _array(tr.get("values"), 6, n) if n else None
        tcb = _array(tr.get("tcb"), 3, n) if values is not None else None
        clips = tr.get("clips") if ok else None
        if (
            tcb is None
            or times is None
            or values is None
            or not isinstance(clips, list)
            or not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c < n_clips for c in clips)
            or bool(np.any(np.diff(times) <= 0))
        ):
            ck.bad(p, "name, clips (indices into clips), increasing times, values (6 each), tcb (3 each)")
            continue
        out.append(TrackRecord(tr["name"], sorted(set(clips)), times, values, tcb))
    return out


def _shp(rec: ShipRecord, shp: dict, ck: _Checker) -> None:
    rec.has_shp = True
    bind = shp.get("bindAnimations", False)
    rec.bind = bind if isinstance(bind, bool) else bool(bind) if isinstance(bind, int) else False
    groups = ck.dict_(shp, "groups", "shp")
    for key, v in (groups or {}).items():
        p = f"shp.groups.{key}"
        if key not in _GROUPS:
            ck.bad(p, f"one of {', '.join(_SHP_KEYS)}")
            continue
        if not isinstance(v, list) or len(v) != _GROUPS[key] or not all(isinstance(g, list) for g in v):
            ck.bad(p, f"{_GROUPS[key]} lists of clip names")
            continue
        lists = []
        for gi, g in enumerate(v):
            names = [ck.token(n, f"{p}[{gi}][{ni}]") for ni, n in enumerate(g[:256])]
            lists.append([n for n in names if n is not None])
        rec.groups[key] = lists
    th = ck.dict_(shp, "thresholds", "shp")
    for key in list(th or {}):
        assert th is not None
        if key not in _THRESHOLDS:
            ck.bad(f"shp.thresholds.{key}", f"one of {', '.join(_THRESHOLDS)}")
            continue
        val = ck.num(th, key, "shp.thresholds", -1e30, 1e30)
        if val is not None:
            rec.thresholds[key] = val
    si = ck.dict_(shp, "startInfo", "shp")
    if si is not None:
        n = ck.int_(si, "fieldsRead", "shp.startInfo", 0, 4)
        pf = ck.int_(si, "placedFlag", "shp.startInfo", -(2**31), 2**31 - 1) or 0
        bf = ck.int_(si, "builtFlag", "shp.startInfo", -(2**31), 2**31 - 1) or 0
        pn = ck.token(si["placedName"], "shp.startInfo.placedName") if "placedName" in si else None
        bn = ck.token(si["builtName"], "shp.startInfo.builtName") if "builtName" in si else None
        if n is None:
            n = 4 if bn is not None else 3 if "builtFlag" in si else 2 if pn is not None else 1
        # scanf stops at the first field it cannot read: keep the fields up to the first missing name
        if n >= 2 and pn is None:
            n = 1
        if n >= 4 and bn is None:
            n = 3
        rec.start = StartInfo(pf, pn, bf, bn, n)


def _lod(rec: ShipRecord, lod: dict, ck: _Checker) -> None:
    levels = lod.get("levels")
    if not isinstance(levels, list) or len(levels) > 6:
        ck.bad("lod.levels", "a list of at most 6 levels")
        return
    out: list[LevelRecord] = []
    for i, lv in enumerate(levels):
        p = f"lod.levels[{i}]"
        if not isinstance(lv, dict) or lv.get("type") not in _LEVEL_TYPES or lv.get("level") != i:
            ck.bad(p, f"{{level: {i}, type: {'/'.join(_LEVEL_TYPES)}, ...}} (levels in order from 0)")
            break
        values = {}
        for key in _SWITCH_KEYS:
            v = ck.num(lv, key, p, -3.4e38, 3.4e38)
            if v is not None:
                values[key] = v
        out.append(LevelRecord(i, lv["type"], values))
    rec.levels = out
    pc = lod.get("pointColor")
    if pc is not None:
        if isinstance(pc, str) and _POINT_COLOR.fullmatch(pc):
            rec.lod_globals["pointColor"] = pc
        else:
            ck.bad("lod.pointColor", "a colour like '200,200,210'")
    for key in ("baseScalar", "stripeScalar"):
        v = ck.num(lod, key, "lod", -1e30, 1e30)
        if v is not None:
            rec.lod_globals[key] = v


def node_index(extras: object) -> int | None:
    """An object node's recorded place in its level's pre-order, else None."""
    d = extras.get(KEY) if isinstance(extras, dict) else None
    v = d.get("index") if isinstance(d, dict) else None
    return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**31 else None


def read_node(extras: object) -> tuple[str | None, np.ndarray | None]:
    """An object node's recorded game name and rest matrix (None for each it lacks or gets wrong:
    a hand-edited node then simply keeps its glTF name and transform)."""
    d = extras.get(KEY) if isinstance(extras, dict) else None
    if not isinstance(d, dict):
        return None, None
    name = d.get("name") if isinstance(d.get("name"), str) else None
    rest = None
    r = d.get("rest")
    if isinstance(r, list) and len(r) == 4 and all(isinstance(row, list) and len(row) == 4 for row in r):
        flat = [x for row in r for x in row]
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in flat):
            m = np.array(flat, np.float64).reshape(4, 4)
            if np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
                rest = m
    return name, rest


def level_of_node(extras: object) -> int | None:
    """The mesh level a ``SHIP LODn`` group node stands for, else None."""
    d = extras.get(KEY) if isinstance(extras, dict) else None
    if not isinstance(d, dict) or set(d) != {"level"}:
        return None
    v = d["level"]
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 5:
        return None
    return v
