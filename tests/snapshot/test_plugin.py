"""The madview pytest plugin: a mod team's test file using ``madview_snapshot``, run with pytester.

The plugin is registered through the ``pytest11`` entry point, so the inner runs load it the
way a mod team's pytest does. The inner runs are in-process (fast); GL modules are imported
here first so they stay loaded across them.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

# keep GL modules loaded across pytester's in-process runs (pytester drops modules an inner run
# imported: a GL module imported afresh in the next run renders wrong pictures)
import madview.qa.snapshot  # noqa: F401
import madview.render.camera  # noqa: F401
import madview.render.context  # noqa: F401
import madview.render.headless  # noqa: F401
import madview.render.labels  # noqa: F401
import madview.render.renderer  # noqa: F401
import madview.ship  # noqa: F401
from madview.formats import mad as mad_fmt
from madview.qa.imagecompare import load_image

pytest_plugins = ["pytester"]
pytestmark = pytest.mark.gl  # every test renders (the madview_snapshot fixture)

ROOT = Path(__file__).resolve().parents[2]
FLEET = ROOT / "assets" / "ships" / "R1"

TEST_FILE = """
def test_kestrel(madview_snapshot):
    rows = madview_snapshot("ships/R1/Kestrel.shp", anim="Wings_Open", times=[0, "end"], size="160x90")
    assert [r.status for r in rows] == ["PASS", "PASS"]

def test_halberd_damaged(madview_snapshot):
    madview_snapshot("ships/R1/Halberd.shp", open="gun", health=0.3, time="end", size=(160, 90),
                     name="halberd-damaged")
"""


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for k in ("MADVIEW_UPDATE_BASELINES", "MADVIEW_FAILURE_DIR"):
        monkeypatch.delenv(k, raising=False)


def _ships(dst: Path) -> None:
    r1 = dst / "ships" / "R1"
    r1.mkdir(parents=True)
    for name in ("Kestrel", "Halberd"):
        for ext in (".shp", ".lod", ".mad"):
            shutil.copy2(FLEET / f"{name}{ext}", r1 / f"{name}{ext}")
        shutil.copytree(FLEET / name, r1 / name)


@pytest.fixture
def modproject(pytester):
    _ships(pytester.path)
    pytester.makepyfile(test_mod=TEST_FILE)
    return pytester


def test_plugin_is_registered_and_light(pytester):
    # an entry-point plugin: loaded in every pytest run, so it must not pull in GL
    assert "madview.qa.pytest_plugin" in sys.modules
    r = pytester.runpytest_subprocess("--help")
    out = r.stdout.str()
    assert "--madview-update-baselines" in out and "madview_baselines" in out
    code = (
        "import sys, madview.qa.pytest_plugin; bad = [m for m in ('moderngl', 'numpy', 'madview.render.headless', "
        "'madview.qa.snapshot') if m in sys.modules]; print(bad); assert not bad"
    )
    import subprocess

    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr


def test_missing_baselines_fail_then_update_flag_creates_them(modproject):
    r = modproject.runpytest()
    r.assert_outcomes(failed=2)
    out = r.stdout.str()
    assert (
        "no baseline" in out and "--madview-update-baselines" in out and "MADVIEW_UPDATE_BASELINES=1" in out
    )
    assert "Traceback" not in out and "snapshot.py:" not in out  # the message, not the plugin's insides
    base = modproject.path / "baselines"
    assert not base.exists() or not list(base.glob("*.png")), "a missing baseline is never created silently"
    assert (modproject.path / "_failures" / "test_kestrel-0.000s.actual.png").is_file()

    r = modproject.runpytest("--madview-update-baselines")
    r.assert_outcomes(passed=2)
    made = sorted(p.name for p in base.glob("*.png"))
    assert made == ["halberd-damaged.png", "test_kestrel-0.000s.png", "test_kestrel-end.png"]
    assert load_image(base / "test_kestrel-end.png").shape == (90, 160, 4)
    assert "madview baselines written" in r.stdout.str() and "updating snapshot baselines" in r.stdout.str()
    stamp = {p.name: p.stat().st_mtime_ns for p in base.glob("*.png")}

    r = modproject.runpytest()
    r.assert_outcomes(passed=2)
    assert "madview baselines written" not in r.stdout.str()

    # updating again keeps baselines that still match (no churn in the mod's repository)
    r = modproject.runpytest("--madview-update-baselines")
    r.assert_outcomes(passed=2)
    assert {p.name: p.stat().st_mtime_ns for p in base.glob("*.png")} == stamp


def test_changed_animation_fails_with_diff(modproject):
    modproject.runpytest("--madview-update-baselines").assert_outcomes(passed=2)
    mad_path = modproject.path / "ships" / "R1" / "Kestrel.mad"
    mad = mad_fmt.read(mad_path.read_bytes())
    t = next(t for t in mad.tracks if t.name == "Wing(1)")
    v = np.array(t.values, np.float32)
    v[0:2, 4] = -1.0
    t.values = v
    mad_path.write_bytes(mad_fmt.write(mad))
    r = modproject.runpytest()
    r.assert_outcomes(passed=1, failed=1)
    out = r.stdout.str()
    assert "madview_snapshot 'test_kestrel' t=0.000s:" in out and "differ by more than 16" in out
    assert "to accept the new render: pytest --madview-update-baselines" in out
    fail = modproject.path / "_failures"
    for suffix in ("actual", "expected", "diff"):
        assert (fail / f"test_kestrel-0.000s.{suffix}.png").is_file()
    assert not (fail / "test_kestrel-end.diff.png").exists()  # the end pose did not change
    diff = load_image(fail / "test_kestrel-0.000s.diff.png")
    magenta = (diff[..., 0] == 255) & (diff[..., 1] == 0) & (diff[..., 2] == 255)
    assert 0 < magenta.mean() < 0.2


def test_env_var_updates_and_ini_folders(pytester, monkeypatch):
    _ships(pytester.path)
    pytester.makeini(
        "[pytest]\nmadview_baselines = snaps\nmadview_failures = out/fail\nmadview_size = 96x54\n"
    )
    sub = pytester.mkpydir("sub")
    (sub / "test_one.py").write_text(
        "from pathlib import Path\n"
        "SHIP = Path(__file__).parent.parent / 'ships' / 'R1' / 'Kestrel.shp'\n"
        "def test_k(madview_snapshot):\n"
        "    madview_snapshot(SHIP, start='built', name='kestrel-built')\n"
    )
    r = pytester.runpytest()
    r.assert_outcomes(failed=1)
    assert (pytester.path / "out" / "fail" / "kestrel-built.actual.png").is_file()
    monkeypatch.setenv("MADVIEW_UPDATE_BASELINES", "1")
    pytester.runpytest().assert_outcomes(passed=1)
    png = sub / "snaps" / "kestrel-built.png"  # next to the test file, in the ini's folder
    assert png.is_file() and load_image(png).shape == (54, 96, 4)
    monkeypatch.delenv("MADVIEW_UPDATE_BASELINES")
    pytester.runpytest().assert_outcomes(passed=1)


def test_bad_arguments_fail_in_one_line(pytester):
    _ships(pytester.path)
    pytester.makepyfile(
        test_bad="""
def test_unknown(madview_snapshot):
    madview_snapshot("ships/R1/Kestrel.shp", anmi="Wings_Open")

def test_bad_time(madview_snapshot):
    madview_snapshot("ships/R1/Kestrel.shp", anim="Wings_Open", time=-2)

def test_no_such_animation(madview_snapshot):
    madview_snapshot("ships/R1/Kestrel.shp", anim="Nope", size="64x36")

def test_twice_unnamed(madview_snapshot):
    madview_snapshot("ships/R1/Kestrel.shp", size="64x36")
    madview_snapshot("ships/R1/Kestrel.shp", size="64x36")
"""
    )
    r = pytester.runpytest("--madview-update-baselines")
    out = r.stdout.str()
    assert "unknown argument 'anmi'" in out
    assert "time: expected seconds >= 0" in out
    assert "madview_snapshot('test_no_such_animation'):" in out and "Nope" in out
    assert "called more than once in this test: give each call its own name=" in out
    assert "During handling" not in out and "Traceback" not in out
    r.assert_outcomes(failed=4)


def test_camera_is_stored_beside_the_baselines(modproject):
    import json

    r = modproject.runpytest("--madview-update-baselines")
    r.assert_outcomes(passed=2)
    base = modproject.path / "baselines"
    cams = sorted(p.name for p in base.glob("*.camera.json"))
    assert cams == ["halberd-damaged.camera.json", "test_kestrel.camera.json"]
    doc = json.loads((base / "test_kestrel.camera.json").read_text())
    assert doc["view"] == "test_kestrel" and doc["size"] == [160, 90] and doc["frame"] == "clip"
    assert set(doc["framing"]) >= {"azimuth", "elevation", "distance", "target", "bounds"}
    assert "test_kestrel.camera.json" in r.stdout.str()
    stamp = {p.name: p.stat().st_mtime_ns for p in base.iterdir()}
    modproject.runpytest("--madview-update-baselines").assert_outcomes(passed=2)
    assert {p.name: p.stat().st_mtime_ns for p in base.iterdir()} == stamp  # nothing rewritten


def test_wider_swing_fails_only_around_the_wing(modproject):
    """The edit makes Wings_Open reach wider: the stored camera keeps the frame, so t=0 still
    matches and the end's diff covers only the wing."""
    modproject.runpytest("--madview-update-baselines").assert_outcomes(passed=2)
    mad_path = modproject.path / "ships" / "R1" / "Kestrel.mad"
    mad = mad_fmt.read(mad_path.read_bytes())
    t = next(t for t in mad.tracks if t.name == "Wing(1)")
    v = np.array(t.values, np.float32)
    v[2, 4] = 0.6  # the key at the end of Wings_Open: the wing opens further
    t.values = v
    mad_path.write_bytes(mad_fmt.write(mad))
    r = modproject.runpytest()
    r.assert_outcomes(passed=1, failed=1)
    out = r.stdout.str()
    assert "madview_snapshot 'test_kestrel' t=end:" in out and "t=0.000s" not in out
    fail = modproject.path / "_failures"
    assert not (fail / "test_kestrel-0.000s.diff.png").exists()
    diff = load_image(fail / "test_kestrel-end.diff.png")
    magenta = (diff[..., 0] == 255) & (diff[..., 1] == 0) & (diff[..., 2] == 255)
    assert 0.0005 < magenta.mean() < 0.05
    ys, xs = np.nonzero(magenta)
    assert (xs.max() - xs.min()) * (ys.max() - ys.min()) < 0.25 * 160 * 90
    # accepting the edit frames the clip anew (the camera file changes) and then passes
    cam = modproject.path / "baselines" / "test_kestrel.camera.json"
    before = cam.read_text()
    r = modproject.runpytest("--madview-update-baselines")
    r.assert_outcomes(passed=2)
    assert cam.read_text() != before
    modproject.runpytest().assert_outcomes(passed=2)
