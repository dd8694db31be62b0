"""madview demo [NAME] [--anim A] [-o OUT] [--list]: the demo fleet shipped inside the package."""

from __future__ import annotations

import sys

NAME = "demo"
HELP = "open or render the demo fleet that comes with madview (works from an installed wheel)"
DESCRIPTION = (
    "The demo fleet (Kestrel, Halberd, Bastion, Lantern) ships inside the package. 'madview demo' opens "
    "the fighter's Wings_Open in the viewer, or without a display writes demo.gif and demo_fleet.png here. "
    "'madview demo NAME' opens that ship (its first animation, or --anim); with -o OUT it renders it "
    "instead (any 'madview render' output: .png, frame_{:04d}.png, .gif, .mp4). --list prints the ships, "
    "their animations and where their files are, to pass to the other commands."
)


def add_arguments(p) -> None:
    p.add_argument(
        "name", nargs="?", metavar="NAME", help="a demo ship: Kestrel, Halberd, Bastion or Lantern"
    )
    p.add_argument("--anim", metavar="A", help="animation to play (default: the ship's first)")
    p.add_argument("-o", "--output", metavar="OUT", help="render to OUT instead of opening the viewer")
    p.add_argument("--size", default=None, metavar="WxH", help="image size for -o (default 1280x720)")
    p.add_argument("--force", action="store_true", help="overwrite OUT")
    p.add_argument("--list", action="store_true", help="list the demo ships, animations and file paths")
    p.add_argument("--headless", action="store_true", help="never open a window (render files instead)")


def fleet() -> list[str]:
    """Names of the demo ships in the installed package, sorted."""
    from madview.resources import demo_ships

    try:
        return demo_ships()
    except FileNotFoundError:
        return []


def ship_file(name: str):
    """The installed ``.shp`` of demo ship ``name`` (any letter case); UsageError naming the fleet."""
    from madview.errors import MadviewError, UsageError

    names = fleet()
    if not names:
        raise MadviewError("the demo fleet is missing from this installation (no assets/ships/R1/*.shp)")
    hit = next((n for n in names if n.lower() == str(name).lower()), None)
    if hit is None:
        raise UsageError(f"demo {name!r}: no such demo ship (the fleet: {', '.join(names)})")
    from madview.resources import default_ship_path

    return default_ship_path(hit)


def _first_anim(path) -> str | None:
    from madview.ship import load_ship

    ship = load_ship(path)
    return ship.mad.animations[0].name if ship.mad is not None and ship.mad.animations else None


def run(args) -> int:
    from madview.cli import main as cli_main

    if args.list:
        from madview.ship import load_ship

        for n in fleet():
            path = ship_file(n)
            ship = load_ship(path)
            anims = ", ".join(ship.mad.animation_names()) if ship.mad is not None else "-"
            print(f"{n:8s} {path}  ({anims})")
        if not fleet():
            print("madview: the demo fleet is missing from this installation", file=sys.stderr)
            return 2
        return 0
    if args.name is None and args.output is None and args.anim is None:
        from madview import demo_run

        return demo_run.main(["--headless"] if args.headless else [])
    path = ship_file(args.name or "Kestrel")
    anim = args.anim or _first_anim(path)
    anim_args = ["--anim", anim] if anim else []
    if args.output is not None:
        extra = (["--size", args.size] if args.size else []) + (["--force"] if args.force else [])
        return cli_main(["render", str(path), *anim_args, "-o", args.output, *extra])
    from madview import demo_run

    if demo_run.has_display() and not args.headless:
        rc = cli_main(["view", str(path), *anim_args])
        if rc != 2:
            return rc
        print("madview: no usable display; rendering the demo headless instead", file=sys.stderr)
    from pathlib import Path

    out = demo_run._fresh(Path(f"{path.stem}_{anim or 'rest'}.gif"))
    return cli_main(["render", str(path), *anim_args, "-o", str(out), "--size", args.size or "640x360"])
