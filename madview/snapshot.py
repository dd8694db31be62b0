"""Screenshot regression tests for ships: a SPEC of views, recorded baselines, comparisons.

``madview snapshot record SPEC -o DIR`` renders every view of a SPEC headless into DIR
(one PNG per view and time, ``manifest.json``, ``contact.png``); ``madview snapshot
compare SPEC DIR`` renders them again and compares with the stored images using the
project's one image metric (:mod:`madview.render.imagecompare`: a pixel differs when a
channel moved by more than 16 of 255; an image fails when more than 0.05 % of its pixels
differ). The pytest fixture ``madview_snapshot`` (:mod:`madview.pytest_plugin`) does the
same inside a test.

The SPEC (TOML)
---------------
::

    [defaults]                     # all optional; a view's own field wins
    size = "320x180"               # or [320, 180]
    camera = "-35,25"              # azimuth,elevation[,distance]  (or [-35, 25] / [-35, 25, 400])
    health = 1.0                   # 0..1, for open/close (damaged variants)
    team_colors = "c0c0c8,2848a0"  # base,stripe as hex (or ["c0c0c8", "2848a0"])
    backend = "auto"               # auto | egl | osmesa   (defaults only: one context per run)
    samples = 4                    # MSAA 0, 1, 2, 4, 8     (defaults only)
    frame = "clip"                 # "clip": the camera frames the whole clip; "times": only the times shown
    grid = true                    # ground grid;  axes = true: world axes;  wireframe = false
    data = ["../HomeworldData"]    # extra folders/archives to search (relative to the SPEC)
    lod = 0
    times = [0.0]                  # default times

    [[view]]
    name = "kestrel-open"          # unique (case-insensitively); the image file's name
    ship = "ships/R1/Kestrel.shp"  # relative to the SPEC file, or "Fleet.big:R1/Kestrel.shp"
    anim = "Wings_Open"            # exactly one of anim / open / close / start, or none (rest pose)
    times = [0, 0.75, "end"]       # seconds, or "start" / "middle" / "end" of the clip; or time = 1.5

    [[view]]
    name = "halberd-gun-damaged"
    ship = "ships/R1/Halberd.shp"
    open = "gun"                   # a state-machine request (gun, dock, special, door) at time 0
    health = 0.3
    time = "end"

A view with one time is stored as ``NAME.png``; with several, ``NAME-0.750s.png`` /
``NAME-end.png`` per time.

The camera
----------
``record`` frames each view on the whole clip (``frame = "clip"``, as ``madview render``
does for a GIF; ``"times"``: on the times shown), so adding a time does not move it, and
stores that framing in ``manifest.json`` under ``views.NAME.framing``: azimuth, elevation,
distance, target, field of view, clip radius, and the box the ground grid is laid out for
(:class:`madview.headless.Framing`). ``compare`` renders each view with exactly that
framing, so an edit that changes how far a clip reaches (a wing that swings wider) does not
re-frame the picture: only the moved part differs, and the diff points at it. A view is
framed anew, with a note, when ``--reframe`` is given, when the manifest has no framing for
it (an older record), or when what the camera depends on in the SPEC changed since the
record (its ``ship``, scenario, ``size``, ``camera``, ``frame`` or ``lod``). Re-record on
purpose to accept a new framing. The pytest fixture stores the same framing beside its
baselines as ``NAME.camera.json`` (:mod:`madview.pytest_plugin`).

Failures and filters
--------------------
``compare`` marks each image PASS, FAIL (over the threshold, or another size), MISSING (no
baseline) or ERROR (the view's ship could not be loaded or rendered: the row carries the
one-line error and the other views are still compared); any but PASS exits 1. ``--view
NAME`` (repeatable; a glob such as ``'kestrel-*'``, any case) limits ``record`` or
``compare`` to the matching views; a pattern that matches no view is an error (exit 2).
``record --view`` leaves the other views' images and manifest entries alone and needs
``--force`` only when the chosen views' own images exist.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import MadviewError, UsageError

__all__ = [
    "CONTACT",
    "FAILURE_DIR",
    "MANIFEST",
    "CompareResult",
    "Renderer",
    "Row",
    "Shot",
    "Spec",
    "SpecError",
    "ViewSpec",
    "compare",
    "compare_image",
    "format_table",
    "load_spec",
    "make_view",
    "parse_spec",
    "record",
    "stored_framing",
]

MANIFEST = "manifest.json"
CONTACT = "contact.png"
FAILURE_DIR = "_failures"
FAILURE_INDEX = "failures.json"
TIME_WORDS = ("start", "middle", "end")
BACKENDS = ("auto", "egl", "osmesa")
SAMPLES = (0, 1, 2, 4, 8)
FRAMES = ("clip", "times")
DEFAULT_SIZE = (320, 180)
MAX_FRAME_SAMPLES = 121

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")
_RESERVED_SUFFIXES = (".actual", ".expected", ".diff")
_RESERVED_NAMES = ("contact", "manifest", "failures")
_BIG_COLON = re.compile(r"\.big:", re.IGNORECASE)

_COMMON = ("size", "camera", "health", "team_colors", "seed", "lod", "data", "grid", "axes", "wireframe",
           "frame", "time", "times")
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
    scenario: object  # madview.scenario.Scenario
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

    def scenario_json(self) -> dict:
        sc = self.scenario
        d = {"label": sc.label()}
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
        }


@dataclass
class Spec:
    path: Path
    views: list[ViewSpec]
    backend: str = "auto"
    samples: int = 4
    selected: list[str] | None = None  # the --view patterns this Spec was cut down with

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
        return Spec(path=self.path, views=keep, backend=self.backend, samples=self.samples,
                    selected=pats)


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
            raise w.err("size", f"expected \"WIDTHxHEIGHT\" like \"320x180\" or [320, 180], not {_show(v)}")
        wh = int(m.group(1)), int(m.group(2))
    elif isinstance(v, list) and len(v) == 2 and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
        wh = int(v[0]), int(v[1])
    else:
        raise w.err("size", f"expected \"WIDTHxHEIGHT\" like \"320x180\" or [320, 180], not {_show(v)}")
    if not all(8 <= x <= 4096 for x in wh):
        raise w.err("size", f"width and height must be 8..4096, not {wh[0]}x{wh[1]}")
    return wh


def _camera(v, w: Where) -> tuple[float, float, float | None]:
    if isinstance(v, str):
        parts = [p.strip() for p in v.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise w.err("camera", f"expected \"AZIMUTH,ELEVATION[,DISTANCE]\" numbers like \"-35,25\", not {_show(v)}") from None
    elif isinstance(v, list) and all(_is_number(x) for x in v):
        vals = [float(x) for x in v]
    else:
        raise w.err("camera", f"expected \"AZIMUTH,ELEVATION[,DISTANCE]\" or [az, el, dist], not {_show(v)}")
    if len(vals) not in (2, 3):
        raise w.err("camera", f"expected 2 or 3 numbers (azimuth, elevation[, distance]), not {_show(v)}")
    from madview.render.camera import camera_problem

    problem = camera_problem(vals, _show(v))
    if problem:
        raise w.err("camera", problem)
    return vals[0], vals[1], (vals[2] if len(vals) == 3 else None)


def _hex(p, w: Where) -> tuple[int, int, int]:
    from madview.render.scene import hex_color

    rgb = hex_color(p)
    if rgb is None:
        raise w.err("team_colors", f"{p!r} is not a hex colour like 2848a0")
    return rgb


def _team_colors(v, w: Where):
    parts = v.split(",") if isinstance(v, str) else v
    if not isinstance(parts, list) or len(parts) != 2 or not all(isinstance(p, str) for p in parts):
        raise w.err("team_colors", f"expected \"BASE,STRIPE\" as hex like \"c0c0c8,2848a0\", not {_show(v)}")
    return _hex(parts[0], w), _hex(parts[1], w)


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
    if s not in choices:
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
            raise w.err("times", f"expected a non-empty list of seconds or \"start\"/\"middle\"/\"end\", not {_show(raw)}")
    else:
        return None
    out: list[float | str] = []
    for t in raw:
        if isinstance(t, str) and t.strip().lower() in TIME_WORDS:
            out.append(t.strip().lower())
        elif _is_number(t) and math.isfinite(float(t)) and float(t) >= 0:
            out.append(float(t))
        else:
            raise w.err(name, f"expected seconds >= 0 or \"start\"/\"middle\"/\"end\", not {_show(t)}")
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
        return f"{_resolve_path(text[: hits[0] - 1], base)}:{text[hits[0]:]}"
    return _resolve_path(text, base)


def _check_ship(resolved: str, text: str, w: Where) -> None:
    hits = [m.end() for m in _BIG_COLON.finditer(resolved)]
    if hits:
        archive = resolved[: hits[0] - 1]
        if not os.path.isfile(archive):
            raise w.err("ship", f"no such archive {archive} (from {text!r})")
        if not resolved[hits[0]:].strip("/\\ "):
            raise w.err("ship", f"name a file inside the archive, like {text}R1/Kestrel.shp")
        return
    p = Path(resolved)
    if not p.is_file():
        raise w.err("ship", f"no such file {p} (from {text!r}; paths are relative to {w.relative_to})")


def check_name(name, w: Where, what: str = "name") -> str:
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise w.err(what, f"{_show(name)} is not a file-name-safe name: use letters, digits, '_', '-', '.' "
                          "(up to 100, starting with a letter or digit)")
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
        raise where.err("ship", f"missing (a .shp/.geo/.peo/.mad path relative to {where.relative_to}, "
                                "or ARCHIVE.big:PATH)")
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
    sc = Scenario(anim=anim, action=action, kind=kind, health=1.0 if health is None else health, start=start,
                  seed=seed)
    times = _times(d, where)
    if times is None:
        times = defaults.get("times") or [0.0]
    multi = len(times) > 1
    shots = [Shot(t, time_label(t), f"{name}-{time_label(t)}" if multi else name) for t in times]
    colors = get("team_colors", lambda v: _team_colors(v, where))
    data = get("data", lambda v: _data(v, base, where))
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
        lod=get("lod", lambda v: _int(v, where, "lod", 0)) or 0,
        data=list(data or []),
        frame=get("frame", lambda v: _choice(v, where, "frame", FRAMES)) or "clip",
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
    unknown = sorted(set(doc) - {"defaults", "view"})
    if unknown:
        hint = " (views are [[view]] tables)" if unknown[0] in ("views", "ship", "ships") else ""
        raise top.err(unknown[0], f"unknown key or table{hint}; a SPEC has [defaults] and [[view]] entries")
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
            raise w.err("name", f"{v.name!r} is already the name of view {names[low]} (names must be unique, "
                                "ignoring case)")
        names[low] = i
        for s in v.shots:
            k = s.stem.lower()
            if k in stems:
                raise w.err("name", f"image {s.stem}.png would also be written by {stems[k]}")
            stems[k] = label
        views.append(v)
    return Spec(path=path, views=views, backend=defaults.get("backend", "auto"),
                samples=defaults.get("samples", 4))


def load_spec(path: str | os.PathLike) -> Spec:
    p = Path(path)
    if p.is_dir():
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


# ----------------------------------------------------------------------------- rendering


def _clip_samples(ship, sc) -> list[float]:
    from madview.scenario import clip_duration

    dur = clip_duration(ship, sc)
    if not dur > 0:
        return [0.0]
    fps = float(ship.mad.fps) if ship.mad is not None and ship.mad.fps > 0 else 30.0
    n = int(min(MAX_FRAME_SAMPLES, max(2, round(dur * fps) + 1)))
    return [float(x) for x in np.linspace(0.0, dur, n)]


class Renderer:
    """Renders views headless: one GL context (lazily made), ships loaded once per run."""

    def __init__(self, backend: str = "auto", samples: int = 4, headless=None):
        self.backend = backend
        self.samples = samples
        self._hl = headless
        self._own = headless is None
        self._ships: dict = {}

    @property
    def headless(self):
        if self._hl is None:
            from madview.headless import Headless

            self._hl = Headless(self.backend, self.samples)
        return self._hl

    def backend_name(self) -> str:
        from madview.render.context import backend_name

        return backend_name(self.headless.ctx)

    def gl_renderer(self) -> str:
        try:
            return str(self.headless.ctx.info.get("GL_RENDERER", ""))
        except Exception:  # pragma: no cover - informational only
            return ""

    def ship(self, view: ViewSpec):
        from madview.ship import load_ship

        key = (view.ship, tuple(view.data), view.lod)
        if key not in self._ships:
            self._ships[key] = load_ship(view.ship, data=view.data, lod=view.lod)
        return self._ships[key]

    def times(self, ship, view: ViewSpec) -> list[float]:
        from madview.scenario import clip_duration

        words = [s.time for s in view.shots if isinstance(s.time, str)]
        dur = clip_duration(ship, view.scenario) if words else 0.0
        at = {"start": 0.0, "middle": dur / 2.0, "end": dur}
        return [at[s.time] if isinstance(s.time, str) else float(s.time) for s in view.shots]

    def _plan(self, view: ViewSpec):
        """(ship, scenario shown, times shown, times framed over or None, the view's seconds)."""
        ship = self.ship(view)
        times = self.times(ship, view)
        sc, shown = view.scenario, times
        over = None
        if view.frame == "clip":
            sc, shown = self._as_clip(ship, sc, times)
            over = sorted(set(_clip_samples(ship, sc)) | set(shown))
        return ship, sc, shown, over, times

    def frame(self, view: ViewSpec):
        """The :class:`~madview.headless.Framing` (camera and grid box) a fresh render of ``view``
        uses: fitted to the whole clip (``frame = "clip"``) or to the times shown."""
        from madview.headless import Headless

        ship, sc, shown, over, _ = self._plan(view)
        return Headless.framing(ship, sc, shown, size=view.size, camera=view.camera, frame_over_times=over)

    def render(self, view: ViewSpec, framing=None) -> list[tuple[Shot, float, np.ndarray]]:
        """(shot, seconds, RGBA image) for each time of ``view``; with ``framing`` (a
        :class:`~madview.headless.Framing`, e.g. the one recorded) exactly that camera."""
        from madview.render.renderer import RenderOptions
        from madview.render.scene import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR

        ship, sc, shown, over, times = self._plan(view)
        opts = RenderOptions(grid=view.grid, axes=view.axes, wireframe=view.wireframe)
        imgs = self.headless.images(
            ship, sc, shown, size=view.size, camera=framing if framing is not None else view.camera,
            options=opts, base=view.base or DEFAULT_BASE_COLOR, stripe=view.stripe or DEFAULT_STRIPE_COLOR,
            frame_over_times=over,
        )
        return list(zip(view.shots, times, imgs))

    @staticmethod
    def _as_clip(ship, sc, times):
        """A start pose is an animation paused at its start or end (MadStartInfo): show it as that
        animation at that time, bit-identical pose, so the camera frames that clip like an anim view
        does. Anything else is returned as it is."""
        from madview.scenario import Scenario, clip_duration, frames

        if not sc.start or sc.anim or sc.action:
            return sc, times
        f = frames(ship, sc, [0.0])[0]
        if not f.animation:
            return sc, times
        alt = Scenario(anim=f.animation)
        for t0 in (0.0, clip_duration(ship, alt)):
            if np.array_equal(frames(ship, alt, [t0])[0].pose.world, f.pose.world):
                return alt, [t0] * len(times)
        return sc, times

    def close(self) -> None:
        if self._own and self._hl is not None:
            self._hl.close()
        self._hl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _in_view(spec: Spec | None, view: ViewSpec, e: MadviewError) -> MadviewError:
    """Name the SPEC and the view in an error raised while loading or rendering it (one line still)."""
    where = f"{spec.path}: " if spec is not None else ""
    return MadviewError(f"{where}view {view.name!r}: {e}")


# ----------------------------------------------------------------------------- sheets


def _fit(img: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """An RGBA image scaled to fit ``cell`` (w, h), on the sheet's background."""
    from PIL import Image

    from madview.render.imagecompare import _rgba

    cw, ch = cell
    h, w = img.shape[:2]
    out = Image.new("RGBA", (cw, ch), (24, 24, 28, 255))
    s = min(cw / w, ch / h, 1.0)
    im = Image.fromarray(np.ascontiguousarray(_rgba(img)), "RGBA")
    if s < 1.0:
        im = im.resize((max(1, round(w * s)), max(1, round(h * s))), Image.Resampling.LANCZOS)
    out.paste(im, ((cw - im.width) // 2, 0))  # top-aligned: right under its label
    return np.asarray(out)


def _placeholder(cell: tuple[int, int], text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    im = Image.new("RGBA", cell, (48, 16, 20, 255))
    ImageDraw.Draw(im).text((8, cell[1] // 2 - 6), text, fill=(255, 140, 140, 255))
    return np.asarray(im)


def _cell(images) -> tuple[int, int]:
    w = max(i.shape[1] for i in images)
    h = max(i.shape[0] for i in images)
    s = min(1.0, 400 / w, 240 / h)
    return max(64, round(w * s)), max(36, round(h * s))


def sheet(tiles: list[tuple[str, np.ndarray | None]], columns: int = 3) -> np.ndarray:
    """A contact sheet of (label, image or None) of any sizes: each fitted to one cell."""
    from madview.headless import contact_sheet

    real = [img for _, img in tiles if img is not None]
    if not real:
        return contact_sheet([])
    cell = _cell(real)
    return contact_sheet([(lab, _fit(img, cell) if img is not None else _placeholder(cell, "no image"))
                          for lab, img in tiles], columns=columns)


def _tile_label(view: ViewSpec, shot: Shot, seconds: float) -> str:
    t = shot.label if not isinstance(shot.time, str) else f"{shot.label} ({seconds:.2f}s)"
    return f"{view.name}  {view.scenario.label()}  {t}"


# ----------------------------------------------------------------------------- record


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _hex_color(c) -> str | None:
    return None if c is None else "".join(f"{int(x):02x}" for x in c)


def _entry(spec: Spec, view: ViewSpec, shot: Shot, seconds: float, path: Path, backend: str) -> dict:
    from madview import __version__

    return {
        "file": path.name,
        "view": view.name,
        "ship": view.ship_text,
        "scenario": view.scenario_json(),
        "time": shot.time if isinstance(shot.time, str) else float(shot.time),
        "seconds": float(seconds),
        "size": list(view.size),
        "camera": list(view.camera) if view.camera is not None else None,
        "frame": view.frame,
        "team_colors": [_hex_color(view.base), _hex_color(view.stripe)] if view.base else None,
        "sha256": _sha256(path),
        "madview": __version__,
        "backend": backend,
    }


@dataclass
class RecordResult:
    out_dir: Path
    images: list[Path]
    manifest: Path
    contact: Path
    removed: list[Path] = field(default_factory=list)


def _old_manifest(out_dir: Path) -> dict | None:
    p = out_dir / MANIFEST
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text("utf-8"))
    except (OSError, ValueError):
        return None


def _view_record(view: ViewSpec, framing) -> dict:
    return {**view.framing_key(), "framing": framing.json()}


def _entry_tile(out: Path, e: dict):
    """A contact-sheet tile for a manifest entry kept from an earlier record (``--view``)."""
    from madview.render.imagecompare import load_image

    name = e.get("file")
    if not isinstance(name, str) or "/" in name or "\\" in name or not (out / name).is_file():
        return None
    try:
        img = load_image(out / name)
    except Exception:  # an unreadable PNG: leave it off the sheet, compare will say so
        return None
    sc = e.get("scenario") if isinstance(e.get("scenario"), dict) else {}
    t, secs = e.get("time"), e.get("seconds")
    label = t if isinstance(t, str) else time_label(t) if _is_number(t) else "?"
    if isinstance(t, str) and _is_number(secs):
        label += f" ({secs:.2f}s)"  # as _tile_label writes it
    return f"{e.get('view', '?')}  {sc.get('label', '')}  {label}", img


def record(spec: Spec, out_dir: str | os.PathLike, *, force: bool = False, renderer: Renderer | None = None,
           backend: str | None = None, progress: bool | None = None, views=None) -> RecordResult:
    """Render every view of ``spec`` into ``out_dir``: PNGs, ``manifest.json``, ``contact.png``.

    The manifest keeps, for each view, the camera and grid box it was framed with
    (``views.NAME.framing``), which :func:`compare` renders with again.

    Existing files are refused before anything is rendered unless ``force``; with ``force``,
    images the previous manifest listed that the SPEC no longer makes are removed.

    ``views``: name patterns (see :meth:`Spec.select`): only those views are rendered; the
    other views' images and manifest entries are kept, the manifest and contact sheet are
    updated in place, and only the chosen views' images count as existing files.
    """
    from madview import __version__
    from madview.render.capture import progress_bar, refuse_existing, write_files, write_png
    from madview.render.imagecompare import DEFAULT_TOLERANCE, save_image

    full = spec
    spec = spec.select(views)
    partial = bool(spec.selected)
    chosen = {v.name.lower() for v in spec.views}
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    targets = [out / f"{s.stem}.png" for _, s in spec.shots()]
    if not partial:
        targets += [out / MANIFEST, out / CONTACT]
    if not force:
        refuse_existing(targets)
    old = _old_manifest(out) if (force or partial) else None
    old_entries = [e for e in (old or {}).get("images", []) if isinstance(e, dict)] if old else []
    old_views = (old or {}).get("views") if isinstance((old or {}).get("views"), dict) else {}

    def is_chosen(e: dict) -> bool:
        return not partial or str(e.get("view", "")).lower() in chosen

    out.mkdir(parents=True, exist_ok=True)
    own = renderer is None
    r = renderer or Renderer(backend or spec.backend, spec.samples)
    new_entries: dict[str, list[dict]] = {}
    new_views: dict[str, dict] = {}
    new_tiles: dict[str, list] = {}
    images = []
    try:
        bname = r.backend_name()
        gl = r.gl_renderer()
        with progress_bar(sum(len(v.shots) for v in spec.views), desc="record", enabled=progress) as bar:
            for view in spec.views:
                try:
                    framing = r.frame(view)
                    shots = r.render(view, framing)
                except MadviewError as e:
                    raise _in_view(spec, view, e) from None
                new_views[view.name] = _view_record(view, framing)
                for shot, seconds, img in shots:
                    p = write_png(out / f"{shot.stem}.png", img, force=force)
                    images.append(p)
                    new_entries.setdefault(view.name, []).append(_entry(spec, view, shot, seconds, p, bname))
                    new_tiles.setdefault(view.name, []).append((_tile_label(view, shot, seconds), img))
                    bar.update(1)
    finally:
        if own:
            r.close()
    removed = []
    if old is not None and force:
        keep = {p.name for p in images}
        for e in old_entries:
            name = e.get("file")
            if is_chosen(e) and isinstance(name, str) and name not in keep and "/" not in name \
                    and "\\" not in name and name.endswith(".png") and (out / name).is_file():
                (out / name).unlink()
                removed.append(out / name)
    # the manifest: with --view, the other views' entries stay, in the SPEC's order where it has them
    entries, tiles, views_out = [], [], {}
    if partial:
        order = [v.name for v in full.views]
        kept: dict[str, list[dict]] = {}
        for e in old_entries:
            if not is_chosen(e):
                kept.setdefault(str(e.get("view", "")), []).append(e)
        names = order + [n for n in kept if n not in order]
        for n in names:
            if n in new_entries:
                entries += new_entries[n]
                tiles += new_tiles[n]
                views_out[n] = new_views[n]
            elif n in kept:
                entries += kept[n]
                tiles += [t for t in (_entry_tile(out, e) for e in kept[n]) if t is not None]
                if isinstance(old_views.get(n), dict):
                    views_out[n] = old_views[n]
    else:
        for v in spec.views:
            entries += new_entries.get(v.name, [])
            tiles += new_tiles.get(v.name, [])
            views_out[v.name] = new_views[v.name]
    manifest = {
        "madview": __version__,
        "backend": bname,
        "gl_renderer": gl,
        "samples": spec.samples,
        "spec": spec.path.name,
        "tolerance": {"threshold": DEFAULT_TOLERANCE.threshold, "max_fraction": DEFAULT_TOLERANCE.max_fraction},
        "images": entries,
        "views": views_out,
    }
    mpath = out / MANIFEST
    write_files({mpath: (json.dumps(manifest, indent=2) + "\n").encode("utf-8")}, force=True)
    cpath = save_image(out / CONTACT, sheet(tiles))
    return RecordResult(out, images, mpath, cpath, removed)


# ----------------------------------------------------------------------------- compare


PASS, FAIL, MISSING, ERROR = "PASS", "FAIL", "MISSING", "ERROR"


@dataclass
class Row:
    view: str
    time: str  # label
    file: str
    status: str  # PASS / FAIL / MISSING / ERROR (the view could not be loaded or rendered)
    fraction: float | None = None  # share of pixels over the threshold
    max_diff: int | None = None
    differing: int | None = None
    total: int | None = None
    message: str = ""
    actual: Path | None = None
    expected: Path | None = None
    diff: Path | None = None
    baseline: Path | None = None

    @property
    def ok(self) -> bool:
        return self.status == PASS

    def json(self) -> dict:
        d = {k: getattr(self, k) for k in ("view", "time", "file", "status", "fraction", "max_diff", "differing",
                                           "total", "message")}
        for k in ("actual", "expected", "diff", "baseline"):
            v = getattr(self, k)
            d[k] = str(v) if v is not None else None
        return d


def _failure_folder(path: Path) -> Path:
    """Make the failure folder; a new one gets a ``.gitignore`` so its files are never committed by accident."""
    if not path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        (path / ".gitignore").write_text("# written by madview snapshot: renders and diffs of failures\n*\n")
    return path


def compare_image(actual: np.ndarray, baseline: Path, failure_dir: Path, *, view: str = "", time: str = "",
                  stem: str | None = None) -> tuple[Row, np.ndarray | None]:
    """Compare one render with its stored PNG (the project's metric). On a failure write
    ``STEM.actual.png``, ``STEM.expected.png`` and ``STEM.diff.png`` into ``failure_dir``.
    Returns the row and the stored image (None when missing)."""
    from madview.render.imagecompare import (
        DEFAULT_TOLERANCE,
        compare_images,
        diff_image,
        load_image,
        save_image,
    )

    stem = stem or baseline.stem
    row = Row(view=view, time=time, file=baseline.name, status=PASS, baseline=baseline)
    if not baseline.is_file():
        row.status = MISSING
        _failure_folder(failure_dir)
        row.actual = save_image(failure_dir / f"{stem}.actual.png", actual)
        row.message = f"no baseline {baseline}"
        return row, None
    expected = load_image(baseline)
    c = compare_images(actual, expected, DEFAULT_TOLERANCE)
    row.differing, row.total, row.max_diff = c.differing, c.total, c.max_diff
    row.fraction = c.fraction
    if c.ok:
        row.message = c.summary()
        return row, expected
    row.status = FAIL
    if not c.same_size:
        row.message = (f"image size {actual.shape[1]}x{actual.shape[0]} differs from the baseline's "
                       f"{expected.shape[1]}x{expected.shape[0]}")
        row.fraction = 1.0
    else:
        row.message = c.summary()
    _failure_folder(failure_dir)
    row.actual = save_image(failure_dir / f"{stem}.actual.png", actual)
    row.expected = save_image(failure_dir / f"{stem}.expected.png", expected)
    row.diff = save_image(failure_dir / f"{stem}.diff.png", diff_image(actual, expected, DEFAULT_TOLERANCE.threshold))
    return row, expected


@dataclass
class CompareResult:
    rows: list[Row]
    failure_dir: Path
    contact: Path | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows)

    @property
    def failed(self) -> list[Row]:
        return [r for r in self.rows if not r.ok]

    def json(self) -> dict:
        from madview.render.imagecompare import DEFAULT_TOLERANCE

        return {
            "ok": self.ok,
            "tolerance": {"threshold": DEFAULT_TOLERANCE.threshold, "max_fraction": DEFAULT_TOLERANCE.max_fraction},
            "failure_dir": str(self.failure_dir),
            "contact": str(self.contact) if self.contact else None,
            "notes": self.notes,
            "images": [r.json() for r in self.rows],
        }


def _clear_old_failures(fail_dir: Path) -> None:
    """Remove the files a previous compare wrote (listed in its failures.json), nothing else."""
    idx = fail_dir / FAILURE_INDEX
    if not idx.is_file():
        return
    try:
        names = json.loads(idx.read_text("utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        names = []
    for n in names:
        if isinstance(n, str) and "/" not in n and "\\" not in n and n.endswith(".png"):
            (fail_dir / n).unlink(missing_ok=True)
    idx.unlink(missing_ok=True)


def stored_framing(record: dict | None, view: ViewSpec):
    """The recorded :class:`~madview.headless.Framing` of ``view`` (from the manifest's
    ``views`` or a fixture's ``NAME.camera.json``), or (None, why not) when there is none
    or the SPEC changed what the camera depends on since."""
    from madview.headless import Framing

    if not isinstance(record, dict) or "framing" not in record:
        return None, "no camera was recorded for it"
    key = view.framing_key()
    changed = [k for k in key if record.get(k) != key[k]]
    if changed:
        return None, f"its {', '.join(changed)} changed since it was recorded"
    try:
        return Framing.from_json(record["framing"]), None
    except ValueError as e:
        return None, f"its recorded camera is unusable ({e})"


def compare(spec: Spec, stored_dir: str | os.PathLike, failure_dir: str | os.PathLike | None = None, *,
            renderer: Renderer | None = None, backend: str | None = None,
            progress: bool | None = None, views=None, reframe: bool = False) -> CompareResult:
    """Render ``spec`` again and compare each image with ``stored_dir``'s; failures (new image,
    stored image, diff; a contact sheet) go to ``failure_dir`` (default ``stored_dir/_failures``).

    Each view is rendered with the camera recorded in the manifest (so an edit that changes
    how far a clip reaches shows only where the ship changed), unless ``reframe``, or the
    view's ship, scenario, size, camera, frame or lod changed in the SPEC since, or the
    manifest has none: then it is framed anew (and a note says so). A view whose ship cannot
    be loaded or rendered gives ERROR rows (the one-line error) and the others are still
    compared. ``views``: name patterns (see :meth:`Spec.select`)."""
    from madview.render.capture import progress_bar
    from madview.render.imagecompare import load_image, save_image

    spec = spec.select(views)
    stored = Path(stored_dir)
    if not stored.is_dir():
        raise UsageError(f"{stored}: no such folder of recorded images "
                         f"(record one with: madview snapshot record {spec.path} -o {stored})")
    fail_dir = Path(failure_dir) if failure_dir is not None else stored / FAILURE_DIR
    if fail_dir.resolve() == stored.resolve():
        raise UsageError(f"--out {fail_dir}: failures must go to another folder than the recorded images")
    if fail_dir.exists() and not fail_dir.is_dir():
        raise UsageError(f"{fail_dir}: exists and is not a folder")
    _clear_old_failures(fail_dir)
    notes: list[str] = []
    man = _old_manifest(stored)
    hashes: dict[str, str] = {}
    recorded_views: dict = {}
    entry_view: dict[str, str] = {}
    if man is None:
        notes.append(f"{stored / MANIFEST} is missing or unreadable: comparing the PNGs alone")
    else:
        for e in man.get("images", []):
            if isinstance(e, dict) and isinstance(e.get("file"), str):
                hashes[e["file"]] = e.get("sha256")
                entry_view[e["file"]] = str(e.get("view", ""))
        if isinstance(man.get("views"), dict):
            recorded_views = {str(k).lower(): v for k, v in man["views"].items()}
    own = renderer is None
    r = renderer or Renderer(backend or spec.backend, spec.samples)
    rows: list[Row] = []
    tiles: list[tuple[str, np.ndarray | None]] = []
    reframed: list[str] = []
    try:
        bname = r.backend_name()
        if man is not None and man.get("backend") not in (None, bname):
            notes.append(f"recorded with the {man.get('backend')} backend, comparing on {bname}")
        with progress_bar(sum(len(v.shots) for v in spec.views), desc="compare", enabled=progress) as bar:
            for view in spec.views:
                framing, why = (None, None) if reframe or man is None else \
                    stored_framing(recorded_views.get(view.name.lower()), view)
                if why:
                    reframed.append(f"{view.name} ({why})")
                try:
                    shots = r.render(view, framing)
                except (MadviewError, OSError) as e:
                    msg = " ".join(str(e).split()) or type(e).__name__
                    for shot in view.shots:
                        base = stored / f"{shot.stem}.png"
                        rows.append(Row(view=view.name, time=shot.label, file=base.name, status=ERROR,
                                        message=msg, baseline=base))
                        expected = load_image(base) if base.is_file() else None
                        tiles += [(f"{shot.stem}: stored", expected), (f"{shot.stem}: ERROR", None),
                                  (msg[:60], None)]
                        bar.update(1)
                    continue
                for shot, _secs, img in shots:
                    base = stored / f"{shot.stem}.png"
                    if base.is_file() and hashes.get(base.name) and _sha256(base) != hashes[base.name]:
                        notes.append(f"{base.name} changed since it was recorded (its sha256 differs from "
                                     "the manifest's)")
                    row, expected = compare_image(img, base, fail_dir, view=view.name, time=shot.label)
                    rows.append(row)
                    if not row.ok:
                        tiles.append((f"{shot.stem}: stored", expected))
                        tiles.append((f"{shot.stem}: new", img))
                        if row.diff is not None:
                            tiles.append((f"diff: {row.fraction:.2%} over, worst {row.max_diff}",
                                          load_image(row.diff)))
                        else:
                            tiles.append(("diff: no baseline", None))
                    bar.update(1)
    finally:
        if own:
            r.close()
    if reframed:
        notes.append(f"framed anew, not with the recorded camera: {'; '.join(reframed[:5])}"
                     + (f" (and {len(reframed) - 5} more)" if len(reframed) > 5 else ""))
    if man is not None:
        made = {row.file for row in rows}
        chosen = {v.name.lower() for v in spec.views}
        extra = sorted(f for f in hashes if f not in made
                       and (not spec.selected or entry_view.get(f, "").lower() in chosen))
        if extra:
            notes.append(f"{len(extra)} recorded image(s) no view of the SPEC makes: {', '.join(extra[:5])}"
                         + (" ..." if len(extra) > 5 else ""))
    res = CompareResult(rows, fail_dir, notes=notes)
    if tiles:
        _failure_folder(fail_dir)
        res.contact = save_image(fail_dir / CONTACT, sheet(tiles, columns=3))
        written = [CONTACT] + [p.name for row in res.failed for p in (row.actual, row.expected, row.diff) if p]
        (fail_dir / FAILURE_INDEX).write_text(json.dumps({"files": written}, indent=2) + "\n", "utf-8")
    return res


def format_table(res: CompareResult) -> str:
    """The comparison as a table a person reads (one row per image), then a summary line."""
    from madview.render.imagecompare import DEFAULT_TOLERANCE

    head = ("VIEW", "TIME", "DIFFERING", "MAX", "RESULT")
    body = []
    for r in res.rows:
        frac = "-" if r.fraction is None else f"{r.fraction:.3%}"
        mx = "-" if r.max_diff is None else str(r.max_diff)
        status = r.status
        if r.status == FAIL and r.diff is not None:
            status += f"  diff {r.diff}"
        elif r.status in (FAIL, ERROR):
            status += f"  {r.message}"
        elif r.status == MISSING:
            status += f"  no baseline {r.file} (render saved as {r.actual})"
        body.append((r.view, r.time, frac, mx, status))
    widths = [max(len(head[i]), *(len(b[i]) for b in body)) if body else len(head[i]) for i in range(4)]
    lines = []
    for row in [head, *body]:
        lines.append("  ".join([row[0].ljust(widths[0]), row[1].rjust(widths[1]), row[2].rjust(widths[2]),
                                row[3].rjust(widths[3]), row[4]]).rstrip())
    n_fail = sum(r.status == FAIL for r in res.rows)
    n_miss = sum(r.status == MISSING for r in res.rows)
    n_err = sum(r.status == ERROR for r in res.rows)
    tol = DEFAULT_TOLERANCE
    crit = (f"a pixel differs when a channel moved by more than {tol.threshold}/255; "
            f"an image fails when more than {tol.max_fraction:.3%} of its pixels differ")
    if res.ok:
        lines.append(f"all {len(res.rows)} image(s) match ({crit})")
    else:
        what = []
        if n_fail:
            what.append(f"{n_fail} differ")
        if n_miss:
            what.append(f"{n_miss} have no baseline")
        if n_err:
            what.append(f"{n_err} could not be rendered")
        lines.append(f"FAILED: {' and '.join(what)} of {len(res.rows)} image(s) ({crit})")
        if res.contact:
            lines.append(f"new images and diffs in {res.failure_dir}; side by side: {res.contact}")
    for n in res.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)
