"""The segment lookup without a table (too many distinct key times) gives the table's answer."""

from __future__ import annotations

import numpy as np
import pytest

from madview.anim import tcb
from madview.formats.mad import MadAnimation, MadFile, MadTrack

F32 = np.float32


def _mad(n_tracks: int, seed: int) -> MadFile:
    rng = np.random.default_rng(seed)
    tracks = []
    for t in range(n_tracks):
        n = int(rng.integers(2, 30))
        inner = np.sort(rng.choice(np.arange(1, 500), n, replace=False)).astype(F32) / F32(30)
        times = np.concatenate([[F32(-1), F32(0)], inner, [inner[-1] + F32(1)]]).astype(F32)
        k = times.shape[0]
        tracks.append(MadTrack(f"O{t}", 1, times, np.zeros((k, 3), F32), rng.normal(size=(k, 6)).astype(F32)))
    return MadFile([MadAnimation("A", 0.0, 16.0, 0)], tracks, fps=30.0)


@pytest.mark.parametrize("seed", [0, 1])
def test_search_without_table_equals_table(monkeypatch, seed):
    mad = _mad(120, seed)
    with_table = tcb.TrackSet.from_mad(mad)
    assert with_table.start_table(0.0).table is not None
    monkeypatch.setattr(tcb, "TABLE_LIMIT", 0)
    without = tcb.TrackSet.from_mad(mad)
    assert without.start_table(0.0).table is None
    rng = np.random.default_rng(seed + 10)
    keys = with_table.times[np.isfinite(with_table.times)]
    taus = np.concatenate(
        [
            rng.uniform(-2, 20, 400),
            keys[:300],
            np.nextafter(keys[:300], F32(np.inf)),
            [np.inf, -np.inf, np.nan],
        ]
    ).astype(F32)
    assert np.array_equal(without.segment_index(0.0, taus), with_table.segment_index(0.0, taus))
    for tau in taus[:50]:
        assert np.array_equal(without.segment_index(0.0, tau), with_table.segment_index(0.0, tau))
    va, oka = tcb.evaluate(without, 0.0, taus)
    vb, okb = tcb.evaluate(with_table, 0.0, taus)
    assert np.array_equal(va, vb, equal_nan=True) and np.array_equal(oka, okb)
