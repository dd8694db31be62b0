"""Helpers of the snapshot tests: a small fleet (an original and a modded copy); imported as ``snapfleet``."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from madview.formats import mad as mad_fmt

ROOT = Path(__file__).resolve().parents[2]
FLEET = ROOT / "assets" / "ships" / "R1"

# the first view passes after the mod, the second fails at t=0 (a wing moved), the third fails too
PACK_SPEC = """
[defaults]
size = "96x54"

[[view]]
name = "halberd"
ship = "R1/Halberd.shp"
open = "gun"
time = "end"

[[view]]
name = "kestrel"
ship = "R1/Kestrel.shp"
anim = "Wings_Open"
times = [0, "end"]

[[view]]
name = "kestrel-built"
ship = "R1/Kestrel.shp"
start = "built"
"""


def copy_ships(dst_root: Path, names=("Kestrel", "Halberd")) -> None:
    r1 = dst_root / "R1"
    r1.mkdir(parents=True, exist_ok=True)
    for name in names:
        for ext in (".shp", ".lod", ".mad"):
            shutil.copy2(FLEET / f"{name}{ext}", r1 / f"{name}{ext}")
        shutil.copytree(FLEET / name, r1 / name, dirs_exist_ok=True)


def move_kestrel_wing(root: Path) -> None:
    """Open Wing(1) of the Kestrel a bit at t=0 (the key and its padding key)."""
    p = root / "R1" / "Kestrel.mad"
    mad = mad_fmt.read(p.read_bytes())
    t = next(t for t in mad.tracks if t.name == "Wing(1)")
    v = np.array(t.values, np.float32)
    v[0:2, 4] = -1.0
    t.values = v
    p.write_bytes(mad_fmt.write(mad))
