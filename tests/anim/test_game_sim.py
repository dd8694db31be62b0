"""An independent simulation of PLAYBACK.md §4–§5, written here from the spec (it calls nothing in
madview), run over random ships and random request scripts and compared row by row with the
package (``scenario.game_rows`` and, for some, ``madview pose --clock --json``).

The documented picks are reproduced: no seed -> the first listed name; a seed ->
``random.Random(seed).randrange(n)`` for each pick among n > 1 names, in the order the picks
are made.
"""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from tests.anim.gameships import write_ship

F32 = np.float32
KINDS = ("gun", "dock", "special", "door")
START_STATUS = {
    ("r1", "heavydefender"): {"placed": ("gun", "closed"), "built": ("gun", "closed")},
    ("r1", "probe"): {"built": ("dock", "closed")},
    ("r2", "heavycorvette"): {"built": ("dock", "closed")},
}


class Spec:
    """PLAYBACK.md §5 for one ship, from the text."""

    def __init__(self, clips, groups, *, gun_thr, wing_thr, health, seed, start, start_info, race, name, hz):
        self.clips = {n: (F32(a), F32(b), lp) for n, a, b, lp in clips}
        self.groups = groups
        self.thr = {"gun": gun_thr, "special": gun_thr, "dock": wing_thr, "door": None}
        self.health = F32(health)
        self.rng = random.Random(seed) if seed is not None else None
        self.dt = F32(1.0 / hz)
        self.status = {"gun": "none", "dock": "none", "special": "none", "door": "closed"}
        self.cur = None  # [name, time, paused]
        self.cue = None  # (kind, action, name)
        self.flag = False
        self.busy = False
        self.slot = None  # (action, kind)
        if start and start_info and start_info[start][0] == 1 and start_info[start][1]:
            self.cur = [start_info[start][1], self.clips[start_info[start][1]][0], True]
            hit = START_STATUS.get((race.lower(), name.lower()), {}).get(start)
            if hit:
                self.status[hit[0]] = hit[1]

    def group(self, kind, which):
        g = self.groups.get(kind)
        if g is None:
            return []
        i = {"open": 0, "close": 1, "damaged_open": 2, "damaged_close": 3}[which]
        return g[i] if i < len(g) else []

    def request(self, action, kind):
        normal = self.group(kind, action)
        if not normal:
            return
        s = self.status[kind]
        mine = ("open", "opening") if action == "open" else ("closed", "closing")
        other = "closing" if action == "open" else "opening"
        if s in mine:
            return
        if s == other:
            self.slot = (action, kind)
            return
        dam = self.group(kind, "damaged_" + action)
        t = self.thr[kind]
        names = dam if (t is not None and self.health < F32(t) and dam) else normal
        j = 0 if (len(names) == 1 or self.rng is None) else self.rng.randrange(len(names))
        self.status[kind] = "opening" if action == "open" else "closing"
        self.cue = (kind, action, names[j])
        self.flag = True
        self.busy = True

    def advance(self):
        """§4 for the current clip; True when it stopped."""
        name, t, _ = self.cur
        a, b, lp = self.clips[name]
        nt = F32(t + self.dt)
        if nt > b:
            if lp:
                self.cur[1] = F32(F32(nt - b) + a)
                return False
            self.cur = None
            return True
        self.cur[1] = nt
        return False

    def tick(self):
        if self.flag:
            self.cur = [self.cue[2], self.clips[self.cue[2]][0], False]
            self.flag = False
            return
        if self.busy:
            if self.cur is not None and self.advance():
                kind, action, _ = self.cue
                self.busy = False
                self.status[kind] = "open" if action == "open" else "closed"
                first = None
                if kind != "door" and action == "close":
                    first = self.group(kind, "open")
                elif kind == "door" and action == "open":
                    first = self.group(kind, "close")
                if first:
                    self.cur = [first[0], self.clips[first[0]][0], True]
                if self.slot is not None:
                    fu = self.slot
                    self.request(*fu)
                    self.slot = None
            return
        if self.cur is not None and not self.cur[2]:
            self.advance()

    def row(self, k, hz):
        return {
            "tick": k,
            "time": k / hz,
            "animation": None if self.cur is None else self.cur[0],
            "anim_time": None if self.cur is None else float(self.cur[1]),
            "paused": False if self.cur is None else self.cur[2],
            "status": dict(self.status),
        }


def random_case(rng: random.Random):
    """A random ship (clips, groups, thresholds, start info, type) and a random request script."""
    clips, groups = [], {}
    t = 0.0
    hz = rng.choice([16, 16, 64, 30])

    def clip(name, loop=False):
        nonlocal t
        dur = rng.choice([0.25, 0.5, 1.5, 1.5333333, 0.3, 0.0625, 0.2, 1 / 30])
        start = t + rng.choice([0.0, 1 / 30])
        clips.append((name, start, start + dur, loop))
        t = start + dur + 1 / 30
        return name

    for kind in KINDS:
        if rng.random() < 0.15:
            continue
        n_groups = 2 if kind == "door" else 4
        gs = []
        for gi in range(n_groups):
            if gi >= 2 and rng.random() < 0.5:
                gs.append([])
                continue
            if rng.random() < 0.1:
                gs.append([])
                continue
            gs.append(
                [clip(f"{kind}_{gi}_{j}", loop=rng.random() < 0.1) for j in range(rng.choice([1, 1, 2, 3]))]
            )
        if kind == "dock":  # the .shp reader applies the count swap; keep both counts equal here
            gs[1] = (gs[1] + gs[0])[: len(gs[0])] if len(gs[1]) != len(gs[0]) else gs[1]
            if len(gs[1]) < len(gs[0]):
                gs[0] = gs[0][: len(gs[1])]
        groups[kind] = gs
    if not clips:
        groups["gun"] = [[clip("gun_0_0")], [clip("gun_1_0")], [], []]
    names = [c[0] for c in clips]
    race, name = rng.choice(
        [("R1", "HeavyDefender"), ("R1", "Probe"), ("R2", "HeavyCorvette"), ("R1", "Other"), ("R2", "Probe")]
    )
    si = None
    if rng.random() < 0.8:
        si = {
            "placed": (rng.choice([0, 1, 1]), rng.choice(names)),
            "built": (rng.choice([0, 1, 1]), rng.choice(names)),
        }
    gun_thr = rng.choice([0.0, 0.4, 0.4, 0.5, 1.0])
    wing_thr = rng.choice([0.0, 0.25, 0.4, 0.4, 1.0])
    # at the float32 boundary of 0.4 often: equal as float32 but below as a double, and just below
    health = rng.choice(
        [0.0, 0.2, 0.399999995, 0.399999995, 0.4, 0.5, 1.0, float(np.nextafter(F32(0.4), F32(0)))]
    )
    seed = rng.choice([None, None, 7, 12345])
    start = rng.choice([None, "placed", "built"])
    ticks = rng.randint(1, 80)
    reqs = []
    for _ in range(rng.choice([0, 3, 8, 16, 30])):
        reqs.append((rng.randint(1, ticks), rng.choice(["open", "close"]), rng.choice(KINDS)))
    # requests are made in the order given; keep them grouped by tick but shuffle within
    reqs.sort(key=lambda r: r[0])
    return dict(
        clips=clips,
        groups=groups,
        race=race,
        name=name,
        si=si,
        gun_thr=gun_thr,
        wing_thr=wing_thr,
        health=health,
        seed=seed,
        start=start,
        ticks=ticks,
        reqs=reqs,
        hz=hz,
    )


def expected_rows(case):
    spec = Spec(
        case["clips"],
        case["groups"],
        gun_thr=case["gun_thr"],
        wing_thr=case["wing_thr"],
        health=case["health"],
        seed=case["seed"],
        start=case["start"],
        start_info=case["si"],
        race=case["race"],
        name=case["name"],
        hz=case["hz"],
    )
    out = [spec.row(0, case["hz"])]
    for k in range(1, case["ticks"] + 1):
        for tk, action, kind in case["reqs"]:
            if tk == k:
                spec.request(action, kind)
        spec.tick()
        out.append(spec.row(k, case["hz"]))
    return out


def write_case(tmp_path, i, case):
    si = case["si"]
    info = (
        None if si is None else f"{si['placed'][0]} , {si['placed'][1]} , {si['built'][0]} , {si['built'][1]}"
    )
    return write_ship(
        tmp_path / f"c{i}",
        case["name"],
        case["clips"],
        case["groups"],
        race=case["race"],
        gun_threshold=case["gun_thr"],
        wing_threshold=case["wing_thr"],
        start_info=info,
    )


def package_rows(shp, case):
    from madview.scenario import Scenario, TickRequest, game_rows
    from madview.ship import load_ship

    ship = load_ship(shp)
    sc = Scenario(
        health=case["health"],
        seed=case["seed"],
        start=case["start"],
        clock=case["hz"],
        requests=[TickRequest(*r) for r in case["reqs"]],
    )
    return [
        {
            "tick": r.tick,
            "time": r.time,
            "animation": r.animation,
            "anim_time": r.anim_time,
            "paused": r.paused,
            "status": r.status,
        }
        for r in game_rows(ship, sc, case["ticks"], with_pose=False)
    ]


def test_random_scripts_match_an_independent_simulation(tmp_path):
    rng = random.Random(20261221)
    busy = 0
    for i in range(200):
        case = random_case(rng)
        shp = write_case(tmp_path, i, case)
        want = expected_rows(case)
        got = package_rows(shp, case)
        assert len(got) == len(want)
        for w, g in zip(want, got):
            assert g == w, (i, case, w, g)
        busy += sum(1 for w in want if w["animation"] is not None)
    assert busy > 1000  # the scripts do play clips (not only rest poses)


def test_random_scripts_through_the_cli(tmp_path, capsys):
    from madview import cli

    rng = random.Random(5)
    for i in range(12):
        case = random_case(rng)
        shp = write_case(tmp_path, i, case)
        argv = [
            "pose",
            str(shp),
            "--clock",
            str(case["hz"]),
            "--ticks",
            str(case["ticks"]),
            "--health",
            repr(case["health"]),
            "--json",
        ]
        if case["seed"] is not None:
            argv += ["--seed", str(case["seed"])]
        if case["start"]:
            argv += ["--start", case["start"]]
        for r in case["reqs"]:
            argv += ["--request", f"{r[0]}:{r[1]}:{r[2]}"]
        rc = cli.main(argv)
        out, err = capsys.readouterr()
        assert rc == 0, err
        got = [json.loads(x) for x in out.splitlines()]
        want = expected_rows(case)
        assert len(got) == len(want)
        for w, g in zip(want, got):
            assert {k: g[k] for k in w} == w, (i, case)
            assert g["ship"] == case["name"] and g["objects"]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_simulation_itself_follows_a_hand_worked_sequence(seed):
    """The independent model against a sequence worked by hand (so it is not trivially equal to
    whatever the package does): open gun at 1, close at 3, 16 Hz, clips 0..0.25 and 0.5..0.75."""
    case = dict(
        clips=[("O", 0.0, 0.25, False), ("C", 0.5, 0.75, False)],
        groups={"gun": [["O"], ["C"], [], []]},
        race="R1",
        name="X",
        si=None,
        gun_thr=0.0,
        wing_thr=0.0,
        health=1.0,
        seed=seed,
        start=None,
        ticks=12,
        reqs=[(1, "open", "gun"), (3, "close", "gun")],
        hz=16,
    )
    rows = expected_rows(case)
    assert [(r["animation"], r["anim_time"]) for r in rows] == [
        (None, None),
        ("O", 0.0),
        ("O", 0.0625),
        ("O", 0.125),
        ("O", 0.1875),
        ("O", 0.25),
        (None, None),
        ("C", 0.5),
        ("C", 0.5625),
        ("C", 0.625),
        ("C", 0.6875),
        ("C", 0.75),
        ("O", 0.0),
    ]
    assert [r["status"]["gun"] for r in rows] == ["none"] + ["opening"] * 5 + ["closing"] * 6 + ["closed"]
