"""From six spline channels to local and world matrices, and a rig that binds tracks to objects.

PLAYBACK.md §2-3: translation ``(y, z, -x)``, rotation ``Rx(-h) @ Rz(p) @ Ry(-b)``
(column vectors, right-handed, radians), the animated matrix **replaces** the
object's rest (GEO) local matrix, ``world = parent world @ local``. Each object
binds to the first track with exactly its name (case-sensitive, as the game's
madBindingListCallback); an object whose track lacks the animation's bit (or
that has no track) keeps its rest matrix.

Matrices are math convention: ``M @ column_vector``, ``M[:3, 3]`` = translation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from madview.anim.tcb import TrackSet, evaluate
from madview.findings import INFO, WARNING, Finding
from madview.lod import object_tracks

F32 = np.float32


def local_matrices(ch) -> np.ndarray:
    """Channels (..., 6) = (x, y, z, h, p, b) -> float32 (..., 4, 4) local matrices.

    ``M = [Rx(-h) Rz(p) Ry(-b) | (y, z, -x)]`` with the bottom row (0, 0, 0, 1).
    """
    ch = np.asarray(ch, F32)
    ang = ch[..., 3:6]
    c = np.cos(ang)
    s = np.sin(ang)
    ch_, cp, cb = c[..., 0], c[..., 1], c[..., 2]
    sh, sp, sb = s[..., 0], s[..., 1], s[..., 2]
    out = np.zeros(ch.shape[:-1] + (4, 4), F32)
    # Rx(-h) Rz(p) Ry(-b), expanded
    out[..., 0, 0] = cp * cb
    out[..., 0, 1] = -sp
    out[..., 0, 2] = -(cp * sb)
    spcb = sp * cb
    spsb = sp * sb
    out[..., 1, 0] = ch_ * spcb + sh * sb
    out[..., 1, 1] = ch_ * cp
    out[..., 1, 2] = sh * cb - ch_ * spsb
    out[..., 2, 0] = ch_ * sb - sh * spcb
    out[..., 2, 1] = -(sh * cp)
    out[..., 2, 2] = sh * spsb + ch_ * cb
    out[..., 0, 3] = ch[..., 1]
    out[..., 1, 3] = ch[..., 2]
    out[..., 2, 3] = -ch[..., 0]
    out[..., 3, 3] = 1
    return out


def depth_levels(parents) -> list[tuple[np.ndarray, np.ndarray]]:
    """Objects grouped by depth below a root: ``[(children, their parents), ...]`` for depth 1, 2, ...

    Works for any order of ``parents`` (preorder not required); raises
    ``ValueError`` on a cycle or a parent index out of range.
    """
    parents = np.asarray(parents, np.int64).reshape(-1)
    n_obj = parents.shape[0]
    if n_obj and (parents.max(initial=-1) >= n_obj or parents.min(initial=-1) < -1):
        raise ValueError("parent index out of range")
    # depth of every object in one pass over the objects, parents first: O(objects), whatever the
    # depth (a 20,000-deep chain), where walking every object's ancestors was O(objects x depth)
    depth = np.full(n_obj, -1, np.int64)
    pl = parents.tolist()
    dl = depth.tolist()
    for i in range(n_obj):
        if dl[i] >= 0:
            continue
        chain = []
        j = i
        while j >= 0 and dl[j] < 0:
            chain.append(j)
            if len(chain) > n_obj:
                raise ValueError("the parent links form a cycle")
            j = pl[j]
        d = dl[j] if j >= 0 else -1
        for k in reversed(chain):
            d += 1
            dl[k] = d
    depth = np.asarray(dl, np.int64)
    # a belt-and-braces check that every object sits one level below its parent
    if n_obj:
        has = parents >= 0
        if not np.array_equal(depth[has], depth[parents[has]] + 1):
            raise ValueError("the parent links form a cycle")
    order = np.argsort(depth, kind="stable")
    ds = depth[order]
    bounds = np.searchsorted(ds, np.arange(1, int(ds[-1]) + 2 if n_obj else 1))
    levels = []
    for d in range(1, int(ds[-1]) + 1 if n_obj else 1):
        c = order[bounds[d - 1] : bounds[d]]
        levels.append((c, parents[c]))
    return levels


def _world_major(levels, local: np.ndarray) -> np.ndarray:
    """World matrices for local (O, ..., 4, 4), objects on the FIRST axis (fast gathers)."""
    world = local.copy()
    for c, p in levels:
        world[c] = world[p] @ local[c]
    return world


def _world(levels, local: np.ndarray) -> np.ndarray:
    """World matrices for local (..., O, 4, 4)."""
    if local.ndim <= 3 or not levels:
        return _world_major(levels, local)
    major = np.ascontiguousarray(np.moveaxis(local, -3, 0))
    return np.ascontiguousarray(np.moveaxis(_world_major(levels, major), 0, -3))


def world_matrices(parents, local) -> np.ndarray:
    """``world[i] = world[parents[i]] @ local[i]`` (roots: parent -1), for local (..., O, 4, 4).

    Vectorised per depth level (one batched matmul per level).
    """
    local = np.asarray(local, F32)
    return _world(depth_levels(parents), local)


@dataclass
class Pose:
    """What the objects look like at one moment.

    ``local``/``world`` float32 (O, 4, 4); ``animated`` bool (O,): the object's
    matrix comes from a track of this animation (else it is its rest matrix);
    ``valid`` bool (O,): for animated objects, the game's spline produced the value
    (False = a viewer fallback, see tcb.py); ``findings``: problems met evaluating.
    ``anim_index`` None and ``tau`` None for the rest pose.
    """

    local: np.ndarray
    world: np.ndarray
    animated: np.ndarray
    findings: list[Finding] = field(default_factory=list)
    anim_index: int | None = None
    tau: float | None = None
    valid: np.ndarray | None = None


class Rig:
    """Tracks of a .mad bound to a mesh hierarchy.

    ``mad``: a MadFile; ``object_names``: list[str] (O,); ``parents``: int (O,),
    -1 = root (preorder expected, any order accepted); ``rest``: float32 (O, 4, 4)
    rest local matrices. Binding is object by object, as the game's (PLAYBACK.md §3, §7):
    each object takes the first track with exactly its name (case-sensitive), so a track
    moves every object of its name; ``object_track`` (O,) is that track, -1 for none.
    ``findings`` lists duplicate names (a track bound to nothing is the loader's TRACK_UNBOUND).
    """

    def __init__(self, mad, object_names, parents, rest, file: str | None = None):
        if mad is None:  # a bare mesh: no tracks, only the rest pose
            from madview.formats.mad import MadFile

            mad = MadFile([], [])
        self.mad = mad
        self.tracks = TrackSet.from_mad(mad)
        self.object_names = list(object_names)
        n_obj = len(self.object_names)
        self.parents = np.asarray(parents, np.int64).reshape(n_obj)
        self.rest = np.ascontiguousarray(np.asarray(rest, F32).reshape(n_obj, 4, 4))
        self.file = file if file is not None else getattr(mad, "path", None)
        self.levels = depth_levels(self.parents)
        self.findings: list[Finding] = []
        # object-major, as the game binds (MeshAnim.c): each object takes the first track with
        # exactly its name, so two objects of one name are both moved by that track
        self.object_track = object_tracks(self.tracks.names, self.object_names)
        track_names = set(self.tracks.names)
        first: dict[str, int] = {}
        for i, name in enumerate(self.object_names):
            if name not in first:
                first[name] = i
                continue
            moved = "the track of that name moves both" if name in track_names else "no track names it"
            self.findings.append(
                Finding(
                    "ANIM_DUPLICATE_OBJECT_NAME",
                    INFO,
                    f"object name {name!r} is used by objects {first[name]} and {i}; each object binds "
                    f"by its own name, so {moved}",
                    file=self.file,
                    objects=[name],
                )
            )
        track_first: dict[str, int] = {}
        for t, name in enumerate(self.tracks.names):
            if name in track_first:
                self.findings.append(
                    Finding(
                        "ANIM_DUPLICATE_TRACK",
                        WARNING,
                        f"tracks {track_first[name]} and {t} both name {name!r}; objects of that name bind "
                        "to the first, the second moves nothing",
                        file=self.file,
                        objects=[name],
                    )
                )
                continue
            track_first[name] = t
        self._anim_cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @classmethod
    def from_ship(cls, ship) -> Rig:
        """A rig for a loaded :class:`madview.ship.Ship` (needs ``ship.mad``)."""
        return cls(ship.mad, ship.objects, ship.parents, ship.rest)

    @property
    def n_objects(self) -> int:
        return len(self.object_names)

    def animation_names(self) -> list[str]:
        return list(self.tracks.anim_names)

    def binding(self, anim_index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(tracks, objects, animated mask (O,)) of the objects that animation ``anim_index`` moves:
        ``objects`` ascending, ``tracks[i]`` the track that moves ``objects[i]`` (a track moves every
        object of its name)."""
        b = self._anim_cache.get(anim_index)
        if b is None:
            if not 0 <= anim_index < len(self.tracks.anim_names):
                raise IndexError(
                    f"animation index {anim_index} out of range (0..{len(self.tracks.anim_names) - 1})"
                )
            part = self.tracks.participating(anim_index)
            has = self.object_track >= 0
            mask = np.zeros(self.n_objects, bool)
            mask[has] = part[self.object_track[has]]
            ob = np.flatnonzero(mask)
            tr = self.object_track[ob]
            b = (tr, ob, mask)
            self._anim_cache[anim_index] = b
        return b

    def rest_pose(self) -> Pose:
        local = self.rest.copy()
        return Pose(
            local,
            _world(self.levels, local),
            np.zeros(self.n_objects, bool),
            valid=np.ones(self.n_objects, bool),
        )

    def pose(self, anim_index: int | None, tau) -> Pose:
        """The pose at ``tau``, the ABSOLUTE .mad time (seconds on the file's timeline, starting at
        the animation's startTime, as the game's tau) — not seconds since the start: see
        :meth:`pose_at`. No wrap or clamp here. ``anim_index`` None gives the rest pose.
        """
        if anim_index is None:
            return self.rest_pose()
        anim_index = int(anim_index)
        tr, ob, mask = self.binding(anim_index)
        ts = self.tracks
        res = evaluate(ts, ts.anim_start[anim_index], tau, anim_index)
        values, valid = res
        local = self.rest.copy()
        local[ob] = local_matrices(values[tr])
        ovalid = np.ones(self.n_objects, bool)
        ovalid[ob] = valid[tr]
        return Pose(
            local, _world(self.levels, local), mask.copy(), res.findings, anim_index, float(tau), ovalid
        )

    def tau_at(self, anim_index: int, t: float) -> float:
        """Absolute time of ``t`` seconds since animation ``anim_index`` started (float32 addition,
        no wrap or clamp; :class:`~madview.anim.player.Player` does those)."""
        start = self.tracks.anim_start[int(anim_index)]
        return float(F32(start + F32(t)))

    def pose_at(self, anim_index: int | None, t: float) -> Pose:
        """:meth:`pose` at ``t`` seconds since the animation's start (not the absolute tau)."""
        if anim_index is None:
            return self.rest_pose()
        return self.pose(anim_index, self.tau_at(anim_index, t))

    def pose_batch(self, anim_index: int | None, taus, chunk: int = 64) -> np.ndarray:
        """World matrices float32 (N, O, 4, 4) at the absolute times ``taus`` (N,).

        Evaluated ``chunk`` times at a time (keeps the temporaries in cache).
        """
        taus = np.asarray(taus, np.float64).reshape(-1)
        N = taus.shape[0]
        out = np.empty((N, self.n_objects, 4, 4), F32)
        if anim_index is not None:
            anim_index = int(anim_index)
            tr, ob, _ = self.binding(anim_index)
            start = self.tracks.anim_start[anim_index]
        chunk = max(1, int(chunk))
        for n0 in range(0, N, chunk):
            part = taus[n0 : n0 + chunk]
            # object-major (O, C, 4, 4) inside: gathers and scatters over whole blocks
            local = np.empty((self.n_objects, part.shape[0], 4, 4), F32)
            local[:] = self.rest[:, None]
            if anim_index is not None:
                values, _valid = evaluate(self.tracks, start, part, anim_index)
                local[ob] = local_matrices(np.swapaxes(values, 0, 1)[tr])
            out[n0 : n0 + chunk] = np.swapaxes(_world_major(self.levels, local), 0, 1)
        return out
