"""The renderer on a synthetic ship (a cube hierarchy, two materials, one textured), headless on EGL.

The ship is a real ``GeoFile`` (madview.formats.geo), written and read back: a hull along +z
(the nose), a turret with a barrel on top (+x), a textured two-sided wing on each side (±y).

These tests FAIL (not skip) when no EGL context can be made, unless ``MADVIEW_ALLOW_NO_GL=1``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

from madview.commands._options import parse_camera, parse_team_colors  # noqa: E402
from madview.errors import MadviewError, RenderError, UsageError  # noqa: E402
from madview.formats import geo as geo_fmt  # noqa: E402
from madview.model import SceneData, world_from_local  # noqa: E402
from madview.qa.imagecompare import (  # noqa: E402
    DEFAULT_TOLERANCE,
    ImageMismatch,
    Tolerance,
    check_baseline,
    compare_images,
    load_image,
)
from madview.render.camera import OrbitCamera  # noqa: E402
from madview.render.capture import (  # noqa: E402
    frame_paths,
    open_writer,
    output_kind,
    progress_bar,
    render_frames,
    write_png,
)
from madview.render.context import create_context  # noqa: E402
from madview.render.renderer import Renderer, RenderOptions  # noqa: E402
from madview.render.scene import GpuScene  # noqa: E402
from madview.safefile import OutputExistsError  # noqa: E402

ALLOW_NO_GL = os.environ.get("MADVIEW_ALLOW_NO_GL") == "1"
BASELINES = ROOT / "tests" / "baselines"
SIZE = (640, 360)

# ----------------------------------------------------------------------------- the synthetic ship


def box_mesh(lo, hi, material, taper=None):
    """A box as (vertices, normals, polygons, n_face_normals); faces CCW from outside.
    ``taper`` shrinks the +z face towards its centre (a nose)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    pos = lo + corners * (hi - lo)
    if taper is not None:
        c = (lo + hi) / 2
        front = corners[:, 2] == 1
        pos[front, :2] = c[:2] + (pos[front, :2] - c[:2]) * taper

    def idx(x, y, z):
        return x * 4 + y * 2 + z

    quads = [
        [idx(1, 0, 0), idx(1, 1, 0), idx(1, 1, 1), idx(1, 0, 1)],  # +x
        [idx(0, 0, 0), idx(0, 0, 1), idx(0, 1, 1), idx(0, 1, 0)],  # -x
        [idx(0, 1, 0), idx(0, 1, 1), idx(1, 1, 1), idx(1, 1, 0)],  # +y
        [idx(0, 0, 0), idx(1, 0, 0), idx(1, 0, 1), idx(0, 0, 1)],  # -y
        [idx(0, 0, 1), idx(1, 0, 1), idx(1, 1, 1), idx(0, 1, 1)],  # +z
        [idx(0, 0, 0), idx(0, 1, 0), idx(1, 1, 0), idx(1, 0, 0)],  # -z
    ]
    polys = np.zeros(12, geo_fmt.POLYGON_DTYPE)
    fn = []
    for qi, q in enumerate(quads):
        a, b, c = pos[q[0]], pos[q[1]], pos[q[2]]
        n = np.cross(b - a, c - a)
        fn.append(n / np.linalg.norm(n))
        for k, (tri, uv) in enumerate(
            (((q[0], q[1], q[2]), ((0, 0), (1, 0), (1, 1))), ((q[0], q[2], q[3]), ((0, 0), (1, 1), (0, 1))))
        ):
            p = polys[2 * qi + k]
            p["v"], p["uv"], p["face_normal"], p["material"] = tri, uv, qi, material
    vn = pos - (lo + hi) / 2
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    normals = np.zeros(6 + 8, geo_fmt.NORMAL_DTYPE)
    normals["n"] = np.concatenate([fn, vn])
    verts = np.zeros(8, geo_fmt.VERTEX_DTYPE)
    verts["pos"] = pos
    verts["normal"] = 6 + np.arange(8)  # index into normals, already offset by nFaceNormals
    return verts, normals, polys, 6


def translate(x, y, z):
    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = (x, y, z)
    return m


def rot_x(deg):
    """Rotation about the up axis (+x): a yaw in the ship's frame."""
    a = np.radians(deg)
    m = np.eye(4, dtype=np.float32)
    m[1, 1] = m[2, 2] = np.cos(a)
    m[1, 2], m[2, 1] = -np.sin(a), np.sin(a)
    return m


def obj(name, mesh, local, parent=-1, child=-1, sibling=-1):
    v, n, p, nf = mesh
    return geo_fmt.GeoObject(
        name=name,
        vertices=v,
        normals=n,
        n_face_normals=nf,
        polygons=p,
        local_matrix=local,
        parent=parent,
        child=child,
        sibling=sibling,
    )


def synthetic_geo(roundtrip: bool = True) -> geo_fmt.GeoFile:
    objects = [
        obj("Hull", box_mesh((-4, -5, -20), (4, 5, 14), 0), np.eye(4), child=1),
        obj(
            "Nose", box_mesh((-3, -4, 0), (3, 4, 10), 0, taper=0.25), translate(0, 0, 14), parent=0, sibling=2
        ),
        obj(
            "Turret",
            box_mesh((0, -2.5, -3), (3, 2.5, 3), 2),
            translate(4, 0, -6),
            parent=0,
            sibling=4,
            child=3,
        ),
        obj("Barrel", box_mesh((-0.6, -0.6, 0), (0.6, 0.6, 8), 2), translate(1.5, 0, 2), parent=2),
        obj("LeftWing", box_mesh((-1, -16, -8), (1, 0, 4), 1), translate(0, -5, -6), parent=0, sibling=5),
        obj("RightWing", box_mesh((-1, 0, -8), (1, 16, 4), 1), translate(0, 5, -6), parent=0),
    ]
    materials = [
        geo_fmt.GeoMaterial(
            "Hull", (90, 90, 100, 255), (170, 170, 185, 255), (200, 200, 200, 255), 1.0, None, 0
        ),
        geo_fmt.GeoMaterial(
            "Wing", (120, 120, 120, 255), (230, 230, 230, 255), (60, 60, 60, 255), 1.0, "WINGTEX", 8 | 16 | 32
        ),
        geo_fmt.GeoMaterial(
            "Turret", (70, 60, 50, 255), (200, 150, 90, 255), (120, 120, 120, 255), 1.0, None, 2
        ),
    ]
    g = geo_fmt.GeoFile(objects=objects, materials=materials, name="Synth")
    return geo_fmt.read(geo_fmt.write(g)) if roundtrip else g


def wing_texture(size=64):
    y, x = np.mgrid[0:size, 0:size]
    checker = ((x // 8 + y // 8) % 2).astype(bool)
    rgba = np.zeros((size, size, 4), np.uint8)
    rgba[..., :3] = np.where(checker[..., None], 220, 120)
    rgba[..., 3] = 255
    rgba[(y >= size // 2 - 6) & (y < size // 2 + 6)] = (40, 72, 160, 255)  # the team stripe
    return rgba


def synthetic_scene(warn=None) -> SceneData:
    return SceneData.from_geo(synthetic_geo(), {"wingtex": wing_texture()}, warn=warn)


def turret_turned(scene: SceneData, deg: float) -> np.ndarray:
    local = scene.rest.copy()
    i = scene.object_names.index("Turret")
    local[i] = local[i] @ rot_x(deg)
    return world_from_local(scene.parents, local)


def render_synthetic(backend, size=SIZE, world=None, **opts) -> np.ndarray:
    """One frame of the synthetic ship (the OSMesa subprocess calls this too)."""
    ctx = create_context(backend)
    scene = synthetic_scene()
    r = Renderer(ctx, size)
    world = scene.rest_world() if world is None else world
    cam = OrbitCamera().frame_bounds(*scene.bounds(world), aspect=r.aspect)
    return r.render(GpuScene(ctx, scene), world, cam, RenderOptions(**opts))


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def ctx():
    try:
        c = create_context("egl")
    except RenderError as exc:
        if ALLOW_NO_GL:
            pytest.skip(f"no EGL: {exc} (MADVIEW_ALLOW_NO_GL=1)")
        pytest.fail(f"no EGL context: {exc}; set MADVIEW_ALLOW_NO_GL=1 to skip the GL tests")
    yield c


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene()


@pytest.fixture(scope="module")
def gpu(ctx, scene):
    g = GpuScene(ctx, scene)
    yield g
    g.release()


@pytest.fixture(scope="module")
def renderer(ctx):
    r = Renderer(ctx, SIZE, samples=4)
    yield r
    r.release()


@pytest.fixture(scope="module")
def camera(scene, renderer):
    return OrbitCamera().frame_bounds(*scene.bounds(scene.rest_world()), aspect=renderer.aspect)


# ----------------------------------------------------------------------------- scene data


def test_scene_data_from_geo(scene):
    assert scene.object_names == ["Hull", "Nose", "Turret", "Barrel", "LeftWing", "RightWing"]
    assert scene.parents.tolist() == [-1, 0, 0, 2, 0, 0]
    assert scene.triangle_count == 6 * 12
    assert sorted((m.object, m.material) for m in scene.meshes) == [
        (0, 0),
        (1, 0),
        (2, 2),
        (3, 2),
        (4, 1),
        (5, 1),
    ]
    wing = scene.materials[1]
    assert wing.textured and wing.two_sided and not wing.self_illum and not wing.translucent
    assert not scene.materials[0].textured and scene.materials[2].smooth
    assert scene.warnings == []
    # flat material: every corner of a triangle carries the face normal
    hull = next(m for m in scene.meshes if m.object == 0)
    n = hull.normals.reshape(-1, 3, 3)
    assert np.allclose(n[:, 0], n[:, 1]) and np.allclose(n[:, 0], n[:, 2])
    # smooth material: corners carry the (diagonal) vertex normals
    turret = next(m for m in scene.meshes if m.object == 2)
    assert not np.allclose(turret.normals.reshape(-1, 3, 3)[:, 0], turret.normals.reshape(-1, 3, 3)[:, 1])
    assert np.allclose(np.linalg.norm(turret.normals, axis=1), 1, atol=1e-5)
    assert (turret.object_index == 2).all()
    # world bounds of the rest pose: the nose reaches z = 24, the turret top x = 7, wings y = ±21
    lo, hi = scene.bounds(scene.rest_world())
    assert np.allclose(hi, [7, 21, 24]) and np.allclose(lo, [-4, -21, -20])


def test_parse_team_colors():
    assert parse_team_colors("#c0c0c8,2848a0") == ((192, 192, 200), (40, 72, 160))
    assert parse_team_colors("fff, 000") == ((255, 255, 255), (0, 0, 0))
    for bad in ("c0c0c8", "c0c0c8,zzzzzz", "1,2,3"):
        with pytest.raises(UsageError):
            parse_team_colors(bad)


def test_gpu_scene_one_buffer_one_draw_per_material(gpu, scene):
    assert gpu.vertex_count == scene.vertex_count
    # indexed: one index buffer for the whole ship, one position per unique vertex
    assert gpu.ibo.size == scene.vertex_count * 4
    assert (
        gpu.vbo.size == scene.unique_vertex_count * 12
        and gpu.unique_vertex_count == scene.unique_vertex_count
    )
    assert [m for m, _, _ in gpu.material_ranges] == [0, 1, 2]
    assert gpu.draw_calls_per_material == 3 and gpu.draw_calls_per_object == 6
    # ranges tile the index buffer
    first = 0
    for _, f, c in gpu.material_ranges:
        assert f == first
        first += c
    assert first == gpu.vertex_count


# ----------------------------------------------------------------------------- rendering


def test_render_is_deterministic(ctx, gpu, renderer, camera, scene, tmp_path):
    world = scene.rest_world()
    a = renderer.render(gpu, world, camera)
    b = renderer.render(gpu, world, camera)
    assert a.shape == (SIZE[1], SIZE[0], 4) and a.dtype == np.uint8
    assert a.tobytes() == b.tobytes()
    # and a fresh renderer + scene on the same context draws the same bytes
    r2 = Renderer(ctx, SIZE)
    c = r2.render(GpuScene(ctx, scene), world, camera)
    assert c.tobytes() == a.tobytes()
    # PNG files are byte-identical too (no timestamps)
    p1, p2 = write_png(tmp_path / "a.png", a), write_png(tmp_path / "b.png", b)
    assert p1.read_bytes() == p2.read_bytes()
    assert ctx.error == "GL_NO_ERROR"


def test_render_matches_baseline(gpu, renderer, camera, scene):
    img = renderer.render(gpu, scene.rest_world(), camera, RenderOptions(pivots=True))
    check_baseline(img, BASELINES / "render_synthetic_threequarter.png")


def test_different_matrices_give_different_images(gpu, renderer, camera, scene):
    a = renderer.render(gpu, scene.rest_world(), camera)
    b = renderer.render(gpu, turret_turned(scene, 20), camera)
    assert not compare_images(a, b).ok
    # the default tolerance catches a 1 degree turn of the (small) turret, not a re-render
    c = renderer.render(gpu, turret_turned(scene, 1), camera)
    assert not compare_images(a, c).ok
    assert compare_images(a, renderer.render(gpu, turret_turned(scene, 0), camera)).ok


def test_orientation_nose_forward_up_is_x(gpu, renderer, scene):
    """From the ship's right (azimuth 90) the nose (+z) is on the right and the turret (+x) on top."""
    world = scene.rest_world()
    cam = OrbitCamera(azimuth=90, elevation=0).frame_bounds(*scene.bounds(world), aspect=renderer.aspect)
    img = renderer.render(gpu, world, cam, RenderOptions(grid=False, axes=False))
    bg = np.array([int(round(c * 255)) for c in RenderOptions().background[:3]])
    mask = np.abs(img[..., :3].astype(int) - bg).max(axis=2) > 10
    ys, xs = np.nonzero(mask)
    (nose_px, tail_px, top_px), _ = renderer.project(
        np.array([[0, 0, 23.5], [0, 0, -19.5], [6.5, 0, -6]]), cam
    )
    assert nose_px[0] > tail_px[0] and top_px[1] < nose_px[1]
    for px in (nose_px, tail_px, top_px):
        assert mask[int(px[1]), int(px[0])], f"nothing drawn at {px}"
    # the silhouette spans from tail to nose, with the turret above
    assert xs.min() < tail_px[0] + 8 and xs.max() > nose_px[0] - 8 and ys.min() < top_px[1] + 8


def test_default_camera_is_three_quarter_front_left_above():
    cam = OrbitCamera()
    eye = cam.eye()
    assert eye[2] > 0 and eye[1] < 0 and eye[0] > 0  # in front (+z), on the port side (-y), above (+x)


def test_frame_bounds_fits_any_pose(scene, renderer):
    for deg in (0, 45, 90):
        world = turret_turned(scene, deg)
        lo, hi = scene.bounds(world)
        for az, el in ((-35, 25), (0, 0), (90, 10), (180, -30), (60, 85)):
            cam = OrbitCamera(azimuth=az, elevation=el).frame_bounds(lo, hi, aspect=renderer.aspect)
            corners = np.array(
                [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
            )
            px, vis = renderer.project(corners, cam)
            assert vis.all(), (deg, az, el)
            # snug: the box fills most of the view in one direction
            span = (px.max(0) - px.min(0)) / np.array(SIZE)
            assert span.max() > 0.8, (deg, az, el, span)


def test_parse_camera():
    assert parse_camera("-35,25") == (-35.0, 25.0, None)
    assert parse_camera(" 0 , 10 , 400 ") == (0.0, 10.0, 400.0)
    for bad in ("10", "a,b", "0,95", "0,0,-1", "1,2,3,4", "nan,0"):
        with pytest.raises(UsageError):
            parse_camera(bad)


def test_draw_per_object_matches_per_material(gpu, renderer, camera, scene):
    world = scene.rest_world()
    a = renderer.render(gpu, world, camera, RenderOptions(draw_mode="material"))
    calls_mat = renderer.last_draw_calls
    b = renderer.render(gpu, world, camera, RenderOptions(draw_mode="object"))
    assert a.tobytes() == b.tobytes()
    assert renderer.last_draw_calls == calls_mat + 3  # 6 batches instead of 3 materials


def test_overlay_passes(ctx, gpu, renderer, camera, scene):
    world = turret_turned(scene, 30)
    base = renderer.render(gpu, world, camera)
    for opts in (
        dict(wireframe=True),
        dict(normals=True),
        dict(pivots=True),
        dict(grid=False),
        dict(axes=False),
        dict(shaded=False, wireframe=True),
    ):
        img = renderer.render(gpu, world, camera, RenderOptions(**opts))
        assert not compare_images(img, base, Tolerance(0, 0)).ok, opts
    assert ctx.error == "GL_NO_ERROR"


def test_no_msaa_and_resize(ctx, gpu, camera, scene):
    r = Renderer(ctx, (320, 180), samples=0)
    a = r.render(gpu, scene.rest_world(), camera)
    assert a.shape == (180, 320, 4)
    r.resize((200, 100), samples=4)
    assert r.render(gpu, scene.rest_world(), camera).shape == (100, 200, 4)
    assert r.samples == 4
    with pytest.raises(RenderError):
        r.resize((0, 10))
    r.release()


def _one_triangle_scene(flags: int, flipped: bool, normal_sign: float = 1.0) -> SceneData:
    from madview.model import DrawMaterial, DrawMesh

    tri = np.array(
        [[-1, -1, 0], [-1, 1, 0], [1, 0, 0]], np.float32
    )  # facing +z (the nose), seen from in front
    if flipped:
        tri = tri[::-1].copy()
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    normal = np.tile(normal_sign * normal / np.linalg.norm(normal), (3, 1)).astype(np.float32)
    mat = DrawMaterial(name="m", diffuse=(1.0, 1.0, 1.0, 1.0), ambient=(1.0, 1.0, 1.0, 1.0), flags=flags)
    mesh = DrawMesh(object=0, material=0, positions=tri, normals=normal, uvs=np.zeros((3, 2), np.float32))
    return SceneData(
        object_names=["Tri"],
        parents=[-1],
        rest=np.eye(4, dtype=np.float32)[None],
        meshes=[mesh],
        materials=[mat],
    )


def test_one_sided_faces_are_culled_two_sided_are_not(ctx):
    """Back-face culling is on for one-sided materials, whichever way the frame is drawn
    (``render`` draws upside down for the read-back, which mirrors the winding)."""
    from madview.model import FLAG_TWO_SIDED

    r = Renderer(ctx, (96, 64), samples=0)
    bg = np.array([int(round(c * 255)) for c in RenderOptions().background[:3]])
    opts = RenderOptions(grid=False, axes=False, markers=False)
    cam = OrbitCamera(azimuth=0.0, elevation=0.0)
    seen = {}
    for flags in (0, FLAG_TWO_SIDED):
        for flipped in (False, True):
            scene = _one_triangle_scene(flags, flipped)
            gpu = GpuScene(ctx, scene)
            c = cam.frame_bounds(*scene.bounds(scene.rest_world()), aspect=r.aspect)
            up = r.render(gpu, None, c, opts)  # flip_y=True inside
            r.draw(gpu, None, c, opts)  # flip_y=False
            down = r.read()
            drawn = [int((np.abs(img[..., :3].astype(int) - bg).max(-1) > 8).sum()) for img in (up, down)]
            assert (drawn[0] > 0) == (drawn[1] > 0), (flags, flipped, drawn)
            seen[flags, flipped] = drawn[0] > 0
            gpu.release()
    r.release()
    assert seen[FLAG_TWO_SIDED, False] and seen[FLAG_TWO_SIDED, True]
    assert seen[0, False] != seen[0, True]  # exactly one winding of a one-sided face faces the camera
    assert ctx.error == "GL_NO_ERROR"


def test_two_sided_back_faces_are_lit_with_the_normal_flipped(ctx):
    """A two-sided triangle seen from behind shows the colour of its mirror (the same corners
    wound the other way, the normal flipped) seen from the front: the back faces' colour of the
    two-sided program, not the front's. Both kinds of mesh program draw in one frame."""
    from madview.model import FLAG_TWO_SIDED

    r = Renderer(ctx, (96, 64), samples=0)
    opts = RenderOptions(grid=False, axes=False, markers=False)
    cam = OrbitCamera(azimuth=0.0, elevation=0.0)

    def shot(scene):
        gpu = GpuScene(ctx, scene)
        c = cam.frame_bounds(*scene.bounds(scene.rest_world()), aspect=r.aspect)
        img = r.render(gpu, None, c, opts)[..., :3].astype(int)
        gpu.release()
        return img

    bg = np.array([int(round(c * 255)) for c in opts.background[:3]])

    def drawn(img):
        return np.abs(img - bg).max(-1) > 8

    # which winding faces this camera: the one a one-sided material shows
    facing = next(f for f in (False, True) if drawn(shot(_one_triangle_scene(0, f))).any())
    away = _one_triangle_scene(FLAG_TWO_SIDED, not facing)  # its front side turned from the camera
    back = shot(away)
    mirror = shot(_one_triangle_scene(0, facing))  # its normal towards the camera
    front_lit = shot(_one_triangle_scene(0, facing, normal_sign=-1.0))  # lit by the back's own normal
    covered = drawn(mirror)
    assert covered.sum() > 200 and (drawn(back) == covered).all()
    assert np.abs(back - mirror)[covered].max() <= 1
    assert np.abs(back - front_lit)[covered].mean() > 20  # it is not the front's lighting
    r.release()
    assert ctx.error == "GL_NO_ERROR"


def test_draw_into_part_of_a_larger_framebuffer(ctx, gpu, camera, scene):
    """``draw(framebuffer=..., size=...)`` (the viewer's straight-to-window path) gives the same
    pixels as the offscreen framebuffer, and background elsewhere."""
    r = Renderer(ctx, (160, 90), samples=0)
    world = turret_turned(scene, 20)
    cam = OrbitCamera().frame_bounds(*scene.bounds(world), aspect=r.aspect)
    r.draw(gpu, world, cam)
    small = r.read()
    big = ctx.framebuffer([ctx.renderbuffer((230, 90), 4)], ctx.depth_renderbuffer((230, 90)))
    r.draw(gpu, world, cam, framebuffer=big, size=(160, 90))
    img = np.frombuffer(big.read(components=4, alignment=1), np.uint8).reshape(90, 230, 4)[::-1]
    assert img[:, :160].tobytes() == small.tobytes()
    bg = np.array([int(round(c * 255)) for c in RenderOptions().background])
    assert (img[:, 160:].astype(int) == bg).all()
    for a in (*big.color_attachments, big.depth_attachment):
        a.release()
    big.release()
    r.release()


def test_cached_grid_and_camera_follow_changes(gpu, renderer, camera, scene):
    """The grid buffer and the camera matrices are cached between frames; a change shows, and
    going back gives the first image again."""
    world = scene.rest_world()
    lo, hi = scene.bounds(world)
    a = renderer.render(gpu, world, camera, bounds=(lo, hi))
    b = renderer.render(gpu, world, camera, bounds=(lo * 3, hi * 3))
    c = renderer.render(gpu, world, camera.orbit(15, 0), bounds=(lo, hi))
    d = renderer.render(gpu, world, camera, bounds=(lo, hi))
    assert a.tobytes() != b.tobytes() and a.tobytes() != c.tobytes()
    assert a.tobytes() == d.tobytes()


def test_wrong_matrix_count_is_a_render_error(gpu, renderer, camera):
    with pytest.raises(RenderError, match="6 objects"):
        renderer.render(gpu, np.tile(np.eye(4, dtype=np.float32), (5, 1, 1)), camera)


_OSMESA_RENDER = r"""
import sys, numpy as np
import tests.render.test_renderer_synthetic as t
img = t.render_synthetic("osmesa", world=t.turret_turned(t.synthetic_scene(), float(sys.argv[2])), pivots=True,
                         wireframe=True)
np.save(sys.argv[1], img)
"""


def test_osmesa_matches_egl(ctx, gpu, renderer, camera, scene, tmp_path):
    out = tmp_path / "osmesa.npy"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run(
        [sys.executable, "-c", _OSMESA_RENDER, str(out), "15"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    if r.returncode != 0:
        msg = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else str(r.returncode)
        if ALLOW_NO_GL:
            pytest.skip(f"OSMesa render failed: {msg}")
        pytest.fail(f"OSMesa render failed: {msg}")
    osm = np.load(out)
    egl = renderer.render(gpu, turret_turned(scene, 15), camera, RenderOptions(pivots=True, wireframe=True))
    result = compare_images(egl, osm, DEFAULT_TOLERANCE)
    print("EGL vs OSMesa:", result.summary())
    assert result.ok, result.summary()
    # measured on Mesa 22.3.6 llvmpipe: the two backends give identical pixels
    assert result.max_diff <= 2, result.summary()


# ----------------------------------------------------------------------------- bad input


def _bad_geo() -> geo_fmt.GeoFile:
    g = synthetic_geo(roundtrip=False)
    hull = g.objects[0]
    # NaN vertex (used by some hull triangles), an out-of-range index, a zero-area face,
    # a material index past the list
    hull.vertices["pos"][7] = np.nan
    hull.polygons["v"][0] = (0, 1, 200)
    hull.polygons["v"][1] = (2, 2, 3)
    hull.polygons["material"][2] = 9
    g.objects[1].polygons = np.zeros(0, geo_fmt.POLYGON_DTYPE)  # the nose: no triangles
    g.objects[3].vertices["pos"][:] = 1.0  # the barrel: every face zero-area
    g.materials[2].texture = "MISSING"
    g.materials.append(
        geo_fmt.GeoMaterial("Also", (1, 1, 1, 255), (1, 1, 1, 255), (1, 1, 1, 255), 1.0, "missing", 0)
    )
    return g


def test_degenerate_meshes_are_skipped_with_warnings(ctx, renderer, camera):
    warnings = []
    scene = SceneData.from_geo(_bad_geo(), {"WINGTEX": wing_texture()}, warn=warnings.append)
    text = "\n".join(warnings)
    assert "out-of-range vertex indices" in text and "NaN/infinite" in text and "zero area" in text
    assert "'Nose'" in text and "without triangles" in text
    assert "'Barrel': no drawable triangles" in text
    assert "default grey" in text
    # one warning per missing texture name (case-insensitive), naming the file looked for
    assert sum("texture" in w and "MISSING.lif" in w for w in warnings) == 1
    assert scene.warnings == warnings
    assert scene.objects_without_mesh().tolist() == [False, True, False, True, False, False]
    gpu = GpuScene(ctx, scene)
    img = renderer.render(gpu, scene.rest_world(), camera)
    assert img.shape == (SIZE[1], SIZE[0], 4)
    assert ctx.error == "GL_NO_ERROR"
    gpu.release()


def test_empty_and_odd_inputs_never_crash(ctx, renderer, camera):
    g = synthetic_geo(roundtrip=False)
    for o in g.objects:
        o.polygons = np.zeros(0, geo_fmt.POLYGON_DTYPE)
    warnings = []
    scene = SceneData.from_geo(g, None, warn=warnings.append)
    assert scene.triangle_count == 0 and any("no triangles in any" in w for w in warnings)
    gpu = GpuScene(ctx, scene)
    renderer.render(gpu, scene.rest_world(), camera, RenderOptions(wireframe=True, normals=True, pivots=True))
    gpu.release()
    # no objects at all
    empty = SceneData.from_geo(geo_fmt.GeoFile(objects=[], materials=[]), None)
    gpu = GpuScene(ctx, empty)
    img = renderer.render(gpu, np.zeros((0, 4, 4), np.float32), camera)
    assert img.shape == (SIZE[1], SIZE[0], 4)
    gpu.release()
    # broken texture arrays are treated as missing
    scene = SceneData.from_geo(synthetic_geo(), {"WINGTEX": np.zeros((4,), np.uint8)}, warn=warnings.append)
    assert not scene.materials[1].textured
    assert ctx.error == "GL_NO_ERROR"


def test_bare_mad_tracks_render_as_markers(ctx, renderer):
    names = ["Door", "Arm", "Gun"]
    scene = SceneData.from_objects(names)
    world = np.tile(np.eye(4, dtype=np.float32), (3, 1, 1))
    world[:, :3, 3] = [(0, 0, 0), (0, 10, 0), (5, 0, 20)]
    cam = OrbitCamera().frame_bounds(*scene.bounds(world), aspect=renderer.aspect)
    gpu = GpuScene(ctx, scene)
    img = renderer.render(gpu, world, cam, RenderOptions(pivots=True))
    marker = np.array([int(round(c * 255)) for c in RenderOptions().marker_color[:3]])
    px, vis = renderer.project(world[:, :3, 3], cam)
    assert vis.all()
    hits = np.abs(img[..., :3].astype(int) - marker).max(axis=2) < 40
    for x, y in px.astype(int):
        assert hits[max(0, y - 12) : y + 12, max(0, x - 12) : x + 12].any(), (x, y)
    gpu.release()


# ----------------------------------------------------------------------------- image comparison


def test_imagecompare_writes_diff_on_failure(gpu, renderer, camera, scene, tmp_path, monkeypatch):
    monkeypatch.delenv("MADVIEW_UPDATE_BASELINES", raising=False)
    img = renderer.render(gpu, scene.rest_world(), camera)
    baseline = tmp_path / "baselines" / "shot.png"
    with pytest.raises(ImageMismatch, match="does not exist"):
        check_baseline(img, baseline, failure_dir=tmp_path / "fail0")
    assert (tmp_path / "fail0" / "shot.actual.png").exists() and not baseline.exists()
    monkeypatch.setenv("MADVIEW_UPDATE_BASELINES", "1")
    check_baseline(img, baseline)  # regenerated on purpose
    monkeypatch.delenv("MADVIEW_UPDATE_BASELINES")
    assert check_baseline(img, baseline).ok
    # small noise below the threshold passes
    noisy = img.copy()
    noisy[::7, ::5, :3] = np.clip(noisy[::7, ::5, :3].astype(int) + 9, 0, 255).astype(np.uint8)
    assert check_baseline(noisy, baseline).ok
    # a deliberately changed patch fails and leaves actual / expected / diff images
    changed = img.copy()
    changed[100:130, 200:260, :3] = (255, 255, 0)
    fail = tmp_path / "fail"
    with pytest.raises(ImageMismatch) as err:
        check_baseline(changed, baseline, failure_dir=fail)
    assert isinstance(err.value, MadviewError) and isinstance(err.value, AssertionError)
    assert "pixels" in str(err.value) and "shot.diff.png" in str(err.value)
    diff = load_image(fail / "shot.diff.png")
    assert (load_image(fail / "shot.actual.png")[..., :3] == changed[..., :3]).all()
    assert (fail / "shot.expected.png").exists()
    magenta = (diff[..., 0] == 255) & (diff[..., 1] == 0) & (diff[..., 2] == 255)
    ys, xs = np.nonzero(magenta)
    assert ys.min() >= 100 and ys.max() < 130 and xs.min() >= 200 and xs.max() < 260
    # a different size fails too
    with pytest.raises(ImageMismatch, match="sizes differ"):
        check_baseline(img[:100], baseline, failure_dir=fail)


def test_imagecompare_metric():
    a = np.zeros((100, 100, 3), np.uint8)
    b = a.copy()
    b[0, :10] = 17  # 10 pixels over threshold 16 = 0.1 %
    r = compare_images(a, b, Tolerance(16, 0.001))
    assert r.ok and r.differing == 10 and r.max_diff == 17
    b[1, 0] = 200
    assert not compare_images(a, b, Tolerance(16, 0.001)).ok
    assert compare_images(a, b, Tolerance(200, 0)).ok


# ----------------------------------------------------------------------------- capture


def test_capture_outputs(gpu, renderer, camera, scene, tmp_path):
    img = renderer.render(gpu, scene.rest_world(), camera)
    p = write_png(tmp_path / "one.png", img)
    with pytest.raises(OutputExistsError, match="--force"):
        write_png(p, img)
    write_png(p, img, force=True)
    assert output_kind("a.png") == "png" and output_kind("f_{:04d}.png") == "sequence"
    assert (
        output_kind("f_%03d.png") == "sequence"
        and output_kind("x.GIF") == "gif"
        and output_kind("x.mp4") == "mp4"
    )
    assert frame_paths(tmp_path / "f_{:03d}.png", 2)[1].name == "f_001.png"
    for bad in ("x.jpg", "f_{}.gif", "f_{:d}{:d}.png"):
        with pytest.raises(UsageError):
            output_kind(bad)

    frames = [renderer.render(gpu, turret_turned(scene, d), camera) for d in (0, 30, 60)]
    gifs = []
    for name in ("a.gif", "b.gif"):
        with open_writer(tmp_path / name, fps=30) as w:
            for f in frames:
                w.append(f)
        gifs.append((tmp_path / name).read_bytes())
    assert gifs[0] == gifs[1]  # deterministic palette
    from PIL import Image

    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == 3 and im.size == SIZE

    with open_writer(tmp_path / "c.mp4", fps=30) as w:
        for f in frames:
            w.append(f[:-1, :-1])  # odd size: padded to even, not rescaled
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(tmp_path / "c.mp4"))
    meta = next(gen)
    assert meta["size"] == (SIZE[0], SIZE[1]) and sum(1 for _ in gen) == 3
    with pytest.raises(OutputExistsError):
        open_writer(tmp_path / "c.mp4")
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_progress_bar_only_on_a_terminal():
    # under pytest stderr is captured: not a terminal, so the bar is disabled
    with progress_bar(10) as bar:
        assert bar.disable
    with progress_bar(10, enabled=True) as bar:
        assert not bar.disable


def test_render_frames(ctx, scene, tmp_path):
    poses = np.stack([turret_turned(scene, d) for d in (0, 20, 40)])
    res = render_frames(scene, poses, tmp_path / "f_{:02d}.png", size=(160, 90), backend=ctx)
    assert [p.name for p in res.paths] == ["f_00.png", "f_01.png", "f_02.png"] and res.frames == 3
    assert len(res.frame_ms) == 3
    imgs = [load_image(p) for p in res.paths]
    assert imgs[0].shape == (90, 160, 4) and not compare_images(imgs[0], imgs[2]).ok
    with pytest.raises(OutputExistsError):
        render_frames(scene, poses, tmp_path / "f_{:02d}.png", size=(160, 90), backend=ctx)
    res = render_frames(scene, iter(poses), tmp_path / "clip.gif", size=(160, 90), backend=ctx, fps=15)
    assert res.paths == [tmp_path / "clip.gif"]
    # a single .png takes one frame
    with pytest.raises(UsageError):
        render_frames(scene, poses, tmp_path / "one.png", size=(160, 90), backend=ctx)
    res = render_frames(
        scene, None, tmp_path / "rest.png", size=(160, 90), backend=ctx, camera_angles=(90, 0, None)
    )
    assert res.paths[0].exists()
    with pytest.raises(RenderError):
        render_frames(scene, poses[:, :2], tmp_path / "bad.gif", size=(160, 90), backend=ctx)


def test_render_frames_subprocess_is_byte_identical(tmp_path):
    """The same render, run twice in fresh processes, writes byte-identical PNGs."""
    code = r"""
import sys
import tests.render.test_renderer_synthetic as t
from madview.render.capture import render_frames
s = t.synthetic_scene()
render_frames(s, t.turret_turned(s, 10)[None], sys.argv[1], size=(320, 180), backend="egl")
"""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    outs = []
    for i in range(2):
        out = tmp_path / f"run{i}.png"
        r = subprocess.run(
            [sys.executable, "-c", code, str(out)],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
        )
        assert r.returncode == 0, r.stderr[-2000:]
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
    json.dumps(len(outs[0]))
