"""What the game shows for a ship: one place for ``pose``, ``render``, ``snapshot``, ``export`` (and the viewer's model).

Everything goes through :class:`madview.anim.states.ShipState`, the game's per-ship state.

A *scenario* is a named animation (``anim``), a state-machine request (``action``
"open"/"close" of a ``kind``, with ``health``), or neither: the start pose (``start``
"placed"/"built" per MadStartInfo) or the rest pose. It runs on one of two clocks:

* **smooth** (``clock=None``, :func:`frames`): any time τ. ``anim``: seconds since the clip's
  start (past a non-looping end its last frame, status "ended"). ``action``: from the opposite
  state, the request at time 0, its clip starting at once (the flagged start takes no time).
* **game** (``clock=HZ``, :func:`game_rows`): the game's own tick, dt = float32(1/HZ), row k
  at k/HZ for k = 0..N. Row 0 is the ship as created (start mode applied), before any tick;
  for k >= 1 the requests for tick k (``requests``, in the order given) are made, then tick k
  runs. ``action`` is the request ``1:ACTION:KIND`` made before the scripted ones of tick 1;
  ``anim`` is that clip current at tick 0, advancing each tick until its end stops it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from madview.anim.pose import Pose, Rig
from madview.anim.states import ACCEPTED, KINDS, Request, ShipState, initial_status
from madview.errors import MadviewError, UsageError
from madview.formats import mad as mad_fmt

if TYPE_CHECKING:
    from madview.ship import Ship

F32 = np.float32

#: the most ticks one game-clock run may take (about 17 minutes at 16 Hz)
MAX_TICKS = 16384


@dataclass(frozen=True)
class TickRequest:
    """``--request TICK:ACTION:KIND``: make ``action`` of ``kind`` at game tick ``tick`` (>= 1)."""

    tick: int
    action: str
    kind: str

    def __str__(self) -> str:
        return f"{self.tick}:{self.action}:{self.kind}"


@dataclass
class Frame:
    time: float  # seconds since the animation (or the request) started; game clock: tick / HZ
    animation: str | None  # what is shown (None: rest pose)
    status: (
        str | None
    )  # "playing", "ended" (--anim past a non-looping end), "paused", "rest", or the kind's status
    # (None on the game clock when --kind names no kind the model tracks)
    pose: Pose
    choice: str | None = None  # the state machine's pick, as text
    state: dict = field(default_factory=dict)  # what the model holds (ShipState.snapshot()'s keys)
    ended: bool = False  # --anim past a non-looping end: its last frame is held
    requests: list[dict] = field(default_factory=list)  # the request this row starts from, its outcome
    notes: list[str] = field(default_factory=list)  # what the model noted


@dataclass
class TickRow:
    """One game tick's row: what the game holds and shows after tick ``tick`` ran."""

    tick: int
    time: float  # tick / HZ
    animation: str | None
    anim_time: float | None  # the float32 clip time (absolute .mad time) as a float, or None
    paused: bool
    status: dict[str, str]  # all four kinds
    cued: str | None
    follow_up: str | None
    start_pending: bool
    pose: Pose | None
    notes: list[str] = field(default_factory=list)  # what the model noted during this tick's requests/tick
    state: dict = field(default_factory=dict)  # ShipState.snapshot() after the tick
    requests: list[dict] = field(default_factory=list)  # the requests made at this tick and their outcomes
    choice: str | None = None  # the model's last pick so far, as text


@dataclass
class Scenario:
    anim: str | None = None
    action: str | None = None  # "open" | "close"
    kind: str | None = None
    health: float = 1.0
    start: str | None = None  # "placed" | "built"
    seed: int | None = None
    clock: float | None = None  # game clock ticks per second; None: smooth
    requests: list[TickRequest] = field(default_factory=list)

    def label(self) -> str:
        if self.anim:
            base = self.anim
        elif self.action:
            base = f"{self.action}:{self.kind}@{self.health:g}"
        else:
            base = self.start or "rest"
        if self.clock:
            base += f" @{self.clock:g}Hz" + "".join(f" {r}" for r in self.requests)
        return base

    def all_requests(self) -> list[TickRequest]:
        """The game clock's requests, ``action`` first as tick 1's (stable order within a tick)."""
        out = [TickRequest(1, self.action, self.kind)] if (self.action and self.kind) else []
        return out + list(self.requests)


def rig_for(ship: Ship) -> Rig:
    if ship.mad is None:  # a bare .geo/.peo, or a .shp without its .mad: only the rest pose
        return Rig(mad_fmt.MadFile([], []), ship.objects, ship.parents, ship.rest)
    return Rig.from_ship(ship)


def _health32(sc: Scenario) -> float:
    """The health fraction as the game holds it (float32), so it compares with the float32 thresholds
    exactly: 0.4 against madGunOpenDamagedHealthThreshold 0.4 is not below it."""
    return float(np.float32(sc.health))


def _check_kind(kind: str | None) -> str:
    k = (kind or "").lower()
    if k not in KINDS:
        raise UsageError(f"unknown animation kind {kind!r}: expected one of {', '.join(KINDS)}")
    return k


def ship_state(
    ship: Ship, sc: Scenario | None = None, rig: Rig | None = None, *, hz: float | None = None
) -> ShipState:
    """THE model of ``ship`` for a scenario's health, seed and start mode (what the viewer holds too)."""
    sc = sc or Scenario()
    rig = rig if rig is not None else rig_for(ship)
    return ShipState.from_ship(ship, rig=rig, health=_health32(sc), seed=sc.seed, start_mode=sc.start, hz=hz)


def _needs_shp(ship: Ship, what: str) -> None:
    if ship.shp is None:
        raise UsageError(f"{ship.name}: {what} need a .shp (this is a bare {next(iter(ship.files), 'file')})")


def _kind_clip(m: ShipState, ship: Ship, kind: str, action: str) -> None:
    if not m.reachable(action, kind):
        from madview.anim.states import KIND_KEYS

        have = ", ".join(KIND_KEYS[k] for k in m.anims) or "none"
        raise MadviewError(
            f"{ship.name}: no {KIND_KEYS[kind]} {action} animation (animation kinds it has: {have})"
        )


def request_outcome(m: ShipState, tick: int | None, action: str, kind: str, outcome: str, notes) -> dict:
    """What one request did, as a row lists it: ``made`` (accepted: cued, its clip starts at the
    next tick) or not, the model's ``outcome`` word ("accepted", "follow-up", "ignored",
    "no-clip") and ``why`` (the model's notes; for an accepted request, the pick)."""
    why = list(notes)
    if outcome == ACCEPTED and m.last_choice is not None:
        why.append(f"picked {m.last_choice}; it starts at the next tick")
    return {
        "tick": tick,
        "action": action,
        "kind": kind,
        "made": outcome == ACCEPTED,
        "outcome": outcome,
        "why": "; ".join(why),
    }


def idle_state(animation: str | None = None, anim_time: float | None = None) -> dict:
    """:meth:`ShipState.snapshot`'s keys for a ship no request has touched (a new ship's statuses),
    showing ``animation`` at ``anim_time`` (absolute .mad time) or the rest pose."""
    return {
        "animation": animation,
        "anim_time": anim_time,
        "paused": False,
        "status": initial_status(),
        "cued": None,
        "follow_up": None,
        "start_pending": False,
    }


def _smooth_request_model(ship: Ship, sc: Scenario, rig: Rig) -> tuple[ShipState, str, dict]:
    """A model with ``sc.kind`` in the state opposite to ``sc.action``, the request made and
    started; with the request's outcome (:func:`request_outcome`)."""
    if ship.mad is None:
        raise UsageError(f"{ship.name}: no .mad loaded, so nothing to {sc.action}")
    _needs_shp(ship, "--open/--close")
    assert sc.action is not None  # callers come here only for an --open/--close scenario
    kind = _check_kind(sc.kind)
    m = ship_state(ship, Scenario(health=sc.health, seed=sc.seed), rig)
    _kind_clip(m, ship, kind, sc.action)
    m.set_status(kind, "closed" if sc.action == "open" else "open")
    n0 = len(m.notes)
    outcome = m.request(sc.action, kind)
    made = request_outcome(m, None, sc.action, kind, outcome, m.notes[n0:])
    m.advance(0.0)  # the flagged start: the clip at its startTime, no time moved
    return m, kind, made


def clip_duration(ship: Ship, sc: Scenario) -> float:
    """Seconds the scenario's clip lasts (0 for the rest/start pose)."""
    mad = ship.mad
    if mad is None:
        return 0.0
    if sc.anim:
        a = mad.animations[mad.find_animation(sc.anim)]
        return float(np.float32(a.end) - np.float32(a.start))
    if sc.action:
        m, _, _ = _smooth_request_model(ship, sc, rig_for(ship))
        i = m.current
        if i is None:
            return 0.0
        a = mad.animations[i]
        return float(np.float32(a.end) - np.float32(a.start))
    return 0.0


def frames(ship: Ship, sc: Scenario, times, rig: Rig | None = None) -> list[Frame]:
    """The pose the game shows at each time of ``times`` (seconds). With ``sc.clock`` the game
    clock: each time shows the row of the last tick at or before it (times >= 0)."""
    times = [float(t) for t in times]
    bad = [t for t in times if not math.isfinite(t)]
    if bad:
        raise UsageError(f"time {bad[0]}: expected a finite number of seconds")
    rig = rig or rig_for(ship)
    if sc.anim and sc.action:
        raise UsageError("give either an animation or --open/--close, not both")
    if sc.clock:
        if any(t < 0 for t in times):
            raise UsageError("times must be >= 0 on the game clock (tick 0 is the ship as created)")
        ticks = [int(math.floor(t * sc.clock + 1e-9)) for t in times]
        rows = game_rows(ship, sc, max(ticks, default=0), rig=rig)
        clock_out: list[Frame] = []
        for t, k in zip(times, ticks):
            r = rows[k]
            assert r.pose is not None  # game_rows made with its poses
            clock_out.append(
                Frame(
                    t,
                    r.animation,
                    r.status.get(sc.kind)
                    if sc.kind
                    else ("paused" if r.paused else "playing" if r.animation else "rest"),
                    r.pose,
                    r.choice,
                    state=r.state,
                    notes=r.notes,
                )
            )
        return clock_out
    out: list[Frame] = []
    if sc.anim:
        if ship.mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so no animation {sc.anim!r}")
        from madview.anim.player import Player

        p = Player(rig, hold_end=True)
        idx = p.play(sc.anim, paused=True)
        name = ship.mad.animations[idx].name
        for t in times:
            p.seek(t)
            # the game stops a non-looping clip on the tick whose float32 tau passes endTime
            ended = not p.effective_loop and np.float32(np.float32(p.start) + np.float32(t)) > np.float32(
                p.end
            )
            out.append(
                Frame(
                    t,
                    name,
                    "ended" if ended else "playing",
                    p.pose(),
                    state=idle_state(name, p.tau),
                    ended=bool(ended),
                )
            )
        return out
    if sc.action:
        if any(t < 0 for t in times):
            raise UsageError("times must be >= 0 (seconds after the request)")
        m, kind, made = _smooth_request_model(ship, sc, rig)
        choice = str(m.last_choice) if m.last_choice else None
        now = 0.0
        got: dict[float, Frame] = {}
        for t in sorted(set(times)):
            if t > now:
                m.advance(t - now)
                now = t
            got[t] = Frame(
                t,
                m.current_name,
                m.status[kind],
                m.pose(),
                choice,
                state=m.snapshot(),
                requests=[made],
                notes=list(m.notes),
            )
        return [got[t] for t in times]
    if sc.start and ship.shp is not None and ship.mad is not None:
        m = ship_state(ship, sc, rig)
        ch = m.last_choice if m.current is not None else None
        pose = m.pose()
        shown = m.current_name
        state = m.snapshot()
        return [
            Frame(
                t,
                shown,
                "paused" if shown is not None else "rest",
                pose,
                str(ch) if ch else None,
                state=state,
                notes=list(m.notes),
            )
            for t in times
        ]
    pose = rig.rest_pose()
    return [Frame(t, None, "rest", pose, state=idle_state()) for t in times]


# ------------------------------------------------------------------------------ game clock
def _game_model(ship: Ship, sc: Scenario, rig: Rig) -> ShipState:
    if sc.anim and sc.action:
        raise UsageError("give either an animation or --open/--close, not both")
    reqs = sc.all_requests()
    if reqs:
        if ship.mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so no requests can play")
        _needs_shp(ship, "requests")
    m = ship_state(ship, sc, rig, hz=sc.clock)
    if sc.action:
        _kind_clip(m, ship, _check_kind(sc.kind), sc.action)
    if sc.anim:
        if ship.mad is None:
            raise UsageError(f"{ship.name}: no .mad loaded, so no animation {sc.anim!r}")
        m.play_clip(sc.anim)
    return m


def _row(
    m: ShipState, k: int, hz: float, with_pose: bool, notes: list[str], requests: list[dict] | None = None
) -> TickRow:
    t = m.anim_time
    return TickRow(
        tick=k,
        time=k / hz,
        animation=m.current_name,
        anim_time=None if t is None else float(t),
        paused=m.paused,
        status={kk: m.status[kk] for kk in KINDS},
        cued=None if m.cued is None else str(m.cued),
        follow_up=None if m.follow_up is None else str(m.follow_up),
        start_pending=m.start_pending,
        pose=m.pose() if with_pose and m.rig is not None else None,
        notes=notes,
        state=m.snapshot(),
        requests=list(requests or []),
        choice=None if m.last_choice is None else str(m.last_choice),
    )


def game_rows(
    ship: Ship,
    sc: Scenario,
    ticks: int | None = None,
    rig: Rig | None = None,
    *,
    with_pose: bool = True,
    findings: list | None = None,
) -> list[TickRow]:
    """Rows for ticks 0..``ticks`` on the game clock ``sc.clock`` (None: until the game ends,
    :func:`game_end_tick`). ``findings``: a list the model's findings are added to."""
    if not sc.clock:
        raise UsageError("the game clock needs a rate (--clock HZ)")
    if ticks is None:
        ticks = game_end_tick(ship, sc)
    ticks = int(ticks)
    if ticks < 0:
        raise UsageError(f"--ticks {ticks}: expected 0 or more")
    if ticks > MAX_TICKS:
        raise UsageError(f"--ticks {ticks}: at most {MAX_TICKS} ticks in one run")
    rig = rig or rig_for(ship)
    m = _game_model(ship, sc, rig)
    if findings is not None:
        findings.extend(m.findings)
    by_tick: dict[int, list[TickRequest]] = {}
    for r in sc.all_requests():
        by_tick.setdefault(r.tick, []).append(r)
    rows = [_row(m, 0, sc.clock, with_pose, list(m.notes))]
    for k in range(1, ticks + 1):
        n0 = len(m.notes)
        made = []
        for r in by_tick.get(k, ()):
            n1 = len(m.notes)
            outcome = m.request(r.action, r.kind)
            made.append(request_outcome(m, k, r.action, r.kind, outcome, m.notes[n1:]))
        m.tick()
        rows.append(_row(m, k, sc.clock, with_pose, m.notes[n0:], made))
    return rows


def game_end_tick(ship: Ship, sc: Scenario) -> int:
    """The tick where the game ends the scenario: the first tick at or after the last request
    when nothing more will happen (no start flagged, nothing processed or playing, no
    follow-up). A looping clip never ends: then one more pass through the longest clip (so a
    recording shows a full loop), capped at :data:`MAX_TICKS`."""
    if not sc.clock:
        raise UsageError("the game clock needs a rate (--clock HZ)")
    m = _game_model(ship, sc, rig_for(ship) if ship.mad is not None else rig_for(ship))
    reqs = sc.all_requests()
    last = max((r.tick for r in reqs), default=0)
    longest = 0.0
    for a in getattr(ship.mad, "animations", []) or []:
        d = float(F32(a.end) - F32(a.start))
        if math.isfinite(d):
            longest = max(longest, d)
    cap = min(MAX_TICKS, last + 2 * (int(math.ceil(longest * sc.clock)) + 2) + 2)
    by_tick: dict[int, list[TickRequest]] = {}
    for r in reqs:
        by_tick.setdefault(r.tick, []).append(r)
    if last == 0 and m.idle:
        return 0
    for k in range(1, cap + 1):
        for r in by_tick.get(k, ()):
            m.request(r.action, r.kind)
        m.tick()
        if k >= last and m.idle:
            return k
    return cap


#: the keys of every ``pose --json`` row, on both clocks, in this order (docs/clock.md)
ROW_KEYS = (
    "ship",
    "clock",
    "tick",
    "time",
    "lod",
    "lod_type",
    "distance",
    "lod_reason",
    "animation",
    "anim_time",
    "paused",
    "ended",
    "status",
    "cued",
    "follow_up",
    "start_pending",
    "choice",
    "requests",
    "notes",
    "objects",
)


def level_json(ship: Ship, pick=None, forced: bool = False) -> dict:
    """A row's level fields: ``lod`` (the level drawn), ``lod_type``, ``distance`` (null unless a
    distance picked it) and ``lod_reason`` (one line), from a :class:`madview.lod.Pick` or the
    level the ship shows (``forced``: named by ``--lod``)."""
    from madview.ship import lod_table

    if pick is not None:
        return {
            "lod": pick.level,
            "lod_type": pick.type,
            "distance": pick.distance,
            "lod_reason": pick.reason,
        }
    table = lod_table(ship)
    n = ship.lod_index
    kind = table.levels[n].type if 0 <= n < table.n else "mesh"
    why = "forced by --lod" if forced else "the level shown when no distance picks one"
    return {"lod": n, "lod_type": kind, "distance": None, "lod_reason": f"LOD {n} ({why})"}


def _row_doc(
    ship: Ship,
    *,
    clock: float | None,
    tick: int | None,
    time: float,
    state: dict,
    ended: bool,
    choice: str | None,
    requests: list[dict],
    notes: list[str],
    pose: Pose | None,
    only: list[str] | None,
    level: dict | None,
) -> dict:
    st = state or idle_state()
    d = {
        "ship": ship.name,
        "clock": clock,
        "tick": tick,
        "time": time,
        **(level if level is not None else level_json(ship)),
        "animation": st["animation"],
        "anim_time": st["anim_time"],
        "paused": st["paused"],
        "ended": ended,
        "status": dict(st["status"]),
        "cued": st["cued"],
        "follow_up": st["follow_up"],
        "start_pending": st["start_pending"],
        "choice": choice,
        "requests": list(requests),
        "notes": list(notes),
        "objects": _objects_json(ship, pose, only) if pose is not None else [],
    }
    return d


def row_json(
    ship: Ship,
    r: TickRow,
    objects: list[str] | None = None,
    *,
    clock: float | None = None,
    level: dict | None = None,
) -> dict:
    """A ``pose --clock --json`` row (:data:`ROW_KEYS`); ``level``: :func:`level_json`'s fields
    (None: the level the ship shows); a row whose ``pose`` is None has no objects."""
    return _row_doc(
        ship,
        clock=clock,
        tick=r.tick,
        time=r.time,
        state=r.state,
        ended=False,
        choice=r.choice,
        requests=r.requests,
        notes=r.notes,
        pose=r.pose,
        only=objects,
        level=level,
    )


def frame_json(
    ship: Ship, f: Frame, objects: list[str] | None = None, *, level: dict | None = None, pose: bool = True
) -> dict:
    """A smooth-clock ``pose --json`` row: the same keys as :func:`row_json`'s, ``clock`` and
    ``tick`` null. ``pose`` False: no objects (a level with no mesh)."""
    return _row_doc(
        ship,
        clock=None,
        tick=None,
        time=f.time,
        state=f.state or idle_state(f.animation),
        ended=f.ended,
        choice=f.choice,
        requests=f.requests,
        notes=f.notes,
        pose=f.pose if pose else None,
        only=objects,
        level=level,
    )


def _objects_json(ship: Ship, pose: Pose, only: list[str] | None = None) -> list[dict]:
    objs = []
    for i, name in enumerate(ship.objects):
        if only and name not in only:
            continue
        par = int(ship.parents[i])
        objs.append(
            {
                "name": name,
                "parent": ship.objects[par] if par >= 0 else None,
                "animated": bool(pose.animated[i]),
                "local": pose.local[i],  # arrays: strict_json writes them as lists, one at a time
                "world": pose.world[i],
            }
        )
    return objs


__all__ = [
    "Frame",
    "ROW_KEYS",
    "Request",
    "Scenario",
    "TickRequest",
    "TickRow",
    "clip_duration",
    "frame_json",
    "frames",
    "game_end_tick",
    "game_rows",
    "idle_state",
    "level_json",
    "request_outcome",
    "rig_for",
    "row_json",
    "ship_state",
]
