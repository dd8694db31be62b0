"""madview view SHIP [--anim NAME] [--exit-after S] [--screenshot PATH] [--size WxH] ...

``madview SHIP`` (no subcommand) means the same.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from madview.commands._options import (
    add_data_argument,
    add_size_argument,
    add_up_argument,
    parse_size,
    parse_up,
)
from madview.errors import UsageError
from madview.ui.input import EVENT_SYNTAX

if TYPE_CHECKING:
    from madview.findings import Finding

NAME = "view"
HELP = "open the interactive viewer (the default: 'madview SHIP')"
DESCRIPTION = (
    "Open a ship in a window: orbit (left drag), pan (right/middle drag), zoom (wheel), "
    "F frame all, R reset, 1-7 preset views, Space play/pause, Left/Right step, L loop, "
    "W wireframe, G grid, H hide panel, Tab next animation, F12 screenshot, "
    "Shift+Left/Right previous/next key of the selected object, comma/period of any object, "
    "Home/End first/last frame, C clock (smooth, 16 Hz, 64 Hz; on a game clock every step, Home/End, "
    "key and scrub goes to a game tick), click on the model selects an object. The panel's LOD selector "
    "follows the camera's distance as the game does (game mode) or holds a level. "
    "The ship's files are watched and reloaded when they change."
)

START_MODES = ("rest", "placed", "built")
WINDOW_BACKENDS = ("auto", "glx", "egl", "x11", "wayland")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "ship",
        nargs="?",
        metavar="SHIP",
        help="a .shp (or .geo/.peo/.mad), or ARCHIVE.big:PATH; none opens the demo fighter",
    )
    p.add_argument("--empty", action="store_true", help="open an empty window (drop a file on it)")
    p.add_argument("--anim", metavar="NAME", help="start playing this animation")
    p.add_argument(
        "--health",
        type=float,
        default=1.0,
        metavar="H",
        help="ship health 0..1 (below a threshold the damaged variants play; default 1)",
    )
    p.add_argument(
        "--start",
        choices=START_MODES,
        default=None,
        help="start pose per MadStartInfo: rest, placed (flag 1) or built (flag 2); default: built when the .shp sets it, else rest",
    )
    add_size_argument(p, "window size")
    p.add_argument(
        "--exit-after", type=float, default=None, metavar="S", help="close after S seconds (for scripted QA)"
    )
    p.add_argument(
        "--screenshot",
        metavar="PATH",
        help="at exit, save the whole window (panel included) as PNG; an existing file is not overwritten "
        "(give --force) and a symbolic link is never written through",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="let --screenshot (and a script's screenshot PATH) replace an existing file",
    )
    p.add_argument(
        "--script",
        metavar="FILE",
        help="feed scripted input, one event a line or a JSON list of them; events: "
        + "; ".join(EVENT_SYNTAX.values()),
    )
    p.add_argument(
        "--backend",
        choices=WINDOW_BACKENDS,
        default="auto",
        help="window system and GL context: glx (X11 + GLX), egl (EGL on X11 or Wayland), x11, wayland; "
        "default auto (MADVIEW_GL_API=glx|egl overrides the context API)",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="MSAA samples (default: 4 on a GPU, 0 on a software rasteriser)",
    )
    add_data_argument(p)
    p.add_argument(
        "--light",
        choices=("studio", "headlight", "key"),
        default=None,
        help="light preset (default studio; the panel's Display section switches it)",
    )
    p.add_argument(
        "--ghosts",
        type=int,
        default=0,
        metavar="N",
        help="onion skin: ghosts of the moving objects at -N..+N frames (default 0: off; O toggles)",
    )
    p.add_argument("--curves", action="store_true", help="open the curves window (V toggles it)")
    add_up_argument(p)
    p.add_argument(
        "--focus", metavar="OBJECT", help="frame the camera on OBJECT and its children over the clip (F, R)"
    )
    p.add_argument("--isolate", metavar="OBJECT", help="draw only OBJECT's triangles")
    p.add_argument(
        "--turntable",
        action="store_true",
        help="orbit the camera about the up axis: one turn over the clip playing (8 s with none)",
    )
    p.add_argument("--no-panel", action="store_true", help="start with the panel hidden (H shows it)")
    p.add_argument("--no-watch", action="store_true", help="do not reload when the files change")
    p.add_argument(
        "--poll",
        action="store_true",
        help="watch the files by reading their times every 0.25 s instead of the system's file events "
        "(for folders that report no events, such as some network drives)",
    )
    p.add_argument(
        "--events",
        metavar="FILE",
        help="write one JSON line per event (file change seen, reload started and done, first frame "
        "with the new ship, control message) with a monotonic timestamp; an existing FILE is refused "
        "without --force",
    )
    p.add_argument(
        "--control",
        metavar="FILE",
        help="open a local control link (UDP on 127.0.0.1 with a random token, written to FILE) that "
        "moves the viewer to a clip and time: what the Blender add-on's timeline link uses",
    )
    p.add_argument("--no-vsync", action="store_true", help="draw as fast as possible")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="pick among several listed variants with random.Random(SEED) (default: the first listed)",
    )


def check_findings(source: str, data: list[str]) -> list[Finding]:
    """What ``madview check`` finds in a ship source (the loader's own findings among them): the
    viewer's Check section."""
    from madview.qa.check import check_ship

    return list(check_ship(source, data=data))


def run(args: argparse.Namespace) -> int:
    size = parse_size(args.size, lo=16, hi=16384)  # a window: larger than render's images
    up = parse_up(args.up)
    if args.exit_after is not None and args.exit_after < 0:
        raise UsageError("--exit-after must be >= 0")
    if not 0.0 <= args.health <= 1.0:
        raise UsageError(f"--health {args.health:g}: expected a fraction 0..1")
    events = None
    if args.script:
        from madview.ui.input import load_script

        events = load_script(args.script)  # before the window: a bad script fails fast
    if args.screenshot:  # refuse before the window opens, not after the session
        from madview.safefile import refuse_existing

        refuse_existing(args.screenshot, args.force)
    # the display check comes before the ship is loaded: no window, no point
    from madview.ui.window import NoDisplayError, display_problem

    reason = display_problem()
    if reason:
        raise NoDisplayError(reason)
    from madview.ui.app import App

    journal = control = None
    if args.events:
        from madview.ui.journal import Journal

        journal = Journal(args.events, args.force)
    if args.control:
        from madview.ui.control import ControlServer

        control = ControlServer(args.control)
    ship = args.ship
    if ship is None and not args.empty:
        from madview.resources import default_ship_path

        ship = str(default_ship_path())
    try:
        app = App(
            ship,
            size=size,
            anim=args.anim,
            health=args.health,
            start=args.start,
            data=args.data,
            backend=args.backend,
            vsync=not args.no_vsync,
            watch=not args.no_watch,
            poll_files=bool(args.poll),
            journal=journal,
            control=control,
            panel=not args.no_panel,
            seed=args.seed,
            samples=args.samples,
            check=check_findings,
            up=up,
            focus=args.focus,
            isolate=args.isolate,
            turntable=args.turntable,
        )
    except BaseException:
        for link in (journal, control):
            if link is not None:
                link.close()
        raise
    app.overwrite_screenshots = bool(args.force)
    try:
        if args.light:
            app.set_display("light", args.light)
        if args.ghosts < 0:
            raise UsageError(f"--ghosts {args.ghosts}: expected 0 or more frames")
        app.set_display("ghosts", args.ghosts)
        app.set_display("curves", bool(args.curves))
        if events:
            app.feed(events)
        rc = app.run(exit_after=args.exit_after, screenshot=None)
        if args.screenshot:
            from madview.safefile import png_bytes, write_new

            app.last_screenshot = write_new(args.screenshot, png_bytes(app.window.read_image()), args.force)
        return rc
    finally:
        app.close()
