"""madview import: demo ship -> export -> import round trip, a glTF made here -> import, the CLI."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from madview.anim.pose import Rig
from madview.cli import main
from madview.formats import mad as mad_fmt
from madview.qa.check import check_ship
from madview.ship import load_ship
from tests import support
from tests.importer.gltfmaker import GLTF_TO_GAME, SceneMaker, quat

TOL_U, TOL_D = 0.01, 0.1  # the default --tolerance
SHIPS = support.DEMO_SHIPS


def _rot_deg(a, b):
    # |a - b| (Frobenius) = 2 sqrt(2) sin(angle / 2): accurate for small angles
    d = np.sqrt(np.sum((np.asarray(a, float) - np.asarray(b, float)) ** 2, axis=(-2, -1)))
    return np.degrees(2 * np.arcsin(np.clip(d / (2 * math.sqrt(2)), 0, 1)))


def _frames_and_keys(mad, ai):
    """Every frame of animation ai and every key time of its tracks inside the window (float32)."""
    a = mad.animations[ai]
    n = int(round((a.end - a.start) * mad.fps))
    t = {float(np.float32(a.start + np.float32(k / mad.fps))) for k in range(n + 1)}
    for tr in mad.tracks:
        if tr.takes_part(ai):
            t |= {float(x) for x in tr.times if a.start <= x <= a.end}
    return sorted(t)


def _check_clean(shp):
    res = check_ship(str(shp))
    findings = res.findings if hasattr(res, "findings") else res
    bad = [f for f in findings if f.severity in ("error", "warning")]
    assert not bad, [f"{f.code}: {f.message}" for f in bad]


@pytest.mark.parametrize(
    "ship,kinds",
    [("Kestrel", None), ("Lantern", "Dish_Spin special open\nDish_Spin_Damaged special damaged-open\n")],
)
def test_demo_ship_round_trip(tmp_path, ship, kinds, capsys):
    glb = tmp_path / f"{ship}.glb"
    assert main(["export", str(SHIPS / f"{ship}.shp"), "-o", str(glb)]) == 0
    args = ["import", str(glb), "-o", str(tmp_path / "out"), "--json"]
    if kinds:
        (tmp_path / "kinds.txt").write_text(kinds)
        args += ["--kinds", str(tmp_path / "kinds.txt")]
    capsys.readouterr()
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    shp = tmp_path / "out" / "R1" / f"{ship}.shp"
    assert shp.is_file()
    a, b = load_ship(str(SHIPS / f"{ship}.shp")), load_ship(str(shp))
    assert b.objects == a.objects
    assert np.array_equal(b.parents, a.parents)
    ra, rb = Rig.from_ship(a), Rig.from_ship(b)
    worst_u = worst_d = 0.0
    n_times = 0
    for ai, an in enumerate(a.mad.animations):
        bi = b.mad.find_animation(an.name)
        bn = b.mad.animations[bi]
        times = _frames_and_keys(a.mad, ai)
        for t in times:
            pa = ra.pose(ai, t)
            pb = rb.pose(bi, float(np.float32(bn.start + np.float32(t - an.start))))
            du = np.linalg.norm(pa.local[:, :3, 3] - pb.local[:, :3, 3], axis=1).max()
            dd = _rot_deg(pa.local[:, :3, :3].astype(float), pb.local[:, :3, :3].astype(float)).max()
            worst_u, worst_d = max(worst_u, du), max(worst_d, dd)
        n_times += len(times)
    print(
        f"{ship}: {n_times} frames/key times compared, worst local error {worst_u:.3g} units, "
        f"{worst_d:.3g} degrees; keys {report['keys_in']} sampled -> {report['keys_out']} fitted "
        f"(original {sum(t.n_keys - 2 for t in a.mad.tracks)})"
    )
    assert worst_u <= TOL_U + 1e-5 and worst_d <= TOL_D + 1e-3
    assert report["keys_out"] < report["sampled"]
    assert report["worst_degrees"] <= TOL_D and report["worst_units"] <= TOL_U
    # the windows: one stationary frame between them, start/end keys on every participating track
    mad = b.mad
    for i in range(1, len(mad.animations)):
        prev, cur = mad.animations[i - 1], mad.animations[i]
        assert cur.start == float(mad_fmt.frame_time(round(prev.end * 30) + 1, 30))
    for tr in mad.tracks:
        for i, an in enumerate(mad.animations):
            if tr.takes_part(i):
                assert np.float32(an.start) in tr.times and np.float32(an.end) in tr.times
        assert tr.times[0] == -1.0 and tr.times[-1] == np.float32(mad.animations[-1].end + np.float32(1))
    _check_clean(shp)


def _synthetic(tmp_path):
    sm = SceneMaker()
    base = sm.node("Base", t=(0, 0, 0))
    arm = sm.node("Arm", base, t=(0, 1, 0), q=quat((0, 0, 1), 10))
    claw = sm.node("Claw", arm, t=(0.5, 0.5, 0))
    sm.node("Antenna", base, t=(0, 0.3, -1), mesh=False)
    # LINEAR: a turn about +Y through +-180 degrees (-150 .. 180 .. 150 = 210 degrees of travel)
    t1 = [0.0, 0.5, 1.0, 1.5]
    angles = [-150.0, -175.0, 175.0, 150.0]  # shortest paths cross 180
    rot1 = [quat((0, 1, 0), a) for a in angles]
    sm.animation(
        "Arm_Open",
        [
            (arm, "rotation", t1, rot1, "LINEAR"),
            (arm, "translation", t1, [[0, 1, 0], [0.2, 1.1, 0], [0.1, 1.3, 0.2], [0, 1, 0]], "LINEAR"),
            # a full turn of the claw: the open clip ends on the rest pose (the game's rest = open)
            (
                claw,
                "rotation",
                [0.0, 0.5, 1.0, 1.5],
                [quat((1, 0, 0), a) for a in (0, 120, 240, 360)],
                "LINEAR",
            ),
        ],
    )
    # CUBICSPLINE: in-tangent, value, out-tangent per key
    t2 = [0.0, 0.6, 1.2]
    tr_vals = [
        [[0, 0, 0], [0, 1, 0], [0.5, 0, 0]],
        [[0, 0, 1], [0.3, 1.2, 0.1], [0, 0, 1]],
        [[-0.5, 0, 0], [0, 1, 0], [0, 0, 0]],
    ]
    q0, q1, q2 = quat((0, 0, 1), 0), quat((0.3, 1, 0), 120), quat((0, 0, 1), 200)
    rot_vals = [
        [[0, 0, 0, 0], q0, [0, 0, 0, 0]],
        [[0, 0, 0, 0], q1, [0, 0, 0, 0]],
        [[0, 0, 0, 0], q2, [0, 0, 0, 0]],
    ]
    sm.animation(
        "Arm_Close",
        [(arm, "translation", t2, tr_vals, "CUBICSPLINE"), (arm, "rotation", t2, rot_vals, "CUBICSPLINE")],
    )
    path = sm.save(tmp_path / "robot.glb")
    return sm, path, (base, arm, claw)


def test_gltf_made_here_plays_as_sampled(tmp_path, capsys):
    sm, path, (base, arm, claw) = _synthetic(tmp_path)
    assert main(["import", str(path), "-o", str(tmp_path / "out"), "--name", "Robot"]) == 0
    out = capsys.readouterr().out
    assert "Arm_Open" in out and "keys out" in out
    ship = load_ship(str(tmp_path / "out" / "R1" / "Robot.shp"))
    assert ship.objects == ["Base", "Arm", "Claw", "Antenna"]
    rig = Rig.from_ship(ship)
    C = np.eye(4)
    C[:3, :3] = GLTF_TO_GAME
    fps = 30.0
    worst = {}
    for name in ("Arm_Open", "Arm_Close"):
        ai = ship.mad.find_animation(name)
        a = ship.mad.animations[ai]
        dur = sm.duration(name)
        n = round(dur * fps)
        wu = wd = 0.0
        for k in range(n + 1):
            tau = float(np.float32(np.float32(a.start) + np.float32(k / fps)))
            pose = rig.pose(ai, tau)
            for node in (arm, claw):
                want = C @ sm.local(name, node, min(k / fps, dur)) @ C.T
                got = pose.local[ship.objects.index(sm.nodes[node][0])].astype(float)
                wu = max(wu, float(np.linalg.norm(got[:3, 3] - want[:3, 3])))
                wd = max(wd, float(_rot_deg(got[:3, :3], want[:3, :3])))
        worst[name] = (wu, wd)
        assert wu <= TOL_U + 1e-5 and wd <= TOL_D + 1e-3, (name, wu, wd)
    print("worst local error per clip (units, degrees):", worst)
    # the turn through 180 degrees is one smooth channel: no 2 pi jump between keys
    tr = ship.mad.track("Arm")
    jumps = np.abs(np.diff(tr.real_values[:, 3:], axis=0)).max()
    assert jumps < math.pi, jumps
    # the rest pose of a node no clip moves stays the glTF's
    rest = ship.rest[ship.objects.index("Antenna")]
    assert np.allclose(rest[:3, 3], GLTF_TO_GAME @ np.array([0, 0.3, -1]), atol=1e-6)
    assert ship.mad.find_animation("Arm_Open") >= 0
    shp_text = (tmp_path / "out" / "R1" / "Robot.shp").read_text()
    assert "MadSpecialCaseAnims 1, Arm_Open, 1, Arm_Close, 0, 0" in shp_text


def test_refuses_to_overwrite_and_bad_options(tmp_path, capsys):
    _, path, _ = _synthetic(tmp_path)
    out = tmp_path / "out"
    assert main(["import", str(path), "-o", str(out)]) == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    capsys.readouterr()
    assert main(["import", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--force" in err and len(err.strip().splitlines()) == 1
    assert before == {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert main(["import", str(path), "-o", str(out), "--force"]) == 0
    capsys.readouterr()
    for bad in (["--tolerance", "0.1"], ["--tolerance", "a,b"], ["--fps", "0"], ["--race", "R1/../x"]):
        assert main(["import", str(path), "-o", str(tmp_path / "o2"), *bad]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
    (tmp_path / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    assert main(["import", str(tmp_path / "broken.glb"), "-o", str(tmp_path / "o3")]) == 2
    assert "broken.glb" in capsys.readouterr().err


def test_tolerance_trades_keys(tmp_path, capsys):
    _, path, _ = _synthetic(tmp_path)
    counts = {}
    for tol in ("0.001,0.01", "0.05,1"):
        capsys.readouterr()
        assert main(["import", str(path), "-o", str(tmp_path / tol), "--tolerance", tol, "--json"]) == 0
        rep = json.loads(capsys.readouterr().out)
        counts[tol] = rep["keys_out"]
        u, d = map(float, tol.split(","))
        assert rep["worst_units"] <= u and rep["worst_degrees"] <= d
    assert counts["0.05,1"] < counts["0.001,0.01"]


def test_cli_subprocess_one_line_error(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(support.ROOT))
    p = subprocess.run(
        [sys.executable, "-m", "madview", "import", str(tmp_path / "missing.glb"), "-o", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert p.returncode == 2 and "missing.glb" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.gl  # renders
def test_imported_ship_renders_like_the_original(tmp_path):
    """Meshes, normals, UVs, materials and textures survive export -> import: the two renders agree
    within the image tolerance (a channel off by more than 16 on at most 0.05 % of the pixels)."""
    from PIL import Image

    src = SHIPS / "Halberd.shp"
    assert main(["export", str(src), "-o", str(tmp_path / "h.gltf")]) == 0  # .gltf + .bin + PNG side files
    assert main(["import", str(tmp_path / "h.gltf"), "-o", str(tmp_path / "out")]) == 0
    imgs = []
    for ship, name in ((src, "orig.png"), (tmp_path / "out" / "R1" / "Halberd.shp", "imported.png")):
        assert (
            main(
                [
                    "render",
                    str(ship),
                    "--anim",
                    "Gun_Open",
                    "--time",
                    "1.0",
                    "-o",
                    str(tmp_path / name),
                    "--size",
                    "320x180",
                    "--samples",
                    "0",
                ]
            )
            == 0
        )
        imgs.append(np.asarray(Image.open(tmp_path / name).convert("RGBA")).astype(int))
    diff = np.abs(imgs[0] - imgs[1]).max(-1)
    bad = float((diff > 16).mean())
    if bad > 0.0005:
        out = support.ROOT / "tests" / "_failures"
        out.mkdir(parents=True, exist_ok=True)
        Image.fromarray((np.minimum(diff * 8, 255)).astype(np.uint8)).save(out / "importer_halberd_diff.png")
    print(f"imported vs original render: {bad:.4%} of pixels differ by more than 16, largest {diff.max()}")
    assert bad <= 0.0005
    assert (
        np.abs(imgs[0] - np.median(imgs[0], axis=(0, 1))).max(-1) > 40
    ).mean() > 0.05  # the ship is in view


def test_kinds_file_text_and_json(tmp_path, capsys):
    from madview.importer.build import kind_of, parse_kinds

    assert kind_of("Wings_Open") == ("dock", "open")
    assert kind_of("Gun_Close_Damaged") == ("gun", "damaged-close")
    assert kind_of("Door_Open") == ("door", "open")
    assert kind_of("Dish_Spin") is None
    (tmp_path / "k.txt").write_text(
        "; comment\nDish_Spin special open\nSpare none\nHatch MadDockAnims close\n"
    )
    (tmp_path / "k.json").write_text(
        json.dumps({"Dish_Spin": "special open", "Spare": "none", "Hatch": ["dock", "close"]})
    )
    want = {"dish_spin": ("special", "open"), "spare": ("none", ""), "hatch": ("dock", "close")}
    assert parse_kinds(tmp_path / "k.txt") == want == parse_kinds(tmp_path / "k.json")
    (tmp_path / "bad.txt").write_text("Dish_Spin sideways open\n")
    _, path, _ = _synthetic(tmp_path)
    assert main(["import", str(path), "-o", str(tmp_path / "o"), "--kinds", str(tmp_path / "bad.txt")]) == 2
    err = capsys.readouterr().err
    assert "bad.txt: line 1" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "swap.txt").write_text("Arm_Open gun open\nArm_Close gun close\n")
    assert main(["import", str(path), "-o", str(tmp_path / "o"), "--kinds", str(tmp_path / "swap.txt")]) == 0
    assert "MadGunAnims 1, Arm_Open, 1, Arm_Close, 0, 0" in (tmp_path / "o" / "R1" / "robot.shp").read_text()
