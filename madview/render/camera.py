"""Orbit camera in the ship's frame: +x up, +z forward (the nose), +y the ship's right (starboard).

Angles in degrees:

- ``azimuth`` turns about the up axis (+x): 0 looks at the nose from straight ahead
  (camera on +z), +90 from the ship's right (+y, starboard), -90 from its left (port),
  180 from behind.
- ``elevation``: 0 is level with the target, +90 straight above (+x), clamped to ±89.

The default is a three-quarter front view: in front of the nose, to the ship's left,
above it (azimuth -35, elevation 25). Matrices are math convention (column vectors),
float32, for OpenGL clip space (right-handed view, -z into the screen). The look-at and
projection matrices are pyrr's (``pyrr.matrix44``; it builds row-vector matrices, transposed here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike
from pyrr import matrix44

__all__ = [
    "DEFAULT_AZIMUTH",
    "DEFAULT_ELEVATION",
    "OrbitCamera",
    "framed_camera",
    "look_at",
    "perspective",
]

DEFAULT_AZIMUTH = -35.0
DEFAULT_ELEVATION = 25.0
UP = np.array([1.0, 0.0, 0.0])
FORWARD = np.array([0.0, 0.0, 1.0])
RIGHT = np.array([0.0, 1.0, 0.0])


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = UP) -> np.ndarray:
    """View matrix (4, 4) float32 looking from ``eye`` at ``target``: pyrr's look-at (row vectors,
    so transposed here), guarded where it has no answer (the eye on the target: look along -z;
    looking along ``up``: another up)."""
    eye = np.asarray(eye, np.float64)
    target = np.asarray(target, np.float64)
    up = np.asarray(up, np.float64)
    f = target - eye
    fl = float(np.linalg.norm(f))
    if not fl > 0:
        f, fl = -FORWARD, 1.0
        target = eye + f
    if np.linalg.norm(np.cross(f / fl, up)) < 1e-9:  # looking along the up axis
        up = FORWARD if abs(f @ FORWARD) < 0.9 * fl else RIGHT
    return np.asarray(matrix44.create_look_at(eye, target, up, dtype=np.float64).T, np.float32)


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (4, 4) float32 (pyrr's, transposed to column vectors)."""
    m = matrix44.create_perspective_projection(fov_y_deg, aspect, near, far, dtype=np.float64)
    return np.asarray(m.T, np.float32)


@dataclass
class OrbitCamera:
    """Azimuth/elevation/distance around a target point, up = +x (ship frame)."""

    azimuth: float = DEFAULT_AZIMUTH
    elevation: float = DEFAULT_ELEVATION
    distance: float = 100.0
    target: np.ndarray = field(default_factory=lambda: np.zeros(3, np.float64))
    fov_y: float = 35.0
    #: radius of what is being looked at (sets the clip planes); frame_bounds sets it
    radius: float = 50.0

    def __post_init__(self):
        self.target = np.asarray(self.target, np.float64).reshape(3)
        self.elevation = float(min(89.0, max(-89.0, self.elevation)))
        self.distance = float(self.distance)

    # ------------------------------------------------------------------ geometry
    def direction(self) -> np.ndarray:
        """Unit vector from the target towards the eye."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        horiz = math.cos(az) * FORWARD + math.sin(az) * RIGHT
        return math.cos(el) * horiz + math.sin(el) * UP

    def eye(self) -> np.ndarray:
        return self.target + self.direction() * self.distance

    def view_matrix(self) -> np.ndarray:
        return look_at(self.eye(), self.target, UP)

    def clip_planes(self) -> tuple[float, float]:
        # tight planes keep the depth buffer precise (decals, the wireframe overlay); the
        # ground grid reaches past the ship, so the far plane sits well behind it
        r = max(self.radius, 1e-6)
        far = self.distance + 4.0 * r
        near = max(self.distance - 2.0 * r, self.distance * 0.02, far * 1e-5)
        return near, far

    def projection_matrix(self, aspect: float) -> np.ndarray:
        near, far = self.clip_planes()
        return perspective(self.fov_y, aspect, near, far)

    def view_projection(self, aspect: float) -> np.ndarray:
        return self.projection_matrix(aspect) @ self.view_matrix()

    # ------------------------------------------------------------------ framing and control
    def frame_bounds(
        self, bounds_min, bounds_max, aspect: float = 16 / 9, margin: float = 1.1
    ) -> OrbitCamera:
        """A copy aimed at the centre of a box, just far enough that all 8 corners are in view.

        The fit is for this camera's angles (a box seen end-on sits closer than one seen
        diagonally); ``margin`` widens the view by that factor. Pass the bounds of every
        pose of a clip to keep one camera for the whole clip.
        """
        lo = np.asarray(bounds_min, np.float64).reshape(3)
        hi = np.asarray(bounds_max, np.float64).reshape(3)
        if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
            lo, hi = -np.ones(3), np.ones(3)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        centre = (lo + hi) / 2.0
        r = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
        tan_v = math.tan(math.radians(self.fov_y) / 2.0) / margin
        tan_h = tan_v * max(aspect, 1e-3)
        view = look_at(self.direction(), np.zeros(3), UP).astype(np.float64)
        right, up, back = view[0, :3], view[1, :3], view[2, :3]
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        target = centre.copy()
        dist = r
        for _ in range(4):
            c = corners - target
            # a corner at (a, b) across the view and z towards the eye needs distance >= z + |a| / tan
            need = c @ back + np.maximum(np.abs(c @ right) / tan_h, np.abs(c @ up) / tan_v)
            dist = max(float(need.max()), r * 0.5, 1e-3)
            # perspective makes the near corners look bigger: re-centre the projected box, refit
            depth = dist - c @ back
            if (depth <= 0).any():
                break
            sx, sy = (c @ right) / depth / tan_h, (c @ up) / depth / tan_v
            ox, oy = (sx.max() + sx.min()) / 2.0, (sy.max() + sy.min()) / 2.0
            if abs(ox) < 1e-3 and abs(oy) < 1e-3:
                break
            target = target + right * (ox * dist * tan_h) + up * (oy * dist * tan_v)
        return replace(self, target=target, distance=dist, radius=r)

    def orbit(self, d_azimuth: float, d_elevation: float) -> OrbitCamera:
        return replace(
            self,
            azimuth=(self.azimuth + d_azimuth + 180.0) % 360.0 - 180.0,
            elevation=self.elevation + d_elevation,
        )

    def zoom(self, factor: float) -> OrbitCamera:
        return replace(self, distance=max(1e-4, self.distance * factor))

    def with_angles(self, azimuth: float, elevation: float, distance: float | None = None) -> OrbitCamera:
        return replace(
            self,
            azimuth=azimuth,
            elevation=elevation,
            distance=self.distance if distance is None else distance,
        )

    def pixel_size(self, height_px: int) -> float:
        """World units per pixel at the target's distance."""
        return 2.0 * self.distance * math.tan(math.radians(self.fov_y) / 2.0) / max(1, height_px)


def framed_camera(bounds_min, bounds_max, aspect: float, angles=None) -> OrbitCamera:
    """The default camera, or one at ``angles`` = (azimuth, elevation[, distance or None]), framed on a box.

    A given distance replaces the fitted one (the target stays the box's). What ``madview render``,
    the headless renders and snapshot's recorded framings all start from.
    """
    cam = OrbitCamera()
    if angles is not None:
        cam = cam.with_angles(angles[0], angles[1])
    cam = cam.frame_bounds(bounds_min, bounds_max, aspect=aspect)
    if angles is not None and len(angles) > 2 and angles[2] is not None:
        cam = cam.with_angles(cam.azimuth, cam.elevation, angles[2])
    return cam


def camera_problem(vals: list[float], shown: str) -> str | None:
    """What is wrong with camera numbers (azimuth, elevation[, distance]) as given (``shown``), or None."""
    if not all(math.isfinite(v) for v in vals):
        return f"{shown} has a value that is not finite"
    if not -90.0 <= vals[1] <= 90.0:
        return f"elevation {vals[1]:g} is outside -90..90 degrees"
    if len(vals) == 3 and vals[2] <= 0:
        return f"distance {vals[2]:g} must be positive"
    return None
