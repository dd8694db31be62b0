"""``render --distance`` and ``render --lod-strip`` draw the level the game picks (docs/lod.md),
and ``render --compare`` labels its panels.

The ship (tests/lod/lodship.py) is the demo Kestrel with a .lod whose level 1 is the demo
Lantern's mesh, level 2 a TinySprite and level 3 a magenta SubPixel; level n + 1 appears beyond
d = 30, 60, 90. Images are compared with baselines in tests/baselines by the project's metric
(madview.qa.imagecompare: a pixel differs when a channel moves more than 16/255, an image fails
over 0.05 % of its pixels); a failure writes NAME.actual.png, .expected.png and .diff.png to
tests/_failures/. GL is required: no skipping.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from madview.qa.imagecompare import check_baseline, compare_images, load_image
from tests.lod.lodship import POINT, make_lod_ship

pytestmark = pytest.mark.gl

BASELINES = Path(__file__).resolve().parent.parent / "baselines"
SIZE = "160x90"


@pytest.fixture(scope="module")
def ship(tmp_path_factory):
    return make_lod_ship(tmp_path_factory.mktemp("lodship"))


def render(cli, ship, out, *more):
    rc, stdout, stderr = cli(
        "render", ship, "--anim", "Wings_Open", "--time", "0.75", "--size", SIZE, "-o", out, *more
    )
    assert rc == 0, stderr
    return stdout, load_image(out)


def _point_pixels(img: np.ndarray) -> int:
    """Pixels exactly in the .lod's pointColor (nothing else in the scene has it)."""
    return int((img[..., :3] == POINT).all(axis=2).sum())


def test_distance_picks_the_level_on_both_sides_of_the_first_switch(madview_cli, ship, tmp_path):
    near, img0 = render(madview_cli, ship, tmp_path / "near.png", "--distance", "29.9")
    far, img1 = render(madview_cli, ship, tmp_path / "far.png", "--distance", "30.1")
    assert near.splitlines()[0] == (
        "LOD 0 (d = 29.9 ≤ √(bOff0 · 0.6) = 30): a mesh level (Kestrel\\Rl0\\LOD0\\Kestrel.geo)"
    )
    assert far.splitlines()[0] == (
        "LOD 1 (d = 30.1 > √(bOff0 · 0.6) = 30): a mesh level (Kestrel\\Rl0\\LOD1\\Lantern.geo)"
    )
    # the camera moved 0.2 units; the mesh changed from the fighter to the dish: most of the
    # ship's pixels differ, and each matches the picture of its own mesh
    c = compare_images(img0, img1)
    assert c.fraction > 0.1, c.summary()
    check_baseline(img0, BASELINES / "lod_distance_29.9_lod0.png")
    check_baseline(img1, BASELINES / "lod_distance_30.1_lod1.png")
    assert _point_pixels(img0) == _point_pixels(img1) == 0


def test_distance_with_a_scale_moves_the_switch(madview_cli, ship, tmp_path):
    # at scale 1.0 level 1 appears beyond √bOff0 = 30/√0.6 ≈ 38.7
    out, _ = render(madview_cli, ship, tmp_path / "s.png", "--distance", "30.1", "--lod-scale", "1")
    assert out.startswith("LOD 0 (d = 30.1 ≤ √(bOff0 · 1) = 38.73)")


def test_non_mesh_levels_are_drawn_as_the_games_stand_in(madview_cli, ship, tmp_path):
    out, sprite = render(madview_cli, ship, tmp_path / "sprite.png", "--distance", "75")
    assert out.splitlines()[0].startswith("LOD 2 (d = 75 > √(bOff1 · 0.6) = 60): a TinySprite level")
    out, point = render(madview_cli, ship, tmp_path / "point.png", "--distance", "95")
    assert out.splitlines()[0].startswith("LOD 3 (d = 95 > √(bOff2 · 0.6) = 90): a SubPixel level")
    assert _point_pixels(sprite) == 9  # a 3x3 sprite at the ship's origin
    assert _point_pixels(point) == 1  # one pixel
    ys, xs = np.nonzero((point[..., :3] == POINT).all(axis=2))
    assert (int(xs[0]), int(ys[0])) in ((79, 44), (80, 45), (79, 45), (80, 44))  # the origin: the centre
    # labelled (light text at the top left), and no part of the ship is drawn
    for img in (sprite, point):
        assert (img[:26, :100, :3] >= 220).all(axis=2).sum() > 40
    check_baseline(sprite, BASELINES / "lod_distance_75_tinysprite.png")
    check_baseline(point, BASELINES / "lod_distance_95_subpixel.png")


def test_lod_strip_has_a_captioned_panel_per_level(madview_cli, ship, tmp_path):
    out, img = render(madview_cli, ship, tmp_path / "strip.png", "--lod-strip")
    lines = out.splitlines()
    assert lines[:4] == [
        "LOD 0 Mesh · d 0..30 · still: none",
        "LOD 1 Mesh · d 28.46..60 · still: Wing(1), Wing(2)",
        "LOD 2 TinySprite · d 56.92..90 · no animation: a tiny sprite (3x3 pixels here) in pointColor",
        "LOD 3 SubPixel · d 85.38..inf · no animation: a one-pixel point in pointColor",
    ]
    assert lines[4].endswith("4 level(s) side by side at scale 0.6, 646x150")
    assert img.shape[:2] == (150, 4 * 160 + 3 * 2)
    # each panel has its caption band under the 90-pixel render, with text in it
    for k in range(4):
        band = img[92:, k * 162 : k * 162 + 160, :3]
        assert (band >= 200).all(axis=2).sum() > 30, k
    # the mesh panels differ (the fighter, the dish); the stand-ins are a sprite and a point
    assert not compare_images(img[:90, :160], img[:90, 162:322]).ok
    assert _point_pixels(img[:90, 324:484]) == 9 and _point_pixels(img[:90, 486:646]) == 1
    check_baseline(img, BASELINES / "lod_strip.png")


def test_distance_and_strip_refuse_what_they_do_not_go_with(madview_cli, ship, tmp_path):
    o = tmp_path / "x.png"
    for args, msg in (
        (
            ["--distance", "40", "--lod", "1"],
            "--distance: the level comes from the distance; --lod 1 forces one",
        ),
        (["--lod-strip", "--lod", "0"], "--lod-strip: it shows every level; --lod 0 forces one"),
        (["--lod-scale", "1"], "--lod-scale: only with --distance or --lod-strip"),
        (["--distance", "40", "--lod-strip"], "--distance and --lod-strip: give one"),
        (["--distance", "0"], "--distance 0: expected a distance above 0"),
        (["--distance", "40", "--camera", "10,20,5"], "--distance: give --camera AZ,EL only"),
        (["--lod-strip", "--compare", ship], "--lod-strip: not with --compare"),
        (["--framing", "{}"], "--framing: bounds: expected"),
    ):
        rc, _, err = madview_cli("render", ship, "-o", o, *args)
        assert rc == 2 and msg in err, (args, err)
    assert not o.exists()
    rc, _, err = madview_cli("render", ship, "--lod-strip", "-o", tmp_path / "x.gif")
    assert rc == 2 and "writes one image; give a .png name" in err


def test_compare_panels_are_labelled_a_and_b(madview_cli, tmp_path):
    from madview.resources import assets_dir

    r1 = assets_dir() / "ships" / "R1"
    out = tmp_path / "ab.png"
    rc, _, err = madview_cli(
        "render",
        r1 / "Kestrel.shp",
        "--compare",
        r1 / "Lantern.shp",
        "--diff",
        "--size",
        "200x100",
        "-o",
        out,
    )
    assert rc == 0, err
    img = load_image(out)
    assert img.shape[:2] == (100, 600)
    for k in range(3):  # text (light pixels) in each panel's top-left corner, where the backdrop is dark
        corner = img[:16, k * 200 : k * 200 + 120, :3]
        assert (corner >= 220).all(axis=2).sum() > 30, k
