"""What the game shows for a ship at given times: one function for ``pose``, ``render``, ``snapshot``.

A *scenario* is either a named animation (``anim``), a state-machine request
(``action`` "open"/"close" of a ``kind``, from the opposite state, at time 0,
with ``health``), or neither: the start pose (``start`` "placed"/"built" per
MadStartInfo) or the rest pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from madview.anim.player import Player
from madview.anim.pose import Pose, Rig
from madview.anim.states import KINDS, StateMachine
from madview.errors import UsageError
from madview.formats import mad as mad_fmt


@dataclass
class Frame:
    time: float  # seconds since the animation (or the request) started
    animation: str | None  # what is shown (None: rest pose)
    status: str  # "playing", "ended" (--anim past a non-looping end), "paused", "rest", or the kind's status
    pose: Pose
    choice: str | None = None  # the state machine's pick, as text


@dataclass
class Scenario:
    anim: str | None = None
    action: str | None = None  # "open" | "close"
    kind: str | None = None
    health: float = 1.0
    start: str | None = None  # "placed" | "built"
    seed: int | None = None

    def label(self) -> str:
        if self.anim:
            return self.anim
        if self.action:
            return f"{self.action}:{self.kind}@{self.health:g}"
        return self.start or "rest"


def rig_for(ship) -> Rig:
    if ship.mad is None:  # a bare .geo/.peo, or a .shp without its .mad: only the rest pose
        return Rig(mad_fmt.MadFile([], []), ship.objects, ship.parents, ship.rest)
    return Rig.from_ship(ship)


def _health32(sc: Scenario) -> float:
    """The health fraction as the game holds it (float32), so it compares with the float32 thresholds
    exactly: 0.4 against madGunOpenDamagedHealthThreshold 0.4 is not below it."""
    return float(np.float32(sc.health))


def _check_kind(kind: str) -> str:
    k = (kind or "").lower()
    if k not in KINDS:
        raise UsageError(f"unknown animation kind {kind!r}: expected one of {', '.join(KINDS)}")
    return k


def clip_duration(ship, sc: Scenario) -> float:
    """Seconds the scenario's clip lasts (0 for the rest/start pose)."""
    mad = ship.mad
    if mad is None:
        return 0.0
    if sc.anim:
        a = mad.animations[mad.find_animation(sc.anim)]
        return float(np.float32(a.end) - np.float32(a.start))
    if sc.action:
        m = _machine(ship, sc, rig_for(ship))
        frames = m.simulate(_check_kind(sc.kind), sc.action, _health32(sc), [0.0], with_pose=False)
        s = frames[0].shown
        if s.anim_index is None:
            return 0.0
        a = mad.animations[s.anim_index]
        return float(np.float32(a.end) - np.float32(a.start))
    return 0.0


def _machine(ship, sc: Scenario, rig: Rig) -> StateMachine:
    if ship.shp is None:
        raise UsageError(f"{ship.name}: --open/--close need a .shp (this is a bare {next(iter(ship.files), 'file')})")
    player = Player(rig, hold_end=False)
    return StateMachine.from_shp(ship.shp, ship.mad, health=_health32(sc), seed=sc.seed, player=player, rig=rig)


def frames(ship, sc: Scenario, times, rig: Rig | None = None) -> list[Frame]:
    """The pose the game shows at each time of ``times`` (seconds)."""
    times = [float(t) for t in times]
    bad = [t for t in times if not math.isfinite(t)]
    if bad:
        raise UsageError(f"time {bad[0]}: expected a finite number of seconds")
    rig = rig or rig_for(ship)
    out: list[Frame] = []
    if sc.anim and sc.action:
        raise UsageError("give either an animation or --open/--close, not both")
    if sc.anim:
        if ship.mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so no animation {sc.anim!r}")
        p = Player(rig, hold_end=True)
        idx = p.play(sc.anim, paused=True)
        name = ship.mad.animations[idx].name
        for t in times:
            p.seek(t)
            # the game stops a non-looping clip on the tick whose float32 tau passes endTime
            ended = not p.effective_loop and np.float32(np.float32(p.start) + np.float32(t)) > np.float32(p.end)
            out.append(Frame(t, name, "ended" if ended else "playing", p.pose()))
        return out
    if sc.action:
        if ship.mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so nothing to {sc.action}")
        kind = _check_kind(sc.kind)
        m = _machine(ship, sc, rig)
        if any(t < 0 for t in times):
            raise UsageError("times must be >= 0 (seconds after the request)")
        for f in m.simulate(kind, sc.action, _health32(sc), times):
            s = f.shown
            choice = str(s.last_choice) if s.last_choice else None
            out.append(Frame(f.t, s.anim_name, f.status, f.pose, choice))
        return out
    if sc.start and ship.shp is not None and ship.mad is not None:
        m = _machine(ship, sc, rig)
        ch = m.start(sc.start)
        s = m.shown()
        pose = m.pose()
        return [Frame(t, s.anim_name, "paused" if s.anim_index is not None else "rest", pose, str(ch) if ch else None)
                for t in times]
    pose = rig.rest_pose()
    return [Frame(t, None, "rest", pose) for t in times]


def frame_json(ship, f: Frame) -> dict:
    objs = []
    for i, name in enumerate(ship.objects):
        par = int(ship.parents[i])
        objs.append(
            {
                "name": name,
                "parent": ship.objects[par] if par >= 0 else None,
                "animated": bool(f.pose.animated[i]),
                "local": f.pose.local[i].astype(float).tolist(),
                "world": f.pose.world[i].astype(float).tolist(),
            }
        )
    d = {"ship": ship.name, "animation": f.animation, "status": f.status, "time": f.time, "objects": objs}
    if f.choice:
        d["choice"] = f.choice
    return d
