"""The Blender add-on, run for real under Blender's Python module (bpy, installed by `make setup`
into .venv-blender: bpy pins numpy < 2, so it gets a venv of its own and runs in a subprocess).

* Blender imports madview's .glb through the add-on: node names, one action per animation, and an
  object's world matrix at two times equal to madview's pose there.
* A Blender-made animation exported through the add-on plays in madview with the poses Blender
  showed, within the import tolerance, at every frame of both clips.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from madview.anim.pose import Rig
from madview.qa.check import check_ship
from madview.ship import load_ship
from tests import support
from tests.importer import roundtrip

ADDON = support.ROOT / "blender"
BPY_PYTHON = os.environ.get("MADVIEW_BPY_PYTHON") or str(support.ROOT / ".venv-blender" / "bin" / "python")
TOL_U, TOL_D = 0.01, 0.1

# glTF (x, y, z) -> Blender (x, -z, y) (Blender is Z up); glTF -> game; game -> glTF (madview's root node)
GLTF_TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
GLTF_TO_GAME = np.array([[0.0, 1, 0], [-1.0, 0, 0], [0, 0, 1.0]])


def _m4(r):
    m = np.eye(4)
    m[:3, :3] = r
    return m


def _run(*args, timeout=600, env_extra=None, user=None):
    assert os.path.exists(BPY_PYTHON), (
        f"{BPY_PYTHON} not found: 'make setup' installs Blender's Python module (bpy) into .venv-blender"
    )
    env = dict(os.environ, MADVIEW_COMMAND=f"{sys.executable} -m madview", PYTHONPATH=str(support.ROOT))
    if user is not None:  # Blender's user folder (config, extensions) inside the test's tmp_path
        env.update(BLENDER_USER_RESOURCES=str(user / "blender-user"), HOME=str(user))
    env.update(env_extra or {})
    p = subprocess.run(
        [BPY_PYTHON, str(support.ROOT / "tests" / "blender" / "bl_script.py"), str(ADDON), *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )
    assert p.returncode == 0, (p.stdout[-3000:], p.stderr[-3000:])
    return p


def _rot_deg(a, b):
    d = np.sqrt(np.sum((np.asarray(a, float) - np.asarray(b, float)) ** 2, axis=(-2, -1)))
    return np.degrees(2 * np.arcsin(np.clip(d / (2 * math.sqrt(2)), 0, 1)))


def test_manifest_is_an_extension():
    import tomllib

    man = tomllib.loads((ADDON / "blender_manifest.toml").read_text())
    assert man["schema_version"] == "1.0.0" and man["type"] == "add-on" and man["id"] == "madview_homeworld"
    src = (ADDON / "__init__.py").read_text()
    assert "import madview" not in src and "from madview" not in src  # it calls the installed madview


def test_extension_zip_installs_in_blender(tmp_path):
    """The zip `make blender-addon` writes installs as an extension and registers both operators."""
    zpath = tmp_path / "madview_homeworld.zip"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "zipfile",
            "-c",
            str(zpath),
            str(ADDON / "__init__.py"),
            str(ADDON / "blender_manifest.toml"),
        ],
        check=True,
    )
    out = tmp_path / "ext.json"
    _run("extension", str(zpath), str(out), user=tmp_path)
    doc = json.loads(out.read_text())
    assert doc["result"] == ["FINISHED"] and doc["enabled"], doc
    assert doc["import_op"] and doc["export_op"] and doc["pref"], doc
    assert (tmp_path / "blender-user").is_dir()  # installed into the test's own user folder


def test_blender_imports_madviews_glb(tmp_path):
    shp = support.DEMO_SHIPS / "Kestrel.shp"
    out = tmp_path / "bl.json"
    _run("import", str(shp), "Wings_Open@0,20;Wings_Close@30", str(out), user=tmp_path)
    doc = json.loads(out.read_text())
    ship = load_ship(str(shp))
    # every object keeps its game name: the root empty, which Blender named first, steps aside
    # (it took 'Kestrel' and the hull became 'Kestrel.001')
    for name in ship.objects:
        assert name in doc["objects"], (name, doc["objects"])
    assert doc["objects"]["Wing(1)"] == "Kestrel" and doc["objects"]["Kestrel"] == "Kestrel (game frame)"
    # only the second level's copies (in a Blender scene of their own) keep Blender's suffix
    dup = [n for n, par in doc["objects"].items() if "." in n and par not in ("Kestrel LOD1", "Kestrel.002")]
    assert not dup, doc["objects"]
    assert doc["actions"] == sorted(a.name for a in ship.mad.animations)
    rig = Rig.from_ship(ship)
    to_bl = _m4(GLTF_TO_BLENDER) @ _m4(np.array([[0.0, -1, 0], [1.0, 0, 0], [0, 0, 1.0]]))  # game -> Blender
    fps = doc["fps"]
    worst = 0.0
    for key, poses in doc["poses"].items():
        anim, frame = key.split("@")
        ai = ship.mad.find_animation(anim)
        world = rig.pose_at(ai, float(frame) / fps).world
        for o in ("Wing(1)", "Wing(2)"):
            want = to_bl @ world[ship.objects.index(o)].astype(float) @ _m4(GLTF_TO_BLENDER).T
            got = np.array(poses[o])
            worst = max(worst, float(np.abs(got[:3, 3] - want[:3, 3]).max()))
            assert np.abs(got[:3, 3] - want[:3, 3]).max() < 1e-4, (key, o)
            assert _rot_deg(got[:3, :3], want[:3, :3]) < 0.01, (key, o)
    print(
        f"Blender vs madview world matrices at {len(doc['poses'])} times: worst translation {worst:.2g} units"
    )
    # the two times of one clip really differ (the test would not notice a frozen pose otherwise)
    a, b = doc["poses"]["Wings_Open@0"]["Wing(1)"], doc["poses"]["Wings_Open@20"]["Wing(1)"]
    assert _rot_deg(np.array(a)[:3, :3], np.array(b)[:3, :3]) > 5


def test_blender_animation_plays_in_madview(tmp_path):
    shp = tmp_path / "data" / "R1" / "Robo.shp"
    shp.parent.mkdir(parents=True)
    out = tmp_path / "bl.json"
    _run("author", str(shp), str(out), user=tmp_path)
    doc = json.loads(out.read_text())
    ship = load_ship(str(shp))
    assert ship.objects == ["Hull", "Gun", "Barrel"]
    assert sorted(a.name for a in ship.mad.animations) == ["Gun_Close", "Gun_Open"]
    assert "MadGunAnims 1, Gun_Open, 1, Gun_Close, 0, 0" in shp.read_text()
    rig = Rig.from_ship(ship)
    b2g = _m4(GLTF_TO_GAME) @ _m4(GLTF_TO_BLENDER).T  # Blender -> game
    worst_u = worst_d = 0.0
    for key, poses in doc["poses"].items():
        anim, frame = key.split("@")
        world = rig.pose_at(ship.mad.find_animation(anim), int(frame) / 30.0).world
        for o, m in poses.items():
            want = b2g @ np.array(m) @ b2g.T
            got = world[ship.objects.index(o)].astype(float)
            worst_u = max(worst_u, float(np.linalg.norm(got[:3, 3] - want[:3, 3])))
            worst_d = max(worst_d, float(_rot_deg(got[:3, :3], want[:3, :3])))
    print(
        f"Blender-made clips in madview: {len(doc['poses'])} frames, worst world error {worst_u:.3g} units, "
        f"{worst_d:.3g} degrees"
    )
    # world errors add up along the hierarchy: two animated levels
    assert worst_u <= 2 * TOL_U + 1e-4 and worst_d <= 2 * TOL_D + 1e-3
    res = check_ship(str(shp))
    findings = getattr(res, "findings", res)
    assert not [f for f in findings if f.severity in ("error", "warning")], findings


def test_an_error_is_one_message_with_one_prefix(tmp_path):
    """It read 'madview export: madview: ...' (madview's own prefix kept)."""
    bad = tmp_path / "data" / "R1" / "Broken.shp"
    bad.parent.mkdir(parents=True)
    bad.write_text("LODFile Missing.lod\r\n")
    out = tmp_path / "fail.json"
    _run("fail", str(bad), str(out), user=tmp_path)
    doc = json.loads(out.read_text())
    assert doc["result"] == ["CANCELLED"], doc
    assert "madview export: " in doc["message"] and "madview: " not in doc["message"], doc["message"]


@pytest.mark.parametrize("made", ["Kestrel", "Warden"])
def test_blender_round_trip_plays_the_same(tmp_path, made):
    """Issue 28 item 3 through Blender: File > Import then File > Export of a demo ship and of a ship
    with damaged variants, thresholds, MadStartInfo and three levels of detail gives the same
    ``pose --clock`` rows and check codes (the record rides through Blender as custom properties)."""
    src = support.DEMO_SHIPS / "Kestrel.shp" if made == "Kestrel" else roundtrip.warden(tmp_path / "made")
    back = tmp_path / "data" / "R1" / src.name
    back.parent.mkdir(parents=True)
    p = _run("roundtrip", str(src), str(back), str(tmp_path / "rt.json"), user=tmp_path)
    assert "madview: madview:" not in p.stdout + p.stderr
    bad, worst, n = roundtrip.differences(src, back)
    print(f"{made} through Blender: {n} rows, largest world difference {worst:.3g}")
    assert not bad, "\n".join(bad[:20])
    assert roundtrip.check_codes(src) == roundtrip.check_codes(back)
    assert load_ship(str(back)).lod_levels == load_ship(str(src)).lod_levels


def test_madview_to_blender_to_madview(tmp_path):
    """Import the demo Kestrel into Blender and export it again through the add-on: the ship that
    comes back has the same objects and plays within the tolerance of the original at every frame."""
    src = support.DEMO_SHIPS / "Kestrel.shp"
    back = tmp_path / "data" / "R1" / "Kestrel.shp"
    back.parent.mkdir(parents=True)
    _run("roundtrip", str(src), str(back), str(tmp_path / "rt.json"), user=tmp_path)
    a, b = load_ship(str(src)), load_ship(str(back))
    assert (
        b.objects == a.objects
    )  # Blender's 'Kestrel.001' (the root empty took 'Kestrel') is 'Kestrel' again
    ra, rb = Rig.from_ship(a), Rig.from_ship(b)
    worst_u = worst_d = 0.0
    for ai, an in enumerate(a.mad.animations):
        bi = b.mad.find_animation(an.name)
        n = round((an.end - an.start) * 30)
        for k in range(n + 1):
            pa, pb = ra.pose_at(ai, k / 30), rb.pose_at(bi, k / 30)
            worst_u = max(worst_u, float(np.abs(pa.local[:, :3, 3] - pb.local[:, :3, 3]).max()))
            worst_d = max(worst_d, float(_rot_deg(pa.local[:, :3, :3], pb.local[:, :3, :3]).max()))
    print(f"madview -> Blender -> madview: worst local error {worst_u:.3g} units, {worst_d:.3g} degrees")
    assert worst_u <= TOL_U + 1e-5 and worst_d <= TOL_D + 1e-3
    res = check_ship(str(back))
    findings = getattr(res, "findings", res)
    assert not [f for f in findings if f.severity in ("error", "warning")], findings
