"""How much the player sees of a difference between two poses.

A jump is measured on the mesh itself: every vertex of every object (with its parents' motion)
in world space, in both poses. ``units`` is the largest distance a vertex moves, ``deg`` the
largest change of an object's world rotation, and ``px`` how many pixels ``units`` is when the
clip's bounding sphere (the ship over the whole clip, rest pose included) fills a view of
:data:`madview.findings.FRAMING_PX` pixels: ``px = units / (2 * radius) * FRAMING_PX``.

Also here: the game's 16 Hz clock as PLAYBACK.md §4 states it, for the last time a clip shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from madview.findings import FRAMING_PX

F32 = np.float32
GAME_HZ = 16  # the original game's universe tick
SPHERE_SAMPLES = 9  # poses sampled over a clip for its bounding sphere (ends included)


@dataclass
class Jump:
    units: float
    deg: float
    px: float
    objects: list[str]  # the objects whose own matrix differs, worst first


class Motion:
    """A ship's rig and mesh, to size pose differences. Needs ``ship.mad`` and a mesh."""

    def __init__(self, ship, rig):
        self.ship = ship
        self.rig = rig
        pts, owner = [], []
        geo = ship.geo
        for oi, g in enumerate(ship.geo_index):
            v = np.zeros((0, 3))
            if geo is not None and g >= 0:
                v = np.asarray(geo.objects[int(g)].vertices["pos"], np.float64).reshape(-1, 3)
                v = v[np.isfinite(v).all(axis=1)]
            if not len(v):
                v = np.zeros((1, 3))  # an object without vertices counts by its pivot
            pts.append(v)
            owner.append(np.full(len(v), oi))
        self.points = np.concatenate(pts) if pts else np.zeros((0, 3))
        self.owner = np.concatenate(owner) if owner else np.zeros(0, np.int64)
        ends = np.cumsum([len(p) for p in pts]).tolist()
        self._slices = [slice(a, b) for a, b in zip([0, *ends[:-1]], ends)]
        self._spheres: dict[int, float] = {}

    # ------------------------------------------------------------------ geometry
    def world_points(self, world: np.ndarray) -> np.ndarray:
        """Every vertex in world space (V, 3), float64."""
        w = np.asarray(world, np.float64)
        out = np.empty_like(self.points)
        for o, sl in enumerate(self._slices):
            out[sl] = self.points[sl] @ w[o, :3, :3].T + w[o, :3, 3]
        return out

    def pose(self, anim_index: int | None, tau: float | None = None):
        """The rig's pose (the rest pose for ``anim_index`` None) at the absolute time ``tau``."""
        if anim_index is None:
            return self.rig.rest_pose()
        return self.rig.pose(anim_index, float(F32(tau)))

    def radius(self, anim_index: int) -> float:
        """Radius of the clip's bounding sphere (rest pose and the sampled clip, in mesh units)."""
        r = self._spheres.get(anim_index)
        if r is None:
            a = self.ship.mad.animations[anim_index]
            taus = np.linspace(float(a.start), float(a.end), SPHERE_SAMPLES)
            clouds = [self.world_points(self.pose(None).world)]
            clouds += [self.world_points(self.pose(anim_index, t).world) for t in taus]
            p = np.concatenate(clouds)
            p = p[np.isfinite(p).all(axis=1)]
            if not len(p):
                r = 0.0
            else:
                center = (p.min(axis=0) + p.max(axis=0)) / 2
                r = float(np.sqrt(((p - center) ** 2).sum(axis=1).max()))
            self._spheres[anim_index] = r
        return r

    def jump(self, pose_a, pose_b, anim_index: int) -> Jump:
        """How far ``pose_b`` is from ``pose_a``, sized at the framing of clip ``anim_index``."""
        world_a, world_b = pose_a.world, pose_b.world
        pa, pb = self.world_points(world_a), self.world_points(world_b)
        d = np.sqrt(((pa - pb) ** 2).sum(axis=1)) if len(pa) else np.zeros(1)
        d = np.where(np.isfinite(d), d, 0.0)
        units = float(d.max()) if len(d) else 0.0
        wa, wb = np.asarray(world_a, np.float64), np.asarray(world_b, np.float64)
        rel = np.einsum("oji,ojk->oik", wa[:, :3, :3], wb[:, :3, :3])
        cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)
        ang = np.degrees(np.arccos(cos))
        ang = np.where(np.isfinite(ang), ang, 0.0)
        deg = float(ang.max()) if len(ang) else 0.0
        radius = self.radius(anim_index)
        px = units / (2 * radius) * FRAMING_PX if radius > 0 else (0.0 if units == 0 else float("inf"))
        # objects whose own (local) matrix differs, the largest vertex motion first
        la = np.asarray(pose_a.local, np.float64)
        lb = np.asarray(pose_b.local, np.float64)
        moved = np.flatnonzero(np.abs(la - lb).reshape(len(la), 16).max(axis=1) > 1e-6)
        per_obj = np.zeros(len(la))
        np.maximum.at(per_obj, self.owner, d)
        order = sorted(moved.tolist(), key=lambda o: -per_obj[o])
        return Jump(units, deg, px, [self.ship.objects[o] for o in order])


# ---------------------------------------------------------------------- the game's clock


def last_shown_time(mad, anim_index: int, hz: int = GAME_HZ, max_ticks: int = 1_000_000) -> np.float32:
    """The last clip time a non-looping clip shows under the game clock (PLAYBACK.md §4), from
    the animation core's own game tick (:meth:`madview.anim.player.Player.tick`): time starts at
    startTime, each tick adds dt in float32, and the tick that would pass endTime stops it."""
    from madview.anim.player import Player

    p = Player(mad=mad)
    p.play(int(anim_index))
    dt = F32(1.0) / F32(hz)
    last = F32(p.tau)
    for _ in range(max_ticks):
        last = F32(p.tau)
        if p.tick(dt):
            break
    return last
