"""A ship whose levels are told apart at a glance, for the render and snapshot LOD tests.

The demo Kestrel (its .shp, .mad and LOD-0 mesh) with a .lod written here: level 1 is the demo
Lantern's mesh (a dish on a mast: nothing like the fighter, and none of its objects is named as
a Kestrel track, so every animated part stands still there), level 2 a TinySprite, level 3 a
SubPixel in magenta. Level n + 1 appears beyond d = 30, 60, 90 at the default scale 0.6 (bOff =
d²/0.6) and goes back inside 0.9 of that squared (bOn = 0.9·bOff): √0.9 · 30 ≈ 28.46, ...
"""

from __future__ import annotations

import shutil
from pathlib import Path

FLEET = Path(__file__).resolve().parents[2] / "assets" / "ships" / "R1"
SWITCH = (30.0, 60.0, 90.0)  # where levels 1, 2, 3 appear at scale 0.6
POINT = (255, 0, 255)


def lod_text() -> str:
    lines = [
        "; the render/snapshot LOD test ship",
        "type0 Mesh",
        "pMeshFile0 Kestrel\\Rl0\\LOD0\\Kestrel.geo",
        "type1 Mesh",
        "pMeshFile1 Kestrel\\Rl0\\LOD1\\Lantern.geo",
        "type2 TinySprite",
        "type3 SubPixel",
    ]
    for i, d in enumerate(SWITCH):
        off = d * d / 0.6
        lines += [f"bOn{i} {0.9 * off!r}", f"bOff{i} {off!r}"]
    lines += ["bOn3 0", "bOff3 10e20", "pointColor {},{},{}".format(*POINT), "baseScalar 1", "stripeScalar 1"]
    return "\n".join(lines) + "\n"


def make_lod_ship(root: Path) -> Path:
    """Write the ship under ``root/R1``; returns its .shp."""
    r1 = root / "R1"
    (r1 / "Kestrel" / "Rl0").mkdir(parents=True, exist_ok=True)
    for ext in (".shp", ".mad"):
        shutil.copy2(FLEET / f"Kestrel{ext}", r1 / f"Kestrel{ext}")
    shutil.copytree(FLEET / "Kestrel" / "Rl0" / "LOD0", r1 / "Kestrel" / "Rl0" / "LOD0", dirs_exist_ok=True)
    shutil.copytree(FLEET / "Lantern" / "Rl0" / "LOD0", r1 / "Kestrel" / "Rl0" / "LOD1", dirs_exist_ok=True)
    (r1 / "Kestrel.lod").write_text(lod_text())
    return r1 / "Kestrel.shp"
