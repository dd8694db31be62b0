"""Kochanek-Bartels (TCB) Hermite splines of a .MAD, evaluated the way Homeworld does.

Every track of a :class:`~madview.formats.mad.MadFile` is packed into one
:class:`TrackSet` so that :func:`evaluate` computes all tracks and all six
channels (x, y, z, h, p, b) in one vectorised call, for one time or an array
of times. The facts reproduced (``shared/spec/PLAYBACK.md`` §1):

* segment k runs from key k to key k+1, and only ``1 <= k <= n-3`` is a real
  segment (key 0 and key n-1 are padding keys);
* the current key index starts at the key whose time is **float32-equal** to
  the animation's start time and advances while ``tau > T[k+1]`` (so at a key
  time the value comes from the segment ending there, s = 1);
* once k reaches n-2 the spline has ended;
* the Hermite/TCB formula with ``a0 = L / (T[k+1]-T[k-1])`` and
  ``a1 = L / (T[k+2]-T[k])`` (no extra 1/2), in float32.

Where the game has no answer, the viewer's choices (documented, and reported
as :class:`~madview.findings.Finding`):

* **spline ended** (tau past a track's last real key): the value of the last
  real key ``P[n-2]`` is held (``P[n-1]`` for a track of under 4 keys); ``valid`` is False. (The player clamps time to
  the animation's end, which is a key of every well-formed track, so this is
  only seen for broken tracks.) Severity info.
* **no key at the start time** (the game reads past its arrays): the curve is
  evaluated from the nearest earlier key (key 0 if there is none); ``valid`` is
  False. Severity error.
* **missing padding keys** (segment ``k < 1`` or a neighbour ``k+2`` beyond
  the array): the missing neighbour is replaced by the nearest key that
  exists; ``valid`` is False. Severity error.
* **zero-length segment** (``T[k+1] == T[k]``): the value of key k+1 (s = 1);
  a zero tangent span (``T[k+1] == T[k-1]`` or ``T[k+2] == T[k]``) gives that
  tangent a zero weight. No division by zero, no NaN. Severity warning.

Performance: all per-segment quantities that do not depend on tau (key values,
the two TCB tangents, the segment start and length) are computed once in
:meth:`TrackSet.from_mad`; per start time a table maps the interval of the
merged key timeline containing tau straight to every track's segment index,
so an evaluation is one ``searchsorted``, two gathers and ~20 float32 array
operations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from madview.findings import ERROR, INFO, WARNING, Finding

F32 = np.float32

# per-(track, segment) row layout of TrackSet.rows
_T0, _L = 0, 1
_P0 = slice(2, 8)
_P1 = slice(8, 14)
_M0 = slice(14, 20)
_M1 = slice(20, 26)
_ROW = 26

# per-(track, segment) problem codes (TrackSet.seg_code)
OK = 0
PADDING = 1  # k < 1, or k + 2 beyond the keys: a neighbour key is missing
ZERO_LENGTH = 2  # T[k+1] == T[k]
ZERO_SPAN = 3  # T[k+1] == T[k-1] or T[k+2] == T[k]
ENDED = 4  # k >= n - 2: the spline has ended (last real key held)

_CODE_NAMES = {
    PADDING: "ANIM_MISSING_PADDING_KEY",
    ZERO_LENGTH: "ANIM_ZERO_LENGTH_SEGMENT",
    ZERO_SPAN: "ANIM_ZERO_TANGENT_SPAN",
    ENDED: "ANIM_SPLINE_ENDED",
}
NO_START_KEY = "ANIM_NO_START_KEY"

# above this many table entries per start time, segment lookup falls back to
# a per-track searchsorted (huge files only)
TABLE_LIMIT = 4_000_000


class EvalResult(tuple):
    """``(values, valid)`` — unpacks as a pair — with ``.findings`` attached.

    ``values``: float32 (T, 6) for a scalar tau, (N, T, 6) for a tau array.
    ``valid``: bool (T,) / (N, T): the game's spline produces this value
    (start key found exactly, a real segment, no degenerate division, and,
    when an animation index was given, the track takes part in it).
    ``findings``: list of :class:`Finding` for the problems met (tracks that
    take part only, when an animation index was given).
    """

    findings: list[Finding]

    def __new__(cls, values: np.ndarray, valid: np.ndarray, findings: list[Finding]) -> EvalResult:
        self = super().__new__(cls, (values, valid))
        self.findings = findings
        return self

    @property
    def values(self) -> np.ndarray:
        return self[0]

    @property
    def valid(self) -> np.ndarray:
        return self[1]


@dataclass
class _StartTable:
    start: np.float32
    k0: np.ndarray  # (T,) start key index per track
    found: np.ndarray  # (T,) bool: a key float32-equal to start exists
    cum: np.ndarray  # (T, K) float32: -inf for j <= k0, running max of T[k0+1..j], +inf padding
    edges: np.ndarray | None  # (M,) sorted unique finite key times after the start keys
    table: np.ndarray | None  # (M + 1, T) int32: segment index for tau in (edges[i-1], edges[i]]
    start_findings: dict = field(default_factory=dict)  # track index -> Finding (no start key)


class TrackSet:
    """Every track of a .mad packed into padded arrays.

    Attributes (T tracks, K = the largest key count):

    ``names`` list[str]; ``times`` float32 (T, K), padded with +inf;
    ``values`` float32 (T, K, 6), padded with each track's last value;
    ``tcb`` float32 (T, K, 3), padded with 0; ``nkeys`` int64 (T,);
    ``bits`` int64 (T,) animation bits; ``anim_names`` list[str];
    ``anim_start`` / ``anim_end`` float32 (A,); ``anim_loop`` bool (A,);
    ``rows`` float32 (T*K, 26): per segment k of track t the precomputed
    ``T[k], L, P[k], P[k+1], a0*(A0*(P[k]-P[k-1]) + B0*D), a1*(A1*D + B1*(P[k+2]-P[k+1]))``;
    ``seg_code`` int8 (T, K): problem code per segment (0 = a real segment).
    """

    def __init__(
        self,
        names,
        times,
        values,
        tcb,
        nkeys,
        bits,
        anim_names=(),
        anim_start=(),
        anim_end=(),
        anim_loop=(),
        fps: float = 30.0,
    ):
        self.names = list(names)
        self.times = np.asarray(times, F32)
        self.values = np.asarray(values, F32)
        self.tcb = np.asarray(tcb, F32)
        self.nkeys = np.asarray(nkeys, np.int64)
        self.bits = np.asarray(bits, np.int64)
        self.anim_names = list(anim_names)
        self.anim_start = np.asarray(anim_start, F32).reshape(-1)
        self.anim_end = np.asarray(anim_end, F32).reshape(-1)
        self.anim_loop = np.asarray(anim_loop, bool).reshape(-1)
        self.fps = float(fps)
        self.n_tracks, self.n_keys = self.times.shape
        self._base = np.arange(self.n_tracks, dtype=np.int64) * self.n_keys
        self._build_segments()
        self._tables: dict[int, _StartTable] = {}

    # ------------------------------------------------------------------ build
    @classmethod
    def from_mad(cls, mad) -> TrackSet:
        """Pack ``mad.tracks`` (padding keys included, as stored) and ``mad.animations``."""
        tracks = list(mad.tracks)
        T = len(tracks)
        ns = [int(np.asarray(t.times).reshape(-1).shape[0]) for t in tracks]
        K = max([1, *ns])
        times = np.full((T, K), np.inf, F32)
        values = np.zeros((T, K, 6), F32)
        tcb = np.zeros((T, K, 3), F32)
        for i, (t, n) in enumerate(zip(tracks, ns)):
            if n == 0:
                continue
            times[i, :n] = np.asarray(t.times, F32).reshape(n)
            values[i, :n] = np.asarray(t.values, F32).reshape(n, 6)
            values[i, n:] = values[i, n - 1]
            tcb[i, :n] = np.asarray(t.tcb, F32).reshape(n, 3)
        anims = list(mad.animations)
        return cls(
            [t.name for t in tracks],
            times,
            values,
            tcb,
            ns,
            [int(t.animation_bits) & 0xFFFFFFFF for t in tracks],
            [a.name for a in anims],
            [a.start for a in anims],
            [a.end for a in anims],
            [bool(int(a.flags) & 1) for a in anims],
            getattr(mad, "fps", 30.0),
        )

    def _build_segments(self) -> None:
        T, K = self.n_tracks, self.n_keys
        n = self.nkeys[:, None]  # (T,1)
        k = np.arange(K)[None, :]  # (1,K)
        ti = np.arange(T)[:, None]

        def idx(j):
            return np.clip(j, 0, np.maximum(n - 1, 0))

        km1, k0, k1, k2 = idx(k - 1), idx(k), idx(k + 1), idx(k + 2)
        tm = self.times[ti, km1]
        t0 = self.times[ti, k0]
        t1 = self.times[ti, k1]
        t2 = self.times[ti, k2]
        pm, p0, p1, p2 = (self.values[ti, j] for j in (km1, k0, k1, k2))
        c0 = self.tcb[ti, k0]
        c1 = self.tcb[ti, k1]
        one = F32(1)
        with np.errstate(all="ignore"):
            L = (t1 - t0).astype(F32)
            d0 = (t1 - tm).astype(F32)
            d1 = (t2 - t0).astype(F32)
            a0 = np.where(d0 != 0, L / np.where(d0 != 0, d0, one), F32(0)).astype(F32)
            a1 = np.where(d1 != 0, L / np.where(d1 != 0, d1, one), F32(0)).astype(F32)
            ten0, con0, bia0 = c0[..., 0], c0[..., 1], c0[..., 2]
            ten1, con1, bia1 = c1[..., 0], c1[..., 1], c1[..., 2]
            A0 = (one - ten0) * (one + con0) * (one + bia0)
            B0 = (one - ten0) * (one - con0) * (one - bia0)
            A1 = (one - ten1) * (one - con1) * (one + bia1)
            B1 = (one - ten1) * (one + con1) * (one - bia1)
            D = p1 - p0
            M0 = a0[..., None] * (A0[..., None] * (p0 - pm) + B0[..., None] * D)
            M1 = a1[..., None] * (A1[..., None] * D + B1[..., None] * (p2 - p1))

        code = np.zeros((T, K), np.int8)
        # a well-padded track (n >= 4) has ended once k reaches n-2; a shorter one
        # (padding keys missing) only past its last key, and that is a padding problem
        short = n < 4
        ended = (k >= n - 1) | ((k == n - 2) & ~short)
        padding = ((k < 1) | (k + 2 > n - 1) | short) & ~(ended & ~short)
        zero_len = (L == 0) & ~ended
        zero_span = ((d0 == 0) | (d1 == 0)) & ~ended & ~zero_len
        code[np.broadcast_to(zero_span, (T, K))] = ZERO_SPAN
        code[np.broadcast_to(zero_len, (T, K))] = ZERO_LENGTH
        code[np.broadcast_to(padding, (T, K))] = PADDING
        code[np.broadcast_to(ended & ~short, (T, K))] = ENDED
        self.seg_code = code
        self.seg_valid = (code == OK).reshape(-1)

        rows = np.zeros((T, K, _ROW), F32)
        rows[..., _T0] = t0
        rows[..., _L] = L
        rows[..., _P0] = p0
        rows[..., _P1] = p1
        rows[..., _M0] = M0
        rows[..., _M1] = M1
        # Rows that must give a constant: t0 = 0, L = inf makes s = +-0 exactly, so
        # h1 = 1, h2 = h3 = h4 = 0 and the value is P0 exactly.
        hold = np.where(self.nkeys >= 4, self.nkeys - 2, self.nkeys - 1)
        last_real = self.values[np.arange(T), np.clip(hold, 0, K - 1)]  # (T,6)
        const = ended | zero_len | ~np.isfinite(L)
        cval = np.where(ended[..., None], last_real[:, None, :], p1)  # zero-length: key k+1
        rows[..., _T0] = np.where(const, F32(0), rows[..., _T0])
        rows[..., _L] = np.where(const, F32(np.inf), rows[..., _L])
        for sl in (_P0, _P1):
            rows[..., sl] = np.where(const[..., None], cval, rows[..., sl])
        for sl in (_M0, _M1):
            rows[..., sl] = np.where(const[..., None] | ~np.isfinite(rows[..., sl]), F32(0), rows[..., sl])
        self.rows = rows.reshape(T * K, _ROW)

    # ------------------------------------------------------------ start table
    def start_table(self, start) -> _StartTable:
        """The (cached) segment lookup for one start time (float32-exact key match)."""
        s = F32(start)
        key = int(np.array(s, F32).view(np.int32))
        tab = self._tables.get(key)
        if tab is None:
            tab = self._build_start_table(s)
            self._tables[key] = tab
        return tab

    def _build_start_table(self, start: np.float32) -> _StartTable:
        T, K = self.n_tracks, self.n_keys
        times = self.times
        eq = times == start
        found = eq.any(axis=1)
        k0 = np.argmax(eq, axis=1)
        earlier = np.where(times < start, times, -np.inf)
        has_earlier = (earlier > -np.inf).any(axis=1)
        k_earlier = np.where(has_earlier, np.argmax(earlier, axis=1), 0)
        k0 = np.where(found, k0, k_earlier).astype(np.int64)
        j = np.arange(K)[None, :]
        after = j > k0[:, None]
        cum = np.where(after, times, -np.inf).astype(F32)
        cum = np.maximum.accumulate(cum, axis=1)
        cum = np.where(j >= self.nkeys[:, None], np.inf, cum).astype(F32)
        finite = np.isfinite(cum)
        edges = np.sort(cum[finite])  # distinct values, sorted (np.unique would import numpy.ma)
        edges = edges[np.concatenate(([True], edges[1:] != edges[:-1]))[: edges.size]].astype(F32)
        M = edges.shape[0]
        table = None
        if (M + 1) * max(T, 1) <= TABLE_LIMIT:
            pos = np.full((T, K), M + 1, np.int64)  # +inf: never counted
            pos[cum == -np.inf] = -1  # always counted
            pos[finite] = np.searchsorted(edges, cum[finite], side="left")
            hist = np.zeros((T, M + 3), np.int64)
            np.add.at(hist, (np.repeat(np.arange(T), K), (pos + 1).reshape(-1)), 1)
            count = np.cumsum(hist, axis=1)[:, : M + 1]  # count[t, i] = #{j: pos < i}
            table = np.ascontiguousarray((count - 1).T, dtype=np.int32)
            table = np.maximum(table, 0)
            edges_out = edges
        else:
            edges_out = None
        tab = _StartTable(start, k0, found, cum, edges_out, table)
        for t in np.flatnonzero(~found):
            tab.start_findings[int(t)] = (float(times[t, k0[t]]) if self.nkeys[t] else None, int(k0[t]))
        return tab

    def segment_index(self, start, tau) -> np.ndarray:
        """The game's current key index k per track: int64 (T,) or (N, T)."""
        tab = self.start_table(start)
        tau = np.asarray(tau, F32)
        return self._segments(tab, tau)

    def _segments(self, tab: _StartTable, tau: np.ndarray) -> np.ndarray:
        if tab.table is not None:
            assert tab.edges is not None  # edges and table are built together
            i = np.searchsorted(tab.edges, tau, side="left")
            return tab.table[i]
        # no table (too many distinct key times): a binary search on every track's row at once,
        # log2(K) vectorised steps; the same answer as searchsorted(cum[t], tau, "left") - 1
        flat = tau.reshape(-1)
        cum = tab.cum
        T, K = cum.shape
        out = np.empty((flat.shape[0], T), np.int64)
        base = np.arange(T, dtype=np.int64) * K
        cflat = cum.reshape(-1)
        n_lead = np.count_nonzero(cum == -np.inf, axis=1)
        n_finite = np.count_nonzero(cum < np.inf, axis=1)
        for c0 in range(0, flat.shape[0], 256):  # bounded temporaries for long batches
            ft = flat[c0 : c0 + 256, None]
            lo = np.zeros((ft.shape[0], T), np.int64)
            hi = np.full((ft.shape[0], T), K, np.int64)
            while True:
                active = lo < hi
                if not active.any():
                    break
                mid = (lo + hi) >> 1
                go = active & (cflat[base + np.minimum(mid, K - 1)] < ft)
                lo = np.where(go, mid + 1, lo)
                hi = np.where(active & ~go, mid, hi)
            # as the table counts: the keys up to the start always (tau = -inf too), and a NaN
            # tau past every finite key
            lo = np.maximum(lo, n_lead)
            nan = np.isnan(ft[:, 0])
            if nan.any():
                lo[nan] = n_finite
            out[c0 : c0 + 256] = lo - 1
        return np.maximum(out, 0).reshape(tau.shape + (T,))

    def participating(self, anim_index: int) -> np.ndarray:
        """bool (T,): tracks whose animation bits have bit ``anim_index``."""
        return (self.bits >> int(anim_index)) & 1 == 1


def evaluate(ts: TrackSet, start, tau, anim_index: int | None = None) -> EvalResult:
    """All tracks, all six channels at time(s) ``tau`` of an animation starting at ``start``.

    ``start``: the animation's start time (float32-exact; None = that of ``anim_index``).
    ``tau``: absolute time on the .mad timeline (not since the start), a scalar
    or an array (N,); computed in float32.
    ``anim_index``: when given, ``valid`` also requires the track to take part in
    that animation, and findings name only the tracks that take part.

    Returns :class:`EvalResult` ``(values, valid)`` — float32 (T, 6) and bool (T,)
    for a scalar tau, (N, T, 6) and (N, T) for an array — with ``.findings``.
    """
    if start is None:
        if anim_index is None:
            raise ValueError("evaluate: give a start time or an animation index")
        start = ts.anim_start[int(anim_index)]
    tab = ts.start_table(start)
    tau32 = np.asarray(tau, F32)
    scalar = tau32.ndim == 0
    tau2 = tau32.reshape(-1)
    k = ts._segments(tab, tau2)  # (N, T)
    idx = k + ts._base  # (N, T)
    g = np.take(ts.rows, idx, axis=0)  # (N, T, 26)
    tt = tau2[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (tt - g[..., _T0]) / g[..., _L]
    s2 = s * s
    s3 = s2 * s
    h2 = F32(3) * s2 - F32(2) * s3
    h1 = F32(1) - h2
    h3 = s3 - F32(2) * s2 + s
    h4 = s3 - s2
    # v = h1*P[k] + h2*P[k+1] + h3*M0 + h4*M1, summed left to right, one scratch buffer
    v = np.multiply(h1[..., None], g[..., _P0])
    tmp = np.multiply(h2[..., None], g[..., _P1])
    v += tmp
    np.multiply(h3[..., None], g[..., _M0], out=tmp)
    v += tmp
    np.multiply(h4[..., None], g[..., _M1], out=tmp)
    v += tmp
    valid = ts.seg_valid[idx] & tab.found
    part = None
    if anim_index is not None:
        part = ts.participating(anim_index)
        valid &= part
    findings = []
    problem = ~valid if part is None else ~valid & part
    if problem.any():
        findings = _findings(ts, tab, k, valid, part, anim_index)
    if scalar:
        return EvalResult(v[0], valid[0], findings)
    shape = tau32.shape
    return EvalResult(v.reshape(shape + v.shape[1:]), valid.reshape(shape + valid.shape[1:]), findings)


def _anim_label(ts: TrackSet, start, anim_index) -> str:
    if anim_index is not None and 0 <= int(anim_index) < len(ts.anim_names):
        return ts.anim_names[int(anim_index)]
    return f"start {float(start):g}"


def _findings(ts: TrackSet, tab: _StartTable, k, valid, part, anim_index) -> list[Finding]:
    out: list[Finding] = []
    label = _anim_label(ts, tab.start, anim_index)
    anim_name = label if anim_index is not None else None
    considered = np.ones(ts.n_tracks, bool) if part is None else part
    for t, (ktime, kk) in sorted(tab.start_findings.items()):
        if not considered[t]:
            continue
        where = (
            f"evaluating from the nearest earlier key {kk} (time {ktime:g})"
            if ktime is not None
            else "the track has no keys"
        )
        out.append(
            Finding(
                NO_START_KEY,
                ERROR,
                f"track {ts.names[t]!r} has no key at the start time {float(tab.start)!r} of animation "
                f"{label!r} (the game reads past its arrays); {where}",
                objects=[ts.names[t]],
                animation=anim_name,
            )
        )
    codes = ts.seg_code.reshape(-1)[k + ts._base]  # (N, T)
    bad = (codes != OK) & considered[None, :]
    if bad.any():
        pairs = np.unique(np.stack([np.nonzero(bad)[1], k[bad], codes[bad]], axis=1), axis=0)
        for t, kk, c in pairs:
            t, kk, c = int(t), int(kk), int(c)
            name = ts.names[t]
            n = int(ts.nkeys[t])
            if c == ENDED:
                msg = (
                    f"track {name!r}: the spline has ended (key index {kk} >= n-2 = {n - 2}: time past "
                    f"its last real key) in animation {label!r}; holding the last real key value"
                )
                sev = INFO
            elif c == PADDING:
                msg = (
                    f"track {name!r}: segment at key {kk} needs a neighbour key that does not exist "
                    f"({n} keys; padding keys missing?) in animation {label!r}; using the nearest key"
                )
                sev = ERROR
            elif c == ZERO_LENGTH:
                msg = (
                    f"track {name!r}: zero-length segment at key {kk} (keys {kk} and {kk + 1} share time "
                    f"{float(ts.times[t, kk]):g}) in animation {label!r}; showing key {kk + 1}"
                )
                sev = WARNING
            else:
                msg = (
                    f"track {name!r}: zero tangent span at key {kk} (duplicate key times) in animation "
                    f"{label!r}; that tangent is given zero weight"
                )
                sev = WARNING
            out.append(Finding(_CODE_NAMES[c], sev, msg, objects=[name], animation=anim_name))
    return out
