"""The viewer writes object names beside their pivots when pivots are shown (under Xvfb)."""

from __future__ import annotations

import numpy as np
from PIL import Image

from madview.render.renderer import Renderer


def _shot(app, path):
    app.run(max_frames=3, screenshot=path)
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def test_pivot_labels_drawn_at_projected_pivots(make_app, tiny_ship, tmp_path):
    app = make_app(tiny_ship, size=(900, 540))
    app.state.select_object("Wing_R")
    app.set_display("pivots", False)
    off = _shot(app, tmp_path / "off.png")
    assert app.label_positions() == [] and app.panel.labels_drawn == []

    app.set_display("pivots", True)
    on = _shot(app, tmp_path / "on.png")
    labels = app.label_positions()
    assert sorted(n for n, _x, _y in labels) == ["Body", "Wing_L", "Wing_R"]

    # the same positions as the renderer's own projection, for a renderer the scene's size
    size = app.scene_size()
    r = Renderer(app.ctx, size, samples=0)
    try:
        px, vis = r.project(app.world_matrices()[:, :3, 3], app.camera)
    finally:
        r.release()
    names = app.gpu.scene.object_names
    want = [(n, float(x), float(y)) for n, (x, y), v in zip(names, px, vis, strict=True) if v]
    assert [n for n, _x, _y in labels] == [n for n, _x, _y in want]
    assert np.allclose([(x, y) for _n, x, y in labels], [(x, y) for _n, x, y in want], atol=1e-3)
    assert [n for n, _x, _y in app.panel.labels_drawn] == [n for n, _x, _y in labels]

    # the scene (left of the panel; below the frame-time overlay, whose numbers change) differs,
    # near the pivots only: the marker and the name to its right
    diff = np.abs(on - off).max(axis=2) > 24
    diff[:, int(app.panel.rect[0]) :] = False  # the panel's own checkbox changed
    diff[:60, :260] = False  # the frame-time overlay
    assert diff.any()
    ys, xs = np.nonzero(diff)
    near = np.zeros(len(xs), bool)
    for name, x, y in labels:
        near |= (xs >= x - 30) & (xs <= x + 30 + 9 * len(name)) & (np.abs(ys - y) <= 30)
    assert near.all(), f"{(~near).sum()} pixels changed away from every pivot"
    # the selected object's name is highlighted (amber: red and green well above blue)
    name, x, y = next(lab for lab in app.panel.labels_drawn if lab[0] == "Wing_R")

    def amber(img):
        box = img[int(y) : int(y) + 14, int(x) : int(x) + 8 * len(name)]
        return int(((box[..., 0] > 200) & (box[..., 1] > 150) & (box[..., 2] < 140)).sum())

    assert amber(on) >= amber(off) + 5
