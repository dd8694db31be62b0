"""The camera's look-at and projection matrices come from pyrr (madview.render.camera): they must
be the matrices madview's own formulas gave (written out here), for every kind of camera."""

from __future__ import annotations

import math

import numpy as np
import pytest

from madview.render.camera import FORWARD, RIGHT, UP, OrbitCamera, look_at, perspective


def _look_at_formula(eye, target, up):
    """The look-at madview computed before pyrr: rows side, up, -forward; column vectors."""
    eye, target, up = (np.asarray(a, np.float64) for a in (eye, target, up))
    f = target - eye
    fl = np.linalg.norm(f)
    f = f / fl if fl > 0 else -FORWARD
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:
        s = np.cross(f, FORWARD if abs(f @ FORWARD) < 0.9 else RIGHT)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m.astype(np.float32)


def _perspective_formula(fov_y_deg, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m.astype(np.float32)


def _cameras(n, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (
            OrbitCamera(
                azimuth=rng.uniform(-180, 180),
                elevation=rng.uniform(-89, 89),
                distance=10 ** rng.uniform(-2, 5),
                target=rng.normal(size=3) * 10 ** rng.uniform(-2, 4),
                fov_y=rng.uniform(5, 120),
                radius=10 ** rng.uniform(-3, 4),
            ),
            rng.uniform(0.2, 4),
        )


def _close(a, b):
    """Equal to float32 rounding, relative to the matrix's size."""
    assert a.dtype == np.float32 and a.shape == (4, 4)
    tol = 4 * np.finfo(np.float32).eps * max(1.0, float(np.abs(b).max()))
    return float(np.abs(a.astype(np.float64) - b.astype(np.float64)).max()) <= tol


def test_orbit_cameras_get_the_same_matrices_as_the_formulas():
    identical = 0
    for cam, aspect in _cameras(3000):
        v, v0 = cam.view_matrix(), _look_at_formula(cam.eye(), cam.target, UP)
        near, far = cam.clip_planes()
        p, p0 = cam.projection_matrix(aspect), _perspective_formula(cam.fov_y, aspect, near, far)
        assert _close(v, v0) and _close(p, p0), (cam, aspect)
        assert np.allclose(cam.view_projection(aspect), p0 @ v0, rtol=1e-5, atol=1e-5 * np.abs(p0 @ v0).max())
        identical += np.array_equal(v, v0) and np.array_equal(p, p0)
    assert identical >= 2900  # nearly all to the bit (float64 inside, float32 out)


@pytest.mark.parametrize(
    "eye, target, up",
    [
        ((0, 0, 5), (0, 0, 0), UP),  # the default axes
        ((3, 0, 0), (0, 0, 0), UP),  # straight down the up axis
        ((-3, 0, 0), (0, 0, 0), UP),  # straight up it
        ((0, 0, 4), (0, 0, 4), UP),  # the eye on the target
        ((1, 2, 3), (4, -5, 6), (0, 0, 1)),  # any up
        ((0, 0, 0), (0, 0, -7), FORWARD),  # along the given up, which is forward
    ],
)
def test_degenerate_and_axis_aligned_look_ats(eye, target, up):
    m = look_at(eye, target, up)
    assert np.isfinite(m).all() and _close(m, _look_at_formula(eye, target, up))
    r = m[:3, :3].astype(np.float64)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-6) and np.linalg.det(r) == pytest.approx(1.0, abs=1e-6)


def test_projection_maps_the_clip_planes_to_opengl_depth():
    p = perspective(40.0, 1.5, 2.0, 50.0).astype(np.float64)
    for z, ndc in ((-2.0, -1.0), (-50.0, 1.0)):
        c = p @ [0.0, 0.0, z, 1.0]
        assert c[2] / c[3] == pytest.approx(ndc)
    assert p[0, 0] * 1.5 == pytest.approx(p[1, 1]) and p[1, 1] == pytest.approx(
        1 / math.tan(math.radians(20))
    )
