"""madview render SHIP [--anim NAME | --open KIND | --close KIND] -o OUT ..."""

from __future__ import annotations

import sys

from madview.commands.pose import add_ship_arguments, scenario_from_args

NAME = "render"
HELP = "render a ship headless to PNG, a PNG sequence, GIF or MP4"
DESCRIPTION = (
    "Render a ship headless (EGL or OSMesa). OUT ending .png writes one image at --time; a pattern like "
    "frame_{:04d}.png writes a sequence; .gif and .mp4 write the whole clip (or --frames) at the file's fps. "
    "Existing files are never overwritten without --force."
)


def add_render_arguments(p) -> None:
    p.add_argument("--size", default="1280x720", metavar="WxH", help="image size (default 1280x720)")
    p.add_argument("--backend", choices=["auto", "egl", "osmesa"], default="auto", help="headless GL backend")
    p.add_argument("--camera", metavar="AZ,EL[,DIST]", help="camera azimuth, elevation (degrees) and distance")
    p.add_argument("--team-colors", metavar="BASE,STRIPE", help="team colours as hex, e.g. c0c0c8,2848a0")
    p.add_argument("--samples", type=int, default=4, choices=[0, 1, 2, 4, 8], help="MSAA samples (default 4)")
    for flag in ("wireframe", "normals", "pivots"):
        p.add_argument(f"--{flag}", action="store_true", help=f"draw {flag}")
    p.add_argument("--labels", action="store_true", help="write object names at their pivots (implies --pivots)")
    p.add_argument("--no-grid", action="store_true", help="hide the ground grid")
    p.add_argument("--no-axes", action="store_true", help="hide the world axes")


def add_arguments(p) -> None:
    add_ship_arguments(p)
    p.add_argument("-o", "--output", required=True, metavar="OUT", help=".png, frame_{:04d}.png, .gif or .mp4")
    p.add_argument("--time", type=float, default=0.0, metavar="T", help="seconds since the start (single image)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--frames", type=int, metavar="N", help="number of frames (animations)")
    p.add_argument("--fps", type=float, metavar="F", help="frames per second (default: the .mad's)")
    from madview import limits

    limits.add_arguments(p, frames=True)
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    add_render_arguments(p)


def parse_size(text: str, lo: int = 8, hi: int = 8192) -> tuple[int, int]:
    """``--size WxH`` (also ``W*H``, ``W,H``) -> (w, h), each ``lo..hi``; UsageError otherwise."""
    import re

    from madview.errors import UsageError

    m = re.fullmatch(r"\s*(\d+)\s*[xX*,]\s*(\d+)\s*", text or "")
    if not m:
        raise UsageError(f"--size {text!r}: expected WIDTHxHEIGHT like 1280x720")
    w, h = int(m.group(1)), int(m.group(2))
    if not (lo <= w <= hi and lo <= h <= hi):
        raise UsageError(f"--size {text!r}: width and height must be {lo}..{hi}")
    return w, h


def render_options(args):
    from madview.render.renderer import RenderOptions

    return RenderOptions(
        wireframe=args.wireframe,
        normals=args.normals,
        pivots=args.pivots or getattr(args, "labels", False),
        grid=not args.no_grid,
        axes=not args.no_axes,
    )


def clip_times(ship, sc, time0: float, frames: int | None, fps: float | None) -> tuple[list[float], float]:
    """Sample times for an animation output: the whole clip at fps, or ``frames`` frames."""
    import math

    from madview.errors import UsageError
    from madview.scenario import clip_duration

    if fps is not None and not (math.isfinite(fps) and fps > 0):  # 0 was taken as "not given", nan crashed
        raise UsageError(f"--fps {fps:g}: expected a rate above 0 frames per second")
    from madview import limits

    rate = float(fps or (ship.mad.fps if ship.mad is not None and ship.mad.fps > 0 else 30.0))
    limits.check_rate(rate, "--fps" if fps else f"{ship.name}.mad framesPerSecond")
    if frames is not None:
        if int(frames) < 1:
            from madview.errors import UsageError

            raise UsageError(f"--frames {frames}: expected at least 1 frame")
        limits.check_frames(int(frames), f"--frames {frames}")
        n = int(frames)
    else:
        dur = clip_duration(ship, sc)
        looping = False
        if sc.anim and ship.mad is not None:
            looping = ship.mad.animations[ship.mad.find_animation(sc.anim)].loop
        # a loop's last frame equals its first: leave it out so the GIF loops seamlessly
        n = limits.clip_frames(dur, rate, f"the clip {sc.label()!r}", extra=0 if looping else 1)
    return [time0 + i / rate for i in range(n)], rate


def run(args) -> int:
    from madview import limits

    limits.configure(args)
    from madview.errors import UsageError
    from madview.render.camera import parse_camera
    from madview.render.capture import output_kind, render_frames
    from madview.render.scene import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData, parse_team_colors
    from madview.scenario import frames
    from madview.ship import load_ship

    size = parse_size(args.size)
    base, stripe = parse_team_colors(args.team_colors) if args.team_colors else (DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR)
    cam = parse_camera(args.camera) if args.camera else None
    kind = output_kind(args.output)
    ship = load_ship(args.ship, data=args.data, lod=args.lod)
    sc = scenario_from_args(args)
    if kind == "png":
        if args.frames not in (None, 1):
            raise UsageError(f"{args.output}: one image; use a pattern like frame_{{:04d}}.png, .gif or .mp4 for --frames")
        times, rate = [args.time], 30.0
    else:
        times, rate = clip_times(ship, sc, args.time, args.frames, args.fps)
    warned: set[str] = set()

    def warn(msg: str) -> None:
        if msg not in warned:
            warned.add(msg)
            print(f"madview: warning: {msg}", file=sys.stderr)

    for f in ship.findings:
        if f.code in ("TEXTURE_MISSING",):
            warn(f.message)
    scene = SceneData.from_ship(ship, base=base, stripe=stripe, warn=warn)
    poses = [f.pose.world for f in frames(ship, sc, times)]
    res = render_frames(
        scene,
        poses,
        args.output,
        size=size,
        fps=rate,
        camera_angles=cam,
        options=render_options(args),
        backend=args.backend,
        samples=args.samples,
        force=args.force,
        labels=args.labels,
    )
    for p in res.paths[:1]:
        more = f" (+{len(res.paths) - 1} more)" if len(res.paths) > 1 else ""
        print(f"wrote {p}{more}: {res.frames} frame(s), {size[0]}x{size[1]}")
    return 0
