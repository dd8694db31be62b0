"""Sampled transforms -> the game's six channels -> the fewest TCB keys that play back right.

Channels (PLAYBACK.md §2, inverted): the game builds ``t = (y, z, -x)`` and
``R = Rx(-h) Rz(p) Ry(-b)``, so ``x = -t_z``, ``y = t_x``, ``z = t_y``, and

* ``p = asin(-R[0,1])``, ``b = atan2(-R[0,2], R[0,0])``, ``h = atan2(-R[2,1], R[1,1])``, or the
  other solution ``(h + pi, pi - p, b + pi)``; at gimbal lock (``cos p = 0``) only ``h - b`` (or
  ``h + b``) is fixed and ``b`` keeps its previous value;
* frame after frame the solution nearest the previous frame is kept, each angle moved by whole
  turns to it (unwrapped), so no channel jumps by 2 pi and rotations through +-180 degrees stay
  smooth.

The fit never re-implements the spline: candidate keys are written into a
:class:`madview.formats.mad.MadFile` by :func:`madview.formats.mad.build` (the padding keys
included, exactly as the file will hold them) and evaluated by
:func:`madview.anim.tcb.evaluate` and :func:`madview.anim.pose.local_matrices`, for every track
at once. Keys sit on whole frames. Greedy: start with each clip's start and end keys, the
channels' turning points and the frames of the source's own keys; in every span between two
keys that is out of tolerance add a key at its worst frame, repeat; then try removing keys (five
apart at once: a removal changes the curve only from two keys before to two after it) and keep
each removal whose span stays within tolerance, until none goes. This runs once per TCB preset
(:data:`TCB_PRESETS`: Catmull-Rom 0,0,0, tension 1 (the ease Relic's tools wrote), and tension 1
on turning points with 0 between) and each track keeps the preset that needs the fewest keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from madview.anim.pose import local_matrices
from madview.anim.tcb import TrackSet, evaluate
from madview.formats import mad as mad_fmt

TWO_PI = 2.0 * math.pi
#: (tension, continuity, bias) tried on all of a track's keys: Catmull-Rom and full ease
#: and "turns": tension 1 on the clip ends and turning points, 0 on the keys added between them
TCB_PRESETS = ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), "turns")


# ---------------------------------------------------------------------------- channels


def _euler_candidates(r: np.ndarray, prev_b: np.ndarray):
    """Both Euler solutions (T, 3) for rotation matrices r (T, 3, 3)."""
    sp = np.clip(-r[:, 0, 1], -1.0, 1.0)
    p = np.arcsin(sp)
    cp = np.sqrt(np.maximum(0.0, r[:, 0, 0] ** 2 + r[:, 0, 2] ** 2))
    b = np.arctan2(-r[:, 0, 2], r[:, 0, 0])
    h = np.arctan2(-r[:, 2, 1], r[:, 1, 1])
    lock = cp < 1e-7
    if lock.any():
        bl = prev_b[lock]
        up = sp[lock] > 0
        # sp = +1: h - b = atan2(R12, R10); sp = -1: h + b = atan2(R12, -R10)
        d = np.where(up, np.arctan2(r[lock, 1, 2], r[lock, 1, 0]), np.arctan2(r[lock, 1, 2], -r[lock, 1, 0]))
        h[lock] = np.where(up, d + bl, d - bl)
        b[lock] = bl
        p[lock] = np.where(up, math.pi / 2, -math.pi / 2)
    c1 = np.stack([h, p, b], 1)
    c2 = np.stack([h + math.pi, math.pi - p, b + math.pi], 1)
    return c1, c2


def _near(a: np.ndarray, ref: np.ndarray | float) -> np.ndarray:
    return a - TWO_PI * np.round((a - ref) / TWO_PI)


def matrices_to_channels(local: np.ndarray) -> np.ndarray:
    """Local matrices (N, T, 4, 4) in the game frame, time along axis 0 -> channels (N, T, 6) float64.

    Angles continuous along axis 0 (nearest solution, unwrapped); rotation parts are
    orthonormalised first (any scale is dropped: the game has none).
    """
    local = np.asarray(local, np.float64)
    N, T = local.shape[:2]
    out = np.zeros((N, T, 6))
    t = local[..., :3, 3]
    out[..., 0] = -t[..., 2]
    out[..., 1] = t[..., 0]
    out[..., 2] = t[..., 1]
    rot = _orthonormal(local[..., :3, :3])
    prev = np.zeros((T, 3))
    for i in range(N):
        c1, c2 = _euler_candidates(rot[i], prev[:, 2])
        if i == 0:
            c1 = _near(c1, 0.0)
            c2 = _near(c2, 0.0)
        else:
            c1 = _near(c1, prev)
            c2 = _near(c2, prev)
        d1 = np.abs(c1 - prev).max(1)
        d2 = np.abs(c2 - prev).max(1)
        pick = np.where((d2 < d1 - 1e-12)[:, None], c2, c1)
        out[i, :, 3:] = pick
        prev = pick
    return out


def _orthonormal(a: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(a)
    r = u @ vt
    neg = np.linalg.det(r) < 0
    if neg.any():
        u = u.copy()
        u[neg, :, -1] *= -1
        r = u @ vt
    return r


def rotation_error_deg(ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
    """Angle in degrees of ``ra^T rb`` for rotation matrices (..., 3, 3).

    From the Frobenius distance, ``|ra - rb| = 2 sqrt(2) sin(angle / 2)``, which stays accurate for
    small angles (the trace formula loses half the digits there)."""
    d = np.sqrt(np.sum((np.asarray(ra, np.float64) - np.asarray(rb, np.float64)) ** 2, axis=(-2, -1)))
    return np.degrees(2.0 * np.arcsin(np.clip(d / (2.0 * math.sqrt(2.0)), 0.0, 1.0)))


# ---------------------------------------------------------------------------- fitting


def turning_points(ch: np.ndarray, eps: float = 1e-6) -> set[int]:
    """Interior samples of ``ch`` (n, 6) where a channel turns (its step changes sign) or starts or
    stops moving: where a curve with flat tangents (tension 1) needs its keys, and a good start
    for any other."""
    d = np.diff(np.asarray(ch, np.float64), axis=0)  # (n-1, 6)
    if d.shape[0] < 2:
        return set()
    sgn = np.where(np.abs(d) <= eps * np.maximum(1.0, np.abs(ch[1:])), 0, np.sign(d))
    a, b = sgn[:-1], sgn[1:]
    turn = (a != b).any(axis=1)  # sign change, start or stop of a channel
    return {int(i) + 1 for i in np.flatnonzero(turn)}


@dataclass
class ClipSpan:
    """One animation window: frames ``start..end`` on the .mad timeline."""

    name: str
    start: int
    end: int
    flags: int = 0


@dataclass
class TrackTarget:
    """What one object must do: per clip it takes part in, the sampled game-frame targets."""

    name: str
    clips: list[int]  # indices into the ClipSpan list, in timeline order
    frames: list[np.ndarray]  # per clip: absolute frames (n_c,) start..end
    channels: list[np.ndarray]  # per clip: (n_c, 6) float64 target channels (continuous angles)
    rot: list[np.ndarray]  # per clip: (n_c, 3, 3) target rotations
    trans: list[np.ndarray]  # per clip: (n_c, 3) target translations (game frame)
    keys_in: int = 0  # source keys (glTF key times inside its clips, per channel, merged)
    hints: set = field(default_factory=set)  # absolute frames of the source's own keys


@dataclass
class TrackFit:
    name: str
    frames: np.ndarray  # int (k,) real keys
    values: np.ndarray  # float32 (k, 6)
    tcb: np.ndarray  # float32 (k, 3)
    bits: int
    keys_in: int
    sampled: int
    worst_units: float = 0.0
    worst_degrees: float = 0.0
    within: bool = True
    recorded: bool = False  # the keys madview's export recorded, which still play the glTF's samples

    def to_dict(self) -> dict:
        return {
            "track": self.name,
            "keys_in": int(self.keys_in),
            "sampled": int(self.sampled),
            "keys_out": int(len(self.frames)),
            "worst_units": float(self.worst_units),
            "worst_degrees": float(self.worst_degrees),
            "within_tolerance": bool(self.within),
            "recorded_keys": bool(self.recorded),
        }


@dataclass
class _State:
    keys: list[np.ndarray]  # per track: sorted int frames
    tcb: list[dict] = field(default_factory=list)  # per track: frame -> (t, c, b)


class Fitter:
    """Fits every track at once, evaluating with the package's own spline."""

    def __init__(
        self,
        clips: list[ClipSpan],
        targets: list[TrackTarget],
        fps: float,
        tol_units: float,
        tol_degrees: float,
    ):
        self.clips = clips
        self.targets = targets
        self.fps = float(fps)
        self.tol_u = float(tol_units)
        self.tol_d = float(tol_degrees)
        self.anims = [
            mad_fmt.MadAnimation(
                c.name,
                float(mad_fmt.frame_time(c.start, fps)),
                float(mad_fmt.frame_time(c.end, fps)),
                c.flags,
            )
            for c in clips
        ]
        # per track: channel values (continuous) by absolute frame, for key values; and all its
        # sampled frames in one sorted array (clips are in timeline order)
        last = max((c.end for c in clips), default=0)
        self.value_at: list[np.ndarray] = []
        self.all_frames: list[np.ndarray] = []
        for tg in targets:
            d = np.zeros((last + 1, 6))
            for fr, ch in zip(tg.frames, tg.channels):
                d[fr] = ch
            self.value_at.append(d)
            self.all_frames.append(np.concatenate(tg.frames) if tg.frames else np.zeros(0, np.int64))
        self.bits = [sum(1 << c for c in tg.clips) for tg in targets]
        self.boundary = [
            set(int(f) for c in tg.clips for f in (clips[c].start, clips[c].end)) for tg in targets
        ]
        self.turns = [
            set(int(fr[i]) for fr, ch in zip(tg.frames, tg.channels) for i in turning_points(ch))
            for tg in targets
        ]
        # per clip: the tracks taking part and where their samples sit
        self._clip_cache: dict[int, tuple] = {}
        self.clip_tracks: list[list[tuple[int, int]]] = [[] for _ in clips]
        for ti, tg in enumerate(targets):
            for j, c in enumerate(tg.clips):
                self.clip_tracks[c].append((ti, j))

    # -- build and evaluate
    def _clip_targets(self, ci: int):
        """(track indices (M,), target translations (N, M, 3), rotations (N, M, 3, 3)) of clip ci."""
        got = self._clip_cache.get(ci)
        if got is None:
            members = self.clip_tracks[ci]
            idx = np.array([m[0] for m in members])
            want_t = np.stack([self.targets[ti].trans[j] for ti, j in members], axis=1)
            want_r = np.stack([self.targets[ti].rot[j] for ti, j in members], axis=1)
            got = self._clip_cache[ci] = (idx, want_t, want_r)
        return got

    def mad(self, keys: list[np.ndarray], tcbs: list[dict], values=None) -> mad_fmt.MadFile:
        """The .mad of keys at ``keys`` frames; their values the targets' there, or ``values``."""
        tracks = []
        for ti, tg in enumerate(self.targets):
            fr = keys[ti]
            vals = self.value_at[ti][fr] if values is None else values[ti]
            tcb = _tcb_array(tcbs[ti], fr)
            tracks.append(
                {
                    "name": tg.name,
                    "frames": fr.astype(np.int64),
                    "values": vals,
                    "tcb": tcb,
                    "animation_bits": self.bits[ti],
                }
            )
        return mad_fmt.build(self.anims, tracks, fps=self.fps)

    def errors(self, keys, tcbs, values=None):
        """Per track: (errors per clip as (units (n,), degrees (n,)) lists)."""
        ts = TrackSet.from_mad(self.mad(keys, tcbs, values))
        out: list[list] = [[None] * len(tg.clips) for tg in self.targets]
        for ci, members in enumerate(self.clip_tracks):
            if not members:
                continue
            c = self.clips[ci]
            frames = np.arange(c.start, c.end + 1)
            taus = mad_fmt.frame_time(frames, self.fps)
            res = evaluate(ts, ts.anim_start[ci], taus, ci)
            vals = res.values  # (N, T, 6)
            idx, want_t, want_r = self._clip_targets(ci)
            m = local_matrices(vals[:, idx]).astype(np.float64)  # (N, M, 4, 4)
            eu = np.linalg.norm(m[..., :3, 3] - want_t, axis=-1)  # (N, M)
            ed = rotation_error_deg(m[..., :3, :3], want_r)
            for k, (ti, j) in enumerate(members):
                out[ti][j] = (eu[:, k], ed[:, k])
        return out

    def _frame_score(self, eu: np.ndarray, ed: np.ndarray) -> np.ndarray:
        """Per frame: the larger of translation error / tolerance and rotation error / tolerance."""
        su = eu / self.tol_u if self.tol_u > 0 else np.where(eu > 1e-6, np.inf, 0.0)
        sd = ed / self.tol_d if self.tol_d > 0 else np.where(ed > 1e-4, np.inf, 0.0)
        return np.maximum(su, sd)

    def _score(self, err) -> tuple[float, float, float]:
        wu = max(float(e[0].max()) for e in err)
        wd = max(float(e[1].max()) for e in err)
        sc = max(
            wu / self.tol_u if self.tol_u > 0 else (math.inf if wu > 1e-6 else 0.0),
            wd / self.tol_d if self.tol_d > 0 else (math.inf if wd > 1e-4 else 0.0),
        )
        return wu, wd, sc

    def fit(self, presets=TCB_PRESETS) -> list[TrackFit]:
        """Fit every track once per TCB preset (the same tension, continuity and bias on all of a
        track's keys) and keep, per track, the preset that needs the fewest keys (then the smallest
        error). Tracks are evaluated independently, so the choice is per track."""
        best: list = [None] * len(self.targets)
        for preset in presets:
            keys, tcbs, err = self._fit_once(preset)
            for ti in range(len(self.targets)):
                sc = self._score(err[ti])
                cand = (sc[2] > 1.0, len(keys[ti]), sc[2], keys[ti], tcbs[ti], sc)
                if best[ti] is None or cand[:3] < best[ti][:3]:
                    best[ti] = cand
        fits = []
        for ti, tg in enumerate(self.targets):
            _, _, _, fr, tcb_d, (wu, wd, sc) = best[ti]
            vals = self.value_at[ti][fr].astype(np.float32)
            tcb = _tcb_array(tcb_d, fr).astype(np.float32)
            sampled = sum(int(f.shape[0]) for f in tg.frames)
            fits.append(
                TrackFit(tg.name, fr, vals, tcb, self.bits[ti], tg.keys_in, sampled, wu, wd, sc <= 1.0)
            )
        return fits

    def _fit_once(self, preset, max_rounds: int = 100000):
        T = len(self.targets)
        keys = [
            np.array(sorted(self.boundary[ti] | self.turns[ti] | set(self.targets[ti].hints)), np.int64)
            for ti in range(T)
        ]
        if preset == "turns":
            tcbs: list[dict] = []
            for ti in range(T):
                d = _Preset((0.0, 0.0, 0.0))
                d.update({f: (1.0, 0.0, 0.0) for f in self.boundary[ti] | self.turns[ti]})
                tcbs.append(d)
        else:
            tcbs = [_Preset(tuple(float(v) for v in preset)) for _ in range(T)]
        err = self.errors(keys, tcbs)
        # ---- grow: in every failing span between two keys, a key at its worst frame
        for _ in range(max_rounds):
            grew = False
            for ti, tg in enumerate(self.targets):
                add = set()
                for j, (eu, ed) in enumerate(err[ti]):
                    s = self._frame_score(eu, ed)
                    if s.max() <= 1.0:
                        continue
                    fr = tg.frames[j]
                    span = np.searchsorted(keys[ti], fr, side="left")  # frames in (K[i-1], K[i]] -> i
                    s = np.where(np.isin(fr, keys[ti]), -1.0, s)
                    for sp in np.unique(span[s > 1.0]):
                        sel = np.flatnonzero(span == sp)
                        add.add(int(fr[sel[int(np.argmax(s[sel]))]]))
                if add:
                    keys[ti] = np.array(sorted(set(keys[ti].tolist()) | add), np.int64)
                    grew = True
            if not grew:
                break
            err = self.errors(keys, tcbs)
        # ---- shrink: try removing keys five apart at once (a removal changes the curve only from two
        # keys before to two keys after it, so each is judged on its own span), until none goes
        ok = [self._score(err[ti])[2] <= 1.0 for ti in range(T)]
        for _pass in range(max_rounds):
            removed_any = False
            for offset in range(5):
                trial = list(keys)
                cands: list[list[int]] = [[] for _ in range(T)]
                for ti in range(T):
                    if not ok[ti]:
                        continue
                    k = keys[ti]
                    idx = [i for i in range(offset, len(k), 5) if int(k[i]) not in self.boundary[ti]]
                    if idx:
                        cands[ti] = idx
                        trial[ti] = np.delete(k, idx)
                if not any(cands):
                    continue
                terr = self.errors(trial, tcbs)
                for ti in range(T):
                    if not cands[ti]:
                        continue
                    k = keys[ti]
                    at = np.asarray(cands[ti])
                    lo = k[np.maximum(0, at - 2)]
                    hi = k[np.minimum(len(k) - 1, at + 2)]
                    sc = np.concatenate([self._frame_score(eu, ed) for eu, ed in terr[ti]])
                    fr = self.all_frames[ti]
                    a = np.searchsorted(fr, lo, side="left")
                    b = np.searchsorted(fr, hi, side="right")
                    # the largest score in each [lo, hi] span: a running maximum per span
                    worst = np.array(
                        [sc[x:y].max() if y > x else 0.0 for x, y in zip(a.tolist(), b.tolist())]
                    )
                    drop = at[worst <= 1.0].tolist()
                    if drop:
                        keys[ti] = np.delete(k, drop)
                        removed_any = True
            if not removed_any:
                break
        err = self.errors(keys, tcbs)
        return keys, tcbs, err


def recorded_fits(
    clips: list[ClipSpan],
    targets: list[TrackTarget],
    recorded: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None],
    fps: float,
    tol_units: float,
    tol_degrees: float,
) -> list[TrackFit | None]:
    """Per target, its recorded keys ``(frames, values, tcb)`` as a :class:`TrackFit` where they
    play back, by the package's own spline, within the tolerance of the target at every frame of
    every clip it takes part in (the glTF's animation unchanged since export); else None (fit it)."""
    out: list[TrackFit | None] = [None] * len(targets)
    idx = [i for i, r in enumerate(recorded) if r is not None]
    if not idx:
        return out
    f = Fitter(clips, [targets[i] for i in idx], fps, tol_units, tol_degrees)
    keys, vals, tcbs = [], [], []
    for i in idx:
        r = recorded[i]
        assert r is not None
        fr, v, tcb = r
        keys.append(np.asarray(fr, np.int64))
        vals.append(np.asarray(v, np.float64))
        tcbs.append({int(k): tuple(float(x) for x in row) for k, row in zip(fr.tolist(), tcb)})
    err = f.errors(keys, tcbs, vals)
    for j, i in enumerate(idx):
        wu, wd, sc = f._score(err[j])
        if sc > 1.0:
            continue
        tg = targets[i]
        r = recorded[i]
        assert r is not None
        sampled = sum(int(x.shape[0]) for x in tg.frames)
        out[i] = TrackFit(
            tg.name,
            keys[j],
            np.asarray(r[1], np.float32),
            np.asarray(r[2], np.float32),
            f.bits[j],
            tg.keys_in,
            sampled,
            wu,
            wd,
            True,
            True,
        )
    return out


def _tcb_array(d, frames: np.ndarray) -> np.ndarray:
    """(k, 3) TCB values of the keys at ``frames`` from a :class:`_Preset` (or a plain dict)."""
    default = getattr(d, "default", (0.0, 0.0, 0.0))
    out = np.tile(np.asarray(default, np.float64), (frames.shape[0], 1))
    if len(d):
        ks = np.fromiter(d.keys(), np.int64, len(d))
        vs = np.asarray(list(d.values()), np.float64).reshape(-1, 3)
        pos = np.clip(np.searchsorted(frames, ks), 0, max(0, frames.shape[0] - 1))
        hit = (frames.shape[0] > 0) & (frames[pos] == ks) if frames.shape[0] else np.zeros(len(ks), bool)
        out[pos[hit]] = vs[hit]
    return out


class _Preset(dict):
    """Per-key TCB values with a default for keys not listed."""

    def __init__(self, default):
        super().__init__()
        self.default = tuple(default)

    def get(self, key, default=None):
        return super().get(key, self.default)
