"""Which animation plays: the ship's state, tick by tick (PLAYBACK.md §5), on a game or a smooth clock.

:class:`ShipState` is THE model of what the game shows for one ship; ``pose``, ``render``,
``snapshot``, ``export`` (through :mod:`madview.scenario`) and the viewer all use it. It holds,
as the game does per ship:

* ``status``: one status per kind, **all four kinds always** — ``"none"``, ``"closed"``,
  ``"opening"``, ``"open"``, ``"closing"``. A new ship has gun, dock and special at ``none``
  and the door at ``closed`` (a kind the .shp does not declare keeps that forever);
* one **current** animation (``current`` / ``current_name``, ``paused``, ``anim_time``: the
  float32 time the game holds, absolute on the .mad timeline, so a clip starts at its
  ``startTime``), or none (the rest pose);
* one **cued** request (:class:`Cue`: the clip the last accepted request picked, its kind and
  action) and ``start_pending``, the flag that starts it at the next tick;
* ONE **follow-up** slot for the whole ship (:class:`Request` or None).

A request (:meth:`request`) follows §5 word for word: no clip in the kind's normal group ->
nothing; *open*/*opening* (close: *closed*/*closing*) -> ignored; the opposite motion running
(*closing* for open) -> the follow-up slot becomes this request; otherwise (*closed*, *none*,
close: *open*, *none*) the clip is picked, the status becomes *opening*/*closing*, the cue is
replaced and its start is flagged for the next tick.

A **tick** (:meth:`tick`, dt = 1/``hz`` in float32, PLAYBACK.md §4) does exactly one of:
1. a start is flagged: the current animation is stopped, the cued clip starts at its
   startTime (time not advanced) and the flag clears;
2. else a request is being processed (from its acceptance until its clip ends): the clock
   advances; when the clip ends, the *cued* kind becomes *open*/*closed*; then gun/dock/special
   after a close pause their first normal open clip at its start, the door after an open pauses
   its first close clip, anything else shows the rest pose; then the follow-up slot, if it holds
   a request, is made (its clip starts at the next tick) and the slot clears;
3. else a current, unpaused animation just advances; its end stops it, statuses unchanged.

The **smooth clock** (:meth:`advance`, any dt >= 0, ``speed`` applies) runs the same three
steps with the viewer's player rules (a loop wraps with fmod, the viewer's loop/speed
overrides apply): a flagged start is one call that moves no time; a clip ends when its time
passes endTime, as in the game. :meth:`update` is what a viewer calls once per frame with the
wall-clock seconds: on a game clock it runs as many ticks as have fallen due (times ``speed``).

Choices where the spec is silent (also in docs/clock.md and docs/fidelity.md):

* **Picks** are deterministic: with ``seed=None`` the first name listed in the group; with an
  int seed ``random.Random(seed).randrange(len(group))`` per pick, in request order. Every pick is
  a :class:`Choice` saying which and why. The Dock count swap is the .shp reader's
  ``AnimGroups.effective`` (what the game uses); the random index over the crosswise count is
  not reproduced (a checker warns about differing group sizes).
* **Start statuses** (MadStartInfo) are set when the start pose is applied (the mode's flag is
  1 and it names an animation): R1 HeavyDefender gun *closed* (placed, built), R1 Probe dock
  *closed* (built), R2 HeavyCorvette dock *closed* (built); race = the folder the .shp is in,
  type = the .shp's name, both compared case-insensitively. Without a start pose nothing is set.
* A request for a kind the .shp lacks, or whose normal group is empty, does nothing (the game's
  rule); it is recorded in ``notes``.
* A name the .mad lacks is an error finding when the model is built; a request that would
  play it raises :class:`~madview.errors.AnimationNotFound` (the game aborts).
* ``anim_time`` is the absolute .mad time (the game's variable), not seconds since the start.
* A looping clip on the game clock wraps with the one float32 subtraction of §4; when drawn, a
  time still past endTime (dt longer than the loop) is wrapped with the fmod rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from madview.anim.player import Player, clock_findings, resolve_animation
from madview.errors import AnimationNotFound, MadviewError
from madview.findings import Finding
from madview.formats.shp import KIND_KEYS, KINDS

if TYPE_CHECKING:
    import random

    from madview.ship import Ship

F32 = np.float32

NONE, CLOSED, OPENING, OPEN, CLOSING = "none", "closed", "opening", "open", "closing"
STATUSES = (NONE, CLOSED, OPENING, OPEN, CLOSING)
ACTIONS = ("open", "close")
START_MODES = ("placed", "built")

#: PLAYBACK.md §5: the status a new ship has, per kind.
INITIAL_STATUS = {"gun": NONE, "dock": NONE, "special": NONE, "door": CLOSED}

#: PLAYBACK.md §5 "Start pose": (race, ship type) -> {start mode: (kind, status)}. Casefolded.
START_STATUS = {
    ("r1", "heavydefender"): {"placed": ("gun", CLOSED), "built": ("gun", CLOSED)},
    ("r1", "probe"): {"built": ("dock", CLOSED)},
    ("r2", "heavycorvette"): {"built": ("dock", CLOSED)},
}

#: What triggers each kind in the game (PLAYBACK.md §5's last paragraph), for a viewer's panel.
TRIGGERS = {
    "gun": "opens when the ship starts firing (fighters on an attack run); closes when its attack order "
    "ends or the ship is disabled",
    "dock": "closes before the ship docks; opens after it launches; closes when the ship is disabled",
    "door": "opens and closes as ships dock with or launch from this mothership-like ship",
    "special": "ship-specific: Probe / Proximity Sensor deploying, Gravity Well Generator field, Resource "
    "Controller / Advanced Support Frigate C… dock point in use, P2 fuel pod docking, salvage grip; "
    "closes when the ship is disabled",
}

#: Game clock rates a viewer offers (the original game: 16; HomeworldSDL's default: 64).
GAME_CLOCKS = (16, 64)


def initial_status() -> dict[str, str]:
    """The four statuses of a new ship (PLAYBACK.md §5)."""
    return dict(INITIAL_STATUS)


def ship_type(ship: Ship) -> tuple[str, str]:
    """(race, type) as the game knows a ship: the race folder its .shp is in ("R1") and its name.

    The race is the folder the .shp is in (``Ship.race``); when that is not a race folder (a ship
    kept in a folder of its own, ``R1/Probe/Probe.shp``), the nearest enclosing folder named like
    one (R1, R2, P1, P2, P3, ...) is taken."""
    import re

    race = ship.race or ""
    disp = (ship.files.get("shp") or "").replace("\\", "/")
    if ".big:" in disp.lower():
        disp = disp[disp.lower().rindex(".big:") + 5 :]
    parts = [p for p in disp.split("/") if p][:-1]
    if not race and parts:
        race = parts[-1]
    looks = re.compile(r"^[A-Za-z]\d$")
    if not looks.match(race):
        for p in reversed(parts):
            if looks.match(p):
                race = p
                break
    return race, ship.name or ""


def _f32(x) -> np.float32:
    return F32(x)


@dataclass
class Choice:
    """One animation pick: what was played for a request, and why."""

    kind: str
    action: str  # "open" | "close" | "start"
    name: str  # as written in the .shp
    index: int  # in the .mad
    damaged: bool  # picked from the damaged group
    reason: str  # e.g. "health 0.3 < threshold 0.5 and the damaged group is not empty"
    candidates: list[str] = field(default_factory=list)
    pick: str = ""  # "only one listed" / "first of 2 listed (no seed)" / "random.Random(3) picked 2 of 3"

    def __str__(self) -> str:
        which = "damaged" if self.damaged else "normal"
        return f"{self.kind} {self.action}: {self.name!r} ({which}; {self.reason}; {self.pick})"


@dataclass(frozen=True)
class Request:
    """A request as the game makes it: ``action`` ("open"/"close") of ``kind``."""

    action: str
    kind: str

    def __str__(self) -> str:
        return f"{self.action} {self.kind}"


@dataclass(frozen=True)
class Cue:
    """The cued request: the clip the last accepted request picked."""

    kind: str
    action: str
    index: int  # in the .mad
    name: str  # the .mad's spelling
    choice: Choice

    def __str__(self) -> str:
        return f"{self.action} {self.kind}: {self.name}"


#: what :meth:`ShipState.request` did
ACCEPTED, FOLLOW_UP, IGNORED, NO_CLIP = "accepted", "follow-up", "ignored", "no-clip"


class ShipState:
    """The game's per-ship animation state (PLAYBACK.md §5), on a game clock (``hz``) or a smooth one.

    ``anims``: the ShpFile's ``anims`` (kind -> AnimGroups with ``.open/.close/.damaged_open/
    .damaged_close``); ``mad``: the MadFile; ``rig``: a :class:`~madview.anim.pose.Rig` for
    poses (None: clock only); ``gun_threshold`` / ``wing_threshold``: the .shp's; ``health``:
    0..1 (compared in float32); ``seed``: None = first listed, int = seeded picks;
    ``start_info``: MadStartInfo; ``race``/``ship_name``: the ship's type (start statuses);
    ``start_mode``: "placed" / "built" / None, applied at once (:meth:`start`); ``hz``: the game
    clock's ticks per second for :meth:`tick` / :meth:`update` (None: the smooth clock).
    """

    def __init__(
        self,
        anims: dict | None,
        mad,
        *,
        rig=None,
        gun_threshold: float = 0.0,
        wing_threshold: float = 0.0,
        health: float = 1.0,
        seed: int | None = None,
        start_info=None,
        race: str = "",
        ship_name: str = "",
        start_mode: str | None = None,
        hz: float | None = None,
        file: str | None = None,
        player: Player | None = None,
    ):
        self.anims = {k: g for k, g in dict(anims or {}).items()}
        for kind in self.anims:
            if kind not in KINDS:
                raise MadviewError(f"unknown animation kind {kind!r}; expected one of {', '.join(KINDS)}")
        if mad is None and rig is None and player is None:
            raise ValueError("ShipState needs a mad, a rig or a player")
        self.player = player if player is not None else Player(rig, mad=mad if mad is not None else rig.mad)
        self.mad = self.player.mad
        self.rig = self.player.rig
        self.gun_threshold = float(gun_threshold)
        self.wing_threshold = float(wing_threshold)
        self.health = float(health)
        self.seed = seed
        self.rng: random.Random | None = None
        if seed is not None:  # imported only for a seeded pick (`render` loads GL libraries meanwhile)
            import random

            self.rng = random.Random(seed)
        self.start_info = start_info
        self.race = race or ""
        self.ship_name = ship_name or ""
        self.file = file if file is not None else getattr(self.mad, "path", None)
        self.hz: float | None = None
        self.set_clock(hz)
        self._due = 0.0  # wall seconds not yet ticked (game clock in update())
        self.ticks = 0  # ticks run since the ship was created (start())
        self.choices: list[Choice] = []
        self.notes: list[str] = []
        self.findings: list[Finding] = []
        self.index: dict[str, int | None] = {}
        self._resolve_names()
        self.findings.extend(clock_findings(self.mad, file=self.file))
        self.status: dict[str, str] = initial_status()
        self.cued: Cue | None = None
        self.follow_up: Request | None = None
        self.start_pending = False
        self.processing = False
        self.start_mode: str | None = None
        self.start(start_mode)

    @classmethod
    def from_ship(cls, ship: Ship, rig=None, **kw) -> ShipState:
        """The model of a loaded :class:`~madview.ship.Ship` (its .shp groups, thresholds,
        MadStartInfo, race and name; a ship without .shp has no groups: every request does nothing)."""
        shp = ship.shp
        race, name = ship_type(ship)
        kw.setdefault("race", race)
        kw.setdefault("ship_name", name)
        if shp is not None:
            kw.setdefault("gun_threshold", shp.gun_threshold)
            kw.setdefault("wing_threshold", shp.wing_threshold)
            kw.setdefault("start_info", shp.start_info)
            kw.setdefault("file", shp.path)
        anims = shp.anims if shp is not None else None
        mad = ship.mad
        if mad is None:
            from madview.formats import mad as mad_fmt

            mad = mad_fmt.MadFile([], [])
        return cls(anims, mad, rig=rig, **kw)

    @classmethod
    def from_shp(cls, shp, mad, **kw) -> ShipState:
        """A model for a ShpFile and its MadFile (race/type from ``race=``/``ship_name=`` if given)."""
        kw.setdefault("gun_threshold", shp.gun_threshold)
        kw.setdefault("wing_threshold", shp.wing_threshold)
        kw.setdefault("start_info", shp.start_info)
        kw.setdefault("file", shp.path)
        return cls(shp.anims, mad, **kw)

    # ------------------------------------------------------------------ setup
    def set_clock(self, hz: float | None) -> None:
        """None: the smooth clock; a rate > 0: the game clock, dt = float32(1/hz)."""
        if hz is None:
            self.hz = None
            return
        hz = float(hz)
        if not (math.isfinite(hz) and hz > 0):
            raise MadviewError(f"clock {hz:g} Hz: expected a finite rate above 0 ticks per second")
        dt = F32(1.0 / hz)
        if not (math.isfinite(float(dt)) and dt > 0):
            raise MadviewError(f"clock {hz:g} Hz: its tick 1/{hz:g} s is not a float32 above 0")
        self.hz = hz
        self._due = 0.0

    @property
    def dt(self) -> np.float32 | None:
        """The game tick as the game holds it (float32 1/hz), None on the smooth clock."""
        return None if self.hz is None else F32(1.0 / self.hz)

    def _resolve_names(self) -> None:
        """The .mad index of every name the groups list (None: the .mad lacks it; madview check
        reports that as SHP_ANIM_MISSING, and a request that needs it raises AnimationNotFound)."""
        for g in self.anims.values():
            for which in ("open", "close", "damaged_open", "damaged_close"):
                for name in self._group(g, which):
                    if name in self.index:
                        continue
                    try:
                        self.index[name] = resolve_animation(self.mad, name)
                    except AnimationNotFound:
                        self.index[name] = None

    @staticmethod
    def _group(g, which: str) -> list[str]:
        return list(getattr(g, which, None) or []) if g is not None else []

    def group(self, kind: str, which: str) -> list[str]:
        """The names the game uses for ``kind``'s ``which`` group ("open", "close", "damaged_open", ...)."""
        return self._group(self.anims.get(kind), which)

    def threshold(self, kind: str) -> float | None:
        """The damaged-variant threshold of a kind (None for the door: no damaged groups)."""
        if kind in ("gun", "special"):
            return self.gun_threshold
        if kind == "dock":
            return self.wing_threshold
        return None

    def _mad_index(self, name: str) -> int:
        i = self.index.get(name)
        if i is None:
            return resolve_animation(self.mad, name)  # raises AnimationNotFound listing the names
        return i

    @staticmethod
    def _check(action: str, kind: str) -> None:
        if action not in ACTIONS:
            raise MadviewError(f"action {action!r}: expected 'open' or 'close'")
        if kind not in KINDS:
            raise MadviewError(f"unknown animation kind {kind!r}: expected one of {', '.join(KINDS)}")

    # ------------------------------------------------------------------ state
    @property
    def current(self) -> int | None:
        """The .mad index of the current animation (playing or paused), None: the rest pose."""
        p = self.player
        return p.current if p.status in ("playing", "paused") else None

    @property
    def current_name(self) -> str | None:
        i = self.current
        return None if i is None else self.mad.animations[i].name

    @property
    def paused(self) -> bool:
        return self.current is not None and self.player.status == "paused"

    @property
    def anim_time(self) -> np.float32 | None:
        """The current clip's time as the game holds it (float32, absolute .mad time), or None."""
        return None if self.current is None else F32(self.player.tau)

    @property
    def last_choice(self) -> Choice | None:
        return self.choices[-1] if self.choices else None

    @property
    def idle(self) -> bool:
        """Nothing more will happen without a new request: no start flagged, no request being
        processed, no follow-up, and nothing playing."""
        return (
            not self.start_pending
            and not self.processing
            and self.follow_up is None
            and (self.current is None or self.paused)
        )

    def reachable(self, action: str, kind: str) -> bool:
        """Whether the kind has a clip for ``action`` (the game does nothing otherwise)."""
        return bool(self.group(kind, action))

    def can_request(self, action: str, kind: str) -> bool:
        """Whether :meth:`request` would do something now (accept it or fill the follow-up slot)."""
        if not self.reachable(action, kind):
            return False
        there, going = (OPEN, OPENING) if action == "open" else (CLOSED, CLOSING)
        return self.status[kind] not in (there, going)

    def snapshot(self) -> dict:
        """What the game holds now, as plain data (the ``pose --clock`` row's state fields)."""
        t = self.anim_time
        return {
            "animation": self.current_name,
            "anim_time": None if t is None else float(t),
            "paused": self.paused,
            "status": {k: self.status[k] for k in KINDS},
            "cued": None
            if self.cued is None
            else {"kind": self.cued.kind, "action": self.cued.action, "animation": self.cued.name},
            "follow_up": None
            if self.follow_up is None
            else {"kind": self.follow_up.kind, "action": self.follow_up.action},
            "start_pending": self.start_pending,
        }

    # ------------------------------------------------------------------ picks
    def choose(self, action: str, kind: str) -> Choice:
        """Pick the clip a request plays (PLAYBACK.md §5); raises when the normal group is empty."""
        self._check(action, kind)
        normal = self.group(kind, action)
        damaged_group = self.group(kind, "damaged_" + action)
        thr = self.threshold(kind)
        h = F32(self.health)
        if thr is None:
            damaged, reason = False, "the door has no damaged variants"
        else:
            t32 = F32(thr)
            if h < t32 and damaged_group:
                damaged, reason = (
                    True,
                    f"health {float(h):g} < threshold {float(t32):g} (float32) and the damaged group is not empty",
                )
            elif h < t32:
                damaged, reason = (
                    False,
                    f"health {float(h):g} < threshold {float(t32):g} but the damaged group is empty",
                )
            else:
                damaged, reason = False, f"health {float(h):g} >= threshold {float(t32):g} (float32)"
        cands = damaged_group if damaged else normal
        if not cands:
            raise MadviewError(f"{KIND_KEYS[kind]}: the {action} group is empty; nothing to play")
        if len(cands) == 1:
            j, pick = 0, "only one listed"
        elif self.rng is None:
            j, pick = 0, f"first of {len(cands)} listed (no seed)"
        else:
            j = self.rng.randrange(len(cands))
            pick = f"random.Random({self.seed}) picked {j + 1} of {len(cands)}"
        name = cands[j]
        return Choice(kind, action, name, self._mad_index(name), damaged, reason, list(cands), pick)

    # --------------------------------------------------------------- requests
    def open(self, kind: str) -> str:
        return self.request("open", kind)

    def close(self, kind: str) -> str:
        return self.request("close", kind)

    def request(self, action: str, kind: str) -> str:
        """Make a request as the game does (PLAYBACK.md §5). Returns what happened:
        ``"accepted"`` (cued; starts at the next tick), ``"follow-up"``, ``"ignored"`` or ``"no-clip"``."""
        self._check(action, kind)
        if not self.reachable(action, kind):
            self.notes.append(
                f"{action} {kind}: no clip in the {KIND_KEYS[kind]} normal {action} group; nothing happens"
            )
            return NO_CLIP
        st = self.status[kind]
        there, going, other_going = (
            (OPEN, OPENING, CLOSING) if action == "open" else (CLOSED, CLOSING, OPENING)
        )
        if st in (there, going):
            self.notes.append(f"{action} {kind} ignored: {kind} is {st}")
            return IGNORED
        if st == other_going:
            old = self.follow_up
            self.follow_up = Request(action, kind)
            self.notes.append(
                f"{action} {kind}: {kind} is {st}; the follow-up slot holds it"
                + (f" (replacing {old})" if old is not None else "")
            )
            return FOLLOW_UP
        choice = self.choose(action, kind)
        self.status[kind] = going
        name = self.mad.animations[choice.index].name
        if self.cued is not None and self.processing and self.cued.kind != kind:
            self.notes.append(
                f"{action} {kind} replaces {self.cued}; {self.cued.kind} stays {self.status[self.cued.kind]}"
            )
        self.cued = Cue(kind, action, choice.index, name, choice)
        self.choices.append(choice)
        self.start_pending = True
        self.processing = True
        return ACCEPTED

    # ------------------------------------------------------------ start pose
    def start(self, mode: str | None) -> Choice | None:
        """Make the ship anew (all statuses initial, nothing current or cued, follow-up empty) and
        apply MadStartInfo for ``mode`` "placed" / "built" (None: no start pose). Returns the
        Choice of the start animation when one is paused at its start."""
        p = self.player
        p.stop()
        self.status = initial_status()
        self.cued = None
        self.follow_up = None
        self.start_pending = False
        self.processing = False
        self.ticks = 0
        self._due = 0.0
        self.start_mode = mode
        if mode is None:
            return None
        if mode not in START_MODES:
            raise MadviewError(f"start mode {mode!r}: expected 'placed', 'built' or none")
        si = self.start_info
        flagno = 1 if mode == "placed" else 2
        if si is None:
            self.notes.append(f"start ({mode}): no MadStartInfo; the rest pose, statuses as new")
            return None
        flag = si.placed if mode == "placed" else si.built
        name = si.placed_name if mode == "placed" else si.built_name
        if not flag or not name:
            self.notes.append(
                f"start ({mode}): MadStartInfo flag {flagno} is not 1; the rest pose, statuses as new"
            )
            return None
        idx = resolve_animation(self.mad, name)  # the game aborts on a missing name
        p.play(idx, paused=True)
        set_ = START_STATUS.get((self.race.casefold(), self.ship_name.casefold()), {}).get(mode)
        if set_ is not None:
            self.status[set_[0]] = set_[1]
            why = f"; {self.race} {self.ship_name} {mode}: {set_[0]} {set_[1]}"
        else:
            why = "; statuses stay as new (only R1 HeavyDefender, R1 Probe and R2 HeavyCorvette get one)"
        ch = Choice(
            set_[0] if set_ else "",
            "start",
            name,
            idx,
            False,
            f"MadStartInfo {mode} (flag {flagno} = 1): paused at the start of {name!r}{why}",
            [name],
            "named by MadStartInfo",
        )
        self.choices.append(ch)
        return ch

    def set_status(self, kind: str, status: str) -> None:
        """Put ``kind`` at rest in ``status`` ("open"/"closed"), showing what the game shows after a
        clip that ended there (used by the smooth "from the opposite state" scenarios)."""
        self._check("open", kind)
        if status not in (OPEN, CLOSED):
            raise MadviewError(f"status {status!r}: expected 'open' or 'closed'")
        self.player.stop()
        self.cued = None
        self.start_pending = self.processing = False
        self.follow_up = None
        self.status[kind] = status
        self._after_end(kind, "open" if status == OPEN else "close")

    # ------------------------------------------------------------------ clock
    def tick(self) -> None:
        """One game tick (dt = float32(1/hz)) in §5's order."""
        if self.hz is None:
            raise MadviewError("tick(): this ShipState runs the smooth clock; set_clock(hz) first")
        self._step(lambda: self.player.tick(self.dt))
        self.ticks += 1

    def advance(self, dt: float) -> None:
        """The smooth clock: the same three steps, the clip time moving by ``dt`` seconds (times
        ``player.speed``; loop wrap by fmod; a flagged start takes the whole call and moves no time)."""
        d = float(dt)
        if not math.isfinite(d) or d < 0:
            return

        def move() -> bool:
            self.player.update(d)
            if self.player.finished:
                self.player.stop()
                return True
            return False

        self._step(move)

    def update(self, wall_dt: float) -> int:
        """What a viewer calls each frame: the smooth clock advances by ``wall_dt``; the game clock
        runs every tick due (``hz * speed`` per wall second, at most 1000 per call). Returns the
        number of ticks run (smooth: 0)."""
        w = float(wall_dt)
        if not math.isfinite(w) or w <= 0:
            return 0
        if self.hz is None:
            self.advance(w)
            return 0
        speed = float(self.player.speed)
        if not math.isfinite(speed) or speed <= 0:
            return 0
        self._due += w * speed
        n = 0
        period = 1.0 / self.hz
        while self._due >= period and n < 1000:
            self._due -= period
            self.tick()
            n += 1
        if n == 1000:
            self._due = 0.0
        return n

    def _step(self, move) -> None:
        if self.start_pending:  # 1.
            cue = self.cued
            assert cue is not None  # a start is flagged only by accepting a cued request
            self.player.stop()
            self.player.play(cue.index)
            self.start_pending = False
            return
        if self.processing:  # 2.
            if self.current is None:  # nothing to advance (the clip was stopped from outside)
                self._clip_ended()
                return
            if move():
                self._clip_ended()
            return
        if self.current is not None and not self.paused:  # 3.
            move()

    def _clip_ended(self) -> None:
        cue = self.cued
        assert cue is not None  # a clip is processing only for a cued request
        self.processing = False
        self.status[cue.kind] = OPEN if cue.action == "open" else CLOSED
        self._after_end(cue.kind, cue.action)
        if self.follow_up is not None:
            fu = self.follow_up
            outcome = self.request(fu.action, fu.kind)
            self.follow_up = None  # made, then the slot clears (a request it put back is dropped)
            if outcome != ACCEPTED:
                self.notes.append(f"follow-up {fu} ({outcome}; {fu.kind} is {self.status[fu.kind]}): dropped")

    def _after_end(self, kind: str, action: str) -> None:
        """What shows once ``kind``'s ``action`` clip ended: the paused first frame, or the rest pose."""
        if kind != "door" and action == "close":
            names = self.group(kind, "open")
        elif kind == "door" and action == "open":
            names = self.group(kind, "close")
        else:
            self.player.stop()
            return
        if not names:
            self.player.stop()
            return
        self.player.play(self._mad_index(names[0]), paused=True)

    # -------------------------------------------------------- viewer extras
    def play_clip(self, anim, time: float | None = None, paused: bool = False) -> int:
        """A clip chosen by hand (not a request): current, statuses untouched, not processed
        (it just plays and its end stops it: §5 step 3). Cancels a flagged start."""
        self.start_pending = False
        self.processing = False
        return self.player.play(anim, time=time, paused=paused)

    def pose(self):
        """The :class:`~madview.anim.pose.Pose` shown now."""
        return self.player.pose()

    def __repr__(self) -> str:
        st = " ".join(f"{k}={self.status[k]}" for k in KINDS)
        return (
            f"ShipState({self.current_name!r} t={self.anim_time} paused={self.paused} {st} "
            f"cued={self.cued} follow_up={self.follow_up} pending={self.start_pending})"
        )
