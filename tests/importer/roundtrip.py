"""What a round trip must keep, compared through the CLI: ``pose --clock`` rows and check codes.

:func:`differences` runs ``madview pose SHIP --clock 16 --json`` on the original and on the ship
that came back, for every scenario a ship's ``.shp`` makes meaningful (no request, each
``--start``, open and close of each kind at full and at low health, each mesh level), and
compares the stable fields of each row: tick, time, clip, clip time, paused, the four statuses
and every object's world matrix (within 5e-3). Fields a row gains later are ignored.

:func:`ship_pack` writes ships made for the round trip: a probe whose special kind opens and
closes, and a ship with damaged variants, thresholds, MadStartInfo and three levels of detail.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np

from madview.cli import main
from madview.formats import geo as geo_fmt
from madview.formats import mad as mad_fmt

WORLD_TOL = 5e-3
FPS = 30.0
DEG = np.pi / 180


def run(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def scenarios(shp: Path) -> list[list[str]]:
    from madview.ship import load_ship

    ship = load_ship(str(shp))
    out: list[list[str]] = [[], ["--start", "placed"], ["--start", "built"]]
    for kind in ship.shp.anims if ship.shp else {}:
        for action in ("--open", "--close"):
            for health in ("1", "0.1"):
                out.append([action, kind, "--health", health])
    for level in ship.lod_levels:
        if level:
            out.append(["--lod", str(level), "--open", next(iter(ship.shp.anims), "gun")])
    return out


def rows(shp: Path, args: list[str]) -> tuple[int, list[dict]]:
    rc, out, _err = run("pose", shp, "--clock", "16", "--json", *args)
    return rc, [json.loads(line) for line in out.splitlines()]


def _status(s):
    """The status of each kind, whatever the row writes beside it (a string or an object)."""
    return {k: (v.get("status", v) if isinstance(v, dict) else v) for k, v in s.items()}


def _stable(r: dict) -> tuple:
    clip = r.get("animation", r.get("clip"))
    clip_t = r.get("anim_time", r.get("clip_time"))
    return (r.get("tick"), r.get("time"), clip, clip_t, r.get("paused"), _status(r.get("status", {})))


def differences(a: Path, b: Path) -> tuple[list[str], float, int]:
    """Every difference between the two ships' rows (one line each), the largest world-matrix
    difference and the number of rows compared."""
    bad: list[str] = []
    worst = 0.0
    n = 0
    for sc in scenarios(a):
        (ca, ra), (cb, rb) = rows(a, sc), rows(b, sc)
        label = " ".join(sc) or "(no request)"
        if ca != cb or len(ra) != len(rb):
            bad.append(f"{label}: exit {ca} / {cb}, {len(ra)} / {len(rb)} rows")
            continue
        for x, y in zip(ra, rb):
            n += 1
            if _stable(x) != _stable(y):
                bad.append(f"{label}: tick {x.get('tick')}: {_stable(x)} != {_stable(y)}")
                continue
            wx = {o["name"]: np.array(o["world"]) for o in x["objects"]}
            wy = {o["name"]: np.array(o["world"]) for o in y["objects"]}
            if list(wx) != list(wy):
                bad.append(f"{label}: tick {x.get('tick')}: objects {list(wx)} != {list(wy)}")
                continue
            for name, m in wx.items():
                d = float(np.abs(m - wy[name]).max())
                worst = max(worst, d)
                if d > WORLD_TOL:
                    bad.append(f"{label}: tick {x.get('tick')}: {name} world differs by {d:.3g}")
    return bad, worst, n


def check_codes(shp: Path) -> list[tuple[str, str]]:
    rc, out, err = run("check", shp, "--json")
    assert rc in (0, 1), err
    doc = json.loads(out)
    findings = doc["findings"] if isinstance(doc, dict) else doc
    return sorted((f["code"], f["severity"]) for f in findings)


# ---------------------------------------------------------------------------- ships made for it


def _box(name, matrix, size, parent=-1) -> geo_fmt.GeoObject:
    s = float(size) / 2
    verts = np.zeros(5, geo_fmt.VERTEX_DTYPE)
    verts["pos"] = [(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0), (0, 0, s)]
    verts["normal"] = 1
    normals = np.zeros(2, geo_fmt.NORMAL_DTYPE)
    normals["n"] = (0, 0, 1)
    polys = np.zeros(4, geo_fmt.POLYGON_DTYPE)
    polys["v"] = [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]
    return geo_fmt.GeoObject(name, verts, normals, 1, polys, np.asarray(matrix, np.float32), parent=parent)


def _geo(parts) -> geo_fmt.GeoFile:
    """parts: [(name, matrix, size, parent index)] in pre-order."""
    objs = [_box(n, m, s, p) for n, m, s, p in parts]
    for i, o in enumerate(objs):
        kids = [j for j, x in enumerate(objs) if x.parent == i]
        o.child = kids[0] if kids else -1
        sib = [j for j, x in enumerate(objs) if x.parent == o.parent and j > i]
        o.sibling = sib[0] if sib else -1
    mat = geo_fmt.GeoMaterial(
        "hull", (60, 60, 70, 255), (170, 175, 190, 255), (255, 255, 255, 255), 1.0, None, 2
    )
    return geo_fmt.GeoFile(objs, [mat])


def _m(x, y, z, h=0.0) -> np.ndarray:
    """A rest matrix: translation, turned h radians about x."""
    m = np.eye(4, dtype=np.float32)
    c, s = np.cos(h), np.sin(h)
    m[1:3, 1:3] = [[c, -s], [s, c]]
    m[:3, 3] = (x, y, z)
    return m


def _channels(m) -> np.ndarray:
    t = np.asarray(m, np.float32)[:3, 3]
    return np.array([-t[2], t[0], t[1], 0, 0, 0], np.float32)


def _write(
    folder: Path, name: str, shp: list[str], lod: list[str], geos: dict[int, geo_fmt.GeoFile], clips, tracks
):
    race = folder / "R1"
    race.mkdir(parents=True, exist_ok=True)
    (race / f"{name}.shp").write_text("\r\n".join(shp) + "\r\n")
    (race / f"{name}.lod").write_text("\r\n".join(lod) + "\r\n")
    for level, g in geos.items():
        d = race / name / "Rl0" / f"LOD{level}"
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{name}.geo").write_bytes(geo_fmt.write(g))
    (race / f"{name}.mad").write_bytes(mad_fmt.write(mad_fmt.build(clips, tracks, fps=FPS)))


def _track(name, keys, bits, tcb=None):
    return {
        "name": name,
        "frames": np.array([k for k, _ in keys]),
        "values": np.array([v for _, v in keys], np.float32),
        "tcb": None if tcb is None else np.tile(np.asarray(tcb, np.float32), (len(keys), 1)),
        "animation_bits": bits,
    }


def probe(folder: Path) -> Path:
    """Seeker: a probe whose special kind opens and closes (``Dish_Opening``/``Dish_Closing``,
    names the old import dropped), with a looping scan clip listed nowhere."""
    parts = [("Seeker", np.eye(4), 6.0, -1), ("Mast", _m(1, 0, 0), 2.0, 0), ("Dish", _m(1.5, 0, 0.5), 3.0, 1)]
    clips = [("Dish_Opening", 0, 30), ("Dish_Closing", 31, 61), ("Dish_Scan", 62, 101, 1)]
    mast_rest, dish_rest = _channels(parts[1][1]), _channels(parts[2][1])
    mast_down = mast_rest + np.array([0, -0.9, 0, 0, 0, 0], np.float32)
    dish_folded = dish_rest + np.array([0, 0, 0, 0, 80 * DEG, 0], np.float32)
    spin = dish_rest + np.array([0, 0, 0, 179 * DEG, 0, 0], np.float32)
    tracks = [
        _track(
            "Mast",
            [
                (0, mast_down),
                (12, mast_down * 0.5 + mast_rest * 0.5),
                (30, mast_rest),
                (31, mast_rest),
                (61, mast_down),
            ],
            0b011,
            (1, 0, 0),
        ),
        _track(
            "Dish",
            [
                (0, dish_folded),
                (30, dish_rest),
                (31, dish_rest),
                (45, dish_folded * 0.3 + dish_rest * 0.7),
                (61, dish_folded),
                (62, dish_rest),
                (82, spin),
                (101, dish_rest),
            ],
            0b111,
        ),
    ]
    shp = [
        "[Seeker]",
        "LODFile Seeker.lod",
        "BindAnimations TRUE",
        "MadSpecialCaseAnims 1, Dish_Opening, 1, Dish_Closing, 0, 0",
    ]
    lod = [
        "type0 Mesh",
        "pMeshFile0 Seeker\\Rl0\\LOD0\\Seeker.geo",
        "bOn0 0",
        "bOff0 2000",
        "type1 SubPixel",
        "bOn1 1800",
        "bOff1 10e20",
    ]
    _write(folder, "Seeker", shp, lod, {0: _geo(parts)}, clips, tracks)
    return folder / "R1" / "Seeker.shp"


def warden(folder: Path) -> Path:
    """Warden: wings (Dock) with damaged variants named ``_DMG``, a gun whose damaged open is named
    ``Damage_Gun_Open``, both thresholds, MadStartInfo, three levels of detail (the last one with
    no gun, a bOn the .lod leaves unset), and rest matrices away from every open clip's end."""
    parts = [
        ("Warden", np.eye(4), 20.0, -1),
        ("Wing(1)", _m(0, 4, 0, 0.2), 5.0, 0),
        ("Wing(2)", _m(0, -4, 0, -0.2), 5.0, 0),
        ("Gun", _m(2, 0, 6), 2.0, 0),
        ("Barrel", _m(0, 0, 1.5), 1.0, 3),
    ]
    clips = [
        ("Wings_Open", 0, 20),
        ("Wings_Close", 21, 41),
        ("Wings_Open_DMG", 42, 70),
        ("Wings_Close_DMG", 71, 99),
        ("Gun_Open", 100, 124),
        ("Gun_Close", 125, 149),
        ("Damage_Gun_Open", 150, 189),
    ]
    tracks = []
    for name, m, _s, _p in parts[1:3]:
        rest = _channels(m)
        sign = 1 if name.endswith("(1)") else -1
        folded = rest + np.array([0, 0, 0, 0, 0, sign * 70 * DEG], np.float32)
        halfway = rest + np.array([0, 0, 0, 0, 0, sign * 40 * DEG], np.float32)
        keys = [
            (0, folded),
            (20, halfway),
            (21, halfway),
            (41, folded),
            (42, folded),
            (56, rest),
            (70, halfway),
            (71, halfway),
            (85, rest),
            (99, folded),
        ]
        tracks.append(_track(name, keys, 0b1111, (0.4, -0.3, 0.2)))
    g_rest, b_rest = _channels(parts[3][1]), _channels(parts[4][1])
    g_up = g_rest + np.array([1.2, 0, 0, 0, 30 * DEG, 0], np.float32)
    b_out = b_rest + np.array([0, 0, 0.8, 0, 0, 0], np.float32)
    tracks.append(
        _track(
            "Gun",
            [
                (100, g_rest),
                (124, g_up),
                (125, g_up),
                (149, g_rest),
                (150, g_rest),
                (170, g_up * 1.1),
                (189, g_up),
            ],
            0b1110000,
        )
    )
    tracks.append(
        _track(
            "Barrel",
            [
                (100, b_rest),
                (110, b_rest),
                (124, b_out),
                (125, b_out),
                (149, b_rest),
                (150, b_rest),
                (189, b_out),
            ],
            0b1110000,
        )
    )
    shp = [
        "[Warden]",
        "maxhealth 900",
        "LODFile Warden.lod",
        "BindAnimations TRUE",
        "MadDockAnims 1, Wings_Open, 1, Wings_Close, 1, Wings_Open_DMG, 1, Wings_Close_DMG",
        "MadGunAnims 1, Gun_Open, 1, Gun_Close, 1, Damage_Gun_Open, 0",
        "madWingOpenDamagedHealthThreshold 0.35",
        "madGunOpenDamagedHealthThreshold 0.6",
        "MadStartInfo 1 , Wings_Open , 1 , Gun_Close",
    ]
    lod = [
        "type0 Mesh",
        "pMeshFile0 Warden\\Rl0\\LOD0\\Warden.geo",
        "mOn0 0",
        "mOff0 3000",
        "bOn0 0",
        "bOff0 3200",
        "type1 Mesh",
        "pMeshFile1 Warden\\Rl0\\LOD1\\Warden.geo",
        "bOn1 2900",
        "bOff1 9000",
        "type2 Mesh",
        "pMeshFile2 Warden\\Rl0\\LOD2\\Warden.geo",
        "bOff2 10e20",
        "pointColor 210,200,190",
        "baseScalar 0.8",
    ]
    lod1 = [(n, m, s * 0.8, p) for n, m, s, p in parts]
    lod2 = parts[:3]
    geos = {0: _geo(parts), 1: _geo(lod1), 2: _geo(lod2)}
    _write(folder, "Warden", shp, lod, geos, clips, tracks)
    return folder / "R1" / "Warden.shp"
