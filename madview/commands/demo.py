"""madview demo [NAME] [--anim A] [-o OUT] [--list]: the demo fleet shipped inside the package."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "demo"
HELP = "open or render the demo fleet that comes with madview (works from an installed wheel)"
DESCRIPTION = (
    "The demo fleet (Kestrel, Halberd, Bastion, Lantern) ships inside the package. 'madview demo' opens "
    "the fighter's Wings_Open in the viewer, or without a display writes demo.gif and demo_fleet.png here. "
    "'madview demo NAME' opens that ship (its first animation, or --anim); with -o OUT it renders it "
    "instead (any 'madview render' output: .png, frame_{:04d}.png, .gif, .mp4). --list prints the ships, "
    "their animations and where their files are, to pass to the other commands."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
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


def ship_file(name: str) -> Path:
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


def _first_anim(path: Path) -> str | None:
    from madview.ship import load_ship

    ship = load_ship(path)
    return ship.mad.animations[0].name if ship.mad is not None and ship.mad.animations else None


def render(path: Path, anim: str | None, output: str, size: str, force: bool = False) -> int:
    """``madview render PATH [--anim ANIM] -o OUTPUT --size SIZE [--force]``."""
    from madview.commands import render as render_command
    from madview.commands._options import namespace

    return render_command.run(
        namespace(
            render_command.add_arguments, ship=str(path), anim=anim, output=output, size=size, force=force
        )
    )


def run(args: argparse.Namespace) -> int:
    from madview import demo_run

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
        return demo_run.play(headless_only=args.headless)
    path = ship_file(args.name or "Kestrel")
    anim = args.anim or _first_anim(path)
    if args.output is not None:
        return render(path, anim, args.output, args.size or "1280x720", args.force)
    if demo_run.has_display() and not args.headless and demo_run.view(path, anim):
        return 0
    out = demo_run._fresh(Path(f"{path.stem}_{anim or 'rest'}.gif"))
    return render(path, anim, str(out), args.size or "640x360")
