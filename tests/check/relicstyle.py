"""A pack of ships in the style of Relic's shipped data, written with this project's writers.

Shipped ships play correctly in the game, and ``madview check`` must say so (no warning, no
error) although they do everything a naive checker flags (PLAYBACK.md §6):

- the root hull is never animated (no track); only its parts have tracks;
- the .shp and .lod carry trailing ``;`` and ``//`` comments on many lines;
- open clips end (close clips start) a hair off the rest pose: 0.014 deg, 0.1 deg, 1e-4 units;
- the animation table is not in time order, and the trailing padding key is the *table's
  last* window's end + 1, which can lie before a later window's keys;
- windows are one frame apart, and once zero frames (two windows share a key);
- tracks move right after their start key; clip lengths are not multiples of 1/16 s;
- instanced parts are named ``Part(1)``, ``Part(2)``; a door (MadMothershipDockingAnims) and
  a special kind next to Gun and Dock; damaged groups with a threshold;
- the .lod sets its switch values as the tuning key writes them (bOn = 0.9 x bOff, the last
  level's bOff REALlyBig) and leaves the last level's bOn unset (it takes part in no switch).

``write_pack(folder)`` writes ``folder/R1/...`` and ``folder/R2/...`` and returns ``folder``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt
from madview.formats import mad as mad_fmt

FPS = 30.0
DEG = np.pi / 180


def _object(name, matrix, size, parent=-1, child=-1, sibling=-1) -> geo_fmt.GeoObject:
    """A small box-like fan of 4 triangles, ``size`` units across."""
    s = float(size) / 2
    verts = np.zeros(5, geo_fmt.VERTEX_DTYPE)
    verts["pos"] = [(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0), (0, 0, s)]
    verts["normal"] = [1, 1, 1, 1, 1]
    normals = np.zeros(2, geo_fmt.NORMAL_DTYPE)
    normals["n"] = (0, 0, 1)
    polys = np.zeros(4, geo_fmt.POLYGON_DTYPE)
    polys["face_normal"] = 0
    polys["v"] = [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]
    polys["material"] = 0
    return geo_fmt.GeoObject(
        name, verts, normals, 1, polys, matrix, parent=parent, child=child, sibling=sibling
    )


def _at(x, y, z) -> np.ndarray:
    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = (x, y, z)
    return m


def _geo(parts) -> geo_fmt.GeoFile:
    """parts: [(name, matrix, size)]; the first is the root, the others its daughters."""
    objs = []
    n = len(parts)
    for i, (name, m, size) in enumerate(parts):
        if i == 0:
            objs.append(_object(name, m, size, child=1 if n > 1 else -1))
        else:
            objs.append(_object(name, m, size, parent=0, sibling=i + 1 if i + 1 < n else -1))
    mat = geo_fmt.GeoMaterial(
        "hull", (60, 60, 70, 255), (170, 175, 190, 255), (255, 255, 255, 255), 1.0, "hull", 2
    )
    return geo_fmt.GeoFile(objs, [mat])


def _lif() -> bytes:
    palette = np.zeros((256, 4), np.uint8)
    palette[:, 3] = 255
    palette[1] = (200, 40, 40, 255)
    return lif_fmt.write(lif_fmt.LifFile(2, 2, 0, np.array([[0, 1], [1, 0]], np.uint8), palette))


def _rest_channels(m) -> np.ndarray:
    """Channel values (x, y, z, h, p, b) of a pure translation rest matrix: game (y, z, -x)."""
    t = np.asarray(m, np.float32)[:3, 3]
    return np.array([-t[2], t[0], t[1], 0, 0, 0], np.float32)


def _clip_keys(f0, f1, a, b, settle=0):
    """Keys from pose a at f0 to pose b at f1: the part moves right after its start key
    (f0 + 1), passes a middle key, and (``settle`` frames before the end) reaches b."""
    mid = (f0 + f1) // 2
    keys = [(f0, a), (f0 + 1, a + (b - a) * 0.05), (mid, (a + b) / 2)]
    if settle:
        keys.append((f1 - settle, b))
    keys.append((f1, b))
    return keys


def _write_ship(folder: Path, race: str, name: str, shp_lines, geo, clips, tracks):
    race_dir = folder / race
    mesh = race_dir / name / "Rl0" / "LOD0"
    mesh.mkdir(parents=True, exist_ok=True)
    (race_dir / f"{name}.shp").write_bytes(("\r\n".join(shp_lines) + "\r\n").encode("latin-1"))
    lod = [
        "; level of detail script  // as shipped",
        "type0 Mesh          ; full detail",
        f"pMeshFile0 {name}\\Rl0\\LOD0\\{name}.geo   ; race-relative",
        "bOn0 15000          ; d^2 / 0.6, 0.9 x bOff0 (the tuning key's hysteresis)",
        "bOff0 16667         ; LOD 1 beyond 100 units",
        "type1 TinySprite    ; far away",
        "bOff1 10e20         ; REALlyBig: the ship comes back from the last level",
    ]
    (race_dir / f"{name}.lod").write_bytes(("\r\n".join(lod) + "\r\n").encode("latin-1"))
    (mesh / f"{name}.geo").write_bytes(geo_fmt.write(geo))
    (mesh / "HULL.lif").write_bytes(_lif())
    (race_dir / f"{name}.mad").write_bytes(mad_fmt.write(_mad(clips, tracks)))


def _mad(clips, tracks) -> mad_fmt.MadFile:
    """The .mad as a shipped exporter writes it: the table in the order given (not time order)
    and each track's trailing padding key at the TABLE's last window's end + 1 (FORMATS.md),
    even where that is not after the track's last real key. (``mad.build`` wants increasing
    times, so the file is built with the table in time order, then reordered.)"""
    order = sorted(range(len(clips)), key=lambda i: clips[i][1])  # time order -> table index
    in_time = [clips[i] for i in order]
    bits_in_time = []
    for t in tracks:
        b = t.get("animation_bits")
        t = dict(t)
        if b is not None:
            t["animation_bits"] = sum(1 << k for k, i in enumerate(order) if b >> i & 1)
        bits_in_time.append(t)
    m = mad_fmt.build(in_time, bits_in_time, fps=FPS)
    anims = [None] * len(clips)
    for k, i in enumerate(order):
        anims[i] = m.animations[k]
    pad = np.float32(np.float32(anims[-1].end) + np.float32(1.0))
    out = []
    for t in m.tracks:
        bits = sum(1 << i for k, i in enumerate(order) if t.animation_bits >> k & 1)
        times = np.array(t.times, np.float32)
        times[-1] = pad
        out.append(mad_fmt.MadTrack(t.name, bits, times, np.array(t.tcb), np.array(t.values), t.name_crc))
    return mad_fmt.MadFile(anims, out, fps=m.fps, length=m.length)


def _shp(name, *lines) -> list[str]:
    head = [
        f"; {name}.shp  -- ship script",
        f"[{name}]",
        "maxhealth 400          ; hit points",
        "maxvelocity 600.0      // units per second",
        "thruststrength 1.0     ; full thrust",
        f"LODFile {name}.lod    ; level of detail",
        "BindAnimations TRUE    ; this ship animates",
    ]
    tail = [f"tweak{i} {i}.0 ; tuning value {i}" for i in range(20)]  # many trailing comments
    return head + list(lines) + tail


def gunship(folder: Path) -> None:
    """R1 Gunship: two turrets; Gun_Open after Gun_Close in the table but before it in time,
    one frame apart; Gun_Open ends 0.014 deg off the rest pose (Gun(1)) and 1e-4 units off (Gun(2))."""
    parts = [
        ("Gunship", np.eye(4, dtype=np.float32), 40.0),
        ("Gun(1)", _at(8, 0, 6), 3.0),
        ("Gun(2)", _at(-8, 0, 6), 3.0),
    ]
    geo = _geo(parts)
    clips = [("Gun_Close", 51, 80), ("Gun_Open", 0, 50)]  # the table is not in time order
    tracks = []
    for name, m, _ in parts[1:]:
        rest = _rest_channels(m)
        folded = rest + np.array([0, 0, -1.5, 0, 70 * DEG, 0], np.float32)
        off = (
            np.array([0, 0, 0, 0.014 * DEG, 0, 0], np.float32)
            if name == "Gun(1)"
            else np.array([1e-4, 0, 0, 0, 0, 0], np.float32)
        )
        keys = _clip_keys(0, 50, folded, rest + off, settle=3) + _clip_keys(51, 80, rest, folded)
        tracks.append(
            {"name": name, "frames": np.array([k for k, _ in keys]), "values": np.array([v for _, v in keys])}
        )
    lines = _shp(
        "Gunship",
        "MadGunAnims 1, Gun_Open, 1, Gun_Close, 0, 0   ; open, close, damaged open, damaged close",
        "MadStartInfo 0 , Gun_Open , 0 , Gun_Open  ; not used",
    )
    _write_ship(folder, "R1", "Gunship", lines, geo, clips, tracks)


def carrier(folder: Path) -> None:
    """R2 Carrier: a hangar door and a special radar; three windows out of time order, the door's
    two sharing a key (zero frames apart, as one shipped file does); the table's last window is
    the earliest, so the trailing padding key lies before the radar's keys; the door's close
    ends 0.1 deg off its rest (closed) pose."""
    parts = [
        ("Carrier", np.eye(4, dtype=np.float32), 120.0),
        ("HangarDoor", _at(0, -10, 30), 20.0),
        ("Radar", _at(0, 12, -20), 6.0),
    ]
    geo = _geo(parts)
    clips = [("Radar_Open", 61, 120), ("Door_Close", 30, 60), ("Door_Open", 0, 30)]
    door_rest = _rest_channels(parts[1][1])
    door_open = door_rest + np.array([0, 0, 0, 0, 80 * DEG, 0], np.float32)
    off = np.array([0, 0, 0, 0.1 * DEG, 0, 0], np.float32)
    door = _clip_keys(0, 30, door_rest, door_open)[:-1] + _clip_keys(30, 60, door_open, door_rest + off)
    radar_rest = _rest_channels(parts[2][1])
    radar_folded = radar_rest + np.array([0, 0, -2, 0, 0, 90 * DEG], np.float32)
    radar = _clip_keys(61, 120, radar_folded, radar_rest, settle=5)
    tracks = [
        {
            "name": "HangarDoor",
            "frames": np.array([k for k, _ in door]),
            "values": np.array([v for _, v in door]),
            "animation_bits": 0b110,
        },
        {
            "name": "Radar",
            "frames": np.array([k for k, _ in radar]),
            "values": np.array([v for _, v in radar]),
            "animation_bits": 0b001,
        },
    ]
    lines = _shp(
        "Carrier",
        "MadMothershipDockingAnims 1, Door_Open, 1, Door_Close  // the hangar",
        "MadSpecialCaseAnims 1, Radar_Open, 0, 0, 0  ; radar deploys",
    )
    _write_ship(folder, "R2", "Carrier", lines, geo, clips, tracks)


def scout(folder: Path) -> None:
    """R1 Scout: wings (Dock) with damaged groups and a threshold; tiny 0.1 deg end jump."""
    parts = [
        ("Scout", np.eye(4, dtype=np.float32), 12.0),
        ("Wing(1)", _at(4, 0, 0), 5.0),
        ("Wing(2)", _at(-4, 0, 0), 5.0),
    ]
    geo = _geo(parts)
    clips = [
        ("Wings_Open", 0, 20),
        ("Wings_Close", 21, 41),
        ("Wings_OpenDamaged", 42, 70),
        ("Wings_CloseDamaged", 71, 99),
    ]
    tracks = []
    for name, m, _ in parts[1:]:
        rest = _rest_channels(m)
        sign = 1 if name.endswith("(1)") else -1
        folded = rest + np.array([0, 0, 0, 0, 0, sign * 60 * DEG], np.float32)
        hair = np.array([0, 0, 0, 0, 0, 0.1 * DEG], np.float32)
        keys = (
            _clip_keys(0, 20, folded, rest + hair, settle=2)
            + _clip_keys(21, 41, rest, folded)
            + _clip_keys(42, 70, folded, rest, settle=2)
            + _clip_keys(71, 99, rest, folded)
        )
        tracks.append(
            {"name": name, "frames": np.array([k for k, _ in keys]), "values": np.array([v for _, v in keys])}
        )
    lines = _shp(
        "Scout",
        "MadDockAnims 1, Wings_Open, 1, Wings_Close, 1, Wings_OpenDamaged, 1, Wings_CloseDamaged ; wings",
        "madWingOpenDamagedHealthThreshold 0.4   ; below 40 %",
    )
    _write_ship(folder, "R1", "Scout", lines, geo, clips, tracks)


def write_pack(folder) -> Path:
    folder = Path(folder)
    gunship(folder)
    carrier(folder)
    scout(folder)
    return folder
