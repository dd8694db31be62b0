"""Indexed drawing (unique vertices + an index buffer) gives the very pixels of unrolled corners.

``GpuScene(indexed=False)`` uploads every triangle corner as its own vertex (the layout before
indexed drawing); both are rendered with every overlay on, at MSAA and without, and must be
equal to the bit. The model's per-corner arrays are checked against a plain unrolling of the GEO.
GL is required (EGL): no skipping.
"""

from __future__ import annotations

import numpy as np
import pytest

from madview.model import SceneData
from madview.render.camera import framed_camera
from madview.render.context import create_context
from madview.render.renderer import Renderer, RenderOptions
from madview.render.scene import GpuScene
from madview.resources import assets_dir
from madview.scenario import Scenario, frames
from madview.ship import load_ship

SHIPS = ["Kestrel", "Halberd", "Bastion", "Lantern"]
SIZE = (320, 180)


@pytest.fixture(scope="module")
def ctx():
    c = create_context("egl")
    yield c
    c.release()


def _ship(name):
    return load_ship(assets_dir() / "ships" / "R1" / f"{name}.shp")


@pytest.mark.parametrize("name", SHIPS)
@pytest.mark.parametrize("samples", [0, 4])
def test_indexed_pixels_equal_unrolled(ctx, name, samples):
    ship = _ship(name)
    sd = SceneData.from_ship(ship)
    anim = ship.mad.animations[0].name if ship.mad is not None and ship.mad.animations else None
    world = frames(ship, Scenario(anim=anim), [0.3])[0].pose.world
    bounds = sd.bounds(world[None])
    cam = framed_camera(*bounds, aspect=SIZE[0] / SIZE[1])
    r = Renderer(ctx, SIZE, samples=samples)
    a, b = GpuScene(ctx, sd, indexed=True), GpuScene(ctx, sd, indexed=False)
    try:
        assert a.unique_vertex_count < b.unique_vertex_count == sd.vertex_count
        for opts in (
            RenderOptions(),
            RenderOptions(wireframe=True, normals=True, pivots=True),
            RenderOptions(draw_mode="object"),
        ):
            ia = r.render(a, world, cam, opts, bounds=bounds)
            ib = r.render(b, world, cam, opts, bounds=bounds)
            assert ia.shape == (SIZE[1], SIZE[0], 4)
            assert (ia[..., :3].astype(int).sum(2) > 0).mean() > 0.01  # something is drawn
            assert np.array_equal(ia, ib), f"{name} {opts}: {(ia != ib).any(2).sum()} pixels differ"
    finally:
        a.release()
        b.release()
        r.release()


def _unrolled(geo_obj):
    """The GEO's corners in file order: positions (3 per triangle) and UVs, by plain Python indexing."""
    v = geo_obj.vertices["pos"]
    pos = np.array([v[i] for tri in geo_obj.polygons["v"] for i in tri], np.float32)
    uv = np.asarray(geo_obj.polygons["uv"], np.float32).reshape(-1, 2)
    return pos, uv


@pytest.mark.parametrize("name", SHIPS)
def test_indexed_model_unrolls_to_the_geo_corners(name):
    ship = _ship(name)
    sd = SceneData.from_ship(ship)
    geo = ship.geo
    by_name = {o.name: o for o in geo.objects}
    for o, oname in enumerate(sd.object_names):
        meshes = [m for m in sd.meshes if m.object == o]
        if not meshes:
            continue
        g = by_name[oname]
        pos, uv = _unrolled(g)
        mat = np.asarray(g.polygons["material"])
        for m in meshes:
            sel = np.repeat(mat == m.material, 3)
            assert m.indices.max() < m.n_vertices <= m.count
            assert len(np.unique(m.indices)) == m.n_vertices  # every vertex is used
            assert np.array_equal(m.positions, pos[sel]), f"{name}/{oname}: positions"
            assert np.array_equal(m.uvs, uv[sel]), f"{name}/{oname}: uvs"
            assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
