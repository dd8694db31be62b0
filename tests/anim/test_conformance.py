"""The game's own local matrices for shared/vectors/conformance.mad, matched to 1e-5."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from madview.anim.player import Player
from madview.anim.pose import Rig, local_matrices
from madview.anim.tcb import TrackSet, evaluate
from madview.formats import mad as mad_fmt
from tests import support

F32 = np.float32
# the vectors are required (CI has shared/ beside the clone): missing is a failure, not a skip
VDIR = support.vector("conformance.mad.json").parent


@pytest.fixture(scope="module")
def data():
    mad = mad_fmt.read(VDIR / "conformance.mad")
    cases = json.loads((VDIR / "conformance.mad.json").read_text())["cases"]
    return mad, cases


def case_ids():
    path = VDIR / "conformance.mad.json"
    if not path.is_file():  # one case, which fails for want of ../shared (tests/conftest.py)
        return ["no-shared-vectors"]
    cases = json.loads(path.read_text())["cases"]
    return [f"{c['animation']}@{c['time']}" for c in cases]


def test_the_vectors_cover_loop_clamp_and_every_track(data):
    mad, cases = data
    assert len(cases) >= 18
    names = {n for c in cases for n in c["local"]}
    assert names == {t.name for t in mad.tracks}
    assert any(mad.animations[mad.find_animation(c["animation"])].loop for c in cases)


def test_every_case_through_the_player(data):
    mad, cases = data
    names = [t.name for t in mad.tracks]
    rig = Rig(mad, names, [-1] * len(names), np.tile(np.eye(4, dtype=F32), (len(names), 1, 1)))
    assert rig.findings == []
    player = Player(rig)
    worst = 0.0
    for c in cases:
        player.play(c["animation"])
        player.seek(c["time"])  # seconds since the start; wraps (loop) or clamps past the end
        pose = player.pose()
        assert pose.findings == []
        for name, m in c["local"].items():
            i = names.index(name)
            assert pose.animated[i], (c["animation"], name)
            err = float(np.abs(pose.local[i] - np.asarray(m, np.float64)).max())
            worst = max(worst, err)
            assert err <= 1e-5, (c["animation"], c["time"], name, err)
    assert worst <= 1e-5


@pytest.mark.parametrize("i", range(len(case_ids())), ids=case_ids())
def test_case_with_evaluate_and_local_matrices(data, i):
    mad, cases = data
    c = cases[i]
    ts = TrackSet.from_mad(mad)
    a = mad.find_animation(c["animation"])
    an = mad.animations[a]
    start, end = F32(an.start), F32(an.end)
    tau = F32(start + F32(c["time"]))
    if tau > end:  # the game's rule, written out here
        tau = (
            F32(float(start) + math.fmod(float(tau) - float(end), float(end) - float(start)))
            if an.loop
            else end
        )
    values, valid = evaluate(ts, an.start, tau, a)
    M = local_matrices(values)
    for name, m in c["local"].items():
        j = ts.names.index(name)
        assert valid[j]
        assert np.allclose(M[j], np.asarray(m), atol=1e-5, rtol=0), (name, M[j], m)


def test_batch_matches_the_vectors(data):
    mad, cases = data
    names = [t.name for t in mad.tracks]
    rig = Rig(mad, names, [-1] * len(names), np.tile(np.eye(4, dtype=F32), (len(names), 1, 1)))
    player = Player(rig)
    for anim in {c["animation"] for c in cases}:
        sub = [c for c in cases if c["animation"] == anim]
        taus = []
        for c in sub:
            player.play(anim)
            player.seek(c["time"])
            taus.append(player.tau)
        W = rig.pose_batch(mad.find_animation(anim), taus)
        for k, c in enumerate(sub):
            for name, m in c["local"].items():
                assert np.allclose(W[k, names.index(name)], np.asarray(m), atol=1e-5, rtol=0)
