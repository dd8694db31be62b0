"""The options several commands share: adding them to a parser, and turning their text into
the typed values the library takes.

Every command-line string is parsed here (or in the command itself); :mod:`madview.render`,
:mod:`madview.scenario`, :mod:`madview.model` and :mod:`madview.ui` take tuples, enums and
dataclasses, never an ``argparse.Namespace`` or an option's text. Errors name the option:
``--camera '1,2,x': ...`` (a :class:`~madview.errors.UsageError`, exit 2).

The module's name starts with ``_``: it is not a command (:func:`madview.cli.command_names`).
Imports of the library are made inside the functions, so ``madview render`` pays for what it
uses only.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from madview.errors import UsageError

if TYPE_CHECKING:
    from madview.render.offscreen import Up
    from madview.render.options import RenderOptions
    from madview.render.renderer import Lighting
    from madview.scenario import Scenario, TickRequest
    from madview.ui.state import Variant

RGB = tuple[int, int, int]
N = TypeVar("N", int, float)
RGBA = tuple[float, float, float, float]

# ----------------------------------------------------------------------------- adding options

#: a value that starts like a negative number: ``-25,20``, ``-35``, ``-.5,10,400`` (argparse alone
#: takes only a bare number like ``-35`` for a value, so ``--camera -25,20`` was "expected one argument")
#: A negative ship axis (``--up -z``) is a value too: no command has an option ``-x``, ``-y`` or ``-z``.
NEGATIVE_VALUE = re.compile(r"^-(\.?\d[\d.,eE+\-]*|[xyzXYZ])$")
#: values argparse must not take for options: negative numbers, negative axes and ``-1:open:gun``
#: (so a negative tick is our one-line error, not argparse's "expected one argument")
CLOCK_VALUE = re.compile(r"^-(\.?\d[\d.,eE+\-]*|\d+\s*:.*|[xyzXYZ])$")


def accept_negative_values(p: argparse.ArgumentParser, pattern: re.Pattern[str] = NEGATIVE_VALUE) -> None:
    """Let options of ``p`` take values that start with ``-`` and a digit (``--camera -25,20``).

    argparse decides whether ``-25,20`` is a value or an option with the parser's negative-number
    pattern; widening it is safe while the parser has no option spelt like a number."""
    p._negative_number_matcher = pattern  # type: ignore[attr-defined]


def add_up_argument(p: argparse.ArgumentParser) -> None:
    """``--up AXIS`` (:func:`parse_up`), taking a negative axis as a value: ``--up -z``."""
    if p._negative_number_matcher not in (NEGATIVE_VALUE, CLOCK_VALUE):  # type: ignore[attr-defined]
        accept_negative_values(p)  # both of ours take a negative axis
    p.add_argument(
        "--up", metavar="AXIS", help="ship axis shown as up: +x (default, the game's), -x, +y, -y, +z, -z"
    )


def add_ship_source_arguments(p: argparse.ArgumentParser) -> None:
    """SHIP, --data and --lod: what every command that loads one ship takes."""
    p.add_argument("ship", metavar="SHIP", help=".shp, .geo/.peo, .mad, or ARCHIVE.big:PATH")
    add_data_argument(p)
    p.add_argument(
        "--lod",
        type=int,
        default=None,
        metavar="N",
        help="show .lod level N (default 0, or the first mesh level where level 0 is not a mesh)",
    )


def add_data_argument(p: argparse.ArgumentParser) -> None:
    """--data SOURCE (repeatable): extra folders and archives to search."""
    p.add_argument(
        "--data", action="append", default=[], metavar="SOURCE", help="extra folder or .big to search"
    )


def add_ship_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments shared by every command that takes a ship and a scenario (pose, render)."""
    add_ship_source_arguments(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--anim", metavar="NAME", help="animation to play (case-insensitive)")
    g.add_argument("--open", metavar="KIND", help="request open of KIND (gun, dock, special, door)")
    g.add_argument("--close", metavar="KIND", help="request close of KIND")
    p.add_argument(
        "--health", type=float, default=1.0, help="health fraction 0..1 for damaged variants (default 1)"
    )
    p.add_argument("--start", choices=["placed", "built"], help="start pose per MadStartInfo (no --anim)")
    p.add_argument("--seed", type=int, default=None, help="seed for the random pick among listed animations")


def add_clock_arguments(p: argparse.ArgumentParser) -> None:
    """--clock HZ and --request TICK:ACTION:KIND (pose and render)."""
    accept_negative_values(p, CLOCK_VALUE)
    p.add_argument(
        "--clock", metavar="HZ", help="the game clock: HZ ticks a second (16: the game, 64: HomeworldSDL)"
    )
    p.add_argument(
        "--request",
        action="append",
        default=[],
        metavar="TICK:ACTION:KIND",
        help="with --clock: make ACTION (open/close) of KIND at game tick TICK >= 1 (repeatable, in order)",
    )


def add_size_argument(p: argparse.ArgumentParser, what: str = "image size") -> None:
    """--size WxH (default 1280x720)."""
    p.add_argument("--size", default="1280x720", metavar="WxH", help=f"{what} (default 1280x720)")


def add_team_colors_argument(p: argparse.ArgumentParser, help: str) -> None:
    """--team-colors BASE,STRIPE (render, export)."""
    p.add_argument("--team-colors", metavar="BASE,STRIPE", help=help)


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected at least 1")
    return v


def add_limit_arguments(p: argparse.ArgumentParser, frames: bool = False, samples: bool = False) -> None:
    """``--max-frames`` and/or ``--max-samples`` (:mod:`madview.limits`)."""
    from madview import limits

    if frames:
        p.add_argument(
            "--max-frames",
            type=_positive_int,
            metavar="N",
            default=None,
            help=f"refuse clips of more than N frames (default {limits.MAX_FRAMES:,})",
        )
    if samples:
        p.add_argument(
            "--max-samples",
            type=_positive_int,
            metavar="N",
            default=None,
            help=f"refuse animations of more than N keys x objects (default {limits.MAX_SAMPLES:,})",
        )


def configure_limits(args: argparse.Namespace) -> None:
    """Set this run's limits from ``--max-frames`` / ``--max-samples`` (defaults where not given)."""
    from madview import limits

    limits.configure(frames=getattr(args, "max_frames", None), samples=getattr(args, "max_samples", None))


def namespace(add_arguments: Callable[[argparse.ArgumentParser], None], **values: Any) -> argparse.Namespace:
    """A command's arguments at their defaults with ``values`` set (as parsing gives them): how
    one command runs another (``madview demo`` runs ``render`` and ``view``) without a command line."""
    p = argparse.ArgumentParser(add_help=False)
    add_arguments(p)
    ns = argparse.Namespace(**{a.dest: a.default for a in p._actions if a.dest != argparse.SUPPRESS})
    unknown = set(values) - set(vars(ns))
    if unknown:
        raise TypeError(f"no such argument: {', '.join(sorted(unknown))}")
    for k, v in values.items():
        setattr(ns, k, v)
    return ns


# ----------------------------------------------------------------------------- typed values


def _number(cast: Callable[[str], N], text: str, problem: str) -> N:
    """``cast(text)`` (int or float); a UsageError saying ``problem`` when it is not a number."""
    try:
        return cast(text)
    except (TypeError, ValueError):
        raise UsageError(problem) from None


def parse_size(text: str, lo: int = 8, hi: int = 8192) -> tuple[int, int]:
    """``--size WxH`` (also ``W*H``, ``W,H``) -> (w, h), each ``lo..hi``; UsageError otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX*,]\s*(\d+)\s*", text or "")
    if not m:
        raise UsageError(f"--size {text!r}: expected WIDTHxHEIGHT like 1280x720")
    w, h = int(m.group(1)), int(m.group(2))
    if not (lo <= w <= hi and lo <= h <= hi):
        raise UsageError(f"--size {text!r}: width and height must be {lo}..{hi}")
    return w, h


def parse_camera(text: str) -> tuple[float, float, float | None]:
    """``--camera AZIMUTH,ELEVATION[,DISTANCE]`` (degrees, degrees, ship units) -> (az, el, dist or None)."""
    from madview.render.camera import camera_problem

    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in (2, 3) or any(not p for p in parts):
        raise UsageError(
            f"--camera wants AZIMUTH,ELEVATION[,DISTANCE] (like -35,25 or 0,10,400), not {text!r}"
        )
    vals = [_number(float, p, f"--camera: {text!r} has a value that is not a number") for p in parts]
    problem = camera_problem(vals, repr(text))
    if problem:
        raise UsageError(f"--camera: {problem}")
    return vals[0], vals[1], (vals[2] if len(vals) == 3 else None)


def parse_up(text: str | None) -> Up:
    """``--up AXIS``: ``+x`` (default, the game's up), ``-x``, ``+y``, ``-y``, ``+z``, ``-z`` (``y`` = ``+y``)."""
    from madview.render.offscreen import Up

    t = (text or "+x").strip().lower()
    if len(t) == 1:
        t = "+" + t
    try:
        return Up(t)
    except ValueError:
        raise UsageError(f"--up {text!r}: expected a ship axis like +x, -x, +y, -y, +z or -z") from None


def parse_team_colors(text: str) -> tuple[RGB, RGB]:
    """``--team-colors BASE,STRIPE`` as hex (``#c0c0c8,2848a0`` or ``c0c0c8,2848a0``) -> two (r, g, b) 0..255."""
    from madview.model import hex_color

    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2:
        raise UsageError(f"--team-colors wants BASE,STRIPE as hex colours (like c0c0c8,2848a0), not {text!r}")
    out = []
    for p in parts:
        rgb = hex_color(p)
        if rgb is None:
            raise UsageError(f"--team-colors: {p!r} is not a hex colour like 2848a0")
        out.append(rgb)
    return out[0], out[1]


def parse_background(text: str) -> tuple[RGBA, RGBA | None]:
    """``--background RRGGBB[,RRGGBB]`` -> (top RGBA 0..1, bottom RGBA or None); UsageError otherwise."""
    from madview.model import hex_color

    parts = [t.strip() for t in str(text).split(",")]
    cols = [hex_color(t) for t in parts]
    if not 1 <= len(parts) <= 2 or any(c is None for c in cols):
        raise UsageError(
            f"--background {text!r}: expected a hex colour like 202830, or top,bottom like 303848,080810"
        )
    rgba: list[RGBA] = [(c[0] / 255.0, c[1] / 255.0, c[2] / 255.0, 1.0) for c in cols if c is not None]
    return rgba[0], (rgba[1] if len(rgba) > 1 else None)


def parse_ghosts(text: str | None) -> int | str | None:
    """``--ghosts N`` -> N (1..32), ``--ghosts keys`` -> "keys", None -> None."""
    if text is None:
        return None
    t = str(text).strip().lower()
    if t in ("keys", "key"):
        return "keys"
    n = _number(int, t, f"--ghosts {text!r}: expected a number of frames (1..32) or 'keys'")
    if not 1 <= n <= 32:
        raise UsageError(f"--ghosts {n}: expected 1..32 frames either side")
    return n


def lighting(name: str | None, ambient: float | None = None) -> Lighting:
    """``--light RIG`` (default studio) and ``--ambient F`` -> the renderer's light rig."""
    from madview.render.renderer import light_preset  # its errors name --light and --ambient

    return light_preset(name or "studio", ambient)


def antialiasing(args: argparse.Namespace, clip: bool) -> tuple[int, bool]:
    """(MSAA samples, FXAA) from ``--aa`` / ``--samples``: one image gets 4x MSAA, a clip (GIF, MP4,
    sequence) the FXAA filter, unless told otherwise."""
    aa, samples = getattr(args, "aa", None), getattr(args, "samples", None)
    if aa is None:
        aa = ("msaa" if samples else "none") if samples is not None else ("fxaa" if clip else "msaa")
    if aa == "msaa":
        if samples == 0:
            raise UsageError("--aa msaa with --samples 0: give --samples 2, 4 or 8 (or --aa fxaa/none)")
        return (4 if samples is None else samples), False
    if samples:
        raise UsageError(f"--samples {samples} is MSAA: it does not go with --aa {aa}")
    return 0, aa == "fxaa"


def render_options(args: argparse.Namespace) -> RenderOptions:
    """What ``madview render``'s display options ask for, as the one options type."""
    from madview.render.options import RenderOptions, unit_rgb

    opts = RenderOptions(
        wireframe=args.wireframe,
        normals=args.normals,
        pivots=args.pivots or getattr(args, "labels", False),
        grid=not args.no_grid,
        axes=not args.no_axes,
        lighting=lighting(getattr(args, "light", None), getattr(args, "ambient", None)),
    )
    if getattr(args, "team_colors", None):
        base, stripe = parse_team_colors(args.team_colors)
        opts.team_base, opts.team_stripe = unit_rgb(base), unit_rgb(stripe)
    if getattr(args, "background", None):
        opts.background, opts.background_bottom = parse_background(args.background)
    return opts


# ----------------------------------------------------------------------------- the scenario


_REQ = re.compile(r"\s*(\d+)\s*:\s*([A-Za-z]+)\s*:\s*([A-Za-z]+)\s*")


def parse_request(text: str) -> TickRequest:
    """``--request 12:open:gun`` -> TickRequest(12, "open", "gun"); UsageError naming what is wrong."""
    from madview.anim.states import ACTIONS, KINDS
    from madview.scenario import TickRequest

    m = _REQ.fullmatch(text or "")
    if not m:
        raise UsageError(
            f"--request {text!r}: expected TICK:ACTION:KIND like 1:open:gun "
            f"(TICK an integer >= 1, ACTION open or close, KIND {'/'.join(KINDS)})"
        )
    tick, action, kind = int(m.group(1)), m.group(2).lower(), m.group(3).lower()
    if tick < 1:
        raise UsageError(
            f"--request {text!r}: tick {tick}: requests are made at ticks 1, 2, ... "
            "(row 0 is the ship before any tick)"
        )
    if action not in ACTIONS:
        raise UsageError(f"--request {text!r}: action {m.group(2)!r}: expected open or close")
    if kind not in KINDS:
        raise UsageError(f"--request {text!r}: kind {m.group(3)!r}: expected one of {', '.join(KINDS)}")
    return TickRequest(tick, action, kind)


def parse_clock(value: str) -> float:
    """``--clock HZ``: a finite rate above 0 whose tick is a float32 above 0."""
    import numpy as np

    hz = _number(
        float, value, f"--clock {value!r}: expected ticks per second, e.g. 16 (the game) or 64 (HomeworldSDL)"
    )
    with np.errstate(over="ignore"):
        dt = float(np.float32(1.0 / hz)) if math.isfinite(hz) and hz > 0 else float("nan")
    if not (math.isfinite(dt) and dt > 0):
        raise UsageError(f"--clock {value}: expected a finite rate above 0 ticks per second, e.g. 16")
    if hz > 100000:
        raise UsageError(f"--clock {value}: at most 100000 ticks per second")
    return hz


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The :class:`~madview.scenario.Scenario` that ``--anim/--open/--close``, ``--health``,
    ``--start``, ``--seed``, ``--clock`` and ``--request`` describe."""
    from madview.scenario import Scenario

    if not (math.isfinite(args.health) and 0.0 <= args.health <= 1.0):
        raise UsageError(f"--health {args.health}: expected a fraction 0..1")
    kind = args.open or args.close
    clock = getattr(args, "clock", None)
    requests = getattr(args, "request", None) or []
    hz = parse_clock(clock) if clock is not None else None
    reqs = [parse_request(r) for r in requests]
    if reqs and hz is None:
        raise UsageError(
            f"--request {requests[0]}: requests are made at game ticks; give --clock HZ (e.g. 16)"
        )
    return Scenario(
        anim=args.anim,
        action="open" if args.open else "close" if args.close else None,
        kind=kind.lower() if kind else None,
        health=args.health,
        start=args.start,
        seed=args.seed,
        clock=hz,
        requests=reqs,
    )


def parse_pose(text: str) -> tuple[str | None, float]:
    """``export --pose ANIM@T`` (T seconds since the animation's start) -> ``(ANIM, T)``; ``"rest"`` -> ``(None, 0.0)``."""
    s = str(text).strip()
    if s.lower() == "rest":
        return None, 0.0
    name, sep, t = s.rpartition("@")
    if not sep or not name.strip():
        raise UsageError(f"--pose wants ANIM@SECONDS (like Wings_Open@0.5) or 'rest', not {text!r}")
    tv = _number(float, t, f"--pose {text!r}: {t!r} is not a time in seconds")
    if not math.isfinite(tv) or tv < 0:
        raise UsageError(f"--pose {text!r}: the time must be a finite number of seconds >= 0")
    return name.strip(), tv


def parse_tolerance(text: str) -> tuple[float, float]:
    """``import --tolerance UNITS,DEGREES`` -> (units, degrees), each finite and >= 0."""
    parts = [p.strip() for p in str(text).split(",")]
    bad = f"--tolerance {text!r}: expected UNITS,DEGREES, like 0.01,0.1"
    if len(parts) != 2:
        raise UsageError(bad)
    u, d = _number(float, parts[0], bad), _number(float, parts[1], bad)
    if not (math.isfinite(u) and math.isfinite(d) and u >= 0 and d >= 0):
        raise UsageError(f"--tolerance {text!r}: both numbers must be finite and at least 0")
    return u, d


def parse_variant(text: str | None, what: str = "--a") -> Variant:
    """``compare --a/--b SPEC``: ``open:gun@0.3``, ``close:dock``, ``anim:NAME`` (or a bare
    animation name), ``start:built``, ``lod:1``, ``clock:16``, joined with commas."""
    from madview.anim.states import KINDS
    from madview.ui.state import CLOCKS, START_MODES, Variant

    if not text:
        return Variant()
    fields: dict[str, Any] = {"text": text}
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        head, _, rest = part.partition(":")
        head_l = head.lower()
        if head_l in ("open", "close") and rest:
            kind, _, health = rest.partition("@")
            if kind.lower() not in KINDS:
                raise UsageError(f"{what} {text!r}: kind {kind!r}; expected one of {', '.join(KINDS)}")
            fields.update(action=head_l, kind=kind.lower())
            if health:
                h = _number(float, health, f"{what} {text!r}: health {health!r} is not a number")
                if not 0.0 <= h <= 1.0:
                    raise UsageError(f"{what} {text!r}: health {h:g} is not a fraction 0..1")
                fields["health"] = h
        elif head_l == "anim" and rest:
            fields["anim"] = rest
        elif head_l == "start" and rest:
            if rest not in START_MODES:
                raise UsageError(f"{what} {text!r}: start {rest!r}; expected one of {', '.join(START_MODES)}")
            fields["start"] = rest
        elif head_l == "lod" and rest:
            if not rest.isdigit():
                raise UsageError(f"{what} {text!r}: lod {rest!r} is not a level number")
            fields["lod"] = int(rest)
        elif head_l == "clock" and rest:
            c = rest.lower().removesuffix("hz")
            if c not in CLOCKS:
                raise UsageError(f"{what} {text!r}: clock {rest!r}; expected smooth, 16 or 64")
            fields["clock"] = c
        elif not rest:
            fields["anim"] = part  # a bare animation name
        else:
            raise UsageError(
                f"{what} {text!r}: {part!r} is not open:KIND[@H], close:KIND[@H], anim:NAME, "
                "start:MODE, lod:N or clock:HZ"
            )
    return Variant(**fields)
