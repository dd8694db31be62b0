"""Snapshot features for a mod pack: exact mode, hash-only baselines, per-backend alternates,
retries, known failures, --jobs, tight contact sheets. Small renders (96x54); these FAIL (not
skip) without a GL context."""

from __future__ import annotations

import hashlib
import importlib
import json
import subprocess
import sys

import numpy as np
import pytest

from madview.errors import MadviewError
from madview.qa import snapshot
from madview.qa.imagecompare import load_image
from madview.qa.snapshot.store import pixels_sha256

pytestmark = pytest.mark.gl  # renders (EGL or OSMesa)

sheet_mod = importlib.import_module(
    "madview.qa.snapshot.sheet"
)  # (the package exports record/compare functions)


def run_cli(*args, env=None):
    import os

    e = dict(os.environ, **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", "madview", *map(str, args)], capture_output=True, text=True, timeout=180, env=e
    )


@pytest.fixture(scope="module")
def base(pack, snap_renderer, tmp_path_factory):
    orig, _ = pack
    out = tmp_path_factory.mktemp("base") / "b"
    snapshot.record(snapshot.load_spec(orig / "spec.toml"), out, renderer=snap_renderer)
    return out


def test_pixels_sha256_is_the_hash_of_rgba_pixels():
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    rgba = np.concatenate([rgb, np.full((2, 3, 1), 255, np.uint8)], axis=2)
    assert pixels_sha256(rgb) == pixels_sha256(rgba) == hashlib.sha256(rgba.tobytes()).hexdigest()
    other = rgba.copy()
    other[1, 2, 0] ^= 1
    assert pixels_sha256(other) != pixels_sha256(rgba)


def test_manifest_holds_pixel_hashes_and_exact_compare_passes(pack, base, snap_renderer, tmp_path):
    man = json.loads((base / "manifest.json").read_text())
    for e in man["images"]:
        assert e["pixels_sha256"] == pixels_sha256(load_image(base / e["file"]))
        assert e["sha256"] == hashlib.sha256((base / e["file"]).read_bytes()).hexdigest()
    res = snapshot.compare(
        snapshot.load_spec(pack[0] / "spec.toml"), base, tmp_path / "f", renderer=snap_renderer, exact=True
    )
    assert res.ok and res.exact
    assert {r.mode for r in res.rows} == {"exact"} and all(
        r.expected_sha256 == r.pixels_sha256 for r in res.rows
    )
    assert "exact: the SHA-256" in snapshot.format_table(res)


def test_exact_fails_a_change_the_metric_lets_through_unless_asked(pack, base, snap_renderer, tmp_path):
    PACK_SPEC = (pack[0] / "spec.toml").read_text()
    # one level brighter hull: under the metric's threshold, but other pixels
    spec = snapshot.parse_spec(
        PACK_SPEC.replace('size = "96x54"', 'size = "96x54"\nteam_colors = "bfbfc5,2848a0"'),
        pack[0] / "spec.toml",
    )
    metric = snapshot.compare(spec, base, tmp_path / "m", renderer=snap_renderer)
    assert metric.ok and any(r.max_diff > 0 for r in metric.rows)
    exact = snapshot.compare(spec, base, tmp_path / "e", renderer=snap_renderer, exact=True)
    assert not exact.ok
    bad = [r for r in exact.rows if r.status == "FAIL"]
    assert bad and all("pixels differ from the recorded SHA-256" in r.message for r in bad)
    assert all(r.diff is not None and r.diff.is_file() for r in bad)  # the PNG is there: a diff is written
    fb = snapshot.compare(spec, base, tmp_path / "fb", renderer=snap_renderer, exact=True, fallback=True)
    assert fb.ok and {r.mode for r in fb.rows if r.max_diff} == {"exact+metric"}


def test_hashes_only_record_is_a_manifest_and_compares_by_hash(pack, snap_renderer, tmp_path):
    orig, mod = pack
    out = tmp_path / "h"
    res = snapshot.record(
        snapshot.load_spec(orig / "spec.toml"), out, renderer=snap_renderer, hashes_only=True
    )
    assert [p.name for p in out.iterdir()] == ["manifest.json"] and res.contact is None
    assert (out / "manifest.json").stat().st_size < 8000
    man = json.loads((out / "manifest.json").read_text())
    assert man["hashes_only"] is True and all(
        e["sha256"] is None and len(e["pixels_sha256"]) == 64 for e in man["images"]
    )
    ok = snapshot.compare(
        snapshot.load_spec(orig / "spec.toml"), out, tmp_path / "f1", renderer=snap_renderer
    )
    assert ok.ok and {r.mode for r in ok.rows} == {"exact"}
    assert any("--hashes-only were compared by the SHA-256" in n for n in ok.notes)
    bad = snapshot.compare(
        snapshot.load_spec(mod / "spec.toml"), out, tmp_path / "f2", renderer=snap_renderer
    )
    status = {r.file: r.status for r in bad.rows}
    assert status == {
        "halberd.png": "PASS",
        "kestrel-0.000s.png": "FAIL",
        "kestrel-end.png": "PASS",
        "kestrel-built.png": "FAIL",
    }
    row = next(r for r in bad.rows if r.status == "FAIL")
    assert "only the hash is stored" in row.message and row.actual.is_file() and row.diff is None
    # a missing PNG of a normal record is still MISSING, not passed by its hash
    full = tmp_path / "full"
    snapshot.record(snapshot.load_spec(orig / "spec.toml"), full, renderer=snap_renderer)
    (full / "halberd.png").unlink()
    res = snapshot.compare(
        snapshot.load_spec(orig / "spec.toml"), full, tmp_path / "f3", renderer=snap_renderer
    )
    assert [r.status for r in res.rows if r.file == "halberd.png"] == ["MISSING"]


def test_alternate_is_picked_for_its_renderer(pack, snap_renderer, tmp_path, monkeypatch):
    orig, mod = pack
    out = tmp_path / "alt"
    snapshot.record(snapshot.load_spec(orig / "spec.toml"), out, renderer=snap_renderer)
    primary = snap_renderer.renderer_string()
    with pytest.raises(MadviewError, match="recorded on this renderer"):
        snapshot.record(snapshot.load_spec(mod / "spec.toml"), out, renderer=snap_renderer, alternate=True)
    # "another driver" draws the modded wing: record its images as an alternate
    monkeypatch.setenv("MADVIEW_RENDERER_STRING", "Vendor GPU 9000/PCIe")
    res = snapshot.record(snapshot.load_spec(mod / "spec.toml"), out, renderer=snap_renderer, alternate=True)
    assert res.alternate == "Vendor GPU 9000/PCIe"
    man = json.loads((out / "manifest.json").read_text())
    assert man["gl_renderer"] == primary and set(man["alternates"]) == {"Vendor GPU 9000/PCIe"}
    alts = {e["file"]: e["alternates"]["Vendor GPU 9000/PCIe"] for e in man["images"]}
    assert alts["halberd.png"]["file"] == "halberd.png"  # same pixels: the primary's file is shared
    moved = alts["kestrel-0.000s.png"]["file"]
    assert moved.startswith("_alternates/vendor-gpu-9000-pcie-") and (out / moved).is_file()
    with pytest.raises(MadviewError, match="already has an alternate"):
        snapshot.record(snapshot.load_spec(mod / "spec.toml"), out, renderer=snap_renderer, alternate=True)
    # on that renderer the modded pack passes against the alternate, and says so
    res = snapshot.compare(
        snapshot.load_spec(mod / "spec.toml"), out, tmp_path / "f", renderer=snap_renderer, exact=True
    )
    assert res.ok and {r.baseline_renderer for r in res.rows} == {"Vendor GPU 9000/PCIe"}
    assert res.baseline_renderer == "Vendor GPU 9000/PCIe"
    assert any("alternate for Vendor GPU 9000/PCIe" in n for n in res.notes)
    # the original fails there (its wing is where the primary has it)
    res = snapshot.compare(
        snapshot.load_spec(orig / "spec.toml"), out, tmp_path / "g", renderer=snap_renderer
    )
    assert [r.file for r in res.rows if r.status == "FAIL"] == ["kestrel-0.000s.png", "kestrel-built.png"]
    # a glob key serves other builds of that driver
    man["alternates"] = {"Vendor GPU*": man["alternates"]["Vendor GPU 9000/PCIe"]}
    for e in man["images"]:
        e["alternates"] = {"Vendor GPU*": e["alternates"]["Vendor GPU 9000/PCIe"]}
    (out / "manifest.json").write_text(json.dumps(man))
    monkeypatch.setenv("MADVIEW_RENDERER_STRING", "Vendor GPU 9100")
    res = snapshot.compare(snapshot.load_spec(mod / "spec.toml"), out, tmp_path / "h", renderer=snap_renderer)
    assert res.ok and res.baseline_renderer == "Vendor GPU*"
    # on the primary's renderer the primary is used: the modded pack fails
    monkeypatch.delenv("MADVIEW_RENDERER_STRING")
    res = snapshot.compare(snapshot.load_spec(mod / "spec.toml"), out, tmp_path / "i", renderer=snap_renderer)
    assert not res.ok and {r.baseline_renderer for r in res.rows} == {"primary"}


class FlakyRenderer(snapshot.SnapshotRenderer):
    """Draws the first ``bad`` renders of the Kestrel wrong (a driver that glitches now and then)."""

    def __init__(self, headless, bad: int):
        super().__init__(headless=headless)
        self.bad = bad

    def render(self, view, framing=None):
        shots = super().render(view, framing)
        if view.name == "kestrel" and self.bad > 0:
            self.bad -= 1
            shots = [(s, t, np.zeros_like(img)) for s, t, img in shots]
        return shots


def test_retries_render_a_failing_view_again(pack, base, snap_renderer, tmp_path):
    spec = snapshot.load_spec(pack[0] / "spec.toml")
    res = snapshot.compare(spec, base, tmp_path / "f0", renderer=FlakyRenderer(snap_renderer.headless, 1))
    assert [r.status for r in res.rows if r.view == "kestrel"] == ["FAIL", "FAIL"]
    fail = tmp_path / "f1"
    res = snapshot.compare(spec, base, fail, renderer=FlakyRenderer(snap_renderer.headless, 1), retries=1)
    assert res.ok and [r.attempts for r in res.rows if r.view == "kestrel"] == [2, 2]
    assert any("kestrel passed on attempt 2 of 2 (flaky)" in n for n in res.notes)
    assert not any(fail.glob("kestrel*.png"))  # the first attempt's failure files are gone
    assert res.counts()["flaky"] == 2
    res = snapshot.compare(
        spec, base, tmp_path / "f2", renderer=FlakyRenderer(snap_renderer.headless, 3), retries=2
    )
    assert not res.ok and {r.attempts for r in res.rows if r.view == "kestrel"} == {3}
    with pytest.raises(MadviewError, match="--retries -1"):
        snapshot.compare(spec, base, tmp_path / "f3", renderer=snap_renderer, retries=-1)


def test_known_failures_report_but_do_not_fail(pack, base, snap_renderer, tmp_path):
    PACK_SPEC = (pack[0] / "spec.toml").read_text()
    spec_text = (
        'known_failures = ["kestrel-0.000s", { view = "kestrel-b*", reason = "wing rework (#12)" }]\n'
        + PACK_SPEC
    )
    (pack[1] / "known.toml").write_text(spec_text)
    spec = snapshot.load_spec(pack[1] / "known.toml")
    assert [k.pattern for k in spec.known_failures] == ["kestrel-0.000s", "kestrel-b*"]
    res = snapshot.compare(spec, base, tmp_path / "f", renderer=snap_renderer)
    assert res.ok
    known = [r for r in res.rows if r.known_failure]
    assert [(r.file, r.status) for r in known] == [
        ("kestrel-0.000s.png", "FAIL"),
        ("kestrel-built.png", "FAIL"),
    ]
    assert known[1].reason == "wing rework (#12)" and known[1].diff.is_file()
    table = snapshot.format_table(res)
    assert (
        "FAIL (known failure: wing rework (#12))" in table
        and "2 known failure(s) reported, not failed" in table
    )
    assert res.counts()["known_failures"] == 2 and res.counts()["FAIL"] == 0
    r = run_cli("snapshot", "compare", pack[1] / "known.toml", base, "--out", tmp_path / "cli")
    assert r.returncode == 0, r.stdout + r.stderr
    # the original passes them: a note says to take them off the list
    (pack[0] / "known.toml").write_text(spec_text)
    res = snapshot.compare(
        snapshot.load_spec(pack[0] / "known.toml"), base, tmp_path / "g", renderer=snap_renderer
    )
    assert any("known failure kestrel passes now" in n for n in res.notes)
    with pytest.raises(snapshot.SpecError, match=r"known_failures\[1\]: 'nothing-\*' matches no view"):
        snapshot.parse_spec('known_failures = ["nothing-*"]\n' + PACK_SPEC, pack[0] / "x.toml")
    with pytest.raises(snapshot.SpecError, match=r"known_failures\[1\]: unknown field 'why'"):
        snapshot.parse_spec(
            'known_failures = [{view = "halberd", why = "x"}]\n' + PACK_SPEC, pack[0] / "x.toml"
        )


def test_jobs_give_the_same_manifest_and_rows(pack, base, tmp_path):
    orig, mod = pack
    spec = snapshot.load_spec(orig / "spec.toml")
    out = tmp_path / "j2"
    res = snapshot.record(spec, out, jobs=2)
    assert sorted(p.name for p in res.images) == sorted(
        p.name for p in base.glob("*.png") if p.name != "contact.png"
    )
    assert (out / "manifest.json").read_bytes() == (base / "manifest.json").read_bytes()
    assert load_image(out / "contact.png").shape == load_image(base / "contact.png").shape
    one = snapshot.compare(snapshot.load_spec(mod / "spec.toml"), base, tmp_path / "f1", jobs=1)
    two = snapshot.compare(snapshot.load_spec(mod / "spec.toml"), base, tmp_path / "f2", jobs=2)
    key = [(r.file, r.status, r.differing, r.pixels_sha256) for r in one.rows]
    assert key == [(r.file, r.status, r.differing, r.pixels_sha256) for r in two.rows]
    assert [r.status for r in two.rows] == ["PASS", "FAIL", "PASS", "FAIL"]
    assert (tmp_path / "f2" / "kestrel-0.000s.diff.png").is_file()


def test_cli_options(pack, tmp_path):
    orig, _ = pack
    out = tmp_path / "h"
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", out, "--hashes-only")
    assert r.returncode == 0 and "wrote the pixel hashes of 4 image(s)" in r.stdout, r.stderr
    r = run_cli("snapshot", "compare", orig / "spec.toml", out, "--exact", "--jobs", "2", "--retries", "1")
    assert r.returncode == 0 and "all 4 image(s) match (exact" in r.stdout, r.stdout + r.stderr
    r = run_cli("snapshot", "compare", orig / "spec.toml", out, "--fallback-metric")
    assert (
        r.returncode == 2
        and r.stderr.strip()
        == "madview: --fallback-metric goes with --exact (the metric is the default comparison)"
    )
    r = run_cli("snapshot", "compare", orig / "spec.toml", out, "--jobs", "-1")
    assert r.returncode == 2 and r.stderr.strip() == "madview: --jobs -1: expected 0 (one per CPU) or more"
    r = run_cli("snapshot", "compare", orig / "spec.toml", out, "--retries", "-2")
    assert r.returncode == 2 and r.stderr.strip() == "madview: --retries -2: expected 0 or more"
    r = run_cli("snapshot", "record", orig / "spec.toml", "-o", tmp_path / "none", "--alternate")
    assert r.returncode == 2 and "no record to add an alternate to" in r.stderr


def test_contact_sheet_rows_are_as_tall_as_their_own_tiles():
    boxes, (w, h) = sheet_mod.layout([(160, 90), (64, 36), (64, 36), (32, 18), None], columns=3)
    pad, lab = sheet_mod.PAD, sheet_mod.LABEL_H
    assert h == pad + (lab + 90 + pad) + (lab + 18 + pad)  # not 2 x the tallest
    assert boxes[1] == (pad + 160 + pad, pad + lab, 64, 36)
    assert boxes[4][2:] == (32, 18)  # a missing image takes its row's size
    assert w == pad + 160 + pad + 64 + pad + 64 + pad
    img = sheet_mod.sheet(
        [
            ("a", np.zeros((90, 160, 4), np.uint8)),
            ("b", np.zeros((36, 64, 4), np.uint8)),
            ("c", None),
            ("d", np.zeros((18, 32, 4), np.uint8)),
        ],
        columns=3,
    )
    pw = pad + 160 + pad + 64 + pad + 160 + pad  # the missing image in row 1 is as big as its row's tallest
    assert img.shape[:2] == (h, pw)
    assert (img[pad + lab + 40, pad + 160 + pad + 64 + pad + 80, :3] == (48, 16, 20)).all()  # the placeholder
