"""madview pose SHIP [--anim NAME | --open KIND | --close KIND] (--time T ... | --clock HZ [--ticks N] [--request TICK:ACTION:KIND ...]) [--lod N | --distance D ... [--lod-scale S]] [--json]"""

from __future__ import annotations

import argparse

from madview.commands._options import add_clock_arguments, add_ship_arguments, scenario_from_args

NAME = "pose"
HELP = "print the pose the game shows at given times (local and world matrices)"
DESCRIPTION = (
    "Print every object's local and world matrix (row-major, translation in the last column, game frame) "
    "at each time. With --anim, time is seconds since the animation started: past the end a non-looping "
    "animation shows its last frame and a looping one wraps like the game. With --open/--close KIND the "
    "state machine runs from the opposite state with the request at time 0. With --clock HZ the game's own "
    "clock runs tick by tick (dt = 1/HZ in float32): one row per tick 0..N, row 0 the ship as created "
    "(--start applied), --request TICK:ACTION:KIND made at that tick before it runs; --open/--close KIND "
    "is the request 1:open:KIND. With --distance D [D2 ...] the level of detail is the game's pick at that camera "
    "distance (a new ship at the first distance, each next one from the level the one before left): each "
    "distance gives its own block of rows."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_ship_arguments(p)
    p.add_argument("--time", type=float, nargs="+", default=None, metavar="T", help="seconds (default 0)")
    add_clock_arguments(p)
    p.add_argument(
        "--ticks",
        type=int,
        metavar="N",
        help="with --clock: rows for ticks 0..N (default: until the game ends)",
    )
    p.add_argument(
        "--distance",
        type=float,
        nargs="+",
        metavar="D",
        help="camera distance(s) to the ship: the game picks the level (several: a dolly, one block of rows each)",
    )
    p.add_argument(
        "--lod-scale",
        type=float,
        metavar="S",
        help="with --distance: the game's lodScaleFactor (default 0.6)",
    )
    p.add_argument("--json", action="store_true", help="JSON Lines: one object per time")
    p.add_argument(
        "--object", action="append", metavar="NAME", help="only this object (exact name; repeatable)"
    )


def _fmt_row(r) -> str:
    return " ".join(f"{v:10.5f}" for v in r)


def _warn(found, seen: set) -> None:
    """Problems met evaluating the poses (no start key, missing padding keys ...), once each per
    run (``seen``: what was printed), on stderr."""
    import sys

    for f in found:
        if f.severity == "info" or (f.code, f.message) in seen:
            continue
        seen.add((f.code, f.message))
        print(f"madview: {f.severity}: {f.code}: {f.message}", file=sys.stderr)


def strict_json(doc, where: str, warn) -> str:
    """``json.dumps`` that never writes NaN/Infinity tokens: a non-finite number becomes null, and
    ``warn(message)`` says where (once per call). numpy arrays in ``doc`` (a row's matrices) are
    written as nested lists of floats, each one as it is written: a 20,000-object row's matrices
    as Python lists would be 40 MB."""
    import json
    import math

    import numpy as np

    def as_list(v):
        if isinstance(v, np.ndarray):
            return v.astype(float).tolist()
        raise TypeError(f"{type(v).__name__} is not JSON")

    try:  # the usual case, without a cleaned copy of the document
        return json.dumps(doc, allow_nan=False, default=as_list)
    except ValueError:
        pass  # a NaN or an infinity somewhere: copied with them as null, and said where
    bad: list[str] = []

    def clean(v, path):
        if isinstance(v, np.ndarray):
            v = as_list(v)
        if isinstance(v, float):
            if math.isfinite(v):
                return v
            bad.append(path)
            return None
        if isinstance(v, dict):
            return {k: clean(x, f"{path}.{k}") for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x, f"{path}[{i}]") for i, x in enumerate(v)]
        return v

    out = clean(doc, where)
    if bad:
        warn(
            f"{where}: {len(bad)} non-finite number(s) written as null (first: {bad[0]}); "
            "JSON has no NaN or Infinity"
        )
    return json.dumps(out, allow_nan=False)


def _state_line(ship, r) -> str:
    st = " ".join(f"{k}={r.status[k]}" for k in ("gun", "dock", "special", "door"))
    if r.animation is None:
        shown = "rest pose"
    else:
        shown = f"{r.animation} t={r.anim_time:.6g}" + (" paused" if r.paused else "")
    extra = ""
    if r.cued:
        extra += f"  cued={r.cued}" + (" (starts next tick)" if r.start_pending else "")
    if r.follow_up:
        extra += f"  follow-up={r.follow_up}"
    for n in r.notes:
        extra += f"  [{n}]"
    return f"{ship.name}  tick {r.tick:4d}  {r.time:8.4f}s  {shown}  {st}{extra}"


def _check_clock_args(args) -> None:
    from madview.errors import UsageError

    if args.time is not None:
        raise UsageError("--time is the smooth clock's; with --clock HZ rows are ticks (use --ticks N)")
    if args.ticks is not None and args.ticks < 0:
        raise UsageError(f"--ticks {args.ticks}: expected 0 or more")


def _clock_rows(args, ship, sc, warn, seen: set, level: dict, mesh: bool) -> None:
    from madview.errors import UsageError
    from madview.scenario import game_rows, row_json

    late = [r for r in sc.requests if args.ticks is not None and r.tick > args.ticks]
    if late:
        raise UsageError(
            f"--request {late[0]}: tick {late[0].tick} is after the last row (--ticks {args.ticks})"
        )
    found: list = []
    rows = game_rows(ship, sc, args.ticks, with_pose=bool(args.json) and mesh, findings=found)
    _warn(found, seen)
    if args.json:
        _warn((x for r in rows if r.pose is not None for x in r.pose.findings), seen)
    for r in rows:
        if args.json:
            doc = row_json(ship, r, args.object, clock=sc.clock, level=level)
            print(strict_json(doc, f"tick {r.tick}", warn))
        else:
            print(_state_line(ship, r))


def _time_rows(args, ship, sc, warn, seen: set, level: dict, mesh: bool) -> None:
    from madview.scenario import frame_json, frames

    shown = frames(ship, sc, args.time if args.time is not None else [0.0])
    if mesh:
        _warn((x for f in shown for x in f.pose.findings), seen)
    for f in shown:
        if args.json:
            doc = frame_json(ship, f, args.object, level=level, pose=mesh)
            print(strict_json(doc, f"t={f.time:g}", warn))
            continue
        head = f"{ship.name}  t={f.time:g}s  animation={f.animation or '-'}  status={f.status}"
        print(head)
        if f.choice:
            print(f"  choice: {f.choice}")
        if not mesh:
            print(f"  no objects: LOD {level['lod']} is a {level['lod_type']} level")
        for i, name in enumerate(ship.objects if mesh else []):
            if args.object and name not in args.object:
                continue
            par = int(ship.parents[i])
            flag = "animated" if f.pose.animated[i] else "rest"
            print(f"  {name}  (parent {ship.objects[par] if par >= 0 else '-'}, {flag})")
            for r_local, r_world in zip(f.pose.local[i], f.pose.world[i]):
                print(f"    {_fmt_row(r_local)}   |  {_fmt_row(r_world)}")
        print()


def _check_level_args(args) -> None:
    """--lod, --distance and --lod-scale, before anything loads."""
    import math

    from madview.errors import UsageError

    if args.distance is None:
        if args.lod_scale is not None:
            raise UsageError(
                f"--lod-scale {args.lod_scale:g}: it scales --distance's pick; give --distance D"
            )
        return
    if args.lod is not None:
        raise UsageError(
            f"--lod {args.lod} and --distance: give one (--lod N forces a level, --distance D lets the game pick)"
        )
    bad = [d for d in args.distance if not (math.isfinite(d) and d >= 0)]
    if bad:
        raise UsageError(f"--distance {bad[0]:g}: expected a finite camera distance >= 0")
    s = args.lod_scale
    if s is not None and not (math.isfinite(s) and s > 0):
        raise UsageError(f"--lod-scale {s:g}: expected a finite scale above 0 (the game's default: 0.6)")


def _plan(args, ship) -> list[dict] | None:
    """The levels to pose, one block of rows each, as the rows' level fields. --distance: the
    game's pick, distance by distance (madview.lod.dolly); None: the level loaded (--lod N,
    default 0)."""
    from madview import lod
    from madview.scenario import level_json
    from madview.ship import lod_table

    if args.distance is None:
        return None
    scale = lod.DEFAULT_SCALE if args.lod_scale is None else args.lod_scale
    plan = [level_json(ship, pk) for pk in lod.dolly(lod_table(ship), args.distance, scale)]
    if ship.lod is None:  # a bare mesh or .mad, or a .shp without LODFile: one level everywhere
        for level in plan:
            level["lod_reason"] = "LOD 0 (no .lod: one level at every distance)"
    return plan


def _show(ship, level: dict) -> bool:
    """Switch ``ship`` to the level a pick chose (its mesh, hierarchy and binding); False, with
    the reason saying so, when it has no mesh to pose."""
    from madview.ship import use_level

    if not ship.lods:  # a bare .mad's track markers: nothing to switch
        return True
    if level["lod_type"] != "mesh":
        level["lod_reason"] += (
            f"; a {level['lod_type']} level is drawn as a sprite or point: no objects to pose"
        )
        return False
    if not use_level(ship, level["lod"]):
        level["lod_reason"] += "; its mesh did not load: no objects to pose"
        return False
    return True


def run(args: argparse.Namespace) -> int:
    import sys

    from madview.errors import UsageError
    from madview.scenario import level_json
    from madview.ship import level_objects, load_ship

    warned: set[str] = set()
    seen: set = set()  # the findings printed so far (once a run, whatever the blocks)

    def warn(msg: str) -> None:
        if msg not in warned:
            warned.add(msg)
            print(f"madview: warning: {msg}", file=sys.stderr)

    sc = scenario_from_args(args)
    if sc.clock is None and args.ticks is not None:
        raise UsageError(f"--ticks {args.ticks}: rows are game ticks only with --clock HZ (e.g. --clock 16)")
    if sc.clock is not None:
        _check_clock_args(args)
    _check_level_args(args)
    ship = load_ship(args.ship, data=args.data, lod=args.lod)
    plan = _plan(args, ship)
    known = set(ship.objects)
    if args.distance is not None:  # a dolly may draw any mesh level
        known = known.union(*level_objects(ship).values())
    unknown = [n for n in args.object or [] if n not in known]
    if unknown:  # an unknown name used to print no objects at all, with exit code 0
        names = ship.objects if args.distance is None else sorted(known)
        raise UsageError(
            f"--object {unknown[0]!r}: {ship.name} has no such object (names are exact: {', '.join(names)})"
        )
    rows = _clock_rows if sc.clock is not None else _time_rows
    if plan is None:
        rows(args, ship, sc, warn, seen, level_json(ship, forced=args.lod is not None), True)
        return 0
    for level in plan:
        mesh = _show(ship, level)
        if not args.json:
            print(f"{ship.name}  distance {level['distance']:g}: {level['lod_reason']}")
        rows(args, ship, sc, warn, seen, level, mesh)
    return 0
