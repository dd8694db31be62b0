"""A test ship with four levels of detail whose meshes bind differently, written with the project's
own writers (``madview.formats.geo/mad``; the objects are ``tests/check/shipfactory``'s triangles).

``write(root)`` -> ``root/R1/Tri.shp`` with ``Tri.lod``, ``Tri.mad`` and one ``.geo`` per mesh level::

    LOD 0  Body > LWing, RWing, Turret           every track binds
    LOD 1  Body > Lwing, RWing(1), Turret, Turret a case-differing name, a "(n)" suffix, two
                                                  objects of one name (the one track moves both)
    LOD 2  Body > RWing > Turret                  LWing missing; Turret's parent differs
    LOD 3  SubPixel                               no mesh

Tracks ``LWing``, ``RWing``, ``Turret`` take part in both clips (``Open`` frames 0..15, ``Close``
16..31 at 30 fps); ``Body`` has none. :data:`B_ON` / :data:`B_OFF` are the .lod's values, chosen so
that at the default scale 0.6 the levels switch out at √(bOff·0.6) ≈ 189.7, 379.5, 758.9 and back
in at √(bOn·0.6) = 180, 360, 720.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from madview.formats import geo as geo_fmt
from madview.formats import mad as mad_fmt
from tests.check.shipfactory import translation, triangle_object

NAME = "Tri"
B_ON = (54000.0, 216000.0, 864000.0, 0.0)
B_OFF = (60000.0, 240000.0, 960000.0, 1e21)
TYPES = ("Mesh", "Mesh", "Mesh", "SubPixel")
TRACKS = ("LWing", "RWing", "Turret")
CLIPS = [("Open", 0, 15), ("Close", 16, 31)]

#: each mesh level: (name, parent index or -1, rest translation), in the file's order
LEVELS: dict[int, list[tuple[str, int, tuple[float, float, float]]]] = {
    0: [("Body", -1, (0, 0, 0)), ("LWing", 0, (0, -4, 0)), ("RWing", 0, (0, 4, 0)), ("Turret", 0, (2, 0, 1))],
    1: [
        ("Body", -1, (0, 0, 0)),
        ("Lwing", 0, (0, -4, 0)),
        ("RWing(1)", 0, (0, 4, 0)),
        ("Turret", 0, (2, 0, 1)),
        ("Turret", 0, (2, 0, -1)),
    ],
    2: [("Body", -1, (0, 0, 0)), ("RWing", 0, (0, 4.5, 0)), ("Turret", 1, (1, 0, 1))],
}

#: each track's keys (frame, channels x y z h p b): both clips move every part
KEYS = {
    "LWing": [(0, (0, 0, -4, 0, 0, 0)), (15, (0, 0, -4, 0, 0, 1.0)), (16, (0, 0, -4, 0, 0, 1.0)), (31, (0, 0, -4, 0, 0, 0))],
    "RWing": [(0, (0, 0, 4, 0, 0, 0)), (15, (0, 0, 4, 0, 0, -1.0)), (16, (0, 0, 4, 0, 0, -1.0)), (31, (0, 0, 4, 0, 0, 0))],
    "Turret": [(0, (0, 2, 1, 0, 0, 0)), (15, (0, 2, 1, 0.8, 0, 0)), (16, (0, 2, 1, 0.8, 0, 0)), (31, (0, 2, 1, 0, 0, 0))],
}  # fmt: skip


def level_geo(level: int) -> geo_fmt.GeoFile:
    """The mesh of ``level``: first-daughter / next-sister links from the parent list."""
    spec = LEVELS[level]
    objs = []
    for i, (name, parent, t) in enumerate(spec):
        child = next((j for j, (_, p, _) in enumerate(spec) if p == i), -1)
        sibling = next((j for j in range(i + 1, len(spec)) if spec[j][1] == parent), -1)
        objs.append(triangle_object(name, translation(t), parent=parent, child=child, sibling=sibling))
    mats = [
        geo_fmt.GeoMaterial(
            "hull", (60, 60, 70, 255), (170, 175, 190, 255), (255, 255, 255, 255), 1.0, None, 2
        )
    ]
    return geo_fmt.GeoFile(objs, mats, name=f"{NAME}{level}")


def lod_text(b_on=B_ON, b_off=B_OFF) -> str:
    """The .lod; a None value leaves that key out of the file."""
    lines = []
    for i, t in enumerate(TYPES):
        lines.append(f"type{i} {t}")
        if t == "Mesh":
            lines.append(f"pMeshFile{i} {NAME}\\Rl0\\LOD{i}\\{NAME}.geo")
        if b_on[i] is not None:
            lines.append(f"bOn{i} {b_on[i]:.9g}")
        if b_off[i] is not None:
            lines.append(f"bOff{i} {b_off[i]:.9g}")
    return "\n".join(lines) + "\n"


def build_mad() -> mad_fmt.MadFile:
    tracks = [
        {
            "name": n,
            "frames": np.array([f for f, _ in KEYS[n]], np.int64),
            "values": np.array([v for _, v in KEYS[n]], np.float32),
            "animation_bits": 0b11,
        }
        for n in TRACKS
    ]
    return mad_fmt.build(CLIPS, tracks, fps=30.0)


def write(root, lod: str | None = None) -> Path:
    race = Path(root) / "R1"
    for level in LEVELS:
        g = race / NAME / "Rl0" / f"LOD{level}" / f"{NAME}.geo"
        g.parent.mkdir(parents=True, exist_ok=True)
        g.write_bytes(geo_fmt.write(level_geo(level)))
    (race / f"{NAME}.lod").write_text(lod if lod is not None else lod_text(), encoding="latin-1")
    (race / f"{NAME}.mad").write_bytes(mad_fmt.write(build_mad()))
    shp = race / f"{NAME}.shp"
    shp.write_text(
        f"[{NAME}]\nLODFile {NAME}.lod\nBindAnimations TRUE\nMadDockAnims 1, Open, 1, Close, 0, 0\n",
        encoding="latin-1",
    )
    return shp
