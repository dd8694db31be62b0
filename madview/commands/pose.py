"""madview pose SHIP --anim NAME --time T [T ...] [--json]"""

from __future__ import annotations

import json

NAME = "pose"
HELP = "print the pose the game shows at given times (local and world matrices)"
DESCRIPTION = (
    "Print every object's local and world matrix (row-major, translation in the last column, game frame) "
    "at each time. With --anim, time is seconds since the animation started: past the end a non-looping "
    "animation shows its last frame and a looping one wraps like the game. With --open/--close KIND the "
    "state machine runs from the opposite state with the request at time 0."
)


def add_ship_source_arguments(p) -> None:
    """SHIP, --data and --lod: what every command that loads one ship takes."""
    p.add_argument("ship", metavar="SHIP", help=".shp, .geo/.peo, .mad, or ARCHIVE.big:PATH")
    p.add_argument("--data", action="append", default=[], metavar="SOURCE", help="extra folder or .big to search")
    p.add_argument("--lod", type=int, default=0, help="level of detail (default 0)")


def add_ship_arguments(p) -> None:
    """Arguments shared by every command that takes a ship and a scenario."""
    add_ship_source_arguments(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--anim", metavar="NAME", help="animation to play (case-insensitive)")
    g.add_argument("--open", metavar="KIND", help="request open of KIND (gun, dock, special, door)")
    g.add_argument("--close", metavar="KIND", help="request close of KIND")
    p.add_argument("--health", type=float, default=1.0, help="health fraction 0..1 for damaged variants (default 1)")
    p.add_argument("--start", choices=["placed", "built"], help="start pose per MadStartInfo (no --anim)")
    p.add_argument("--seed", type=int, default=None, help="seed for the random pick among listed animations")


def scenario_from_args(args):
    from madview.errors import UsageError
    from madview.scenario import Scenario

    if not 0.0 <= args.health <= 1.0:
        raise UsageError(f"--health {args.health}: expected a fraction 0..1")
    kind = args.open or args.close
    return Scenario(
        anim=args.anim,
        action="open" if args.open else "close" if args.close else None,
        kind=kind.lower() if kind else None,
        health=args.health,
        start=args.start,
        seed=args.seed,
    )


def add_arguments(p) -> None:
    add_ship_arguments(p)
    p.add_argument("--time", type=float, nargs="+", default=[0.0], metavar="T", help="seconds (default 0)")
    p.add_argument("--json", action="store_true", help="JSON Lines: one object per time")
    p.add_argument("--object", action="append", metavar="NAME", help="only this object (exact name; repeatable)")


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


def run(args) -> int:
    from madview.errors import UsageError
    from madview.scenario import frame_json, frames
    from madview.ship import load_ship

    ship = load_ship(args.ship, data=args.data, lod=args.lod)
    sc = scenario_from_args(args)
    unknown = [n for n in args.object or [] if n not in ship.objects]
    if unknown:  # an unknown name used to print no objects at all, with exit code 0
        raise UsageError(
            f"--object {unknown[0]!r}: {ship.name} has no such object (names are exact: {', '.join(ship.objects)})"
        )
    shown = frames(ship, sc, args.time)
    _warn(x for f in shown for x in f.pose.findings)
    for f in shown:
        if args.json:
            doc = frame_json(ship, f)
            if args.object:  # --object used to be ignored with --json
                doc["objects"] = [o for o in doc["objects"] if o["name"] in args.object]
            print(json.dumps(doc))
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
