"""glTF's transform math (madview.gltfmath), which export and import share: matrix <-> TRS."""

from __future__ import annotations

import numpy as np
import pytest

from madview.export.gltf import GAME_TO_GLTF, ROOT_ROTATION
from madview.gltfmath import SHEAR_TOL, decompose, quat_from_matrix, quat_to_matrix, trs_matrix


def _random_trs(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    s = rng.uniform(0.2, 3, (n, 3))
    s[:, 0] *= rng.choice([1, -1], n)  # some mirror
    return rng.normal(size=(n, 3)) * 100, q, s


def test_quaternion_round_trip():
    rng = np.random.default_rng(7)
    _, q, _ = _random_trs(rng, 500)
    r = quat_to_matrix(q)
    assert np.allclose(np.einsum("nki,nkj->nij", r, r), np.eye(3), atol=1e-12)
    q2 = quat_from_matrix(r)
    assert (q2[:, 3] >= 0).all() and np.allclose(np.linalg.norm(q2, axis=1), 1)
    assert np.allclose(np.abs(np.sum(q * q2, axis=1)), 1, atol=1e-12)  # the same rotation (q or -q)
    assert np.allclose(quat_to_matrix(q2), r, atol=1e-12)
    # each of Shepperd's four branches: rotations by 180 degrees about x, y and z, and none
    for axis in range(3):
        flip = np.diag([-1.0, -1.0, -1.0])
        flip[axis, axis] = 1.0
        assert np.allclose(quat_to_matrix(quat_from_matrix(flip)), flip)
    assert np.allclose(quat_from_matrix(np.eye(3)), [0, 0, 0, 1])


def test_matrix_trs_round_trip_batched():
    rng = np.random.default_rng(11)
    t, q, s = _random_trs(rng, 300)
    m = trs_matrix(t, q, s)
    d = decompose(m)
    assert d.translation.shape == (300, 3) and d.rotation.shape == (300, 4) and d.shear.shape == (300,)
    assert (d.shear == 0).all() and (d.error < 1e-9).all()
    assert np.allclose(d.matrix(), m, atol=1e-9)
    assert np.allclose(d.translation, t) and np.allclose(d.scale, s)
    assert np.allclose(np.abs(np.sum(d.rotation * q, axis=1)), 1)
    # any leading shape, and one matrix on its own
    d2 = decompose(m.reshape(3, 100, 4, 4))
    assert d2.rotation.shape == (3, 100, 4) and np.allclose(d2.rotation.reshape(300, 4), d.rotation)
    one = decompose(m[5])
    assert one.translation.shape == (3,) and float(one.error) < 1e-9
    assert np.allclose(one.matrix(), m[5])
    assert decompose(np.zeros((0, 4, 4))).rotation.shape == (0, 4)


def test_shear_is_measured_and_dropped_to_the_nearest_rotation():
    m = np.eye(4)
    m[0, 1] = 0.3
    d = decompose(m)
    assert d.shear > 0.1 and d.error > 0.01
    r = quat_to_matrix(d.rotation)
    assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    # below the tolerance it is not shear
    m[0, 1] = SHEAR_TOL / 10
    assert decompose(m).shear == 0


def test_root_rotation_turns_the_game_frame_into_gltfs():
    # game up (x) to +Y, game forward (z) to +Z, game right (y) to -X
    assert np.allclose(quat_to_matrix(ROOT_ROTATION), GAME_TO_GLTF[:3, :3])
    assert np.allclose(GAME_TO_GLTF[:3, :3] @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(GAME_TO_GLTF[:3, :3] @ [0, 1, 0], [-1, 0, 0])
    assert np.linalg.det(GAME_TO_GLTF[:3, :3]) == pytest.approx(1.0)
