"""Headless object-name labels (``madview render --labels``): at the projected pivots, deterministic."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from madview.cli import main
from madview.model import SceneData
from madview.render.camera import framed_camera
from madview.render.context import create_context
from madview.render.labels import anchor_labels, draw_labels, project
from madview.render.renderer import Renderer
from madview.resources import assets_dir
from madview.scenario import Scenario
from madview.ship import load_ship

SHIP = assets_dir() / "ships" / "R1" / "Halberd.shp"
SIZE = (480, 270)


def _render(tmp_path, name, *flags):
    out = tmp_path / name
    assert (
        main(
            [
                "render",
                str(SHIP),
                "-o",
                str(out),
                "--size",
                f"{SIZE[0]}x{SIZE[1]}",
                "--backend",
                "egl",
                *flags,
            ]
        )
        == 0
    )
    return out


def _pivots_px():
    """The pivots' pixels as the renderer projects them, with the camera ``madview render`` frames."""
    from madview.render.headless import _worlds

    ship = load_ship(SHIP)
    scene = SceneData.from_ship(ship)
    world = _worlds(ship, Scenario(), [0.0])
    bounds = scene.bounds(world)
    cam = framed_camera(*bounds, aspect=SIZE[0] / SIZE[1])
    ctx = create_context("egl")
    try:
        r = Renderer(ctx, SIZE, samples=0)
        px, vis = r.project(world[0][:, :3, 3], cam)
        r.release()
    finally:
        ctx.release()
    return scene.object_names, px, vis, world[0], cam


def test_labels_differ_from_pivots_only_near_the_pivots_and_repeat(tmp_path):
    plain = np.asarray(Image.open(_render(tmp_path, "pivots.png", "--pivots")).convert("RGB")).astype(int)
    a = _render(tmp_path, "a.png", "--labels")
    b = _render(tmp_path, "b.png", "--labels")
    assert a.read_bytes() == b.read_bytes()
    lab = np.asarray(Image.open(a).convert("RGB")).astype(int)
    names, px, vis, _w, _c = _pivots_px()
    assert vis.any()
    ys, xs = np.nonzero(np.abs(lab - plain).max(axis=2) > 0)
    assert len(xs) > 50, "no names were written"
    near = np.zeros(len(xs), bool)
    for n, (x, y), v in zip(names, px, vis, strict=True):
        if v:
            near |= (xs >= x - 2) & (xs <= x + 10 + 8 * len(n)) & (ys >= y - 10) & (ys <= y + 12)
    assert near.all(), f"{(~near).sum()} pixels changed away from every pivot"


def test_labels_imply_pivots(tmp_path):
    assert _render(tmp_path, "l.png", "--labels").exists()
    plain = np.asarray(Image.open(_render(tmp_path, "p.png")).convert("RGB")).astype(int)
    piv = np.asarray(Image.open(_render(tmp_path, "q.png", "--pivots")).convert("RGB")).astype(int)
    assert (plain != piv).any()


def test_anchor_labels_match_renderer_project():
    names, px, vis, world, cam = _pivots_px()
    mine, mvis = project(world[:, :3, 3], cam, SIZE)
    assert np.array_equal(mvis, vis) and np.allclose(mine[vis], px[vis])
    labels = anchor_labels(names, world, cam, SIZE)
    assert [n for n, _x, _y in labels] == [n for n, v in zip(names, vis, strict=True) if v]


def test_points_behind_or_outside_are_skipped():
    _names, _px, _vis, world, cam = _pivots_px()
    eye, target = np.asarray(cam.eye(), np.float64), np.asarray(cam.target, np.float64)
    far_side = eye + (eye - target)  # behind the camera
    w = np.repeat(np.eye(4)[None], 2, axis=0)
    w[0, :3, 3] = far_side
    w[1, :3, 3] = target + np.array([1e6, 0, 0])  # far outside the view
    assert anchor_labels(["behind", "outside"], w, cam, SIZE) == []


def test_draw_labels_is_pure_and_empty_is_a_copy():
    img = np.zeros((40, 120, 4), np.uint8)
    img[..., 3] = 255
    out = draw_labels(img, [("Name", 10.0, 20.0)])
    assert out.shape == img.shape and (out != img).any() and not img[..., :3].any()
    assert np.array_equal(out, draw_labels(img, [("Name", 10.0, 20.0)]))
    assert np.array_equal(draw_labels(img, []), img)


@pytest.mark.parametrize("labels", [False, True])
def test_headless_images_option(labels):
    from madview.render.headless import Headless

    ship = load_ship(SHIP)
    with Headless(backend="egl") as hl:
        base = hl.images(ship, Scenario(), [0.0], size=SIZE)[0]
        got = hl.images(ship, Scenario(), [0.0], size=SIZE, labels=labels)[0]
    assert np.array_equal(base, got) != labels
