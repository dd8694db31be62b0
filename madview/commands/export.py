"""madview export SHIP -o OUT.glb [--anim NAME ...] [--fps F] [--lod N] [--team-colors BASE,STRIPE] [--pose ANIM@T]"""

from __future__ import annotations

import argparse
import sys

from madview.commands._options import (
    add_limit_arguments,
    add_ship_source_arguments,
    add_team_colors_argument,
    configure_limits,
    parse_pose,
    parse_team_colors,
)

NAME = "export"
HELP = "write the ship as glTF 2.0 (.glb/.gltf) with its animations, or one pose as OBJ/STL"
DESCRIPTION = (
    "Write the ship for Blender, three.js, f3d and other tools. .glb (one file) or .gltf (with a .bin and "
    "one PNG per texture beside it): one node per mesh object with Homeworld's names and hierarchy, meshes "
    "with normals, UVs and materials, team-coloured textures, and one glTF animation per .mad animation, "
    "sampled from the game's own evaluation (what 'madview pose' prints) at the file's frame rate, LINEAR "
    "between keys. --pose ANIM@T writes one static pose instead; .obj/.stl hold one pose (default: rest). "
    "Everything is in glTF's frame (+Y up, +Z forward): the root node named after the ship turns the game's "
    "frame (x up, z forward) into it. Existing files are never overwritten without --force."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_ship_source_arguments(p)
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT",
        help="output file: .glb, .gltf (plus side files), .obj (plus .mtl and PNGs) or .stl",
    )
    p.add_argument(
        "--anim",
        action="extend",
        nargs="+",
        metavar="NAME",
        help="only these animations (case-insensitive; default every animation of the .mad)",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=None,
        help="sampling rate of the animations in keys per second (default the .mad's framesPerSecond)",
    )
    p.add_argument(
        "--pose",
        metavar="ANIM@T",
        help="one static pose: ANIM at T seconds since its start (like 'madview pose'), or 'rest'",
    )
    add_team_colors_argument(p, "team colours as hex, like c0c0c8,2848a0 (default the renderer's)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    add_limit_arguments(p, samples=True)
    p.add_argument(
        "--validate",
        action="store_true",
        help="run the Khronos glTF validator on the result (needs node and npm's gltf-validator); "
        "exit 1 if it reports errors",
    )


def _size(n: int) -> str:
    return f"{n / 1024:.0f} KiB" if n < 1024 * 1024 else f"{n / 1024 / 1024:.1f} MiB"


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from madview.export import export_ship, output_format
    from madview.safefile import check_targets
    from madview.ship import load_ship

    configure_limits(args)
    fmt = output_format(args.output)
    pose = parse_pose(args.pose) if args.pose is not None else None
    base = stripe = None
    if args.team_colors:
        base, stripe = parse_team_colors(args.team_colors)
    check_targets([Path(args.output)], args.force)  # before any loading: refuse at once
    ship = load_ship(args.ship, data=args.data, lod=args.lod)
    # .obj/.stl: export_ship refuses --anim, --fps and --validate
    res = export_ship(
        ship,
        args.output,
        pose=pose,
        base=base,
        stripe=stripe,
        force=args.force,
        anims=args.anim,
        fps=args.fps,
        validate=args.validate,
    )
    for w in res.warnings:
        print(f"madview: warning: {w}", file=sys.stderr)
    extra = f" (+{len(res.files) - 1} side files)" if len(res.files) > 1 else ""
    what = [f"{res.triangles} triangles"]
    if fmt in ("glb", "gltf"):
        what = [
            f"{res.nodes} nodes",
            f"{res.meshes} meshes",
            f"{res.materials} materials",
            f"{res.textures} textures",
        ] + what
    print(f"wrote {res.path} ({_size(res.bytes)}){extra}: {', '.join(what)}")
    if res.pose:
        print(f"  pose {res.pose}")
    for level, tris in res.levels:
        print(f"  level of detail {level}: {tris} triangles, under the node '{ship.name} LOD{level}'")
    for a in res.animations:
        loop = ", loops" if a.loop else ""
        print(
            f"  animation {a.name}: {a.samples} keys over {a.duration:g} s at {a.fps:g} fps{loop}; "
            f"moves {', '.join(a.objects) or 'nothing'}"
        )
    if res.validation is not None:
        v = res.validation
        print(f"  glTF validator {v.version}: {v.summary()}")
        if not v.ok:
            return 1
    return 0
