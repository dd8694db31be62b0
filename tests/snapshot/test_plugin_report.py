"""The fixture's ``--madview-report DIR``, ``--madview-exact`` and baselines manifest, in one process."""

from __future__ import annotations

import json

import jsonschema
import pytest
from snapfleet import copy_ships, move_kestrel_wing

# pytester drops the modules an inner run imported; a GL module imported afresh in a later run
# draws wrong pictures, so the GL modules are loaded here, before the inner runs
import madview.qa.snapshot  # noqa: F401
import madview.render.context  # noqa: F401
import madview.render.headless  # noqa: F401
import madview.render.renderer  # noqa: F401
import madview.ship  # noqa: F401

pytest_plugins = ["pytester"]
pytestmark = pytest.mark.gl  # renders (EGL or OSMesa)

TEST_FILE = """
def test_halberd(madview_snapshot):
    madview_snapshot("R1/Halberd.shp", open="gun", time="end", size="64x36")

def test_kestrel(madview_snapshot):
    madview_snapshot("R1/Kestrel.shp", anim="Wings_Open", times=[0, "end"], size="64x36")
"""


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for k in ("MADVIEW_UPDATE_BASELINES", "MADVIEW_FAILURE_DIR", "MADVIEW_RENDERER_STRING"):
        monkeypatch.delenv(k, raising=False)


def test_fixture_report_manifest_and_exact(pytester):
    copy_ships(pytester.path)
    pytester.makepyfile(test_mod=TEST_FILE)
    pytester.runpytest("--madview-update-baselines").assert_outcomes(passed=2)
    base = pytester.path / "baselines"
    man = json.loads((base / "manifest.json").read_text())
    assert [e["file"] for e in man["images"]] == [
        "test_halberd.png",
        "test_kestrel-0.000s.png",
        "test_kestrel-end.png",
    ]
    assert set(man["views"]) == {"test_halberd", "test_kestrel"}
    pytester.runpytest("--madview-exact").assert_outcomes(passed=2)
    move_kestrel_wing(pytester.path)
    rep = pytester.path / "rep"
    r = pytester.runpytest("--madview-exact", "--madview-report", "rep")
    r.assert_outcomes(passed=1, failed=1)
    out = r.stdout.str()
    assert "pixels differ from the recorded SHA-256" in out and f"madview report: {rep / 'index.html'}" in out
    doc = json.loads((rep / "report.json").read_text())
    schema = json.loads((rep / "report.schema.json").read_text())
    jsonschema.validate(doc, schema, cls=jsonschema.Draft202012Validator)
    assert doc["source"] == "pytest" and doc["mode"] == "exact" and doc["ok"] is False
    assert [(x["file"], x["status"]) for x in doc["rows"]] == [
        ("test_kestrel-0.000s.png", "FAIL"),
        ("test_halberd.png", "PASS"),
        ("test_kestrel-end.png", "PASS"),
    ]
    assert all((rep / x["images"]["actual"]).is_file() for x in doc["rows"])
    assert (rep / doc["rows"][0]["images"]["diff"]).is_file()
    assert "test_kestrel-0.000s" in (rep / "index.html").read_text()
