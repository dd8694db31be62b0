"""Viewer tests run under a private Xvfb, started here and stopped at the end of the session.

Without Xvfb the GL tests *fail* (the viewer is a product feature, not an optional
extra); set ``MADVIEW_ALLOW_NO_GL=1`` to skip them instead.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

ALLOW_NO_GL = os.environ.get("MADVIEW_ALLOW_NO_GL") == "1"


def _die_with_parent() -> None:
    """In the child: SIGTERM when the test process dies, however it dies (Linux prctl)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
    except Exception:
        pass


def _start_xvfb():
    exe = shutil.which("Xvfb")
    if exe is None:
        return None, "Xvfb is not installed (apt-get install xvfb)"
    r, w = os.pipe()
    try:
        proc = subprocess.Popen(
            [exe, "-displayfd", str(w), "-screen", "0", "1600x1000x24", "-nolisten", "tcp", "-noreset"],
            pass_fds=(w,),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            preexec_fn=_die_with_parent,
        )
    finally:
        os.close(w)
    number = b""
    deadline = time.monotonic() + 10
    with os.fdopen(r, "rb") as fh:
        while time.monotonic() < deadline and not number.endswith(b"\n"):
            ch = fh.read(1)
            if not ch:
                break
            number += ch
    if not number.strip():
        proc.kill()
        proc.wait()
        return None, "Xvfb did not start"
    return proc, f":{number.decode().strip()}"


@pytest.fixture(scope="session")
def xdisplay():
    """The DISPLAY of a private Xvfb for this test session (set in os.environ while it runs)."""
    proc, display = _start_xvfb()
    if proc is None:
        if ALLOW_NO_GL:
            pytest.skip(f"{display}; MADVIEW_ALLOW_NO_GL=1")
        pytest.fail(f"{display}: the viewer tests need it (set MADVIEW_ALLOW_NO_GL=1 to skip them)")
    old = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = display
    try:
        yield display
    finally:
        if old is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = old
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def make_app(xdisplay):
    """``make_app(ship=None, **kw)`` -> a started App, closed after the test."""
    from madview.ui.app import App

    apps = []

    def make(ship=None, **kw):
        kw.setdefault("size", (800, 500))
        kw.setdefault("vsync", False)
        app = App(ship, **kw)
        apps.append(app)
        return app

    yield make
    for app in apps:
        app.close()


# -- a tiny ship, written with the project's own writers -------------------------------------------
TINY_SHP = """; Moth.shp - madview viewer tests
LODFile Moth.lod
BindAnimations TRUE
MadDockAnims 1, Wings_Open, 1, Wings_Close, 1, Wings_Open_Damaged, 1, Wings_Close_Damaged
madWingOpenDamagedHealthThreshold 0.5
MadStartInfo 0 , Wings_Open , 1 , Wings_Open
"""

TINY_LOD = """type0 Mesh
pMeshFile0 Moth\\Rl0\\LOD0\\Moth.geo
baseScalar 1.0
stripeScalar 1.0
"""

#: (name, first frame, last frame): short clips, one frame apart, so tests wait little
TINY_CLIPS = (
    ("Wings_Close", 0, 6),
    ("Wings_Open", 7, 13),
    ("Wings_Close_Damaged", 14, 20),
    ("Wings_Open_Damaged", 21, 27),
)


def _box_object(name, half, matrix, parent=-1, child=-1, sibling=-1, material=0):
    import numpy as np

    from madview.formats import geo

    hx, hy, hz = half
    corners = np.array(
        [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float32
    )
    # 12 triangles, counter-clockwise seen from outside
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    tris = np.array(tris, np.int64)
    p = corners[tris]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    vn = corners / np.linalg.norm(corners, axis=1, keepdims=True)
    normals = np.zeros(len(fn) + len(vn), geo.NORMAL_DTYPE)
    normals["n"][: len(fn)] = fn
    normals["n"][len(fn) :] = vn
    verts = np.zeros(8, geo.VERTEX_DTYPE)
    verts["pos"] = corners
    verts["normal"] = len(fn) + np.arange(8)
    polys = np.zeros(len(tris), geo.POLYGON_DTYPE)
    polys["face_normal"] = np.arange(len(tris))
    polys["v"] = tris
    polys["material"] = material
    return geo.GeoObject(
        name, verts, normals, len(fn), polys, matrix, parent=parent, child=child, sibling=sibling
    )


def _translation(t):
    import numpy as np

    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = t
    return m


def write_tiny_ship(folder, shp: str = TINY_SHP, clips=TINY_CLIPS) -> Path:
    """``folder/R1/Moth.shp`` (+ .lod, .mad, Moth/Rl0/LOD0/Moth.geo): a body and two folding wings
    with Dock animations (normal and damaged, threshold 0.5), each clip 0.2 s long (``shp`` and
    ``clips``: other animations; every clip moves both wings)."""
    import numpy as np

    from madview.formats import geo, mad

    race = Path(folder) / "R1"
    mesh_dir = race / "Moth" / "Rl0" / "LOD0"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    grey = (90, 90, 100, 255)
    mats = [
        geo.GeoMaterial("hull", (60, 60, 70, 255), (170, 175, 190, 255), (255, 255, 255, 255), 1.0, None, 2),
        geo.GeoMaterial("wing", grey, (200, 120, 60, 255), (255, 255, 255, 255), 1.0, None, 2),
    ]
    objs = [
        _box_object("Body", (1.0, 1.5, 5.0), np.eye(4, dtype=np.float32), child=1),
        _box_object(
            "Wing_L", (0.2, 2.5, 2.0), _translation((0.0, -4.0, 0.0)), parent=0, sibling=2, material=1
        ),
        _box_object("Wing_R", (0.2, 2.5, 2.0), _translation((0.0, 4.0, 0.0)), parent=0, material=1),
    ]
    (mesh_dir / "Moth.geo").write_bytes(geo.write(geo.GeoFile(objs, mats, name="Moth")))

    # channels (x, y, z, h, p, b) with translation (y, z, -x) = the rest matrices' translation
    rest = {
        "Wing_L": np.array([0, 0, -4, 0, 0, 0], np.float32),
        "Wing_R": np.array([0, 0, 4, 0, 0, 0], np.float32),
    }
    folded = {
        k: v + np.array([0, 0, 0, 0, 0, (1.2 if k == "Wing_L" else -1.2)], np.float32)
        for k, v in rest.items()
    }
    tracks = []
    for name in ("Wing_L", "Wing_R"):
        frames, values = [], []
        for clip, f0, f1 in clips:
            a, b = (rest, folded) if "Close" in clip else (folded, rest)
            frames += [f0, (f0 + f1) // 2, f1]
            values += [a[name], (a[name] + b[name]) / 2, b[name]]
        tracks.append(
            {
                "name": name,
                "frames": np.array(frames),
                "values": np.array(values),
                "animations": [c[0] for c in clips],
            }
        )
    m = mad.build([(c, f0, f1) for c, f0, f1 in clips], tracks, fps=30.0)
    (race / "Moth.mad").write_bytes(mad.write(m))
    (race / "Moth.shp").write_text(shp)
    (race / "Moth.lod").write_text(TINY_LOD)
    return race / "Moth.shp"


@pytest.fixture
def tiny_ship(tmp_path) -> Path:
    return write_tiny_ship(tmp_path / "ships")


#: issue 28 item 1: a non-looping gun clip 0 -> 2.7333 s at 30 fps (not a whole number of 1/16 s)
GUN_SHP = """; Moth.shp - a gun clip whose end falls between two game ticks
LODFile Moth.lod
BindAnimations TRUE
MadGunAnims 1, Gun_Open, 1, Gun_Close, 0, 0
"""
GUN_CLIPS = (("Gun_Open", 0, 82), ("Gun_Close", 83, 165))


@pytest.fixture
def gun_ship(tmp_path) -> Path:
    return write_tiny_ship(tmp_path / "gunship", GUN_SHP, GUN_CLIPS)


#: a second mesh level: out beyond sqrt(100 * 0.6) = 7.746, back in inside sqrt(90 * 0.6) = 7.348;
#: its left wing is spelt "wing_L", so the track Wing_L binds to nothing there (it stands still)
LOD_LOD = """type0 Mesh
pMeshFile0 Moth\\Rl0\\LOD0\\Moth.geo
bOn0 90
bOff0 100
type1 Mesh
pMeshFile1 Moth\\Rl0\\LOD1\\Moth.geo
bOn1 90
bOff1 10e20
baseScalar 1.0
stripeScalar 1.0
"""


def write_lod_ship(folder) -> Path:
    """The tiny ship with a level 1 whose left wing is misspelt (``wing_L``)."""
    from madview.formats import geo

    shp = write_tiny_ship(folder)
    race = shp.parent
    lod1 = race / "Moth" / "Rl0" / "LOD1"
    lod1.mkdir(parents=True, exist_ok=True)
    g = geo.read((race / "Moth" / "Rl0" / "LOD0" / "Moth.geo").read_bytes())
    g.objects[1].name = "wing_L"
    (lod1 / "Moth.geo").write_bytes(geo.write(g))
    (race / "Moth.lod").write_text(LOD_LOD)
    return shp


@pytest.fixture
def lod_ship(tmp_path) -> Path:
    return write_lod_ship(tmp_path / "lodship")
