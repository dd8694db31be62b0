"""The snapshot review report: report.json against its JSON schema, and index.html opened from
disk in headless Chromium (Debian's ``chromium``, driven by Playwright for Python).

Why Playwright and not Selenium: Playwright drives Chromium over its DevTools protocol with the
``playwright`` wheel alone (``executable_path=/usr/bin/chromium``, no browser download), reports
console messages and page errors as events, and screenshots single elements; Selenium needs a
chromedriver of the very same version as the browser (a second Debian package) and reads the
console only through a logging preference that drops page errors. These FAIL, not skip, when
Chromium is missing.
"""

from __future__ import annotations

import copy
import importlib
import json
import os
import shutil
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from madview.errors import MadviewError
from madview.qa import snapshot
from madview.qa.imagecompare import compare_images, load_image

pytestmark = pytest.mark.gl  # renders (EGL or OSMesa)

#: Debian's chromium; MADVIEW_CHROMIUM names another build of it (CI on Ubuntu: google-chrome)
CHROMIUM = os.environ.get("MADVIEW_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture(scope="module")
def report(pack, snap_renderer, tmp_path_factory):
    """A compare of the modded pack (its first view passes, the Kestrel's fail) with --report."""
    orig, mod = pack
    top = tmp_path_factory.mktemp("report")
    snapshot.record(snapshot.load_spec(orig / "spec.toml"), top / "base", renderer=snap_renderer)
    res = snapshot.compare(
        snapshot.load_spec(mod / "spec.toml"),
        top / "base",
        top / "fail",
        renderer=snap_renderer,
        report=top / "rep",
    )
    return res, top / "rep"


def _validator(rep: Path):
    schema = json.loads((rep / "report.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_report_json_follows_its_schema(report):
    res, rep = report
    assert res.report == rep / "index.html" and res.report.is_file()
    doc = json.loads((rep / "report.json").read_text())
    v = _validator(rep)
    v.validate(doc)
    assert (rep / "report.schema.json").read_bytes() == importlib.import_module(
        "madview.qa.snapshot.report"
    ).SCHEMA_PATH.read_bytes()
    # the same facts as the comparison, failures first
    assert doc["ok"] is False and doc["counts"] == {
        "PASS": 2,
        "FAIL": 2,
        "MISSING": 0,
        "ERROR": 0,
        "known_failures": 0,
        "flaky": 0,
        "total": 4,
    }
    files = [r["file"] for r in doc["rows"]]
    assert files == ["kestrel-0.000s.png", "kestrel-built.png", "halberd.png", "kestrel-end.png"]
    first = doc["rows"][0]
    assert first["status"] == "FAIL" and first["failing"] and first["ship"] == "R1/Kestrel.shp"
    assert first["animation"] == "Wings_Open" and first["seconds"] == 0.0 and first["time"] == "0.000s"
    assert first["metric"]["threshold"] == 16 and first["metric"]["fraction"] > 0.0005
    assert (
        first["command"].startswith("madview render ")
        and "--anim Wings_Open --time 0 --size 96x54" in first["command"]
        and '--framing \'{"azimuth":-35.0,"elevation":25.0,' in first["command"]
    )
    for row in doc["rows"]:
        for kind, rel in row["images"].items():
            if rel is not None:
                assert (rep / rel).is_file(), (kind, rel)
        assert row["images"]["actual"] is not None
    assert all(first["images"][k] for k in ("expected", "actual", "diff"))
    assert doc["rows"][2]["images"]["diff"] is None  # a pass has no diff
    # the schema rejects what it should
    for bad in (
        {"status": "BROKEN"},
        {"seconds": "soon"},
        {"images": {"expected": "/etc/x.png", "actual": None, "diff": None}},
    ):
        d = copy.deepcopy(doc)
        d["rows"][0].update(bad)
        assert not v.is_valid(d), bad
    d = copy.deepcopy(doc)
    del d["counts"]
    assert not v.is_valid(d)


def test_report_reproduce_command_renders_the_same_view(report, tmp_path):
    """The row's 'madview render' command shows the same picture, pixel for pixel: it carries the
    exact camera and grid box (--framing), not angles that render would fit a new target to."""
    import shlex
    import subprocess
    import sys

    _, rep = report
    row = next(r for r in json.loads((rep / "report.json").read_text())["rows"] if r["file"] == "halberd.png")
    argv = shlex.split(row["command"])
    assert argv[:2] == ["madview", "render"]
    argv[argv.index("-o") + 1] = str(tmp_path / "h.png")
    r = subprocess.run(
        [sys.executable, "-m", "madview", *argv[1:]], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert load_image(tmp_path / "h.png").shape == (54, 96, 4)
    shown = load_image(rep / row["images"]["actual"])
    c = compare_images(load_image(tmp_path / "h.png"), shown)
    assert c.same_size and c.differing == 0 and c.max_diff == 0, c.summary()


def test_report_folder_is_refused_when_it_holds_other_files(pack, tmp_path):
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "mine.txt").write_text("keep")
    (tmp_path / "base").mkdir()
    with pytest.raises(MadviewError, match="holds other files and no report.json"):
        snapshot.compare(
            snapshot.load_spec(pack[0] / "spec.toml"), tmp_path / "base", report=tmp_path / "rep"
        )
    with pytest.raises(MadviewError, match="another folder than the recorded images"):
        snapshot.compare(
            snapshot.load_spec(pack[0] / "spec.toml"), tmp_path / "base", report=tmp_path / "base"
        )
    assert (tmp_path / "rep" / "mine.txt").read_text() == "keep"


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    assert Path(CHROMIUM).is_file(), f"{CHROMIUM}: Debian's chromium is needed (make setup installs it)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
        yield b
        b.close()


def _png(data: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _settled(locator, tries: int = 20) -> np.ndarray:
    """A screenshot of ``locator`` once two in a row are the same: under load chromium may paint
    an image before its final, smoothed decode (a 1-in-many 8-level difference was seen)."""
    last = _png(locator.screenshot())
    for _ in range(tries):
        now = _png(locator.screenshot())
        if np.array_equal(now, last):
            return now
        last = now
    raise AssertionError(f"the element's picture did not settle in {tries} screenshots")


def test_report_in_chromium(report, browser, tmp_path):
    _, rep = report
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    problems: list[str] = []
    page.on(
        "console",
        lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning") else None,
    )
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
    requested: list[str] = []
    page.on("request", lambda r: requested.append(r.url))
    page.goto((rep / "index.html").as_uri())
    page.wait_for_load_state("load")
    shot = page.screenshot(path=str(tmp_path / "report.png"), full_page=True)
    assert _png(shot).shape[1] == 1400

    # the failing row is first, and the summary says how many fail
    rows = page.locator("tbody tr")
    assert rows.count() == 4
    assert rows.nth(0).get_attribute("id") == "kestrel-0.000s.png"
    assert rows.nth(0).get_attribute("data-status") == "FAIL"
    assert "2 failing" in page.locator("header h1").inner_text()

    # the first row's images are loaded (lazy ones in view load), with their real sizes
    imgs = rows.nth(0).locator("img")
    assert imgs.count() == 5  # A/B pair + expected, actual, diff
    for i in range(imgs.count()):
        imgs.nth(i).scroll_into_view_if_needed()
        page.wait_for_function(
            "img => img.complete && img.naturalWidth > 0", arg=imgs.nth(i).element_handle()
        )
        assert imgs.nth(i).evaluate("img => [img.naturalWidth, img.naturalHeight]") == [96, 54]
    assert all(u.startswith("file://") or u.startswith("data:") for u in requested), requested

    # the A/B slider changes the shown image: all expected at 100, all actual at 0
    ab = rows.nth(0).locator(".ab")
    slider = rows.nth(0).locator("input[type=range]")
    slider.fill("100")
    at_expected = _settled(ab)
    slider.fill("0")
    at_actual = _settled(ab)
    assert np.abs(at_expected.astype(int) - at_actual.astype(int)).max() > 64
    # the A/B toggle flips between the two whole images
    toggle = rows.nth(0).locator("button[data-ab=toggle]")
    toggle.click()
    assert ab.get_attribute("data-shown") == "expected"
    shown_a = _settled(ab)
    toggle.click()
    assert ab.get_attribute("data-shown") == "actual"
    shown_b = _settled(ab)
    assert np.abs(shown_a.astype(int) - shown_b.astype(int)).max() > 64
    assert np.abs(shown_a.astype(int) - at_expected.astype(int)).max() <= 2  # the same picture as slider 100
    # blink alternates on its own
    rows.nth(0).locator("button[data-ab=blink]").click()
    first = ab.get_attribute("data-shown")
    page.wait_for_function(f"el => el.dataset.shown !== '{first}'", arg=ab.element_handle(), timeout=5000)
    rows.nth(0).locator("button[data-ab=blink]").click()

    # filters: by status and by ship
    page.select_option("#f-status", "PASS")
    assert [rows.nth(i).is_visible() for i in range(4)] == [False, False, True, True]
    assert page.locator("#shown").inner_text() == "2"
    page.select_option("#f-status", "all")
    page.select_option("#f-ship", "R1/Halberd.shp")
    assert [rows.nth(i).is_visible() for i in range(4)] == [False, False, True, False]
    page.select_option("#f-ship", "")
    page.locator(".chips span[data-f=failing]").click()
    assert [rows.nth(i).is_visible() for i in range(4)] == [True, True, False, False]

    assert problems == []
    page.close()
