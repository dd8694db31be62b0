"""madview compare A.shp [B.shp] [--anim NAME] [--a SPEC] [--b SPEC] ...: an A/B split view."""

from __future__ import annotations

import argparse

from madview.commands._options import add_data_argument, add_size_argument, parse_size, parse_variant
from madview.errors import UsageError
from madview.ui.input import EVENT_SYNTAX

NAME = "compare"
HELP = "open two ships (or two variants of one) side by side, one camera and one time"
DESCRIPTION = (
    "A/B compare in a window: A on the left, B on the right, one camera (orbit/pan/zoom move both) and one "
    "time (play, step, keys, scrub, the clip picked and open/close requests act on both; the panel shows A). "
    "B defaults to A, so --a/--b compare two variants of one ship. A variant SPEC is one or more of "
    "open:KIND[@HEALTH], close:KIND[@HEALTH], anim:NAME (or a bare animation name), start:rest|placed|built, "
    "lod:N, clock:smooth|16|64, joined with commas, e.g. --a 'open:gun@1.0' --b 'open:gun@0.3'."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("a_ship", metavar="A", help="a .shp (or .geo/.peo/.mad), or ARCHIVE.big:PATH")
    p.add_argument(
        "b_ship", metavar="B", nargs="?", help="the other ship (default: A again, for --a/--b variants)"
    )
    p.add_argument("--anim", metavar="NAME", help="play this animation on both sides")
    p.add_argument("--a", dest="a_spec", metavar="SPEC", help="what side A shows (see above)")
    p.add_argument("--b", dest="b_spec", metavar="SPEC", help="what side B shows")
    add_size_argument(p, "window size")
    p.add_argument("--exit-after", type=float, default=None, metavar="S", help="close after S seconds")
    p.add_argument("--screenshot", metavar="PATH", help="at exit, save the whole window as PNG")
    p.add_argument(
        "--script",
        metavar="FILE",
        help="scripted input as for 'madview view'; events: " + "; ".join(EVENT_SYNTAX.values()),
    )
    add_data_argument(p)
    p.add_argument("--samples", type=int, default=None, metavar="N", help="MSAA samples")
    p.add_argument("--no-panel", action="store_true", help="start with the panel hidden")
    p.add_argument("--no-vsync", action="store_true", help="draw as fast as possible")
    p.add_argument(
        "--seed", type=int, default=None, help="pick among listed variants with random.Random(SEED)"
    )


def run(args: argparse.Namespace) -> int:
    size = parse_size(args.size, lo=16, hi=16384)
    if args.exit_after is not None and args.exit_after < 0:
        raise UsageError("--exit-after must be >= 0")
    a = parse_variant(args.a_spec, "--a")
    b = parse_variant(args.b_spec, "--b")
    events = None
    if args.script:
        from madview.ui.input import load_script

        events = load_script(args.script)
    from madview.ui.window import NoDisplayError, display_problem

    reason = display_problem()
    if reason:
        raise NoDisplayError(reason)
    from madview.commands.view import check_findings
    from madview.ui.compare import CompareApp

    app = CompareApp(
        args.a_ship,
        args.b_ship,
        a=a,
        b=b,
        anim=args.anim,
        data=args.data,
        seed=args.seed,
        size=size,
        vsync=not args.no_vsync,
        panel=not args.no_panel,
        samples=args.samples,
        check=check_findings,
    )
    try:
        if events:
            app.feed(events)
        return app.run(exit_after=args.exit_after, screenshot=args.screenshot)
    finally:
        app.close()
