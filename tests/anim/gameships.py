"""Small test ships for the game clock and the ship's state: a ``.shp`` and a ``.mad`` (no mesh: the
tracks become marker objects), written from this project's own writer.

``write_ship(root, name, clips, groups, ...)`` -> path of ``root/RACE/NAME.shp``.

* ``clips``: ``[(name, start_s, end_s, loop)]`` in seconds (float32-rounded by the writer);
  one track ``Arm`` has keys at every clip's start and end (its value moves between them), so
  it takes part in every clip.
* ``groups``: ``{kind: [open, close, damaged_open, damaged_close]}`` (door: ``[open, close]``),
  each a list of names.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from madview.formats import mad as mad_fmt

KEYS = {
    "gun": "MadGunAnims",
    "dock": "MadDockAnims",
    "special": "MadSpecialCaseAnims",
    "door": "MadMothershipDockingAnims",
}


def group_line(kind: str, gs) -> str:
    parts = []
    for g in gs:
        parts.append(str(len(g)))
        parts.extend(g)
    return f"{KEYS[kind]} {', '.join(parts)}"


def write_ship(
    root,
    name: str,
    clips,
    groups: dict,
    *,
    race: str = "R1",
    gun_threshold: float | None = None,
    wing_threshold: float | None = None,
    start_info: str | None = None,
    fps: float = 30.0,
) -> Path:
    folder = Path(root) / race
    folder.mkdir(parents=True, exist_ok=True)
    anims = [{"name": n, "start": float(a), "end": float(b), "loop": bool(lp)} for n, a, b, lp in clips]
    times = sorted({float(np.float32(t)) for _, a, b, _ in clips for t in (a, b)})
    vals = np.zeros((len(times), 6), np.float32)
    vals[:, 0] = np.arange(len(times), dtype=np.float32) * 0.25  # x moves key to key
    vals[:, 3] = np.linspace(0.0, 1.0, len(times), dtype=np.float32)  # so does heading
    mad = mad_fmt.build(
        anims,
        [{"name": "Arm", "times": times, "values": vals, "animations": [n for n, *_ in clips]}],
        fps=fps,
    )
    (folder / f"{name}.mad").write_bytes(mad_fmt.write(mad))
    lines = [f"; {name}.shp - a madview test ship", f"[{name}]", "BindAnimations TRUE"]
    for kind, gs in groups.items():
        lines.append(group_line(kind, gs))
    if gun_threshold is not None:
        lines.append(f"madGunOpenDamagedHealthThreshold {gun_threshold}")
    if wing_threshold is not None:
        lines.append(f"madWingOpenDamagedHealthThreshold {wing_threshold}")
    if start_info is not None:
        lines.append(f"MadStartInfo {start_info}")
    shp = folder / f"{name}.shp"
    shp.write_text("\n".join(lines) + "\n", encoding="latin-1")
    return shp


#: a ship with all four kinds, clips of whole ticks at 16 Hz (0.25 s = 4 ticks, 0.5 s = 8 ticks)
FULL_CLIPS = [
    ("Gun_Open", 0.0, 0.25, False),
    ("Gun_Close", 0.5, 0.75, False),
    ("Gun_Open_D", 1.0, 1.25, False),
    ("Gun_Close_D", 1.5, 1.75, False),
    ("Wings_Open", 2.0, 2.5, False),
    ("Wings_Close", 3.0, 3.5, False),
    ("Spec_Open", 4.0, 4.25, False),
    ("Spec_Close", 4.5, 4.75, False),
    ("Door_Open", 5.0, 5.5, False),
    ("Door_Close", 6.0, 6.5, False),
]
FULL_GROUPS = {
    "gun": [["Gun_Open"], ["Gun_Close"], ["Gun_Open_D"], ["Gun_Close_D"]],
    "dock": [["Wings_Open"], ["Wings_Close"], [], []],
    "special": [["Spec_Open"], ["Spec_Close"], [], []],
    "door": [["Door_Open"], ["Door_Close"]],
}


def full_ship(root, name: str = "Tester", race: str = "R1", **kw) -> Path:
    kw.setdefault("start_info", "1 , Gun_Open , 1 , Wings_Open")
    return write_ship(root, name, FULL_CLIPS, FULL_GROUPS, race=race, **kw)
