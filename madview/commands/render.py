"""madview render SHIP [--anim NAME | --open KIND | --close KIND] -o OUT ..."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from madview.commands._options import (
    accept_negative_values,
    add_clock_arguments,
    add_limit_arguments,
    add_ship_arguments,
    add_size_argument,
    add_team_colors_argument,
    add_up_argument,
    antialiasing,
    configure_limits,
    parse_camera,
    parse_ghosts,
    parse_size,
    parse_up,
    render_options,
    scenario_from_args,
)
from madview.commands._watch import add_watch_argument
from madview.render.context import HEADLESS_BACKENDS

if TYPE_CHECKING:
    from madview.ship import Ship

NAME = "render"
HELP = "render a ship headless to PNG, a PNG sequence, GIF or MP4"
DESCRIPTION = (
    "Render a ship headless (EGL or OSMesa on Linux, a standalone context on Windows and macOS). OUT ending .png writes one image at --time; a pattern like "
    "frame_{:04d}.png writes a sequence; .gif and .mp4 write the whole clip (or --frames) at the file's fps. "
    "Existing files are never overwritten without --force."
)


def add_render_arguments(p: argparse.ArgumentParser) -> None:
    accept_negative_values(p)
    add_size_argument(p)
    p.add_argument("--backend", choices=HEADLESS_BACKENDS, default="auto", help="headless GL backend")
    p.add_argument(
        "--camera", metavar="AZ,EL[,DIST]", help="camera azimuth, elevation (degrees) and distance"
    )
    add_team_colors_argument(p, "team colours as hex, e.g. c0c0c8,2848a0")
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        choices=[0, 1, 2, 4, 8],
        help="MSAA samples (default 4; implies --aa msaa unless 0)",
    )
    p.add_argument(
        "--aa",
        choices=["msaa", "fxaa", "none"],
        default=None,
        help="anti-aliasing: msaa (default for one image), fxaa (a post-process filter: the default "
        "for clips: about 1.4x the frames/s of MSAA on llvmpipe) or none",
    )
    for flag in ("wireframe", "normals", "pivots"):
        p.add_argument(f"--{flag}", action="store_true", help=f"draw {flag}")
    p.add_argument(
        "--labels", action="store_true", help="write object names at their pivots (implies --pivots)"
    )
    p.add_argument("--no-grid", action="store_true", help="hide the ground grid")
    p.add_argument("--no-axes", action="store_true", help="hide the world axes")
    p.add_argument(
        "--light",
        default="studio",
        metavar="RIG",
        help="lighting: studio (default: key, fill and rim light), headlight (follows the camera) "
        "or key (one light fixed on the ship)",
    )
    p.add_argument(
        "--ambient",
        type=float,
        metavar="F",
        help="ambient term 0..1 on every surface's colour (default: the rig's; 0 = none)",
    )
    p.add_argument(
        "--background",
        metavar="RGB[,RGB]",
        help="backdrop colour as hex (e.g. 202830), or top,bottom for a vertical gradient",
    )
    add_up_argument(p)


def add_look_arguments(p: argparse.ArgumentParser) -> None:
    """Clip options: turntable, onion skin, focus, isolate, A/B compare."""
    p.add_argument(
        "--turntable",
        action="store_true",
        help="orbit the camera about the up axis over the clip (GIF, MP4, sequences): one turn, or --turns",
    )
    p.add_argument(
        "--turns", type=float, metavar="N", help="turntable turns over the clip (implies --turntable)"
    )
    p.add_argument(
        "--ghosts",
        metavar="N|keys",
        help="onion skin: translucent ghosts of the moving objects N frames before and after "
        "(earlier blue, later orange), or at every key of the animation",
    )
    p.add_argument(
        "--focus", metavar="OBJECT", help="frame the camera on OBJECT and its children over the clip"
    )
    p.add_argument("--isolate", metavar="OBJECT", help="draw only OBJECT's triangles")
    p.add_argument(
        "--compare",
        metavar="B",
        help="render B (another ship, same scenario) beside SHIP, "
        "with one camera and one time; the image is twice as wide",
    )
    p.add_argument(
        "--diff",
        action="store_true",
        help="with --compare: a third panel, A greyed with the pixels where A and B differ in magenta",
    )


def add_lod_arguments(p: argparse.ArgumentParser) -> None:
    """Levels of detail as the game plays them (docs/lod.md), and the exact camera snapshot records."""
    p.add_argument(
        "--distance",
        type=float,
        metavar="D",
        help="draw what the game draws with the camera D units from the ship's origin: the level a new "
        "ship picks there (its own mesh and animation binding; a level without a mesh as the game's "
        "point or sprite, labelled); the camera looks at the origin from --camera's angles",
    )
    p.add_argument(
        "--lod-scale",
        type=float,
        metavar="S",
        help="the game's lodScaleFactor for --distance and --lod-strip (default 0.6)",
    )
    p.add_argument(
        "--lod-strip",
        action="store_true",
        help="one image (.png) with a panel per level of detail at the same pose, each captioned with "
        "its level, its distance range and the animated parts that stand still there",
    )
    p.add_argument(
        "--framing",
        metavar="JSON|@FILE",
        help="the exact camera and ground-grid box (the JSON snapshot's manifest records per view: "
        "azimuth, elevation, distance, target, fov_y, radius, bounds), inline or from a file",
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_ship_arguments(p)
    p.add_argument(
        "-o", "--output", required=True, metavar="OUT", help=".png, frame_{:04d}.png, .gif or .mp4"
    )
    p.add_argument(
        "--time", type=float, default=0.0, metavar="T", help="seconds since the start (single image)"
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--frames", type=int, metavar="N", help="number of frames (animations)")
    p.add_argument("--fps", type=float, metavar="F", help="frames per second (default: the .mad's)")
    add_limit_arguments(p, frames=True)
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    add_watch_argument(p, "rendering")
    add_render_arguments(p)
    add_look_arguments(p)
    add_lod_arguments(p)
    # --clock HZ: frames at the game's tick times, ending where the game ends; last, so its value
    # matcher (negative numbers and -1:open:gun) is the one argparse uses
    add_clock_arguments(p)


def key_times(ship: Ship, sc) -> list[float]:
    """Clip times (seconds from the animation's start) of every key of the tracks taking part in ``sc.anim``."""
    import numpy as np

    from madview.errors import UsageError

    if not sc.anim or ship.mad is None:
        raise UsageError("--ghosts keys: needs --anim NAME (the keys of that animation)")
    mad = ship.mad
    ai = mad.find_animation(sc.anim)
    a = mad.animations[ai]
    out: set[float] = set()
    for t in mad.tracks:
        if not t.takes_part(ai):
            continue
        for k in np.asarray(t.real_times, np.float64):
            k = float(k)
            if a.start - 1e-6 <= k <= a.end + 1e-6:
                out.add(round(k - float(a.start), 6))
    return sorted(out)


def clip_times(
    ship: Ship, sc, time0: float, frames: int | None, fps: float | None
) -> tuple[list[float], float]:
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


def clock_times(
    ship: Ship, sc, time0: float, frames: int | None, fps: float | None
) -> tuple[list[float], float]:
    """``--clock HZ``: one frame per game tick from ``time0`` (rounded down to a tick) to the tick
    where the game ends (:func:`madview.scenario.game_end_tick`), or ``frames`` ticks; played
    back at ``fps`` (default HZ, real time)."""
    import math

    from madview.errors import UsageError
    from madview.scenario import game_end_tick

    hz = float(sc.clock)
    if fps is not None and not (math.isfinite(fps) and fps > 0):
        raise UsageError(f"--fps {fps:g}: expected a rate above 0 frames per second")
    if not (math.isfinite(time0) and time0 >= 0):
        raise UsageError(f"--time {time0:g}: with --clock, seconds >= 0 (tick 0 is the ship as created)")
    k0 = int(math.floor(time0 * hz + 1e-9))
    if frames is not None:
        if int(frames) < 1:
            raise UsageError(f"--frames {frames}: expected at least 1 frame")
        last = k0 + int(frames) - 1
    else:
        last = max(game_end_tick(ship, sc), k0)
    from madview import limits

    limits.check_frames(last - k0 + 1, f"--clock {hz:g} ticks {k0}..{last}")
    return [k / hz for k in range(k0, last + 1)], float(fps or hz)


def parse_framing(text: str):
    """``--framing``: a :class:`~madview.render.headless.Framing` from inline JSON or ``@FILE``."""
    import json
    from pathlib import Path

    from madview.errors import UsageError
    from madview.render.headless import Framing

    raw, where = text, "--framing"
    if text.startswith("@"):
        where = f"--framing {text}"
        try:
            raw = Path(text[1:]).read_text("utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise UsageError(f"{where}: cannot read ({getattr(e, 'strerror', None) or e})") from None
    try:
        doc = json.loads(raw)
    except ValueError as e:
        raise UsageError(f"{where}: not JSON ({e})") from None
    if isinstance(doc, dict) and "framing" in doc and "azimuth" not in doc:
        doc = doc["framing"]  # a manifest's views entry
    try:
        return Framing.from_json(doc)
    except ValueError as e:
        raise UsageError(f"{where}: {e}") from None


def _lod_conflicts(args, cam) -> None:
    """What --distance, --lod-strip and --framing do not go with (one-line usage errors)."""
    from madview.errors import UsageError

    if args.distance is not None and args.lod_strip:
        raise UsageError("--distance and --lod-strip: give one (the strip shows every level)")
    modes = [
        f
        for f, on in (
            ("--distance", args.distance is not None),
            ("--lod-strip", args.lod_strip),
            ("--framing", args.framing is not None),
        )
        if on
    ]
    if args.lod_scale is not None and not (args.distance is not None or args.lod_strip):
        raise UsageError("--lod-scale: only with --distance or --lod-strip")
    if not modes:
        return
    m = modes[0]
    if m != "--framing" and args.lod is not None:
        what = "the level comes from the distance" if m == "--distance" else "it shows every level"
        raise UsageError(f"{m}: {what}; --lod {args.lod} forces one (give one of them)")
    if m != "--framing" and args.compare:
        raise UsageError(f"{m}: not with --compare (render each ship on its own)")
    if args.focus:
        raise UsageError(f"{m}: not with --focus (the camera is placed by {m})")
    if m == "--framing" and (args.camera or args.turntable or args.turns is not None):
        raise UsageError("--framing: not with --camera or --turntable (it is the whole camera)")
    if m == "--distance" and cam is not None and cam[2] is not None:
        raise UsageError("--distance: give --camera AZ,EL only (the distance is --distance's)")
    if m == "--lod-strip" and (args.turntable or args.turns is not None):
        raise UsageError("--lod-strip: one image; not with --turntable")


def _tracks(ship: Ship) -> list[tuple[str, list[str]]]:
    """(track name, the animations it takes part in) of the ship's .mad."""
    mad = ship.mad
    if mad is None or ship.markers_only:
        return []
    return [
        (t.name, [a.name for i, a in enumerate(mad.animations) if t.animation_bits >> i & 1])
        for t in mad.tracks
    ]


def lod_strip(args, ship: Ship, sc, size, options, up, cam, base, stripe, warn) -> int:
    """``--lod-strip``: one panel per level at the same pose and camera, captioned."""
    import numpy as np

    from madview import lod as lod_model
    from madview.errors import UsageError
    from madview.model import SceneData
    from madview.render import lodview
    from madview.render.camera import framed_camera
    from madview.render.capture import check_outputs, output_kind, write_png
    from madview.render.offscreen import Offscreen, Shots, apply_up, side_by_side
    from madview.scenario import frames
    from madview.ship import level_geo, level_objects, lod_table, use_level

    if output_kind(args.output) != "png":
        raise UsageError(f"--lod-strip: {args.output}: writes one image; give a .png name")
    check_outputs(args.output, 1, args.force)
    scale = lodview.check_scale(args.lod_scale) if args.lod_scale is not None else lod_model.DEFAULT_SCALE
    table = lod_table(ship)
    objs: dict[int, Sequence[str]] = dict(level_objects(ship))
    still = lod_model.still_parts(table, _tracks(ship), objs, scale)
    panels: list[tuple[int, SceneData | None, np.ndarray | None]] = []  # (level, scene, poses) per level
    for lv in table.levels:
        loaded = lv.is_mesh and (ship.lod is None or level_geo(ship, lv.index) is not None)
        if not loaded:
            panels.append((lv.index, None, None))
            continue
        if ship.lod is not None:
            use_level(ship, lv.index)
        scene = SceneData.from_ship(ship, base=base, stripe=stripe, warn=warn)
        poses = apply_up(np.stack([f.pose.world for f in frames(ship, sc, [args.time])]), up)
        panels.append((lv.index, scene, poses))
    ship.geo, ship.lods, ship.lod_levels = None, [], []  # the scenes hold the meshes now
    drawn = [(s, p) for _, s, p in panels if s is not None and p is not None]
    lo = np.min([s.bounds(p)[0] for s, p in drawn], axis=0)
    hi = np.max([s.bounds(p)[1] for s, p in drawn], axis=0)
    w, h = size
    camera = framed_camera(lo, hi, aspect=w / h, angles=cam)
    shots = Shots([camera], (lo, hi))
    samples, fxaa = antialiasing(args, clip=False)
    color = lodview.point_color(ship)
    images = []
    with Offscreen(args.backend, samples=samples, fxaa=fxaa) as off:
        for level, scene_n, poses_n in panels:
            if scene_n is not None and poses_n is not None:
                img = next(iter(off.frames(scene_n, poses_n, size, shots, options, labels=args.labels)))
            else:
                s0, p0 = drawn[0]
                hidden = np.zeros(s0.n_objects, bool)
                img = next(iter(off.frames(s0, p0, size, shots, options, visible=hidden)))
                img = lodview.stand_in(img, camera, table.levels[level].type, color)
            images.append(img)
    said, captions = [], []
    for (level, scene_n, _), _img in zip(panels, images, strict=True):
        names = [p.track for p in still if p.level == level]
        lines = lodview.strip_caption(table, level, scale, names, loaded=scene_n is not None)
        said.append(" · ".join(lines))
        captions.append(lodview.wrapped(lines, w))
    n_lines = max(len(c) for c in captions)
    cols = [
        np.concatenate([img, lodview.caption_band(w, cap, n_lines, img.shape[2])], axis=0)
        for img, cap in zip(images, captions, strict=True)
    ]
    out = write_png(args.output, side_by_side(cols, gap=2), force=args.force)
    for line in said:
        print(line)
    full = side_by_side(cols, gap=2).shape
    print(f"wrote {out}: {len(cols)} level(s) side by side at scale {scale:g}, {full[1]}x{full[0]}")
    return 0


def run(args) -> int:
    if getattr(args, "watch", False):
        from madview.commands._watch import rerun, ship_files

        return rerun(args, _run_once, lambda a: ship_files(a.ship, a.data))
    return _run_once(args)


def _run_once(args) -> int:
    # the modules the render needs first (dlopen below holds the loader's lock), then, on Linux,
    # the GL libraries load on the other core while the ship is read. The thread is joined
    # before returning, however the render ends: a process that exits while another thread is
    # inside dlopen can hang or crash in the loader (a missing ship file did).
    import madview.model
    import madview.render.capture
    import madview.render.offscreen
    import madview.scenario
    import madview.ship  # noqa: F401
    from madview.render.context import preload

    loading = preload(args.backend)
    try:
        return _render(args)
    finally:
        if loading is not None:
            loading.join()


def _render(args) -> int:
    configure_limits(args)
    import numpy as np

    from madview.errors import UsageError
    from madview.model import SceneData
    from madview.render.capture import output_kind, render_frames
    from madview.render.offscreen import Shots, apply_up, frame_clip, object_mask, onion_ghosts
    from madview.scenario import frames
    from madview.ship import load_ship

    size = parse_size(args.size)
    options = render_options(args)
    base, stripe = options.team_colors()
    cam = parse_camera(args.camera) if args.camera else None
    kind = output_kind(args.output)
    up = parse_up(args.up)
    ghosts_arg = parse_ghosts(args.ghosts)
    turns = args.turns if args.turns is not None else (1.0 if args.turntable else 0.0)
    if args.turns is not None and not (np.isfinite(args.turns) and args.turns != 0):
        raise UsageError(f"--turns {args.turns:g}: expected a number of turns other than 0")
    if args.diff and not args.compare:
        raise UsageError("--diff: only with --compare B")
    _lod_conflicts(args, cam)
    framing = parse_framing(args.framing) if args.framing is not None else None
    from madview import lod as lod_model
    from madview.render import lodview

    distance = lodview.check_distance(args.distance) if args.distance is not None else None
    lod_scale = lodview.check_scale(args.lod_scale) if args.lod_scale is not None else lod_model.DEFAULT_SCALE
    ship = load_ship(args.ship, data=args.data, lod=args.lod)
    sc = scenario_from_args(args)
    if kind == "png":
        if args.frames not in (None, 1):
            raise UsageError(
                f"{args.output}: one image; use a pattern like frame_{{:04d}}.png, .gif or .mp4 for --frames"
            )
        times, rate = [args.time], 30.0
    elif sc.clock:
        times, rate = clock_times(ship, sc, args.time, args.frames, args.fps)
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
    if args.lod_strip:
        return lod_strip(args, ship, sc, size, options, up, cam, base, stripe, warn)
    shown = None
    if distance is not None:
        shown = lodview.pick_level(ship, distance, lod_scale)
        print(shown.line())
    scene = SceneData.from_ship(ship, base=base, stripe=stripe, warn=warn)
    # the meshes are in the scene now; the poses need only the hierarchy and the clips: let the
    # mesh files go before the GL work (a 1M-triangle .geo holds its 72 MB of bytes)
    ship.geo, ship.lods, ship.lod_levels = None, [], []

    def poses_at(ship_, ts):
        return apply_up(np.stack([f.pose.world for f in frames(ship_, sc, list(ts))]), up)

    poses = poses_at(ship, times)
    focus = object_mask(scene, args.focus, what="--focus") if args.focus else None
    visible = object_mask(scene, args.isolate, children=False, what="--isolate") if args.isolate else None
    compare = None
    also: list[tuple] = []  # (SceneData, poses) framed together with the ship
    if args.compare:
        ship_b = load_ship(args.compare, data=args.data, lod=args.lod)
        for f in ship_b.findings:
            if f.code in ("TEXTURE_MISSING",):
                warn(f.message)
        if sc.anim and (
            ship_b.mad is None or sc.anim.lower() not in [n.lower() for n in ship_b.mad.animation_names()]
        ):
            raise UsageError(f"--compare {args.compare}: {ship_b.name} has no animation {sc.anim!r}")
        scene_b = SceneData.from_ship(ship_b, base=base, stripe=stripe, warn=warn)
        compare = (scene_b, poses_at(ship_b, times))
        also = [compare]
    overlay = None
    labels = args.labels
    if framing is not None:
        shots = Shots([framing.camera], framing.bounds)
    elif shown is not None and distance is not None:
        from dataclasses import replace

        bounds = scene.bounds(poses)
        cam0 = lodview.distance_camera(cam, distance, bounds)
        n = len(times)
        cams = (
            [cam0]
            if not turns
            else [
                replace(
                    cam0,
                    azimuth=(cam0.azimuth + 360.0 * float(turns) * i / max(n, 1) + 180.0) % 360.0 - 180.0,
                )
                for i in range(n)
            ]
        )
        shots = Shots(cams, bounds)
    else:
        shots = frame_clip(
            scene, poses, size, angles=cam, focus=focus, turns=turns, n_frames=len(times), also=also
        )
    if shown is not None and not shown.is_mesh:
        visible = np.zeros(scene.n_objects, bool)
        labels = False
        color = lodview.point_color(ship)
        pick = shown

        def overlay(img, i):
            return lodview.stand_in(
                img, shots.camera(i), pick.pick.type, color, lodview.stand_in_lines(pick, size[0])
            )

    if compare is not None:
        from pathlib import PurePath

        names = [PurePath(str(x).replace("\\", "/")).name for x in (args.ship, args.compare)]
        heads = [f"A  {names[0]}", f"B  {names[1]}"] + (
            ["A vs B: differing pixels in magenta"] if args.diff else []
        )

        def overlay(img, i):
            for k, text in enumerate(heads):
                img = lodview.draw_caption(img, lodview.wrap(text, size[0] - 8), xy=(k * size[0] + 4, 3))
            return img

    samples, fxaa = antialiasing(args, clip=kind != "png")
    ghosts = None
    if ghosts_arg is not None:
        from madview.scenario import clip_duration

        span = (0.0, max(clip_duration(ship, sc), max(times)))
        if isinstance(ghosts_arg, str):  # "keys"
            ghosts = onion_ghosts(
                lambda ts: poses_at(ship, ts), times, key_times=key_times(ship, sc), span=span
            )
        else:
            step = 1.0 / (args.fps or (ship.mad.fps if ship.mad is not None and ship.mad.fps > 0 else 30.0))
            offs = [k * step * s for k in range(1, ghosts_arg + 1) for s in (-1, 1)]
            ghosts = onion_ghosts(lambda ts: poses_at(ship, ts), times, offsets=offs, span=span)
    res = render_frames(
        scene,
        poses,
        args.output,
        size=size,
        fps=rate,
        shots=shots,
        options=options,
        backend=args.backend,
        samples=samples,
        fxaa=fxaa,
        force=args.force,
        labels=labels,
        ghosts=ghosts,
        visible=visible,
        compare=compare,
        diff=args.diff,
        overlay=overlay,
    )
    width = size[0] * ((3 if args.diff else 2) if compare is not None else 1)
    for p in res.paths[:1]:
        more = f" (+{len(res.paths) - 1} more)" if len(res.paths) > 1 else ""
        note = f"; {res.note}" if res.note else ""
        print(f"wrote {p}{more}: {res.frames} frame(s), {width}x{size[1]}{note}")
    return 0
