"""madview pose SHIP [--anim NAME | --open KIND | --close KIND] (--time T ... | --clock HZ [--ticks N] [--request TICK:ACTION:KIND ...]) [--json]"""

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
    "is the request 1:open:KIND."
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
    p.add_argument("--json", action="store_true", help="JSON Lines: one object per time")
    p.add_argument(
        "--object", action="append", metavar="NAME", help="only this object (exact name; repeatable)"
    )


def _fmt_row(r) -> str:
    return " ".join(f"{v:10.5f}" for v in r)


def _warn(found) -> None:
    """Problems met evaluating the poses (no start key, missing padding keys ...), once each, on stderr."""
    import sys

    seen = set()
    for f in found:
        if f.severity == "info" or (f.code, f.message) in seen:
            continue
        seen.add((f.code, f.message))
        print(f"madview: {f.severity}: {f.code}: {f.message}", file=sys.stderr)


def strict_json(doc, where: str, warn) -> str:
    """``json.dumps`` that never writes NaN/Infinity tokens: a non-finite number becomes null, and
    ``warn(message)`` says where (once per call)."""
    import json
    import math

    bad: list[str] = []

    def clean(v, path):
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


def _run_clock(args, ship, sc, warn) -> int:
    from madview.errors import UsageError
    from madview.scenario import row_json

    if args.time is not None:
        raise UsageError("--time is the smooth clock's; with --clock HZ rows are ticks (use --ticks N)")
    if args.ticks is not None and args.ticks < 0:
        raise UsageError(f"--ticks {args.ticks}: expected 0 or more")
    late = [r for r in sc.requests if args.ticks is not None and r.tick > args.ticks]
    if late:
        raise UsageError(
            f"--request {late[0]}: tick {late[0].tick} is after the last row (--ticks {args.ticks})"
        )
    from madview.scenario import game_rows

    found: list = []
    rows = game_rows(ship, sc, args.ticks, with_pose=bool(args.json), findings=found)
    _warn(found)
    if args.json:
        _warn(x for r in rows if r.pose is not None for x in r.pose.findings)
    for r in rows:
        if args.json:
            print(strict_json(row_json(ship, r, args.object), f"tick {r.tick}", warn))
        else:
            print(_state_line(ship, r))
    return 0


def run(args: argparse.Namespace) -> int:
    import sys

    from madview.errors import UsageError
    from madview.scenario import frame_json, frames
    from madview.ship import load_ship

    warned: set[str] = set()

    def warn(msg: str) -> None:
        if msg not in warned:
            warned.add(msg)
            print(f"madview: warning: {msg}", file=sys.stderr)

    sc = scenario_from_args(args)
    if sc.clock is None and args.ticks is not None:
        raise UsageError(f"--ticks {args.ticks}: rows are game ticks only with --clock HZ (e.g. --clock 16)")
    ship = load_ship(args.ship, data=args.data, lod=args.lod)
    unknown = [n for n in args.object or [] if n not in ship.objects]
    if unknown:  # an unknown name used to print no objects at all, with exit code 0
        raise UsageError(
            f"--object {unknown[0]!r}: {ship.name} has no such object (names are exact: {', '.join(ship.objects)})"
        )
    if sc.clock is not None:
        return _run_clock(args, ship, sc, warn)
    shown = frames(ship, sc, args.time if args.time is not None else [0.0])
    _warn(x for f in shown for x in f.pose.findings)
    for f in shown:
        if args.json:
            doc = frame_json(ship, f)
            if args.object:  # --object used to be ignored with --json
                doc["objects"] = [o for o in doc["objects"] if o["name"] in args.object]
            print(strict_json(doc, f"t={f.time:g}", warn))
            continue
        head = f"{ship.name}  t={f.time:g}s  animation={f.animation or '-'}  status={f.status}"
        print(head)
        if f.choice:
            print(f"  choice: {f.choice}")
        for i, name in enumerate(ship.objects):
            if args.object and name not in args.object:
                continue
            par = int(ship.parents[i])
            flag = "animated" if f.pose.animated[i] else "rest"
            print(f"  {name}  (parent {ship.objects[par] if par >= 0 else '-'}, {flag})")
            for r_local, r_world in zip(f.pose.local[i], f.pose.world[i]):
                print(f"    {_fmt_row(r_local)}   |  {_fmt_row(r_world)}")
        print()
    return 0
