"""Snapshot's ``distance`` (the level the game picks, docs/lod.md) and the fixes of issue 28
item 8 (compare --out never overwrites what it did not write) and item 14 (contact-sheet
labels, hash-only rows, ERROR rows' and every row's reproduce command). Small renders; these
FAIL (not skip) without a GL context."""

from __future__ import annotations

import importlib
import json
import shlex

import numpy as np
import pytest

from madview.errors import MadviewError
from madview.qa import snapshot
from madview.qa.imagecompare import compare_images, load_image, save_image
from madview.safefile import OutputExistsError
from tests import support
from tests.lod.lodship import POINT, make_lod_ship

pytestmark = pytest.mark.gl

sheet_mod = importlib.import_module("madview.qa.snapshot.sheet")

SPEC = """
[defaults]
size = "96x54"
distance = 29.9

[[view]]
name = "near"
ship = "R1/Kestrel.shp"
anim = "Wings_Open"
time = 0.75

[[view]]
name = "past-switch"
ship = "R1/Kestrel.shp"
anim = "Wings_Open"
time = 0.75
distance = 30.1

[[view]]
name = "point"
ship = "R1/Kestrel.shp"
anim = "Wings_Open"
time = 0.75
distance = 95

[[view]]
name = "forced"
ship = "R1/Kestrel.shp"
anim = "Wings_Open"
time = 0.75
lod = 1
"""


@pytest.fixture(scope="module")
def lodpack(tmp_path_factory):
    root = tmp_path_factory.mktemp("lodpack")
    make_lod_ship(root)
    (root / "spec.toml").write_text(SPEC)
    return root


#: the same views without distance: what the item-28 tests use (they fail before their own fix)
PLAIN = "\n".join(x for x in SPEC.splitlines() if not x.startswith("distance"))
#: PLAIN with the "point" view at another time: its image differs (the wings moved)
MOVED = PLAIN.replace(
    'name = "point"\nship = "R1/Kestrel.shp"\nanim = "Wings_Open"\ntime = 0.75',
    'name = "point"\nship = "R1/Kestrel.shp"\nanim = "Wings_Open"\ntime = 0.1',
)


@pytest.fixture(scope="module")
def plain(lodpack, snap_renderer):
    out = lodpack / "plain-base"
    snapshot.record(snapshot.parse_spec(PLAIN, lodpack / "spec.toml"), out, renderer=snap_renderer)
    (lodpack / "plain.toml").write_text(PLAIN)
    (lodpack / "moved.toml").write_text(MOVED)
    return out


@pytest.fixture(scope="module")
def recorded(lodpack, snap_renderer):
    out = lodpack / "base"
    snapshot.record(snapshot.load_spec(lodpack / "spec.toml"), out, renderer=snap_renderer)
    return out


def test_spec_distance_in_a_view_and_in_the_defaults(lodpack):
    spec = snapshot.load_spec(lodpack / "spec.toml")
    by = {v.name: v for v in spec.views}
    assert by["near"].distance == 29.9 and by["near"].lod == 0  # the default's
    assert by["past-switch"].distance == 30.1
    assert (
        by["forced"].lod == 1 and by["forced"].distance is None
    )  # a view's lod wins over the default distance
    assert by["near"].framing_key()["distance"] == 29.9
    for text, msg in (
        ("distance = 0", "distance: expected a distance above 0"),
        ('distance = "far"', "distance: expected a distance above 0"),
        ("distance = 40\nlod = 1", "give lod (a level forced) or distance"),
        ('distance = 40\ncamera = "10,20,300"', "camera: with distance give azimuth,elevation only"),
    ):
        bad = f'[[view]]\nname = "v"\nship = "R1/Kestrel.shp"\n{text}\n'
        with pytest.raises(MadviewError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            snapshot.parse_spec(bad, lodpack / "bad.toml")
    with pytest.raises(MadviewError, match=r"\[defaults\]: distance: give lod"):
        snapshot.parse_spec(
            '[defaults]\nlod = 1\ndistance = 5\n[[view]]\nname = "v"\nship = "R1/Kestrel.shp"\n',
            lodpack / "bad.toml",
        )


def test_distance_views_render_the_picked_level(recorded):
    near = load_image(recorded / "near.png")
    past = load_image(recorded / "past-switch.png")
    point = load_image(recorded / "point.png")
    forced = load_image(recorded / "forced.png")
    assert compare_images(near, past).fraction > 0.1  # the fighter, then the dish
    assert int((point[..., :3] == POINT).all(axis=2).sum()) == 1  # the SubPixel stand-in
    assert int((near[..., :3] == POINT).all(axis=2).sum()) == 0
    man = json.loads((recorded / "manifest.json").read_text())
    fr = man["views"]["past-switch"]["framing"]
    assert fr["distance"] == 30.1 and fr["target"] == [0.0, 0.0, 0.0]  # at the distance, at the origin
    assert man["views"]["past-switch"]["distance"] == 30.1
    assert man["views"]["forced"]["distance"] is None
    # the picked level 1 is the level --lod 1 forces (the same mesh, the same binding); the camera differs
    assert forced.shape == past.shape


def test_a_changed_distance_makes_the_recorded_camera_stale(lodpack, recorded, snap_renderer, tmp_path):
    spec = snapshot.parse_spec(SPEC.replace("distance = 30.1", "distance = 75"), lodpack / "spec.toml")
    res = snapshot.compare(spec, recorded, tmp_path / "f", renderer=snap_renderer, views=["past-switch"])
    assert any("past-switch (its distance changed since it was recorded)" in n for n in res.notes), res.notes
    assert res.rows[0].status == "FAIL"  # the sprite, not the dish
    ok = snapshot.compare(
        snapshot.load_spec(lodpack / "spec.toml"), recorded, tmp_path / "g", renderer=snap_renderer
    )
    assert ok.ok, snapshot.format_table(ok)


def test_compare_out_does_not_overwrite_files_it_did_not_write(lodpack, plain, snap_renderer, tmp_path):
    recorded = plain
    spec = snapshot.load_spec(lodpack / "moved.toml")
    assert MOVED != PLAIN
    out = tmp_path / "fails"
    out.mkdir()
    mine = out / "point.actual.png"
    save_image(mine, np.zeros((4, 4, 4), np.uint8))
    before = mine.read_bytes()
    with pytest.raises(
        OutputExistsError, match=r"point\.actual\.png already exists; use --force to overwrite"
    ):
        snapshot.compare(spec, recorded, out, renderer=snap_renderer)
    assert mine.read_bytes() == before
    (out / "contact.png").write_bytes(b"mine")
    mine.unlink()
    with pytest.raises(OutputExistsError, match=r"contact\.png already exists"):
        snapshot.compare(spec, recorded, out, renderer=snap_renderer)
    assert (out / "contact.png").read_bytes() == b"mine"
    res = snapshot.compare(spec, recorded, out, renderer=snap_renderer, force=True)
    assert not res.ok and load_image(out / "contact.png").shape[0] > 8
    # what compare wrote itself is replaced by the next compare without --force
    again = snapshot.compare(spec, recorded, out, renderer=snap_renderer)
    assert [r.status for r in again.rows] == [r.status for r in res.rows]
    # the command line: refused, exit 2, one line; --force goes through
    (out / "failures.json").unlink()
    r = support.run_madview("snapshot", "compare", lodpack / "moved.toml", recorded, "--out", out)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "use --force to overwrite" in r.stderr, (
        r.stderr
    )
    r = support.run_madview("snapshot", "compare", lodpack / "moved.toml", recorded, "--out", out, "--force")
    assert r.returncode == 1 and "FAILED: 1 differ" in r.stdout, r.stdout + r.stderr


def test_hash_only_rows_show_no_made_up_metric(lodpack, plain, snap_renderer, tmp_path):
    spec = snapshot.load_spec(lodpack / "plain.toml").select(["near"])
    snapshot.record(spec, tmp_path / "h", renderer=snap_renderer, hashes_only=True)
    res = snapshot.compare(spec, tmp_path / "h", tmp_path / "f", renderer=snap_renderer)
    row = res.rows[0]
    assert row.status == "PASS" and row.mode == "exact"
    assert row.fraction is None and row.max_diff is None and row.differing is None
    table = snapshot.format_table(res).splitlines()
    assert "0.000%" not in table[1] and table[1].split()[2:4] == ["-", "-"], table


def test_error_rows_carry_a_render_command(lodpack, plain, snap_renderer, tmp_path):
    broken = tmp_path / "broken"
    make_lod_ship(broken)
    (broken / "R1" / "Kestrel.lod").write_text("type0 Mesh\npMeshFile0 Kestrel\\Rl0\\LOD0\\Missing.geo\n")
    spec = snapshot.parse_spec(PLAIN, broken / "spec.toml").select(["near"])
    res = snapshot.compare(spec, plain, tmp_path / "f", renderer=snap_renderer)
    row = res.rows[0]
    assert row.status == "ERROR" and "mesh not found" in row.message
    argv = shlex.split(row.command)
    assert argv[:3] == ["madview", "render", str(broken / "R1" / "Kestrel.shp")]
    assert "--time" in argv and argv[-2:] == ["-o", "near.png"]
    r = support.run_madview(*argv[1:-2], "-o", tmp_path / "near.png")
    assert r.returncode == 2 and "mesh not found" in r.stderr  # the command shows the same error


@pytest.mark.parametrize("which", ["plain", "distance"])
def test_reproduce_commands_give_the_same_picture(lodpack, request, snap_renderer, tmp_path, which):
    base = request.getfixturevalue("plain" if which == "plain" else "recorded")
    spec = snapshot.load_spec(lodpack / ("plain.toml" if which == "plain" else "spec.toml"))
    res = snapshot.compare(spec, base, tmp_path / "f", renderer=snap_renderer)
    assert res.ok
    for row in res.rows:
        argv = shlex.split(row.command)
        assert "--framing" in argv
        out = tmp_path / row.file
        argv[argv.index("-o") + 1] = str(out)
        r = support.run_madview(*argv[1:])
        assert r.returncode == 0, r.stderr
        c = compare_images(load_image(out), load_image(base / row.file))
        assert c.same_size and c.max_diff == 0, (row.file, c.summary())


def test_contact_sheet_labels_stay_over_their_own_tile():
    long = "kestrel-wings-open-damaged-0.750s  open wings (damaged)  0.750s"
    tiles = [(long, np.full((135, 240, 4), 40, np.uint8)) for _ in range(3)] + [("short", None)]
    img = sheet_mod.sheet(tiles, columns=3)
    boxes, _ = sheet_mod.layout(
        [(240, 135)] * 3 + [None], 3, [len(sheet_mod._lines(lbl, 240)) for lbl, _ in tiles]
    )
    x0, y0, w, _ = boxes[0]
    assert y0 > sheet_mod.LABEL_H  # the long label took more than one line
    bg = np.array(sheet_mod.BACKGROUND[:3])
    band = img[sheet_mod.PAD : y0, :, :3]
    for x, _, bw, _ in boxes[:2]:  # the gap after each of the first two tiles holds no text
        gap = band[:, x + bw : x + bw + sheet_mod.PAD]
        assert (gap == bg).all(), x
    text = (band[:, x0 : x0 + w] != bg).any(axis=2)
    assert text.any(axis=1).sum() > 12  # two lines' worth of rows
