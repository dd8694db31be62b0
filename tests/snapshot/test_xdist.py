"""The madview_snapshot fixture under pytest-xdist: a 40-view SPEC recorded and compared with
``-n 2``, twice; the two manifests are identical (parallel workers merge into one manifest
under a lock, atomically, in a fixed order) and hold all 40 views. Tiny images (32x18) keep
it quick; the runs are subprocesses because xdist starts its own workers."""

from __future__ import annotations

import json

import pytest
from snapfleet import copy_ships

pytestmark = pytest.mark.gl  # renders (EGL or OSMesa)

pytest_plugins = ["pytester"]

TEST_FILE = """
from pathlib import Path

import pytest

from madview.qa.snapshot import load_spec

SPEC = load_spec(Path(__file__).parent / "pack.toml")


@pytest.mark.parametrize("view", SPEC.views, ids=[v.name for v in SPEC.views])
def test_view(madview_snapshot, view):
    rows = madview_snapshot.view(view)
    assert [r.status for r in rows] == ["PASS"]
"""


def _spec(n: int = 40) -> str:
    lines = ['[defaults]\nsize = "32x18"\n']
    for i in range(n // 2):
        lines.append(
            f'[[view]]\nname = "kestrel-{i:02d}"\nship = "R1/Kestrel.shp"\nanim = "Wings_Open"\n'
            f"time = {i * 0.075:.3f}\n"
        )
    for i in range(n - n // 2):
        lines.append(
            f'[[view]]\nname = "halberd-{i:02d}"\nship = "R1/Halberd.shp"\nopen = "gun"\n'
            f"health = {0.2 + 0.04 * i:.2f}\ntime = {0.1 * i:.1f}\n"
        )
    return "\n".join(lines)


def test_forty_views_on_two_workers_twice_give_identical_manifests(pytester):
    copy_ships(pytester.path)
    (pytester.path / "pack.toml").write_text(_spec())
    pytester.makepyfile(test_pack=TEST_FILE)
    manifests = []
    for run in ("b1", "b2"):
        pytester.makeini(f"[pytest]\nmadview_baselines = {run}\n")
        r = pytester.runpytest_subprocess("-n", "2", "--madview-update-baselines", "-p", "no:cacheprovider")
        r.assert_outcomes(passed=40)
        assert "2 workers" in r.stdout.str()
        folder = pytester.path / run
        assert len(list(folder.glob("*.png"))) == 40 and len(list(folder.glob("*.camera.json"))) == 40
        assert not list(folder.glob(".*.tmp")), "no temporary files left behind"
        rep = pytester.path / f"report-{run}"
        r = pytester.runpytest_subprocess(
            "-n", "2", "--madview-exact", "--madview-report", str(rep), "-p", "no:cacheprovider"
        )
        r.assert_outcomes(passed=40)
        doc = json.loads((rep / "report.json").read_text())
        assert doc["counts"]["PASS"] == 40 and len(doc["rows"]) == 40 and doc["mode"] == "exact"
        assert all((rep / row["images"]["actual"]).is_file() for row in doc["rows"])
        assert not (rep / ".parts").exists()
        manifests.append((folder / "manifest.json").read_bytes())
    assert manifests[0] == manifests[1]
    man = json.loads(manifests[0])
    assert len(man["images"]) == 40 and len(man["views"]) == 40
    assert [e["file"] for e in man["images"]] == sorted(e["file"] for e in man["images"])
    assert all(len(e["pixels_sha256"]) == 64 for e in man["images"])
