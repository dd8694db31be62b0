"""glTF's transform conventions, written once for ``export/`` (game -> glTF) and ``importer/``
(glTF -> game): quaternions are (x, y, z, w), a node's matrix is ``T @ R @ S`` (column vectors).
Pure numpy, batched over any leading axes: :func:`trs_matrix` builds a matrix from translation,
rotation and scale, :func:`decompose` takes one apart again."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["SHEAR_TOL", "TRS", "decompose", "quat_from_matrix", "quat_to_matrix", "trs_matrix"]

#: |R^T R - I| above this after dividing out the scale: the matrix has shear (TRS cannot hold it)
SHEAR_TOL = 1e-5


def quat_to_matrix(q: ArrayLike) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w), normalised here -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, np.float64)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-300)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def quat_from_matrix(r: ArrayLike) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions as glTF stores them: (x, y, z, w), w >= 0.

    Shepperd's method, each branch where its pivot is largest (float64 inside).
    """
    r = np.asarray(r, np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    tr = m00 + m11 + m22
    q = np.empty(r.shape[:-2] + (4,), np.float64)
    piv = np.stack([tr, m00, m11, m22], axis=-1).argmax(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2  # 4w
        cand_w = np.stack(
            [
                (r[..., 2, 1] - r[..., 1, 2]) / s,
                (r[..., 0, 2] - r[..., 2, 0]) / s,
                (r[..., 1, 0] - r[..., 0, 1]) / s,
                0.25 * s,
            ],
            -1,
        )
        s = np.sqrt(np.maximum(1.0 + m00 - m11 - m22, 1e-300)) * 2  # 4x
        cand_x = np.stack(
            [
                0.25 * s,
                (r[..., 0, 1] + r[..., 1, 0]) / s,
                (r[..., 0, 2] + r[..., 2, 0]) / s,
                (r[..., 2, 1] - r[..., 1, 2]) / s,
            ],
            -1,
        )
        s = np.sqrt(np.maximum(1.0 + m11 - m00 - m22, 1e-300)) * 2  # 4y
        cand_y = np.stack(
            [
                (r[..., 0, 1] + r[..., 1, 0]) / s,
                0.25 * s,
                (r[..., 1, 2] + r[..., 2, 1]) / s,
                (r[..., 0, 2] - r[..., 2, 0]) / s,
            ],
            -1,
        )
        s = np.sqrt(np.maximum(1.0 + m22 - m00 - m11, 1e-300)) * 2  # 4z
        cand_z = np.stack(
            [
                (r[..., 0, 2] + r[..., 2, 0]) / s,
                (r[..., 1, 2] + r[..., 2, 1]) / s,
                0.25 * s,
                (r[..., 1, 0] - r[..., 0, 1]) / s,
            ],
            -1,
        )
    for k, cand in enumerate((cand_w, cand_x, cand_y, cand_z)):
        sel = piv == k
        q[sel] = cand[sel]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q *= np.where(q[..., 3:4] < 0, -1.0, 1.0)
    return q


def trs_matrix(t: ArrayLike, q: ArrayLike, s: ArrayLike) -> np.ndarray:
    """(..., 4, 4) ``T @ R @ S`` from translation (..., 3), rotation (..., 4) and scale (..., 3)."""
    t, q, s = (np.asarray(a, np.float64) for a in (t, q, s))
    shape = np.broadcast_shapes(t.shape[:-1], q.shape[:-1], s.shape[:-1])
    m = np.zeros(shape + (4, 4))
    m[..., :3, :3] = quat_to_matrix(q) * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1
    return m


@dataclass
class TRS:
    """What :func:`decompose` makes of (..., 4, 4) matrices; each field has their leading shape."""

    translation: np.ndarray  #: (..., 3)
    rotation: np.ndarray  #: (..., 4) x, y, z, w (w >= 0)
    scale: np.ndarray  #: (..., 3); the first negative where the matrix mirrors
    shear: np.ndarray  #: (...) largest |R^T R - I| left after dividing out the scale; 0 below SHEAR_TOL
    error: np.ndarray  #: (...) largest |T R S - M| of the TRS given

    def matrix(self) -> np.ndarray:
        return trs_matrix(self.translation, self.rotation, self.scale)


def decompose(m: ArrayLike) -> TRS:
    """(..., 4, 4) affine matrices (math convention) -> glTF translation, rotation and scale, with
    the shear that drops.

    Scale = column lengths (the first negative when the matrix mirrors); rotation = the columns
    divided by them, or, where that is not orthonormal (shear above :data:`SHEAR_TOL`), its nearest
    rotation (polar decomposition).
    """
    m = np.asarray(m, np.float64)
    lead = m.shape[:-2]
    m = m.reshape(-1, 4, 4)
    t = m[:, :3, 3].copy()
    a = m[:, :3, :3]
    s = np.linalg.norm(a, axis=1)
    s = np.where(s > 1e-30, s, 1.0)
    if len(m):
        s[:, 0] = np.where(np.linalg.det(a) < 0, -s[:, 0], s[:, 0])
    r = a / s[:, None, :]
    shear = np.abs(np.einsum("nki,nkj->nij", r, r) - np.eye(3)).max(axis=(1, 2), initial=0.0)
    sheared = shear > SHEAR_TOL
    if sheared.any():
        u, _, vt = np.linalg.svd(r[sheared])
        flip = np.linalg.det(u @ vt) < 0  # keep a proper rotation
        u[flip, :, -1] = -u[flip, :, -1]
        r = r.copy()
        r[sheared] = u @ vt
    q = quat_from_matrix(r)
    shear = np.where(sheared, shear, 0.0)
    error = np.abs(trs_matrix(t, q, s) - m).max(axis=(1, 2), initial=0.0)
    return TRS(
        t.reshape(lead + (3,)),
        q.reshape(lead + (4,)),
        s.reshape(lead + (3,)),
        shear.reshape(lead),
        error.reshape(lead),
    )
