"""madview import SCENE.glb|.gltf -o DIR [--name SHIP] [--race R1] [--fps 30] [--tolerance UNITS,DEGREES] [--kinds FILE]"""

from __future__ import annotations

import argparse
import json
import sys

NAME = "import"
HELP = "turn a glTF scene (.glb/.gltf, e.g. from Blender) into a ship: .shp, .lod, .mad, .geo and .lif files"
DESCRIPTION = (
    "Write a ship in the game's layout under DIR (the data root): R1/SHIP.shp, R1/SHIP.lod, R1/SHIP.mad and "
    "R1/SHIP/Rl0/LOD0/SHIP.geo plus one .lif per texture. The node hierarchy, rest matrices, normals, UVs and "
    "materials become the .geo; each glTF animation becomes one .mad animation on one timeline (one stationary "
    "frame between them), its keys fitted so that the game's own TCB spline stays within --tolerance of the "
    "glTF at every frame; clip names like Wings_Open or Gun_Close_Damaged (or --kinds) fill the .shp's Mad*Anims "
    "groups. Existing files are never overwritten without --force."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", metavar="SCENE", help="the .glb or .gltf to import")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="DIR",
        help="data root to write into (the folder that will hold the race folder)",
    )
    p.add_argument(
        "--name", metavar="SHIP", help="ship name (default: the scene's ship or root node, or the file name)"
    )
    p.add_argument(
        "--race", metavar="R1", help="race folder (default: the race madview's export recorded, else R1)"
    )
    p.add_argument(
        "--fps",
        type=float,
        help="frames per second of the .mad timeline (default: the rate madview's export recorded, else 30)",
    )
    p.add_argument(
        "--tolerance",
        default="0.01,0.1",
        metavar="UNITS,DEGREES",
        help="largest allowed difference between the game's playback and the glTF at any frame: "
        "translation in game units, rotation in degrees (default 0.01,0.1)",
    )
    p.add_argument(
        "--kinds",
        metavar="FILE",
        help="lines 'CLIP KIND ROLE' (KIND gun/dock/special/door, ROLE open/close/damaged-open/"
        'damaged-close; \'CLIP none\' lists a clip nowhere; or JSON {"CLIP": "KIND ROLE"}) for clips '
        "whose names do not say",
    )
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--force", action="store_true", help="overwrite existing files")


def run(args: argparse.Namespace) -> int:
    from madview.commands._options import parse_tolerance
    from madview.importer.build import import_scene

    tol = parse_tolerance(args.tolerance)
    res = import_scene(
        args.scene,
        args.output,
        name=args.name,
        race=args.race,
        fps=args.fps,
        tolerance=tol,
        kinds=args.kinds,
        force=args.force,
    )
    if args.json:
        print(json.dumps(res.to_dict(), indent=1))
    else:
        d = res.to_dict()
        print(
            f"{res.ship}: {res.objects} objects, {res.triangles} triangles, {res.textures} textures, "
            f"{len(res.clips)} animations -> {res.shp}"
        )
        for c in res.clips:
            print(f"  animation {c.name:24s} frames {c.start}..{c.end}{'  loop' if c.flags & 1 else ''}")
        for kind, groups in d["kinds"].items():
            print(f"  {kind} " + ", ".join(", ".join([str(len(g)), *g]) if g else "0" for g in groups))
        if len(res.levels) > 1:
            print(f"  mesh levels of detail: {', '.join(map(str, res.levels))}")
        if res.fits:
            print(
                f"  keys: {d['keys_in']} in the glTF, {d['sampled']} frames sampled, {d['keys_out']} written; "
                f"worst error {d['worst_units']:.3g} units, {d['worst_degrees']:.3g} degrees "
                f"(tolerance {tol[0]:g},{tol[1]:g})"
            )
            print(
                f"  {'track':28s} {'keys in':>7s} {'frames':>6s} {'keys out':>8s} {'units':>9s} {'degrees':>9s}"
            )
            for f in res.fits:
                print(
                    f"  {f.name:28s} {f.keys_in:7d} {f.sampled:6d} {len(f.frames):8d} {f.worst_units:9.3g} "
                    f"{f.worst_degrees:9.3g}{'' if f.within else '  OUT OF TOLERANCE'}"
                )
        for line in res.choices:
            print(f"re-derived: {line}")
        for w in res.warnings:
            print(f"madview: warning: {w}", file=sys.stderr)
    return 0 if all(f.within for f in res.fits) else 1
