"""The snapshot SPEC: a TOML file of views, validated into :class:`Spec` / :class:`ViewSpec`.

Every problem is one :class:`SpecError` line naming the SPEC file, the view and the field.
The format is described in :mod:`madview.qa.snapshot` and docs/snapshot.md.
"""

from __future__ import annotations

import fnmatch
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from madview.errors import MadviewError, UsageError
from madview.render.context import HEADLESS_BACKENDS

if TYPE_CHECKING:
    from madview.scenario import Scenario

TIME_WORDS = ("start", "middle", "end")
BACKENDS = HEADLESS_BACKENDS
SAMPLES = (0, 1, 2, 4, 8)
FRAMES = ("clip", "times")
DEFAULT_SIZE = (320, 180)
MAX_FRAME_SAMPLES = 121

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")
_RESERVED_SUFFIXES = (".actual", ".expected", ".diff")
_RESERVED_NAMES = ("contact", "manifest", "failures")
_BIG_COLON = re.compile(r"\.big:", re.IGNORECASE)

_COMMON = (
    "size",
    "camera",
    "health",
    "team_colors",
    "seed",
    "lod",
    "distance",
    "data",
    "grid",
    "axes",
    "wireframe",
    "frame",
    "time",
    "times",
)
DEFAULT_KEYS = frozenset(_COMMON + ("backend", "samples"))
VIEW_KEYS = frozenset(_COMMON + ("ship", "name", "anim", "open", "close", "start"))


class SpecError(MadviewError):
    """A SPEC that cannot be used: one line naming the file, the view and the field."""


# ----------------------------------------------------------------------------- the SPEC


@dataclass(frozen=True)
class Shot:
    """One image of a view: a time (seconds, or a word resolved per ship) and its file stem."""

    time: float | str  # seconds, or "start" / "middle" / "end"
    label: str  # "0.750s" / "end"
    stem: str  # file name without ".png"


@dataclass
class ViewSpec:
    """One [[view]] of a SPEC (or one fixture call), validated, defaults applied."""

    name: str
    ship: str  # what load_ship gets: an absolute path or ARCHIVE.big:PATH
    ship_text: str  # as written
    scenario: Scenario  # imported lazily: the SPEC parser loads no animation code
    shots: list[Shot]
    size: tuple[int, int] = DEFAULT_SIZE
    camera: tuple[float, float, float | None] | None = None
    base: tuple[int, int, int] | None = None
    stripe: tuple[int, int, int] | None = None
    grid: bool = True
    axes: bool = True
    wireframe: bool = False
    frame: str = "clip"
    lod: int = 0
    data: list[str] = field(default_factory=list)
    #: the camera's distance from the ship's origin: the level the game picks there is drawn
    #: (madview.lod.pick at the default scale, as ``render --distance``); None: ``lod`` as given
    distance: float | None = None

    def scenario_json(self) -> dict:
        sc = self.scenario
        d: dict[str, object] = {"label": sc.label()}
        for k in ("anim", "action", "kind", "start", "seed"):
            v = getattr(sc, k)
            if v is not None:
                d[k] = v
        if sc.action:
            d["health"] = sc.health
        return d

    def framing_key(self) -> dict:
        """What the camera a view is framed with depends on in the SPEC (besides the ship's
        animation): a recorded camera is reused only while these are unchanged. JSON-plain."""
        return {
            "ship": self.ship_text,
            "scenario": self.scenario_json(),
            "size": list(self.size),
            "camera": list(self.camera) if self.camera is not None else None,
            "frame": self.frame,
            "lod": self.lod,
            "distance": self.distance,
        }


@dataclass(frozen=True)
class KnownFailure:
    """One ``known_failures`` entry: a view name or image stem (a glob, any case) and why."""

    pattern: str
    reason: str = ""

    def matches(self, view: str, stem: str) -> bool:
        p = self.pattern.lower()
        return fnmatch.fnmatchcase(view.lower(), p) or fnmatch.fnmatchcase(stem.lower(), p)


@dataclass
class Spec:
    path: Path
    views: list[ViewSpec]
    backend: str = "auto"
    samples: int = 4
    selected: list[str] | None = None  # the --view patterns this Spec was cut down with
    known_failures: list[KnownFailure] = field(default_factory=list)

    def known(self, view: str, stem: str) -> KnownFailure | None:
        """The ``known_failures`` entry that covers image ``stem`` of ``view``, or None."""
        return next((k for k in self.known_failures if k.matches(view, stem)), None)

    def shots(self):
        for v in self.views:
            for s in v.shots:
                yield v, s

    def select(self, patterns) -> Spec:
        """The views whose names match any of ``patterns`` (globs: ``*``, ``?``, ``[...]``;
        case-insensitive, like the names' uniqueness), in the SPEC's order. None or empty: all.
        A pattern that matches no view is a :class:`~madview.errors.UsageError` listing the views."""
        if not patterns:
            return self
        pats = [str(p) for p in patterns]
        keep = []
        for p in pats:
            if not any(fnmatch.fnmatchcase(v.name.lower(), p.lower()) for v in self.views):
                names = ", ".join(v.name for v in self.views[:12]) + (" ..." if len(self.views) > 12 else "")
                raise UsageError(f"--view {p!r} matches no view of {self.path} (its views: {names})")
        for v in self.views:
            if any(fnmatch.fnmatchcase(v.name.lower(), p.lower()) for p in pats):
                keep.append(v)
        return Spec(
            path=self.path,
            views=keep,
            backend=self.backend,
            samples=self.samples,
            selected=pats,
            known_failures=self.known_failures,
        )


class Where:
    """Says where a value came from, for one-line errors."""

    def __init__(self, spec_name: str, view: str | None, relative_to: str = "the SPEC file"):
        self.spec_name = spec_name
        self.view = view
        self.relative_to = relative_to  # what relative paths are relative to, for messages

    def err(self, fieldname: str | None, message: str) -> SpecError:
        parts = [self.spec_name]
        if self.view:
            parts.append(self.view)
        if fieldname:
            parts.append(fieldname)
        return SpecError(": ".join(parts) + ": " + message)


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _show(v) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def parse_size(v, w: Where) -> tuple[int, int]:
    if isinstance(v, str):
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", v)
        if not m:
            raise w.err("size", f'expected "WIDTHxHEIGHT" like "320x180" or [320, 180], not {_show(v)}')
        wh = int(m.group(1)), int(m.group(2))
    elif (
        isinstance(v, list) and len(v) == 2 and all(isinstance(x, int) and not isinstance(x, bool) for x in v)
    ):
        wh = int(v[0]), int(v[1])
    else:
        raise w.err("size", f'expected "WIDTHxHEIGHT" like "320x180" or [320, 180], not {_show(v)}')
    if not all(8 <= x <= 4096 for x in wh):
        raise w.err("size", f"width and height must be 8..4096, not {wh[0]}x{wh[1]}")
    return wh


def _camera(v, w: Where) -> tuple[float, float, float | None]:
    if isinstance(v, str):
        parts = [p.strip() for p in v.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise w.err(
                "camera", f'expected "AZIMUTH,ELEVATION[,DISTANCE]" numbers like "-35,25", not {_show(v)}'
            ) from None
    elif isinstance(v, list) and all(_is_number(x) for x in v):
        vals = [float(x) for x in v]
    else:
        raise w.err("camera", f'expected "AZIMUTH,ELEVATION[,DISTANCE]" or [az, el, dist], not {_show(v)}')
    if len(vals) not in (2, 3):
        raise w.err("camera", f"expected 2 or 3 numbers (azimuth, elevation[, distance]), not {_show(v)}")
    from madview.render.camera import camera_problem

    problem = camera_problem(vals, _show(v))
    if problem:
        raise w.err("camera", problem)
    return vals[0], vals[1], (vals[2] if len(vals) == 3 else None)


def _hex(p, w: Where) -> tuple[int, int, int]:
    from madview.model import hex_color

    rgb = hex_color(p)
    if rgb is None:
        raise w.err("team_colors", f"{p!r} is not a hex colour like 2848a0")
    return rgb


def _team_colors(v, w: Where):
    parts = v.split(",") if isinstance(v, str) else v
    if not isinstance(parts, list) or len(parts) != 2 or not all(isinstance(p, str) for p in parts):
        raise w.err("team_colors", f'expected "BASE,STRIPE" as hex like "c0c0c8,2848a0", not {_show(v)}')
    return _hex(parts[0], w), _hex(parts[1], w)


def _distance(v, w: Where) -> float:
    if not _is_number(v) or not (math.isfinite(float(v)) and float(v) > 0):
        raise w.err(
            "distance", f"expected a distance above 0 (world units from the ship's origin), not {_show(v)}"
        )
    return float(v)


def _lod_or_distance(d: dict, defaults: dict, w: Where) -> tuple[int, float | None]:
    """A view's ``lod`` and ``distance``: one of them; the view's own field wins over the
    default of the other (a view with ``distance`` ignores a default ``lod``)."""
    if "lod" in d and "distance" in d:
        raise w.err(
            "distance", "give lod (a level forced) or distance (the level the game picks there), not both"
        )
    if "lod" in d:
        return _int(d["lod"], w, "lod", 0), None
    if "distance" in d:
        return 0, _distance(d["distance"], w)
    return defaults.get("lod") or 0, defaults.get("distance")


def _fraction(v, w: Where, name: str) -> float:
    if not _is_number(v) or not (0.0 <= float(v) <= 1.0):
        raise w.err(name, f"expected a number 0..1, not {_show(v)}")
    return float(v)


def _int(v, w: Where, name: str, lo: int | None = None) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or (lo is not None and v < lo):
        more = f" >= {lo}" if lo is not None else ""
        raise w.err(name, f"expected a whole number{more}, not {_show(v)}")
    return int(v)


def _bool(v, w: Where, name: str) -> bool:
    if not isinstance(v, bool):
        raise w.err(name, f"expected true or false, not {_show(v)}")
    return v


def _text(v, w: Where, name: str) -> str:
    if not isinstance(v, str) or not v.strip():
        raise w.err(name, f"expected a non-empty string, not {_show(v)}")
    return v.strip()


def _choice(v, w: Where, name: str, choices) -> str:
    s = v.strip().lower() if isinstance(v, str) else None
    if s is None or s not in choices:
        raise w.err(name, f"expected one of {', '.join(choices)}, not {_show(v)}")
    return s


def time_label(t: float | str) -> str:
    return t if isinstance(t, str) else f"{float(t):.3f}s"


def _times(d: dict, w: Where) -> list[float | str] | None:
    if "time" in d and "times" in d:
        raise w.err("time", "give time or times, not both")
    if "time" in d:
        raw, name = [d["time"]], "time"
    elif "times" in d:
        raw, name = d["times"], "times"
        if not isinstance(raw, list) or not raw:
            raise w.err(
                "times", f'expected a non-empty list of seconds or "start"/"middle"/"end", not {_show(raw)}'
            )
    else:
        return None
    out: list[float | str] = []
    for t in raw:
        if isinstance(t, str) and t.strip().lower() in TIME_WORDS:
            out.append(t.strip().lower())
        elif _is_number(t) and math.isfinite(float(t)) and float(t) >= 0:
            out.append(float(t))
        else:
            raise w.err(name, f'expected seconds >= 0 or "start"/"middle"/"end", not {_show(t)}')
    labels = [time_label(t) for t in out]
    dup = next((x for i, x in enumerate(labels) if x in labels[:i]), None)
    if dup is not None:
        raise w.err(name, f"time {dup} is listed twice (times are kept to the millisecond in file names)")
    return out


def _resolve_path(text: str, base: Path) -> str:
    p = Path(os.path.expanduser(text))
    return str(p if p.is_absolute() else base / p)


def resolve_ship(text: str, base: Path) -> str:
    """A ship as written (relative to ``base``; ``ARCHIVE.big:PATH`` allowed) -> what load_ship gets."""
    hits = [m.end() for m in _BIG_COLON.finditer(text)]
    for end in hits:
        archive = _resolve_path(text[: end - 1], base)
        if os.path.isfile(archive):
            return f"{archive}:{text[end:]}"
    if hits:
        return f"{_resolve_path(text[: hits[0] - 1], base)}:{text[hits[0] :]}"
    return _resolve_path(text, base)


def _check_ship(resolved: str, text: str, w: Where) -> None:
    hits = [m.end() for m in _BIG_COLON.finditer(resolved)]
    if hits:
        archive = resolved[: hits[0] - 1]
        if not os.path.isfile(archive):
            raise w.err("ship", f"no such archive {archive} (from {text!r})")
        if not resolved[hits[0] :].strip("/\\ "):
            raise w.err("ship", f"name a file inside the archive, like {text}R1/Kestrel.shp")
        return
    p = Path(resolved)
    if not os.path.isfile(p):  # False, not OSError, for a name too long for the system (Path.is_file raises)
        raise w.err("ship", f"no such file {p} (from {text!r}; paths are relative to {w.relative_to})")


def check_name(name, w: Where, what: str = "name") -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise w.err(
            what,
            f"{_show(name)} is not a file-name-safe name: use letters, digits, '_', '-', '.' "
            "(up to 100, starting with a letter or digit)",
        )
    low = name.lower()
    if low.endswith(_RESERVED_SUFFIXES) or low in _RESERVED_NAMES:
        raise w.err(what, f"{name!r} is reserved (it would collide with the files snapshot writes)")
    return name


def make_view(d: dict, base: Path, where: Where, defaults: dict | None = None, *, keys=VIEW_KEYS) -> ViewSpec:
    """Validate one view's fields (``defaults`` already validated) and build a :class:`ViewSpec`."""
    from madview.anim.states import KINDS
    from madview.scenario import Scenario

    unknown = sorted(set(d) - set(keys))
    if unknown:
        raise where.err(unknown[0], f"unknown field (expected one of {', '.join(sorted(keys))})")
    defaults = defaults or {}
    name = check_name(d.get("name"), where) if "name" in d else None
    if name is None:
        raise where.err("name", "missing (every view needs a unique name: its image file's name)")
    if "ship" not in d:
        raise where.err(
            "ship",
            f"missing (a .shp/.geo/.peo/.mad path relative to {where.relative_to}, or ARCHIVE.big:PATH)",
        )
    ship_text = _text(d["ship"], where, "ship")
    ship = resolve_ship(ship_text, base)
    _check_ship(ship, ship_text, where)

    given = [k for k in ("anim", "open", "close", "start") if k in d]
    if len(given) > 1:
        raise where.err(given[1], f"give one of anim, open, close, start, not both {given[0]} and {given[1]}")
    anim = action = kind = start = None
    if "anim" in d:
        anim = _text(d["anim"], where, "anim")
    elif "open" in d or "close" in d:
        action = "open" if "open" in d else "close"
        kind = _choice(d[action], where, action, KINDS)
    elif "start" in d:
        start = _choice(d["start"], where, "start", ("placed", "built"))

    def get(key, conv):
        if key in d:
            return conv(d[key])
        return defaults.get(key)

    health = get("health", lambda v: _fraction(v, where, "health"))
    seed = get("seed", lambda v: _int(v, where, "seed"))
    sc = Scenario(
        anim=anim, action=action, kind=kind, health=1.0 if health is None else health, start=start, seed=seed
    )
    times = _times(d, where)
    if times is None:
        times = defaults.get("times") or [0.0]
    multi = len(times) > 1
    shots = [Shot(t, time_label(t), f"{name}-{time_label(t)}" if multi else name) for t in times]
    colors = get("team_colors", lambda v: _team_colors(v, where))
    data = get("data", lambda v: _data(v, base, where))
    lod, distance = _lod_or_distance(d, defaults, where)
    v = ViewSpec(
        name=name,
        ship=ship,
        ship_text=ship_text,
        scenario=sc,
        shots=shots,
        size=get("size", lambda v: parse_size(v, where)) or DEFAULT_SIZE,
        camera=get("camera", lambda v: _camera(v, where)),
        base=colors[0] if colors else None,
        stripe=colors[1] if colors else None,
        lod=lod,
        distance=distance,
        data=list(data or []),
        frame=get("frame", lambda v: _choice(v, where, "frame", FRAMES)) or "clip",
    )
    if v.distance is not None and v.camera is not None and v.camera[2] is not None:
        raise where.err(
            "camera", "with distance give azimuth,elevation only (the camera's distance is distance's)"
        )
    for flag in ("grid", "axes", "wireframe"):
        val = get(flag, lambda v, f=flag: _bool(v, where, f))
        if val is not None:
            setattr(v, flag, val)
    return v


def _data(v, base: Path, w: Where) -> list[str]:
    items = [v] if isinstance(v, str) else v
    if not isinstance(items, list) or not all(isinstance(x, str) and x.strip() for x in items):
        raise w.err("data", f"expected a folder/archive path or a list of them, not {_show(v)}")
    out = []
    for x in items:
        p = _resolve_path(x.strip(), base)
        if not os.path.exists(p):
            raise w.err("data", f"no such folder or archive {p} (from {x!r}; relative to {w.relative_to})")
        out.append(p)
    return out


def _defaults(d, base: Path, w: Where) -> dict:
    if not isinstance(d, dict):
        raise w.err(None, "expected a [defaults] table")
    unknown = sorted(set(d) - DEFAULT_KEYS)
    if unknown:
        raise w.err(unknown[0], f"unknown field (expected one of {', '.join(sorted(DEFAULT_KEYS))})")
    out: dict = {}
    conv = {
        "size": lambda v: parse_size(v, w),
        "camera": lambda v: _camera(v, w),
        "health": lambda v: _fraction(v, w, "health"),
        "team_colors": lambda v: _team_colors(v, w),
        "seed": lambda v: _int(v, w, "seed"),
        "lod": lambda v: _int(v, w, "lod", 0),
        "distance": lambda v: _distance(v, w),
        "data": lambda v: _data(v, base, w),
        "grid": lambda v: _bool(v, w, "grid"),
        "axes": lambda v: _bool(v, w, "axes"),
        "wireframe": lambda v: _bool(v, w, "wireframe"),
        "frame": lambda v: _choice(v, w, "frame", FRAMES),
        "backend": lambda v: _choice(v, w, "backend", BACKENDS),
        "samples": lambda v: _samples(v, w),
    }
    for k, f in conv.items():
        if k in d:
            out[k] = f(d[k])
    if "lod" in out and "distance" in out:
        raise w.err(
            "distance", "give lod (a level forced) or distance (the level the game picks there), not both"
        )
    t = _times(d, w)
    if t is not None:
        out["times"] = t
    return out


def _samples(v, w: Where) -> int:
    if not isinstance(v, int) or isinstance(v, bool) or v not in SAMPLES:
        raise w.err("samples", f"expected one of {', '.join(map(str, SAMPLES))}, not {_show(v)}")
    return int(v)


def parse_spec(text: str, path: str | os.PathLike = "snapshot.toml") -> Spec:
    """A SPEC from TOML text; relative paths in it are relative to ``path``'s folder."""
    path = Path(path)
    spec_name = str(path)
    base = path.parent.absolute()
    top = Where(spec_name, None)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise top.err(None, f"not valid TOML: {' '.join(str(e).split())}") from None
    unknown = sorted(set(doc) - {"defaults", "view", "known_failures"})
    if unknown:
        hint = " (views are [[view]] tables)" if unknown[0] in ("views", "ship", "ships") else ""
        raise top.err(
            unknown[0],
            f"unknown key or table{hint}; a SPEC has [defaults], [[view]] entries and known_failures",
        )
    dw = Where(spec_name, "[defaults]")
    defaults = _defaults(doc.get("defaults", {}), base, dw)
    views_raw = doc.get("view")
    if views_raw is None:
        raise top.err(None, "no views: add [[view]] tables with ship, name and anim/open/close/start")
    if not isinstance(views_raw, list) or not all(isinstance(v, dict) for v in views_raw):
        raise top.err("view", "expected [[view]] tables (an array of tables)")
    views: list[ViewSpec] = []
    stems: dict[str, str] = {}
    names: dict[str, int] = {}
    for i, vd in enumerate(views_raw, 1):
        label = f"view {i}" + (f" ({vd['name']!r})" if isinstance(vd.get("name"), str) else "")
        w = Where(spec_name, label)
        v = make_view(vd, base, w, defaults)
        low = v.name.lower()
        if low in names:
            raise w.err(
                "name",
                f"{v.name!r} is already the name of view {names[low]} (names must be unique, ignoring case)",
            )
        names[low] = i
        for s in v.shots:
            k = s.stem.lower()
            if k in stems:
                raise w.err("name", f"image {s.stem}.png would also be written by {stems[k]}")
            stems[k] = label
        views.append(v)
    known = _known_failures(doc.get("known_failures", []), top, views)
    return Spec(
        path=path,
        views=views,
        backend=defaults.get("backend", "auto"),
        samples=defaults.get("samples", 4),
        known_failures=known,
    )


def _known_failures(v, w: Where, views: list[ViewSpec]) -> list[KnownFailure]:
    """``known_failures = ["halberd-*", {view = "kestrel-end", reason = "driver bug 123"}]``: each a
    view name or image stem (glob, any case) that must match something the SPEC makes."""
    if not isinstance(v, list):
        raise w.err(
            "known_failures",
            f"expected a list of view names or {{view = ..., reason = ...}} tables, not {_show(v)}",
        )
    out = []
    for i, item in enumerate(v, 1):
        where = f"known_failures[{i}]"
        pat: object
        if isinstance(item, str):
            pat, reason = item, ""
        elif isinstance(item, dict):
            extra = sorted(set(item) - {"view", "reason"})
            if extra:
                raise w.err(where, f"unknown field {extra[0]!r} (expected view and reason)")
            pat, reason = item.get("view"), item.get("reason", "")
            if not isinstance(reason, str):
                raise w.err(where, f"reason: expected a string, not {_show(reason)}")
        else:
            raise w.err(
                where, f"expected a view name or a {{view = ..., reason = ...}} table, not {_show(item)}"
            )
        if not isinstance(pat, str) or not pat.strip():
            raise w.err(where, f"view: expected a view name or image stem (a glob), not {_show(pat)}")
        k = KnownFailure(pat.strip(), reason.strip())
        if not any(k.matches(vs.name, s.stem) for vs in views for s in vs.shots):
            raise w.err(where, f"{pat!r} matches no view or image of the SPEC")
        out.append(k)
    return out


def load_spec(path: str | os.PathLike) -> Spec:
    p = Path(path)
    if os.path.isdir(p):
        raise SpecError(f"{p}: is a folder; give the SPEC file (a .toml)")
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise SpecError(f"{p}: no such SPEC file") from None
    except OSError as e:
        raise SpecError(f"{p}: cannot read ({e.strerror or e})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SpecError(f"{p}: not UTF-8 text (byte {e.start})") from None
    return parse_spec(text, p)
