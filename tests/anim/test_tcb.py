"""TCB spline evaluation against hand-computed values and a scalar reference written from PLAYBACK.md §1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from madview.anim import tcb as tcb_mod
from madview.anim.tcb import TrackSet, evaluate
from madview.formats.mad import MadAnimation, MadFile, MadTrack

F32 = np.float32


# ----------------------------------------------------------------------------------------------
# A scalar reference, written from the text of PLAYBACK.md §1 (plain Python floats, one channel).
def ref_value(T, P, tcb, start, tau):
    """T, P: key times and one channel's values, padding keys included; tcb: list of (t, c, b)."""
    n = len(T)
    k = T.index(start)  # the key whose time equals the start time
    while tau > T[k + 1]:  # advance while tau > T[k+1]
        k += 1
        if k >= n - 2:
            return None  # spline ended
    L = T[k + 1] - T[k]
    s = (tau - T[k]) / L
    h1 = 1 - (3 * s**2 - 2 * s**3)
    h2 = 3 * s**2 - 2 * s**3
    h3 = s**3 - 2 * s**2 + s
    h4 = s**3 - s**2
    a0 = L / (T[k + 1] - T[k - 1])
    a1 = L / (T[k + 2] - T[k])
    t0, c0, b0 = tcb[k]
    t1, c1, b1 = tcb[k + 1]
    A0 = (1 - t0) * (1 + c0) * (1 + b0)
    B0 = (1 - t0) * (1 - c0) * (1 - b0)
    A1 = (1 - t1) * (1 - c1) * (1 + b1)
    B1 = (1 - t1) * (1 + c1) * (1 - b1)
    D = P[k + 1] - P[k]
    return (
        h1 * P[k]
        + h2 * P[k + 1]
        + h3 * a0 * (A0 * (P[k] - P[k - 1]) + B0 * D)
        + h4 * a1 * (A1 * D + B1 * (P[k + 2] - P[k + 1]))
    )


def track(name, times, chan0, tcb=None, bits=1, other=None):
    """A MadTrack: ``chan0`` in channel x; other channels ``other`` (n, 5) or derived."""
    times = np.asarray(times, F32)
    n = len(times)
    vals = np.zeros((n, 6), F32)
    vals[:, 0] = chan0
    if other is not None:
        vals[:, 1:] = other
    t = np.zeros((n, 3), F32) if tcb is None else np.asarray(tcb, F32).reshape(n, 3)
    return MadTrack(name, bits, times, t, vals)


def mad_of(tracks, anims):
    return MadFile([MadAnimation(*a) for a in anims], list(tracks))


def ev1(tr, start, tau, anim=0, anims=None):
    mad = mad_of([tr], anims or [("A", start, 100.0)])
    ts = TrackSet.from_mad(mad)
    res = evaluate(ts, start, tau, anim)
    return res


# Uniform keys at times -1 (pad), 0, 1, 2, 3, 4 (pad) with values pad=1, 1, 3, 2, 5, pad=5
UT = [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0]
UP = [1.0, 1.0, 3.0, 2.0, 5.0, 5.0]


def test_catmull_rom_midpoint_is_minus1_9_9_minus1_over_16():
    tr = track("A", UT, UP)
    # segment k=2 between times 1 and 2, neighbours P[1]=1, P[2]=3, P[3]=2, P[4]=5
    v, valid = ev1(tr, 0.0, 1.5)
    expected = (-1 + 9 * 3 + 9 * 2 - 5) / 16  # = 39/16 = 2.4375, written out by hand
    assert expected == 2.4375
    assert v.dtype == np.float32 and v.shape == (1, 6) and valid.shape == (1,)
    assert v[0, 0] == pytest.approx(expected, abs=1e-6)
    assert valid[0]


def test_catmull_rom_midpoint_every_segment():
    tr = track("A", UT, UP)
    for k in (1, 2, 3):
        v, _ = ev1(tr, 0.0, UT[k] + 0.5)
        want = (-UP[k - 1] + 9 * UP[k] + 9 * UP[k + 1] - UP[k + 2]) / 16
        assert v[0, 0] == pytest.approx(want, abs=1e-6), k


def test_exact_key_values_at_key_times():
    rng = np.random.default_rng(3)
    times = [-1.0, 0.0, 0.25, 0.7, 1.5, 2.0, 3.0]
    vals = rng.uniform(-2, 2, (7, 6)).astype(F32)
    vals[0] = vals[1]
    vals[-1] = vals[-2]
    tcb = rng.uniform(-1, 1, (7, 3)).astype(F32)
    tr = MadTrack("A", 1, np.array(times, F32), tcb, vals)
    ts = TrackSet.from_mad(mad_of([tr], [("A", 0.0, 2.0)]))
    for j in range(1, 6):
        v, valid = evaluate(ts, 0.0, times[j], 0)
        assert np.array_equal(v[0], vals[j]), j  # s = 0 or s = 1: the key value, bit-exact
        assert valid[0]


def test_at_a_key_time_the_segment_ending_there_is_used():
    tr = track("A", UT, UP)
    ts = TrackSet.from_mad(mad_of([tr], [("A", 0.0, 3.0)]))
    assert ts.segment_index(0.0, 1.0)[0] == 1  # s = 1 of segment 1, not s = 0 of segment 2
    assert ts.segment_index(0.0, np.nextafter(F32(1.0), F32(2)))[0] == 2
    assert ts.segment_index(0.0, 0.0)[0] == 1
    assert ts.segment_index(0.0, 3.0)[0] == 3
    assert ts.segment_index(2.0, 2.0)[0] == 3  # starts at the start key, even at its own time
    assert ts.segment_index(2.0, 0.5)[0] == 3  # never before the start key


def test_tension_one_flattens_both_tangents_to_smoothstep():
    tcb = [[1, 0, 0]] * 6
    tr = track("A", UT, UP, tcb)
    # segment 2 (P=3 -> P=2); tangents vanish: v = h1*3 + h2*2
    v, _ = ev1(tr, 0.0, 1.25)
    h2 = 3 * 0.25**2 - 2 * 0.25**3  # 0.15625
    assert h2 == 0.15625
    assert v[0, 0] == pytest.approx(3 - 0.15625, abs=1e-6)  # 2.84375
    v, _ = ev1(tr, 0.0, 1.5)
    assert v[0, 0] == pytest.approx(2.5, abs=1e-6)


def test_tension_minus_one_doubles_the_tangent():
    # only key 2 (start of segment 2) has tension -1: its outgoing tangent doubles (A0 = B0 = 2)
    tcb = np.zeros((6, 3))
    tcb[2, 0] = -1
    tr = track("A", UT, UP, tcb)
    s = 0.5
    h3, h4 = s**3 - 2 * s**2 + s, s**3 - s**2  # 0.125, -0.125
    m0 = 0.5 * (2 * (3 - 1) + 2 * (2 - 3))  # a0 = 1/2 ; = 1.0
    m1 = 0.5 * ((2 - 3) + (5 - 2))  # = 1.0
    want = 0.5 * 3 + 0.5 * 2 + h3 * m0 + h4 * m1  # 2.5 + 0.125 - 0.125 = 2.5
    v, _ = ev1(tr, 0.0, 1.5)
    assert want == 2.5
    assert v[0, 0] == pytest.approx(want, abs=1e-6)
    # tension 0 for comparison: m0 = 0.5 (half), 2.5 + 0.0625 - 0.125 = 2.4375 (the Catmull-Rom value)
    v0, _ = ev1(track("A", UT, UP), 0.0, 1.5)
    assert v0[0, 0] == pytest.approx(2.4375, abs=1e-6)


def test_continuity_on_the_outgoing_and_incoming_tangents():
    # c = +1 at key 2: outgoing (A0 = 2, B0 = 0) uses only the incoming chord P2-P1 = 2
    tcb = np.zeros((6, 3))
    tcb[2, 1] = 1
    v, _ = ev1(track("A", UT, UP, tcb), 0.0, 1.5)
    m0 = 0.5 * (2 * (3 - 1))  # 2.0
    m1 = 0.5 * ((2 - 3) + (5 - 2))  # 1.0
    assert v[0, 0] == pytest.approx(2.5 + 0.125 * m0 - 0.125 * m1, abs=1e-6)  # 2.625
    # c = +1 at key 3 (end of segment 2): incoming (A1 = 0, B1 = 2) uses only the next chord P4-P3 = 3
    tcb = np.zeros((6, 3))
    tcb[3, 1] = 1
    v, _ = ev1(track("A", UT, UP, tcb), 0.0, 1.5)
    m0 = 0.5 * ((3 - 1) + (2 - 3))  # 0.5
    m1 = 0.5 * (2 * (5 - 2))  # 3.0
    assert v[0, 0] == pytest.approx(2.5 + 0.125 * m0 - 0.125 * m1, abs=1e-6)  # 2.1875
    # c = -1 at key 3: A1 = 2, B1 = 0: only the segment chord D = -1
    tcb = np.zeros((6, 3))
    tcb[3, 1] = -1
    v, _ = ev1(track("A", UT, UP, tcb), 0.0, 1.5)
    m1 = 0.5 * (2 * (2 - 3))  # -1.0
    assert v[0, 0] == pytest.approx(2.5 + 0.125 * 0.5 - 0.125 * m1, abs=1e-6)  # 2.6875


def test_bias_weights_the_previous_or_next_chord():
    # b = +1 at key 2: A0 = 2, B0 = 0 (overshoot: previous chord); b = -1: A0 = 0, B0 = 2
    for b, m0 in ((1, 0.5 * 2 * (3 - 1)), (-1, 0.5 * 2 * (2 - 3))):
        tcb = np.zeros((6, 3))
        tcb[2, 2] = b
        v, _ = ev1(track("A", UT, UP, tcb), 0.0, 1.5)
        assert v[0, 0] == pytest.approx(2.5 + 0.125 * m0 - 0.125 * 1.0, abs=1e-6), b
    # b = +1 at key 3: A1 = 2, B1 = 0 (incoming side: segment chord only)
    tcb = np.zeros((6, 3))
    tcb[3, 2] = 1
    v, _ = ev1(track("A", UT, UP, tcb), 0.0, 1.5)
    assert v[0, 0] == pytest.approx(2.5 + 0.125 * 0.5 - 0.125 * (0.5 * 2 * (2 - 3)), abs=1e-6)


def test_uneven_key_spacing_uses_the_a0_a1_ratios():
    T = [-1.0, 0.0, 1.0, 3.0, 4.0, 5.0]
    P = [0.0, 0.0, 2.0, -1.0, 1.0, 1.0]
    tr = track("A", T, P)
    # segment 2: L = 2, a0 = 2 / (3 - 0) = 2/3, a1 = 2 / (4 - 1) = 2/3; s at tau = 1.5 is 0.25
    s = 0.25
    h1, h2 = 1 - (3 * s * s - 2 * s**3), 3 * s * s - 2 * s**3
    h3, h4 = s**3 - 2 * s * s + s, s**3 - s * s
    m0 = (2 / 3) * ((2 - 0) + (-1 - 2))
    m1 = (2 / 3) * ((-1 - 2) + (1 - -1))
    want = h1 * 2 + h2 * -1 + h3 * m0 + h4 * m1
    v, _ = ev1(tr, 0.0, 1.5)
    assert v[0, 0] == pytest.approx(want, abs=1e-6)
    assert want == pytest.approx(ref_value(T, P, [(0, 0, 0)] * 6, 0.0, 1.5))


def test_against_the_scalar_reference_all_channels_random_tcb():
    rng = np.random.default_rng(11)
    tracks, refs = [], []
    for i in range(5):
        n_real = 3 + i
        gaps = rng.uniform(0.05, 0.6, n_real - 1)
        real_t = np.concatenate([[0.0], np.cumsum(gaps)]).astype(F32)
        end = F32(real_t[-1])
        times = np.concatenate([[F32(-1)], real_t, [F32(4.5)]]).astype(F32)
        vals = rng.uniform(-3, 3, (n_real, 6)).astype(F32)
        vals = np.concatenate([vals[:1], vals, vals[-1:]])
        tcb = rng.uniform(-1, 1, (n_real + 2, 3)).astype(F32)
        tracks.append(MadTrack(f"T{i}", 1, times, tcb, vals))
        refs.append(
            (times.astype(float).tolist(), vals.astype(float), tcb.astype(float).tolist(), float(end))
        )
    ts = TrackSet.from_mad(mad_of(tracks, [("A", 0.0, 3.0)]))
    taus = np.linspace(0, 3.5, 57).astype(F32)
    vals, valid = evaluate(ts, 0.0, taus, 0)
    assert vals.shape == (57, 5, 6) and valid.shape == (57, 5)
    for ti, (T, V, C, end) in enumerate(refs):
        for ni, tau in enumerate(taus.astype(float)):
            for c in range(6):
                want = ref_value(T, V[:, c].tolist(), C, 0.0, tau)
                if want is None:  # ended: the viewer holds the last real key
                    assert tau > end
                    assert not valid[ni, ti]
                    assert vals[ni, ti, c] == F32(V[-2, c])
                else:
                    assert valid[ni, ti]
                    assert vals[ni, ti, c] == pytest.approx(want, abs=2e-5, rel=2e-6), (ti, tau, c)


def test_scalar_and_array_tau_shapes():
    ts = TrackSet.from_mad(mad_of([track("A", UT, UP), track("B", UT, UP)], [("A", 0.0, 3.0)]))
    v, ok = evaluate(ts, 0.0, 1.5)
    assert v.shape == (2, 6) and ok.shape == (2,)
    v, ok = evaluate(ts, 0.0, np.array([0.5, 1.5, 2.5]))
    assert v.shape == (3, 2, 6) and ok.shape == (3, 2) and v.dtype == np.float32
    v2, _ = evaluate(ts, 0.0, np.array([[0.5, 1.5, 2.5]]))
    assert v2.shape == (1, 3, 2, 6)
    assert np.array_equal(v2[0], v)
    res = evaluate(ts, None, 1.5, anim_index=0)
    assert res.values.shape == (2, 6) and res.findings == []


def test_padding_layout_and_bits():
    a = track("A", UT, UP, bits=0b101)
    b = track("B", [-1.0, 0.0, 1.0, 2.0], [0, 0, 1, 1], bits=0b10)
    ts = TrackSet.from_mad(mad_of([a, b], [("X", 0.0, 1.0), ("Y", 0.0, 1.0), ("Z", 0.0, 1.0)]))
    assert ts.times.shape == (2, 6) and ts.values.shape == (2, 6, 6) and ts.tcb.shape == (2, 6, 3)
    assert list(ts.nkeys) == [6, 4]
    assert np.all(np.isinf(ts.times[1, 4:]))
    assert list(ts.participating(0)) == [True, False]
    assert list(ts.participating(1)) == [False, True]
    assert list(ts.participating(2)) == [True, False]
    assert ts.anim_names == ["X", "Y", "Z"]


def test_participation_sets_valid_and_filters_findings():
    a = track("A", UT, UP, bits=0b01)
    b = track("B", [-1.0, 0.5, 1.0, 2.0], [0, 0, 1, 1], bits=0b10)  # no key at 0.0
    ts = TrackSet.from_mad(mad_of([a, b], [("X", 0.0, 1.0), ("Y", 0.5, 1.0)]))
    res = evaluate(ts, 0.0, 0.5, 0)
    assert list(res.valid) == [True, False]
    assert res.findings == []  # B does not take part in X: not reported
    res = evaluate(ts, 0.0, 0.5)  # no animation index: every track considered
    # B has no key at 0.0: evaluated from key 0 (the padding key), segment 0 lacks key -1
    assert [f.code for f in res.findings] == ["ANIM_NO_START_KEY", "ANIM_MISSING_PADDING_KEY"]
    assert all(f.objects == ["B"] for f in res.findings)


def test_missing_start_key_evaluates_from_the_nearest_earlier_key_and_reports():
    T = [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0]
    tr = track("Hatch", T, UP)
    mad = mad_of([tr], [("Open", 1.5, 3.0)])
    ts = TrackSet.from_mad(mad)
    res = evaluate(ts, 1.5, 1.75, 0)
    v, valid = res
    assert not valid[0]
    assert len(res.findings) == 1
    f = res.findings[0]
    assert f.code == "ANIM_NO_START_KEY" and f.severity == "error"
    assert "Hatch" in f.message and "Open" in f.message and f.animation == "Open" and f.objects == ["Hatch"]
    # nearest earlier key is key 2 (time 1.0): segment 2, as the reference started from time 1.0
    assert v[0, 0] == pytest.approx(ref_value(T, UP, [(0, 0, 0)] * 6, 1.0, 1.75), abs=1e-6)


def test_spline_end_holds_the_last_real_key():
    tr = track("A", UT, UP)
    ts = TrackSet.from_mad(mad_of([tr], [("A", 0.0, 3.0)]))
    res = evaluate(ts, 0.0, 3.5, 0)
    assert res.values[0, 0] == 5.0 and not res.valid[0]
    assert [f.code for f in res.findings] == ["ANIM_SPLINE_ENDED"]
    assert res.findings[0].severity == "info"
    res = evaluate(ts, 0.0, 50.0, 0)  # past the padding key too
    assert res.values[0, 0] == 5.0 and not res.valid[0]


def test_zero_length_segment_no_nan_and_reported():
    # keys 2 and 3 share time 1.0
    T = [-1.0, 0.0, 1.0, 1.0, 2.0, 3.0]
    tr = MadTrack(
        "Flap", 1, np.array(T, F32), np.zeros((6, 3), F32), np.tile(np.array(UP, F32)[:, None], (1, 6))
    )
    ts = TrackSet.from_mad(mad_of([tr], [("Go", 1.0, 2.0)]))
    with np.errstate(all="raise"):
        res = evaluate(ts, 1.0, np.array([1.0, 1.5, 2.0]), 0)
    assert np.isfinite(res.values).all()
    # start key is key 2 (first with time 1.0); at tau = 1.0 segment 2 has L = 0: key 3 shown
    assert res.values[0, 0, 0] == UP[3]
    assert not res.valid[0, 0]
    codes = {f.code for f in res.findings}
    assert "ANIM_ZERO_LENGTH_SEGMENT" in codes
    msg = next(f.message for f in res.findings if f.code == "ANIM_ZERO_LENGTH_SEGMENT")
    assert "Flap" in msg and "key 2" in msg
    # tau = 1.5 is on segment 3 (1.0 -> 2.0), a real segment: a0 = L / (T[4] - T[2]) = 1 / 1
    s = 0.5
    m0 = 1.0 * (UP[3] - UP[2] + UP[4] - UP[3])
    m1 = 0.5 * (UP[4] - UP[3] + UP[5] - UP[4])
    want = 0.5 * UP[3] + 0.5 * UP[4] + (s**3 - 2 * s * s + s) * m0 + (s**3 - s * s) * m1
    assert res.valid[1, 0]
    assert res.values[1, 0, 0] == pytest.approx(want, abs=1e-6)


def test_zero_tangent_span_gives_zero_weight_not_nan():
    # T[k+1] == T[k-1] cannot happen with increasing keys; build a non-monotonic track on purpose
    T = [-1.0, 1.0, 0.0, 1.0, 2.0, 3.0]
    tr = track("Odd", T, UP)
    ts = TrackSet.from_mad(mad_of([tr], [("Go", 0.0, 2.0)]))
    with np.errstate(all="raise"):
        res = evaluate(ts, 0.0, 0.5, 0)
    assert np.isfinite(res.values).all()
    assert any(
        f.code == "ANIM_ZERO_TANGENT_SPAN" and "Odd" in f.message and "key 2" in f.message
        for f in res.findings
    )
    # a0 = 0: the outgoing tangent has zero weight, the incoming one stays (a1 = 1/2)
    s = 0.5
    m1 = 0.5 * ((UP[3] - UP[2]) + (UP[4] - UP[3]))
    want = 0.5 * UP[2] + 0.5 * UP[3] + (s**3 - s * s) * m1
    assert res.values[0, 0] == pytest.approx(want, abs=1e-6)


def test_missing_padding_keys_no_nan_and_reported():
    # real keys only, no padding: start key 0 -> segment 0 needs key -1
    tr = track("Bare", [0.0, 1.0], [2.0, 4.0])
    ts = TrackSet.from_mad(mad_of([tr], [("Go", 0.0, 1.0)]))
    with np.errstate(all="raise"):
        res = evaluate(ts, 0.0, np.array([0.0, 0.5, 1.0]), 0)
    assert np.isfinite(res.values).all()
    assert not res.valid.any()
    f = [f for f in res.findings if f.code == "ANIM_MISSING_PADDING_KEY"]
    assert f and "Bare" in f[0].message and "key 0" in f[0].message
    # neighbours clamped to the nearest existing key: a flat-tangent-free Hermite from 2 to 4
    assert res.values[0, 0, 0] == 2.0
    # track with a single key, and one with none
    one = track("One", [0.0], [7.0])
    none = MadTrack("None", 1, np.zeros(0, F32), np.zeros((0, 3), F32), np.zeros((0, 6), F32))
    ts = TrackSet.from_mad(mad_of([one, none], [("Go", 0.0, 1.0)]))
    with np.errstate(all="raise"):
        res = evaluate(ts, 0.0, 0.5, 0)
    assert np.isfinite(res.values).all() and not res.valid.any()
    assert res.values[0, 0] == 7.0


def test_no_tracks_at_all():
    ts = TrackSet.from_mad(mad_of([], [("Go", 0.0, 1.0)]))
    v, ok = evaluate(ts, 0.0, 0.5, 0)
    assert v.shape == (0, 6) and ok.shape == (0,)
    v, ok = evaluate(ts, 0.0, np.zeros(4), 0)
    assert v.shape == (4, 0, 6)


def test_non_monotonic_times_follow_the_games_loop():
    # the game advances while tau > T[k+1]; it stops at the first later key >= tau
    T = [-1.0, 0.0, 2.0, 1.0, 3.0, 4.0, 5.0]
    tr = track("W", T, [0, 0, 1, 2, 3, 4, 4])
    ts = TrackSet.from_mad(mad_of([tr], [("Go", 0.0, 3.0)]))
    assert ts.segment_index(0.0, 1.5)[0] == 1  # 1.5 > T[2] = 2? no
    assert ts.segment_index(0.0, 2.5)[0] == 3  # past 2 (k=2), past 1 (k=3), not past 3
    assert ts.segment_index(0.0, 0.5)[0] == 1


def test_fallback_segment_lookup_matches_the_table(monkeypatch):
    rng = np.random.default_rng(5)
    tracks = []
    for i in range(4):
        real = np.sort(rng.choice(np.arange(1, 60), 8, replace=False)).astype(F32) / F32(30)
        real = np.concatenate([[F32(0)], real])
        times = np.concatenate([[F32(-1)], real, [F32(3)]]).astype(F32)
        v = rng.uniform(-1, 1, (len(times), 6)).astype(F32)
        tracks.append(MadTrack(f"T{i}", 1, times, rng.uniform(-1, 1, (len(times), 3)).astype(F32), v))
    mad = mad_of(tracks, [("A", 0.0, 2.0)])
    taus = np.linspace(-0.1, 2.2, 300)
    a = evaluate(TrackSet.from_mad(mad), 0.0, taus, 0)
    monkeypatch.setattr(tcb_mod, "TABLE_LIMIT", 0)
    ts2 = TrackSet.from_mad(mad)
    assert ts2.start_table(0.0).table is None
    b = evaluate(ts2, 0.0, taus, 0)
    assert np.array_equal(a.values, b.values) and np.array_equal(a.valid, b.valid)


def test_start_must_match_bit_exactly():
    # 1/30 as float32 vs as float64: only the float32 value matches the key
    f30 = F32(1) / F32(30)
    T = [-1.0, 0.0, float(f30), float(F32(2) / F32(30)), 1.0, 2.0]
    tr = track("A", T, [0, 0, 1, 2, 3, 3])
    ts = TrackSet.from_mad(mad_of([tr], [("A", float(f30), 1.0)]))
    assert evaluate(ts, float(f30), 0.05, 0).findings == []
    # a start time that is not a key
    res = evaluate(ts, 1 / 30 + 1e-4, 0.05)
    assert [f.code for f in res.findings] == ["ANIM_NO_START_KEY"]


def test_float32_arithmetic():
    tr = track("A", UT, UP)
    ts = TrackSet.from_mad(mad_of([tr], [("A", 0.0, 3.0)]))
    v, _ = evaluate(ts, 0.0, math.pi / 3)
    assert v.dtype == np.float32
