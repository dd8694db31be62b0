"""What the viewer shows, apart from the window: a GL-free ``ViewerState``.

The window (:mod:`madview.ui.app`) keeps the GL context, the renderer, the panel and the hot
reload; everything the viewer *knows* lives here and is tested without a display:

* the ship and the one game model every front end uses (rig, player and state machine, made
  by :class:`GameModel`, a thin adapter over :mod:`madview.anim` and :mod:`madview.scenario`);
* the clock: ``smooth`` (wall time, any tau) or the game's fixed tick (16 or 64 Hz,
  PLAYBACK.md §4), playback modes for a clip picked by hand (once / loop / ping-pong /
  repeat N, reverse, speed; smooth clock only);
* health, start mode (MadStartInfo), display options and the selected object;
* keys (previous / next key of the selected object or of any object, first / last frame);
* typed rows for the panel (:class:`AnimationRow`, :class:`KindRow`, :class:`MachineRow`,
  :class:`TimelineRow`, :class:`ObjectRow`, :class:`CurveData`, :class:`Summary`).

Importing this module loads no GL, glfw or imgui module (a test checks it).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from madview import lod as lod_model
from madview.anim.states import GAME_CLOCKS, KIND_KEYS, KINDS, TRIGGERS
from madview.errors import AnimationNotFound, MadviewError, UsageError
from madview.render.options import RenderOptions

if TYPE_CHECKING:
    from madview.anim.player import Player
    from madview.anim.pose import Rig
    from madview.anim.states import ShipState
    from madview.formats.mad import MadFile
    from madview.ship import Ship

F32 = np.float32

#: what makes each kind open or close in the game (PLAYBACK.md §5, last paragraph)
KIND_TRIGGERS = TRIGGERS
START_MODES = ("rest", "placed", "built")
#: clock selector: the wall-time clock, or the game's tick at 16 / 64 Hz
CLOCKS = ("smooth", *(str(hz) for hz in GAME_CLOCKS))
CLOCK_LABELS = {"smooth": "smooth (wall time)", "16": "game 16 Hz", "64": "game 64 Hz"}
#: playback of a clip picked by hand ("file": as its loop flag says)
PLAYBACK_MODES = ("file", "once", "loop", "pingpong", "repeat")
PLAYBACK_LABELS = {
    "file": "as the file says",
    "once": "play once",
    "loop": "always loop",
    "pingpong": "ping-pong",
    "repeat": "repeat N times",
}
LOOP_MODES = ("file", "loop", "once")  # the older name of the first three
CHANNELS = ("x", "y", "z", "h", "p", "b")
#: samples per curve over a clip in the curves panel
CURVE_SAMPLES = 160
#: largest wall-time step one frame advances (a stall is not a quarter-minute jump)
MAX_FRAME_DT = 0.25
#: the most ticks the game clock's End, keys and scrubbing look ahead of the tick shown
MAX_LOOKAHEAD = 20_000
#: the game clock's timeline keeps the game's state every this many ticks (a step back, a scrub
#: runs the game again from the nearest one, not from tick 0)
CHECKPOINT_TICKS = 512


#: the viewer's own display toggles beside :class:`RenderOptions` -> the ViewerState attribute
VIEW_TOGGLES = {
    "keys_all": "keys_all",  # timeline marks: keys of every object (False: the selected one)
    "curves": "show_curves",  # the curves window (the selected object's channels)
}
_OPTION_NAMES = frozenset(f.name for f in fields(RenderOptions)) | {"light"}


# ------------------------------------------------------------------------------------ rows
@dataclass(frozen=True)
class AnimationRow:
    index: int
    name: str
    start: float  # absolute .mad time
    end: float
    loop: bool
    objects: tuple[str, ...]  # tracks taking part

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass(frozen=True)
class KindRow:
    """One animation kind in the state panel (all four are shown, declared or not)."""

    kind: str
    label: str
    key: str  # the .shp keyword
    status: str  # none | closed | opening | open | closing
    declared: bool  # the .shp has this kind
    trigger: str  # what makes it move in the game
    can_open: bool  # a request can do something (the kind has an open clip)
    can_close: bool
    open_reason: str  # why the Open button is disabled ("" when enabled)
    close_reason: str
    picked_name: str | None = None  # the last clip picked for this kind
    action: str | None = None
    damaged: bool = False
    reason: str | None = None  # why that clip (health vs threshold)
    note: str | None = None  # one line when the pick needs saying why (a start clip of another kind)


@dataclass(frozen=True)
class MachineRow:
    """The ship's one current animation, cued request and follow-up slot."""

    current: str | None  # clip shown now (None: rest pose)
    paused: bool
    cued: str | None  # "open dock: Wings_Open" (the clip the last accepted request picked)
    follow_up: str | None  # "close gun" or None
    clock: str
    tick: int  # game ticks run so far (game clock)


@dataclass(frozen=True)
class TimelineRow:
    playing: bool
    time: float  # seconds since the clip's start
    range: tuple[float, float]
    speed: float
    mode: str  # PLAYBACK_MODES
    repeat: int
    reverse: bool
    fps: float
    keys: tuple[float, ...]  # key times shown on the strip (seconds since the start)
    status: str
    tau: float | None
    clock: str


@dataclass(frozen=True)
class ObjectRow:
    name: str
    local: np.ndarray
    world: np.ndarray
    animated: bool


@dataclass(frozen=True)
class CurveData:
    """The selected object's six channels over the current clip, in the file's terms and units
    (x, y, z as stored; h, p, b in radians as stored)."""

    object: str
    animation: str
    start: float  # absolute times of the clip window
    end: float
    now: float  # absolute time shown
    sample_times: np.ndarray  # (N,) absolute
    samples: np.ndarray  # (N, 6)
    key_times: np.ndarray  # (K,) real keys inside the clip window
    key_values: np.ndarray  # (K, 6)
    key_tcb: np.ndarray  # (K, 3)
    key_frames: np.ndarray  # (K,) frame numbers at the file's fps
    padding_times: np.ndarray  # (2,) the track's two padding keys (time -1, last end + 1)
    padding_values: np.ndarray  # (2, 6)


@dataclass(frozen=True)
class Summary:
    title: str
    files: tuple[tuple[str, str], ...] = ()
    lines: tuple[str, ...] = ()


@dataclass(frozen=True)
class Pick:
    """The last clip the state machine picked for a kind."""

    kind: str
    action: str
    name: str
    damaged: bool
    reason: str


@dataclass(frozen=True)
class Trace:
    """The game clock's timeline tick by tick from tick ``first``: ``(clip shown or None, its
    time tau, idle)`` per tick."""

    first: int
    rows: list[tuple[int | None, float, bool]]

    @property
    def end(self) -> int:
        return self.first + len(self.rows)

    def has(self, k: int) -> bool:
        return self.first <= k < self.end

    def __getitem__(self, k: int) -> tuple[int | None, float, bool]:
        if not self.has(k):
            raise IndexError(f"tick {k} is not on this trace ({self.first}..{self.end - 1})")
        return self.rows[k - self.first]


# ------------------------------------------------------------------------------ game model
class GameModel:
    """The rig and the game's per-ship state (:class:`madview.anim.states.ShipState`, made by
    :func:`madview.scenario.ship_state`): the one model ``pose``, ``render`` and the viewer share.
    The viewer talks to the game only through this class."""

    def __init__(self, ship, *, health: float = 1.0, seed: int | None = None):
        from madview.scenario import Scenario, rig_for, ship_state

        self.ship = ship
        self.rig = rig_for(ship)
        self.machine = ship_state(ship, Scenario(health=float(health), seed=seed), self.rig)
        self.player = self.machine.player

    # status -----------------------------------------------------------------------------
    @property
    def health(self) -> float:
        return self.machine.health

    @health.setter
    def health(self, h: float) -> None:
        self.machine.health = float(h)

    def declared(self, kind: str) -> bool:
        return kind in self.machine.anims

    def clips(self, kind: str, action: str) -> list[str]:
        """The kind's normal group for ``action`` (a request does nothing when it is empty)."""
        return self.machine.group(kind, action)

    def status(self, kind: str) -> str:
        return self.machine.status[kind]

    @property
    def driving(self) -> bool:
        """A request's clip is flagged to start or running (the game's state drives the clock)."""
        m = self.machine
        return bool(m.start_pending or m.processing)

    def last_pick(self, kind: str) -> Pick | None:
        c = next((c for c in reversed(self.machine.choices) if c.kind == kind), None)
        if c is None:
            return None
        return Pick(c.kind, c.action, c.name, bool(c.damaged), c.reason)

    def cued(self) -> str | None:
        c = self.machine.cued
        return (
            None
            if c is None
            else str(c) + ("  (starts at the next tick)" if self.machine.start_pending else "")
        )

    def follow_up_text(self) -> str | None:
        f = self.machine.follow_up
        return None if f is None else str(f)

    # requests ---------------------------------------------------------------------------
    def request(self, kind: str, action: str) -> str | None:
        """Make a request as the game does; returns the game's note unless it was accepted."""
        outcome = self.machine.request(action, kind)
        return None if outcome == "accepted" else (self.machine.notes[-1] if self.machine.notes else outcome)

    def from_opposite(self, kind: str, action: str) -> None:
        """Put ``kind`` at rest in the state opposite ``action`` (what ``render --open`` starts from)."""
        if self.machine.reachable(action, kind):
            self.machine.set_status(kind, "closed" if action == "open" else "open")

    def start(self, mode: str | None):
        return self.machine.start(mode)

    def play_clip(self, name) -> None:
        """A clip chosen by hand: current, statuses untouched, not a request."""
        self.machine.play_clip(name)

    def stop(self) -> None:
        """Nothing current (the rest pose), no start flagged; statuses untouched."""
        self.machine.start_pending = self.machine.processing = False
        self.player.stop()

    def set_clock(self, hz: int | None) -> None:
        self.machine.set_clock(hz)

    def update(self, dt: float) -> None:
        """The smooth clock (the player's speed and loop overrides apply)."""
        self.machine.advance(dt)

    def tick(self) -> None:
        self.machine.tick()

    def findings(self) -> list:
        return list(self.rig.findings) + list(self.machine.findings)

    # the game clock's timeline ------------------------------------------------------------
    def save(self) -> ShipState:
        """A copy of the game's state now (the rig and the .mad shared, not copied)."""
        return self.copy_state(self.machine)

    def restore(self, saved: ShipState) -> None:
        """Go back to a state :meth:`save` made (a copy of it: ``saved`` stays as it was)."""
        m = self.copy_state(saved)
        m.rig = self.rig
        m.player.set_rig(self.rig)
        self.machine, self.player = m, m.player

    def copy_state(self, m: ShipState) -> ShipState:
        """A deep copy of a game state, sharing what never changes (rigs, .mad, .shp groups)."""
        import copy

        shared: list[object] = [m.rig, m.mad, m.player.rig, self.rig, m.anims, m.start_info]
        return copy.deepcopy(m, {id(x): x for x in shared if x is not None})

    def set_rig(self, rig: Rig) -> None:
        """Bind the animation to another level's objects: the game's state stays as it is."""
        self.rig = rig
        self.machine.rig = rig
        self.player.set_rig(rig)

    def keep_from(self, old: GameModel) -> None:
        """Carry statuses, the follow-up slot and the picks over from the model before a reload."""
        self.machine.status = dict(old.machine.status)
        self.machine.follow_up = old.machine.follow_up
        self.machine.choices = list(old.machine.choices)


# ----------------------------------------------------------------------------- the state
class ViewerState:
    """Everything the viewer knows and does, without a window. ``ship``: a loaded Ship or None."""

    def __init__(
        self,
        ship=None,
        *,
        health: float = 1.0,
        start: str | None = None,
        seed: int | None = None,
        anim: str | None = None,
    ):
        if start is not None and start not in START_MODES:
            raise UsageError(f"start mode {start!r}: expected one of {', '.join(START_MODES)}")
        #: what a frame shows: the renderer's own options type
        self.display = RenderOptions()
        self.keys_all = False
        self.show_curves = False
        self.health = float(min(max(health, 0.0), 1.0))
        self.seed = seed
        self.start_mode = start or "rest"
        # no --start and no --anim: a ship the .shp says is built with an animation paused at its
        # start (MadStartInfo flag 2) opens in that pose, as a factory-built ship would
        self._auto_start = start is None and anim is None
        self.clock = "smooth"
        self.speed = 1.0
        self.mode = "file"
        self.repeat = 2
        self.reverse = False
        self.notice: str | None = None
        self.selected_object: str | None = None
        self.ship: Ship | None = None
        self.model: GameModel | None = None
        self.ticks = 0  # the game clock's tick shown (0: the timeline's start)
        self._acc = 0.0  # wall time not yet spent on game ticks
        #: the game clock runs with wall time (False: held; a step runs one tick)
        self.running = True
        #: the game clock's timeline: the game's state at tick 0, and what was done at which tick
        #: (a request, a health change), so any tick of it can be shown again by running the game
        self._base: ShipState | None = None
        self._checkpoints: dict[int, ShipState] = {}  # tick -> the game's state there (replays start there)
        self._events: list[tuple[int, str, tuple]] = []
        self.start_error: str | None = None  # why the start pose could not be applied
        #: level of detail: "game" (the camera's distance picks it, with the game's hysteresis)
        #: or a level's number as text ("0", "1", ...)
        self.lod_mode = "game"
        self.lod_scale = lod_model.DEFAULT_SCALE
        self.distance: float | None = None  # the camera eye's distance to the ship's origin
        self.lod_pick: lod_model.Pick | None = None  # the game's last pick (game mode)
        self.lod_level = 0  # the level the game shows (or the one chosen)
        self._picker: lod_model.Picker | None = None
        self._rigs: dict[int, Rig] = {}  # per mesh level: its binding (a switch back is cheap)
        self._still: dict[tuple[int, float], list[lod_model.StillPart]] = {}
        self._dir = 1  # ping-pong direction
        self._passes = 0  # repeat N: passes done
        self.revision = 0  # bumped on every change the panel shows (the panel cache's key)
        self.set_ship(ship)
        if anim is not None:
            self._check_anim(anim)
            self.select_animation(anim)

    # -- ship -----------------------------------------------------------------------------
    def _check_anim(self, anim: str) -> None:
        mad = self.ship.mad if self.ship is not None else None
        if mad is None:
            raise AnimationNotFound(f"--anim {anim}: {getattr(self.ship, 'name', 'the ship')} has no .mad")
        from madview.anim.player import resolve_animation

        resolve_animation(mad, anim)

    def set_ship(self, ship) -> None:
        """Show ``ship`` (None: an empty view): a new game model, start mode applied."""
        self.ship = ship
        self.model = None
        self._rigs, self._still = {}, {}
        self._picker, self.lod_pick = None, None
        if ship is not None:
            from madview.ship import lod_table

            self.lod_level = int(getattr(ship, "lod_index", 0))
            self._picker = lod_model.Picker(lod_table(ship), self.lod_scale, start=self.lod_level)
        if ship is not None and len(ship.objects):
            self.model = GameModel(ship, health=self.health, seed=self.seed)
            self._rigs[self.lod_level] = self.model.rig
            shp = ship.shp
            if self._auto_start:
                si = getattr(shp, "start_info", None)
                if si is not None and si.built and si.built_name:
                    self.start_mode = "built"
                self._auto_start = False
            if shp is None and self.start_mode != "rest":
                self.notice = f"start {self.start_mode}: the ship has no .shp (no MadStartInfo); rest pose"
            else:
                self._start(self.start_mode)
            self.model.set_clock(self.hz)
        if self.lod_mode != "game" and self.lod_table is not None and int(self.lod_mode) < self.lod_table.n:
            self._show_level(int(self.lod_mode))  # a reload keeps the level chosen
        names = self.object_names()
        if self.selected_object not in names:
            self.selected_object = names[0] if names else None
        self._rebase()
        self.changed()

    def _start(self, mode: str) -> None:
        """Apply the start pose; one the ship's files break (MadStartInfo naming a clip the .mad
        lacks: the game aborts) opens at the rest pose, the error in :attr:`start_error`."""
        assert self.model is not None
        self.start_error = None
        try:
            self.model.start(None if mode == "rest" else mode)
        except MadviewError as e:
            self.model.start(None)
            self.start_error = self._start_problem(mode, e)

    def _start_problem(self, mode: str, e: MadviewError) -> str:
        """One line, as ``check`` words it: which MadStartInfo name the .mad lacks, and what it has."""
        si = getattr(self.ship.shp if self.ship is not None else None, "start_info", None)
        name = None if si is None else (si.placed_name if mode == "placed" else si.built_name)
        mad = self._mad()
        if name is None or mad is None:
            return f"start {mode}: {e}; the viewer shows the rest pose"
        have = ", ".join(a.name for a in mad.animations) or "none"
        return (
            f"MadStartInfo ({mode}) names {name!r}, which the .mad lacks (it has {have}): the game "
            "aborts; the viewer shows the rest pose"
        )

    def swap_ship(self, ship) -> None:
        """A reloaded ship: keep animation, time, play state, statuses and playback settings."""
        old = self.model
        p = old.player if old is not None else None
        keep = (p.name, p.time, p.status) if p is not None and p.current is not None else None
        self._auto_start = False  # a reload keeps the start mode
        self.set_ship(ship)
        if self.model is None or old is None:
            return
        self.model.keep_from(old)
        self._apply_loop()
        if keep is None:
            self.model.player.stop()
            return
        name, t, status = keep
        try:
            self.model.play_clip(name)  # the clip goes on as one picked by hand
            self.model.player.seek(t)
            if status != "playing":
                self.model.player.pause()
        except AnimationNotFound:
            self.model.player.stop()
            self.notice = f"animation {name!r} is gone from the reloaded .mad: rest pose"
        self._rebase()

    def set_display(self, name: str, value: Any) -> bool:
        """Set a display option: a field of :class:`RenderOptions` (``light``: a preset's name;
        ``team_base``/``team_stripe``: RGB 0..1) or one of :data:`VIEW_TOGGLES`. True when a team
        colour changed (the scene's textures must be made again)."""
        target: object = self.display
        attr = name
        if name in VIEW_TOGGLES:
            target, attr = self, VIEW_TOGGLES[name]
        elif name not in _OPTION_NAMES:
            raise UsageError(f"unknown display option {name!r}")
        team = name.startswith("team_")
        if team:
            value = tuple(float(v) for v in value)
        recolour = team and value != getattr(self.display, name)
        setattr(target, attr, value)
        self.changed()
        return recolour

    def display_option(self, name: str) -> Any:
        """The value of the display option :meth:`set_display` sets."""
        if name in VIEW_TOGGLES:
            return getattr(self, VIEW_TOGGLES[name])
        return getattr(self.display, name)

    def changed(self) -> None:
        self.revision += 1

    @property
    def player(self) -> Player | None:
        return None if self.model is None else self.model.player

    @property
    def rig(self) -> Rig | None:
        return None if self.model is None else self.model.rig

    @property
    def machine(self) -> ShipState | None:
        return None if self.model is None else self.model.machine

    def _mad(self) -> MadFile | None:
        return self.ship.mad if self.ship is not None else None

    def object_names(self) -> list[str]:
        return list(getattr(self.ship, "objects", []) or [])

    # -- clock ----------------------------------------------------------------------------
    @property
    def game_clock(self) -> bool:
        return self.clock != "smooth"

    @property
    def hz(self) -> int | None:
        return None if self.clock == "smooth" else int(self.clock)

    def set_clock(self, clock: str) -> None:
        clock = str(clock).lower().removesuffix("hz").strip()
        if clock not in CLOCKS:
            raise UsageError(f"clock {clock!r}: expected one of smooth, 16, 64")
        self.clock = clock
        self._acc = 0.0
        if self.model is not None:
            self.model.set_clock(self.hz)
        self._apply_loop()
        self.running = True
        self._rebase()
        self.changed()

    def cycle_clock(self) -> None:
        self.set_clock(CLOCKS[(CLOCKS.index(self.clock) + 1) % len(CLOCKS)])

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds of wall time pass (times the speed)."""
        m = self.model
        if m is None:
            return
        p = m.player
        dt = min(max(float(dt), 0.0), MAX_FRAME_DT) * self.speed
        hz = self.hz  # None: the smooth clock
        if dt == 0:
            if hz is None and m.driving:
                m.update(0.0)  # a flagged start moves no time: it happens even at speed 0
            return
        if hz is not None:
            if not self.running:
                return
            self._acc += dt
            step = 1.0 / hz
            n = int(self._acc / step + 1e-9)
            self._acc -= n * step
            for _ in range(min(n, 64)):
                self.tick()
            return
        if m.driving:
            p.speed = 1.0
            m.update(dt)
        elif p.playing:
            self._advance_hand(dt)

    def tick(self) -> None:
        """One game tick (PLAYBACK.md §4-§5) at the game clock's rate."""
        m = self.model
        if m is None:
            return
        if not self.game_clock:
            raise UsageError("a game tick needs the game clock (set_clock 16 or 64)")
        m.player.speed = 1.0
        m.tick()
        self.ticks += 1
        for t, what, args in self._events:  # made at this tick before (the tick was shown again)
            if t == self.ticks:
                self._apply(m, what, args)
        if self._base is not None and self.ticks % CHECKPOINT_TICKS == 0:
            self._checkpoints.setdefault(self.ticks, m.save())  # a step back runs from here

    # -- the game clock's timeline ----------------------------------------------------------
    def _rebase(self) -> None:
        """The game clock's timeline starts here: tick 0 is the game's state now."""
        self.ticks, self._acc = 0, 0.0
        self._events = []
        self._checkpoints = {}
        self._base = self.model.save() if self.model is not None and self.game_clock else None

    def _log(self, what: str, *args) -> None:
        """Something done at the tick shown (what follows it on the timeline is dropped)."""
        if self._base is None:
            return
        self._events = [e for e in self._events if e[0] <= self.ticks]
        self._events.append((self.ticks, what, args))
        self._checkpoints = {t: c for t, c in self._checkpoints.items() if t < self.ticks}

    @staticmethod
    def _apply(m: GameModel | ShipState, what: str, args: tuple) -> None:
        if what == "request":
            kind, action = args
            if isinstance(m, GameModel):
                m.request(kind, action)
            else:
                m.request(action, kind)
        elif what == "health":
            m.health = args[0]

    def _by_tick(self) -> dict[int, list[tuple[str, tuple]]]:
        by: dict[int, list[tuple[str, tuple]]] = {}
        for t, what, args in self._events:
            by.setdefault(t, []).append((what, args))
        return by

    def _start_at(self, k: int) -> tuple[int, ShipState]:
        """The nearest state kept at or before tick ``k`` (tick 0: the base), and its tick."""
        assert self._base is not None
        start = max((t for t in self._checkpoints if t <= k), default=0)
        return start, self._checkpoints[start] if start else self._base

    def _run_on(self, g: GameModel | ShipState, start: int, by) -> Iterator[int]:
        """Run ``g`` (the game at tick ``start``) a tick at a time, doing what was done at each
        tick and keeping its state every :data:`CHECKPOINT_TICKS` ticks; yields each tick."""
        assert self.model is not None
        if start == 0:
            for what, args in by.get(0, ()):
                self._apply(g, what, args)
        k = start
        while True:
            yield k
            k += 1
            g.tick()
            for what, args in by.get(k, ()):
                self._apply(g, what, args)
            if k % CHECKPOINT_TICKS == 0 and k not in self._checkpoints:
                self._checkpoints[k] = self.model.copy_state(g.machine if isinstance(g, GameModel) else g)

    def _goto(self, k: int) -> None:
        """Show tick ``k`` of the timeline: the game run again to it, doing what was done."""
        m = self.model
        if m is None or self._base is None:
            return
        k = max(0, int(k))
        start, kept = self._start_at(k)
        m.restore(kept)
        for t in self._run_on(m, start, self._by_tick()):
            if t >= k:
                break
        self.ticks = k
        m.health = self.health  # what the slider shows is what a request made now uses
        self.changed()

    def _lookahead(self) -> int:
        """Ticks past the one shown that End, a key or a scrub may look at: two passes through
        the longest clip (a loop shows a whole pass), as ``pose --clock`` without ``--ticks``."""
        mad, hz = self._mad(), self.hz or 16
        longest = 0.0
        for a in getattr(mad, "animations", None) or []:
            d = float(F32(a.end) - F32(a.start))
            if math.isfinite(d):
                longest = max(longest, d)
        return min(MAX_LOOKAHEAD, 2 * (int(math.ceil(longest * hz)) + 2) + 2)

    def trace(self) -> Trace:
        """The timeline tick by tick around the tick shown: from a pass's length before it to
        where the game stops after it (or :meth:`_lookahead` ticks on)."""
        m = self.model
        if m is None or self._base is None:
            return Trace(0, [])
        look = self._lookahead()
        last_event = max((t for t, _, _ in self._events), default=0)
        # from a kept state a whole lookahead before (the pass shown began after it)
        start, kept = self._start_at(max(0, self.ticks - look))
        g = m.copy_state(kept)  # a copy to run: the game shown stays as it is
        rows: list[tuple[int | None, float, bool]] = []
        stop = self.ticks + look
        for k in self._run_on(g, start, self._by_tick()):
            rows.append((g.current, float(g.player.tau), g.idle))
            if k >= stop or k >= max(self.ticks, last_event) and g.idle:
                break
        return Trace(start, rows)

    def _run(self, tr: Trace) -> tuple[int, int] | None:
        """The ticks (first, last) of the clip shown now on the timeline ``tr``: one pass of it
        (a loop's wrap starts another); None when no clip shows."""
        k = self.ticks
        if not tr.has(k) or tr[k][0] is None:
            return None
        clip = tr[k][0]
        a = k
        while tr.has(a - 1) and tr[a - 1][0] == clip and tr[a - 1][1] <= tr[a][1]:
            a -= 1
        b = k
        while tr.has(b + 1) and tr[b + 1][0] == clip and tr[b + 1][1] >= tr[b][1]:
            b += 1
        return a, b

    def _advance_hand(self, dt: float) -> None:
        """A clip picked by hand plays by the viewer's playback mode (smooth clock)."""
        m = self.model
        if m is None:
            return
        p = m.player
        direction = (-1 if self.reverse else 1) * self._dir
        if self.mode in ("file", "once", "loop"):
            p.speed = float(direction)
            m.update(dt)
            return
        dur = p.duration
        if dur <= 0:
            return
        t = p.time + direction * dt
        if self.mode == "pingpong":
            while t > dur or t < 0:
                if t > dur:
                    t = 2 * dur - t
                else:
                    t = -t
                self._dir = -self._dir
        else:  # repeat N
            while t > dur or t < 0:
                self._passes += 1
                if self._passes >= max(1, self.repeat):
                    t = dur if t > dur else 0.0
                    p.seek(t)
                    p.pause()
                    self._passes = 0
                    self.changed()
                    return
                t = t - dur if t > dur else t + dur
        p.seek(t)

    # -- playback -------------------------------------------------------------------------
    @property
    def current_animation(self) -> str | None:
        p = self.player
        return None if p is None else p.name

    def play_pause(self) -> None:
        p = self.player
        if p is None:
            return
        if self.game_clock:
            self.running = not self.running  # the game's clock runs or holds; the game's state is its own
            self.changed()
            return
        if p.current is None:
            rows = self.animation_rows()
            if rows:
                self.select_animation(rows[0].name)
            return
        p.toggle()
        self.changed()

    def select_animation(self, name: str | None) -> None:
        """Play ``name`` from its start (its end in reverse; None: stop, rest pose)."""
        m = self.model
        if m is None:
            if name is not None:
                self.notice = f"{name}: the ship has no animations"
            return
        p = m.player
        self._dir, self._passes = 1, 0
        if name is None:
            m.stop()
        else:
            p.speed = -1.0 if (self.reverse and not self.game_clock) else 1.0
            m.play_clip(name)
            self._apply_loop()
            self._select_participant()
        self.running = True
        self._rebase()  # the game clock: tick 0 is the clip at its start, as pose --clock --anim
        self.changed()

    def cycle_animation(self, direction: int) -> None:
        names = [r.name for r in self.animation_rows()]
        if not names:
            return
        cur = self.current_animation
        i = names.index(cur) if cur in names else (-1 if direction > 0 else 0)
        self.select_animation(names[(i + direction) % len(names)])

    def step(self, n: int) -> None:
        """Move ``n`` frames on the file's grid (game clock: ``n`` game ticks, back by running the
        game again to that tick); pauses."""
        p = self.player
        if p is None or (p.current is None and not self.game_clock):
            return
        if self.game_clock:  # one game tick each, where the game goes (its end and what follows)
            self.running = False
            if n < 0:
                self._goto(max(0, self.ticks + int(n)))
            for _ in range(max(0, int(n))):
                self.tick()
        else:
            p.step(n)
        self.changed()

    def seek(self, t: float) -> None:
        """Place the clock ``t`` seconds after the current clip's start (pauses it)."""
        p = self.player
        if p is None or p.current is None:
            return
        if self.game_clock:  # snap to the tick of this pass of the clip nearest ``t``
            self.running = False
            tr = self.trace()
            run = self._run(tr)
            if run is None:
                return
            want = float(F32(F32(p.start) + F32(t)))
            best = min(range(run[0], run[1] + 1), key=lambda k: (abs(tr[k][1] - want), k))
            self._goto(best)
            return
        p.seek(t)
        p.pause()
        self.changed()

    def first_frame(self) -> None:
        """Home. The game clock: the tick this pass of the clip starts at; there (or with no clip),
        tick 0."""
        if not self.game_clock:
            self.seek(0.0)
            return
        self.running = False
        run = self._run(self.trace())
        self._goto(run[0] if run is not None and run[0] != self.ticks else 0)

    def last_frame(self) -> None:
        """End. The game clock: the last tick this pass of the clip shows; there (or with no clip),
        the tick where the game stops (nothing more happens: the clip's end and what follows)."""
        p = self.player
        if not self.game_clock:
            if p is not None and p.current is not None:
                self.seek(p.duration)
            return
        if self.model is None:
            return
        self.running = False
        tr = self.trace()
        run = self._run(tr)
        if run is not None and run[1] != self.ticks:
            self._goto(run[1])
            return
        stop = next((k for k in range(self.ticks, tr.end) if tr[k][2]), tr.end - 1)
        self._goto(max(stop, self.ticks))

    def set_speed(self, speed: float) -> None:
        self.speed = max(0.0, float(speed))
        self.changed()

    def set_mode(self, mode: str, repeat: int | None = None) -> None:
        if mode not in PLAYBACK_MODES:
            raise UsageError(f"playback mode {mode!r}: expected one of {', '.join(PLAYBACK_MODES)}")
        self.mode = mode
        if repeat is not None:
            self.set_repeat(repeat)
        self._dir, self._passes = 1, 0
        self._apply_loop()
        self.changed()

    def set_repeat(self, n: int) -> None:
        if int(n) < 1:
            raise UsageError(f"repeat {n}: expected 1 or more")
        self.repeat = int(n)
        self.changed()

    def set_reverse(self, on: bool) -> None:
        self.reverse = bool(on)
        self.changed()

    @property
    def loop_mode(self) -> str:
        """The older three-way loop override: file / loop / once."""
        return self.mode if self.mode in LOOP_MODES else "loop"

    def set_loop_mode(self, mode: str) -> None:
        if mode not in LOOP_MODES:
            raise UsageError(f"loop mode {mode!r}: expected one of {', '.join(LOOP_MODES)}")
        self.set_mode(mode)

    def toggle_loop(self) -> None:
        p = self.player
        if p is not None:
            self.set_mode("once" if p.effective_loop else "loop")

    def _apply_loop(self) -> None:
        p = self.player
        if p is None:
            return
        if self.game_clock or self.mode == "file":
            p.loop = None  # the game's own rule: the clip's loop flag
        elif self.mode == "loop":
            p.loop = True
        else:
            p.loop = False  # once; ping-pong and repeat turn at the ends themselves

    def _select_participant(self) -> None:
        """Keep the selected object one the current clip moves, when it moves any."""
        row = next((r for r in self.animation_rows() if r.name == self.current_animation), None)
        if row and row.objects and self.selected_object not in row.objects:
            bound = [o for o in row.objects if o in self.object_names()]
            if bound:
                self.selected_object = bound[0]

    # -- state machine --------------------------------------------------------------------
    def set_health(self, health: float) -> None:
        self.health = float(min(max(health, 0.0), 1.0))
        if self.model is not None:
            self.model.health = self.health
            self._log("health", self.model.machine.health)
        self.changed()

    def request(self, kind: str, action: str) -> None:
        """Open or close a kind as the game would be asked to."""
        if kind not in KINDS or action not in ("open", "close"):
            raise UsageError(f"request {action}:{kind}: expected open|close of {', '.join(KINDS)}")
        if self.model is None:
            self.notice = f"{action} {kind}: no ship"
            return
        self._dir, self._passes = 1, 0
        try:
            note = self.model.request(kind, action)
            self.notice = note
            self._log("request", kind, action)
        except MadviewError as e:
            self.notice = str(e)
        self._apply_loop()
        self._select_participant()
        self.changed()

    def open_kind(self, kind: str) -> None:
        self.request(kind, "open")

    def close_kind(self, kind: str) -> None:
        self.request(kind, "close")

    def start_modes(self) -> list[str]:
        return list(START_MODES) if self.ship is not None and self.ship.shp is not None else []

    def set_start_mode(self, mode: str) -> None:
        if mode not in START_MODES:
            raise UsageError(f"start mode {mode!r}: expected one of {', '.join(START_MODES)}")
        self.start_mode = mode
        if self.model is not None:
            self._start(mode)
        self.running = True
        self._rebase()
        self.changed()

    def from_opposite(self, kind: str, action: str) -> None:
        """``kind`` at rest in the state opposite ``action`` (what ``render --open`` starts from);
        the game clock's timeline starts there."""
        if self.model is not None:
            self.model.from_opposite(kind, action)
            self._rebase()
            self.changed()

    def thresholds(self) -> dict[str, float]:
        shp = self.ship.shp if self.ship is not None else None
        if shp is None:
            return {}
        out = {}
        kinds = set(shp.anims or {})
        if kinds & {"gun", "special"} or shp.gun_threshold:
            out["gun/special"] = float(shp.gun_threshold)
        if "dock" in kinds or shp.wing_threshold:
            out["dock"] = float(shp.wing_threshold)
        return out

    def kind_rows(self) -> list[KindRow]:
        """All four kinds (declared or not) with their game status and what triggers them."""
        if self.model is None:
            return []
        rows = []
        for kind in KINDS:
            m = self.model
            declared = m.declared(kind)
            pick = m.last_pick(kind)
            reasons = {}
            for action in ("open", "close"):
                if not declared:
                    reasons[action] = f"the ship declares no {KIND_KEYS[kind]}"
                elif not m.clips(kind, action):
                    reasons[action] = (
                        f"{KIND_KEYS[kind]} lists no normal {action} clip (the game does nothing)"
                    )
                else:
                    reasons[action] = ""
            rows.append(
                KindRow(
                    kind=kind,
                    label=kind.capitalize(),
                    key=KIND_KEYS[kind],
                    status=m.status(kind),
                    declared=declared,
                    trigger=KIND_TRIGGERS[kind],
                    can_open=not reasons["open"],
                    can_close=not reasons["close"],
                    open_reason=reasons["open"],
                    close_reason=reasons["close"],
                    picked_name=pick.name if pick else None,
                    action=pick.action if pick else None,
                    damaged=pick.damaged if pick else False,
                    reason=pick.reason if pick else None,
                    note=self._start_note(kind, pick),
                )
            )
        return rows

    def _start_note(self, kind: str, pick: Pick | None) -> str | None:
        """Why a start clip shows in ``kind``'s row when the .shp lists it under another kind
        (a Probe built: its Special clip paused at its start, and the game sets Dock closed)."""
        if pick is None or pick.action != "start" or self.model is None:
            return None
        m = self.model.machine
        groups = ("open", "close", "damaged_open", "damaged_close")
        if any(pick.name in m.group(kind, g) for g in groups):
            return None
        owners = [KIND_KEYS[k] for k in KINDS if any(pick.name in m.group(k, g) for g in groups)]
        whose = f"a {' and '.join(owners)} clip" if owners else "a clip no animation kind lists"
        race, name = m.race or "?", m.ship_name or "?"
        return (
            f"{pick.name} is {whose}: MadStartInfo ({self.start_mode}) pauses it at its start, and the "
            f"game sets {kind} {self.model.status(kind)} for a {race} {name} started {self.start_mode}"
        )

    def machine_row(self) -> MachineRow:
        p = self.player
        m = self.model
        return MachineRow(
            current=None if p is None or p.showing is None else p.name,
            paused=bool(p is not None and p.paused),
            cued=m.cued() if m is not None else None,
            follow_up=m.follow_up_text() if m is not None else None,
            clock=self.clock,
            tick=self.ticks,
        )

    # -- selection and keys ---------------------------------------------------------------
    def select_object(self, name: str) -> None:
        if name not in self.object_names():
            raise UsageError(f"no object {name!r}")
        self.selected_object = name
        self.changed()

    def pick(self, scene, camera, size, x: float, y: float, world=None) -> str | None:
        """Select the object under scene pixel (x, y) (see :func:`pick_object`) of the ship drawn at
        ``world`` (default: the pose shown); None: nothing there."""
        if world is None:
            pose = self.pose()
            world = pose.world if pose is not None else scene.rest_world()
        name = pick_object(scene, world, camera, size, x, y)
        if name is not None:
            self.select_object(name)
        return name

    def _track_of(self, name: str | None) -> int:
        rig = self.rig
        if rig is None or name not in rig.object_names:
            return -1
        return int(rig.object_track[rig.object_names.index(name)])

    def key_taus(self, all_objects: bool = False) -> np.ndarray:
        """Absolute times of the real keys in the current clip's window, of the selected
        object's track (``all_objects``: of every track taking part), sorted, unique."""
        p, mad = self.player, self._mad()
        if p is None or p.current is None or mad is None:
            return np.zeros(0)
        if all_objects:
            tracks = [t for t in mad.tracks if t.animation_bits >> p.current & 1]
        else:
            i = self._track_of(self.selected_object)
            tracks = [mad.tracks[i]] if i >= 0 and mad.tracks[i].animation_bits >> p.current & 1 else []
        if not tracks:
            return np.zeros(0)
        times = np.concatenate([np.asarray(t.times, np.float64)[1:-1] for t in tracks])
        lo, hi = p.start, p.end
        return np.unique(times[(times >= lo - 1e-6) & (times <= hi + 1e-6)])

    def key_times(self, all_objects: bool | None = None) -> list[float]:
        """Key times (seconds since the clip's start) shown on the timeline."""
        if all_objects is None:
            all_objects = self.keys_all
        p = self.player
        return [float(x) - p.start for x in self.key_taus(all_objects)] if p is not None else []

    def next_key(self, direction: int = 1, all_objects: bool = False) -> bool:
        """Go to the next (direction +1) or previous (-1) key; False when there is none."""
        p = self.player
        if p is None or p.current is None:
            return False
        keys = self.key_taus(all_objects)
        now = p.tau
        eps = 1e-5
        cand = keys[keys > now + eps] if direction > 0 else keys[keys < now - eps]
        if not len(cand):
            return False
        tau = float(cand[0] if direction > 0 else cand[-1])
        if self.game_clock:  # the first tick at or past the key (back: the last one at or before it)
            self.running = False
            tr = self.trace()
            run = self._run(tr)
            if run is None:
                return False
            # a key the game's ticks never reach (past the last one shown): that last tick
            if direction > 0:
                ks = [k for k in range(self.ticks + 1, run[1] + 1) if tr[k][1] >= tau - eps]
                k = ks[0] if ks else (run[1] if run[1] > self.ticks else None)
            else:
                ks = [k for k in range(run[0], self.ticks) if tr[k][1] <= tau + eps]
                k = ks[-1] if ks else (run[0] if run[0] < self.ticks else None)
            if k is None:
                return False
            self._goto(k)
            return True
        self.seek(float(F32(tau)) - p.start)
        return True

    # -- what the panel reads -------------------------------------------------------------
    def animation_rows(self) -> list[AnimationRow]:
        mad = self.ship.mad if self.ship is not None else None
        if mad is None:
            return []
        return [
            AnimationRow(
                i,
                a.name,
                float(a.start),
                float(a.end),
                bool(int(a.flags) & 1),
                tuple(t.name for t in mad.tracks if t.animation_bits >> i & 1),
            )
            for i, a in enumerate(mad.animations)
        ]

    def timeline(self) -> TimelineRow:
        p = self.player
        mad = self._mad()
        fps = float((mad.fps if mad is not None else 30.0) or 30.0)
        mode = (self.speed, self.mode, self.repeat, self.reverse)
        tick = f", tick {self.ticks}" + ("" if self.running else " (clock held)") if self.game_clock else ""
        if p is None or p.current is None:
            status = ("no animations" if p is None else "rest pose") + tick
            return TimelineRow(
                self.game_clock and self.running, 0.0, (0.0, 1.0), *mode, fps, (), status, None, self.clock
            )
        status = f"{p.status}, tau {p.tau:.4f}" + (" (loops)" if p.effective_loop else "") + tick
        keys = tuple(self.key_times())
        playing = self.running if self.game_clock else p.playing
        return TimelineRow(playing, p.time, (0.0, p.duration), *mode, fps, keys, status, p.tau, self.clock)

    def pose(self):
        """The pose shown now (None: no rig)."""
        return None if self.player is None else self.player.pose()

    def ghost_poses(self, n: int | None = None) -> list[tuple[int, np.ndarray]]:
        """Onion skin: ``[(offset, world (O,4,4))]`` at -n..+n frames (0 left out) of the
        current clip, clamped to its window (offsets that fall outside are left out)."""
        n = self.display.ghosts if n is None else int(n)
        p, rig = self.player, self.rig
        if n <= 0 or p is None or p.current is None or rig is None:
            return []
        fps = p.fps
        out = []
        for k in [*range(-n, 0), *range(1, n + 1)]:
            tau = F32(F32(p.tau) + F32(k / fps))
            if tau < F32(p.start) - 1e-6 or tau > F32(p.end) + 1e-6:
                continue
            out.append((k, rig.pose(p.current, tau).world))
        return out

    def object_row(self) -> ObjectRow | None:
        names = self.object_names()
        if self.ship is None or self.selected_object not in names:
            return None
        i = names.index(self.selected_object)
        pose = self.pose()
        if pose is not None:
            return ObjectRow(self.selected_object, pose.local[i], pose.world[i], bool(pose.animated[i]))
        rest = np.asarray(self.ship.rest, np.float32)
        return ObjectRow(self.selected_object, rest[i], rest[i], False)

    def curves(self, samples: int = CURVE_SAMPLES) -> CurveData | None:
        """The selected object's channels over the current clip (None: no track, no clip)."""
        p, mad, rig, name = self.player, self._mad(), self.rig, self.selected_object
        i = self._track_of(name)
        if p is None or p.current is None or i < 0 or mad is None or rig is None or name is None:
            return None
        track = mad.tracks[i]
        if not track.animation_bits >> p.current & 1:
            return None
        clip = p.name
        if clip is None:
            return None
        from madview.anim.tcb import evaluate

        ts = rig.tracks
        start, end = F32(p.start), F32(p.end)
        taus = np.linspace(float(start), float(end), max(2, int(samples)))
        values, _valid = evaluate(ts, start, taus.astype(np.float32), p.current)
        times = np.asarray(track.times, np.float64)
        vals = np.asarray(track.values, np.float64)
        tcb = np.asarray(track.tcb, np.float64)
        real = slice(1, len(times) - 1)
        rt, rv, rtcb = times[real], vals[real], tcb[real]
        inside = (rt >= float(start) - 1e-6) & (rt <= float(end) + 1e-6)
        fps = p.fps
        pad = [0, len(times) - 1] if len(times) >= 2 else []
        return CurveData(
            object=name,
            animation=clip,
            start=float(start),
            end=float(end),
            now=p.tau,
            sample_times=taus,
            samples=np.asarray(values[:, i, :], np.float64),
            key_times=rt[inside],
            key_values=rv[inside],
            key_tcb=rtcb[inside],
            key_frames=np.round(rt[inside] * fps, 3),
            padding_times=times[pad],
            padding_values=vals[pad],
        )

    def summary(self, gpu_scene=None, n_textures: int = 0) -> Summary:
        ship = self.ship
        if ship is None:
            return Summary("(no ship loaded)")
        lines = [f"{len(ship.objects)} object(s)"]
        mad = ship.mad
        if mad is not None:
            lines.append(f"{len(mad.animations)} animation(s), {len(mad.tracks)} track(s) at {mad.fps:g} fps")
        if gpu_scene is not None:
            lines.append(
                f"{gpu_scene.triangle_count} triangles, {len(gpu_scene.materials)} material(s), "
                f"{n_textures} texture(s)"
            )
        if len(ship.lods) > 1:
            lines.append(f"LOD {ship.lod_index} of {len(ship.lods)}")
        shp = ship.shp
        if shp is not None:
            kinds = ", ".join(sorted(shp.anims)) or "none"
            lines.append(f"animation kinds: {kinds}; BindAnimations {'yes' if shp.bind_animations else 'NO'}")
        return Summary(ship.name, tuple(ship.files.items()), tuple(lines))

    # -- level of detail ------------------------------------------------------------------
    @property
    def lod_table(self) -> lod_model.Table | None:
        return self._picker.table if self._picker is not None else None

    @property
    def lod_drawn(self) -> int:
        """The mesh level drawn: the level shown when it is a mesh that loaded, else the one before."""
        return int(getattr(self.ship, "lod_index", 0))

    def lod_options(self) -> list[tuple[str, str]]:
        """(value, label) of the LOD selector: "game (distance)", then every level of the .lod."""
        t = self.lod_table
        levels = t.levels if t is not None else ()
        return [("game", "game (distance)")] + [(str(lv.index), f"{lv.index} {lv.type}") for lv in levels]

    def set_lod(self, mode: str | int) -> None:
        """``"game"``: the camera's distance picks the level (from the one shown now, as the game
        keeps it); a level's number: that level, whatever the distance."""
        mode = str(mode).strip().lower()
        t = self.lod_table
        n = t.n if t is not None else 1
        if mode != "game" and not (mode.isdigit() and int(mode) < n):
            raise UsageError(f"level of detail {mode!r}: expected game or 0..{n - 1}")
        self.lod_mode = mode
        if mode == "game":
            if self._picker is not None:
                self._picker.current = self.lod_level
            self.lod_pick = None
            if self.distance is not None:
                self.set_camera_distance(self.distance)
        else:
            self.lod_pick = None
            self._show_level(int(mode))
        self.changed()

    def set_lod_scale(self, scale: float) -> None:
        """The game's ``lodScaleFactor`` (0.6 by default; the game's AutoLOD moves it)."""
        s = float(scale)
        if not (math.isfinite(s) and s > 0):
            raise UsageError(f"LOD scale {scale!r}: expected a number above 0")
        self.lod_scale = s
        if self._picker is not None:
            self._picker.scale = s
        if self.lod_mode == "game" and self.distance is not None:
            self.lod_pick = None
            self.set_camera_distance(self.distance)
        self.changed()

    def set_camera_distance(self, distance: float) -> None:
        """The camera eye's distance to the ship's origin, each frame; in game mode it picks the
        level with the game's rule (from the level shown last)."""
        d = float(distance)
        if not math.isfinite(d):
            return
        self.distance = d
        if self.lod_mode != "game" or self._picker is None:
            return
        pick = self._picker.update(d)
        if self.lod_pick is None or pick.level != self.lod_pick.level or pick.reason != self.lod_pick.reason:
            self.lod_pick = pick
            self._show_level(pick.level)
            self.changed()

    def _show_level(self, level: int) -> None:
        """Show level ``level``: its own mesh and binding when it is a mesh that loaded (the
        game's state, clock and time go on); another level keeps the mesh drawn."""
        self.lod_level = int(level)
        ship = self.ship
        if ship is None or self.model is None:
            return
        from madview.ship import use_level

        if not use_level(ship, self.lod_level):
            return
        rig = self._rigs.get(self.lod_drawn)
        if rig is None:
            from madview.scenario import rig_for

            rig = self._rigs[self.lod_drawn] = rig_for(ship)
        if rig is not self.model.rig:
            self.model.set_rig(rig)
            names = self.object_names()
            if self.selected_object not in names:
                self.selected_object = names[0] if names else None
            self.changed()

    def still_parts(self) -> list[lod_model.StillPart]:
        """The animated parts (tracks moving an object at LOD 0) the level drawn leaves still."""
        ship, t = self.ship, self.lod_table
        if ship is None or t is None or ship.mad is None or t.n < 2:
            return []
        key = (self.lod_drawn, self.lod_scale)
        out = self._still.get(key)
        if out is None:
            from madview.ship import level_objects

            mad = ship.mad
            tracks = [
                (tr.name, [a.name for i, a in enumerate(mad.animations) if tr.animation_bits >> i & 1])
                for tr in mad.tracks
            ]
            objs: dict[int, Sequence[str]] = dict(level_objects(ship))
            found = lod_model.still_parts(t, tracks, objs, self.lod_scale)
            out = self._still[key] = [sp for sp in found if sp.level == self.lod_drawn]
        return out

    def still_mask(self) -> np.ndarray:
        """bool (O,): the drawn level's objects that stand still where LOD 0's move (named like a
        track but for case or an ``(n)`` suffix), for highlighting."""
        names = self.object_names()
        near = {sp.near for sp in self.still_parts() if sp.near}
        return np.array([n in near for n in names], bool)

    def lod_lines(self) -> list[str]:
        """What the panel says about the level: distance, level and why, its range at the scale."""
        t = self.lod_table
        if t is None:
            return []
        s, n = self.lod_scale, self.lod_level
        lines = []
        if self.distance is not None:
            lines.append(f"distance {self.distance:.4g} (camera to the ship's origin)")
        kind = t.levels[n].type if n < t.n else "mesh"
        if self.lod_mode == "game" and self.lod_pick is not None:
            lines.append(f"game pick: {self.lod_pick.reason}")
        else:
            lines.append(f"LOD {n} ({kind}), chosen by hand")
        if n > 0:
            lo = f"beyond {t.out_distance(n - 1, s):.4g} (back in inside {t.in_distance(n - 1, s):.4g})"
        else:
            lo = "from 0"
        hi = f"to {t.out_distance(n, s):.4g}" if n < t.n - 1 else "on out (the last level)"
        lines.append(f"LOD {n} is shown {lo} {hi}, at scale {s:g}")
        if kind != "mesh":
            lines.append(
                f"a {kind} level: the game draws a stand-in there; the viewer shows LOD {self.lod_drawn}'s mesh"
            )
        return lines

    def lod_json(self) -> dict:
        t = self.lod_table
        lv = self.lod_level
        kind = t.levels[lv].type if t is not None and lv < t.n else "mesh"
        return {
            "lod": lv,
            "lod_type": kind,
            "lod_picked": self.lod_mode == "game",
            # as pose's rows: the distance that picked the level, null when it was chosen
            "distance": self.distance if self.lod_mode == "game" else None,
            "lod_reason": self.lod_pick.reason if self.lod_mode == "game" and self.lod_pick else None,
            "camera_distance": self.distance,
            "lod_scale": self.lod_scale,
            "lod_drawn": self.lod_drawn,
            "still": [sp.track for sp in self.still_parts()],
        }

    def state_json(self) -> dict:
        """What the viewer shows now, as ``state PATH`` writes it: the fields ``pose --clock
        --json`` rows have (``tick``, ``time``, ``animation``, ``anim_time``, ``paused``, ``status``
        of all four kinds), the cue and follow-up slot, the clock, the clip time, the health, the
        level of detail and the start error."""
        m, p = self.model, self.player
        hz = self.hz
        snap: dict[str, Any] = (
            m.machine.snapshot()
            if m is not None
            else {
                "animation": None,
                "anim_time": None,
                "paused": False,
                "status": {k: "none" if k != "door" else "closed" for k in KINDS},
                "cued": None,
                "follow_up": None,
                "start_pending": False,
            }
        )
        out: dict[str, Any] = {
            "ship": getattr(self.ship, "name", None),
            "clock": float(hz) if hz is not None else None,  # as pose's rows: ticks per second
            "tick": self.ticks if hz is not None else None,
            "time": self.ticks / hz if hz is not None else None,
            "running": self.running if hz is not None else bool(p is not None and p.playing),
        }
        out.update(snap)
        out["clip"] = out["animation"]
        out["clip_time"] = p.time if p is not None and p.current is not None and snap["animation"] else None
        out["health"] = self.health
        out["start_mode"] = self.start_mode
        out["start_error"] = self.start_error
        out["notice"] = self.notice
        out.update(self.lod_json())
        return out

    def overlay_text(self) -> str:
        p = self.player
        if p is None or p.current is None:
            return "rest pose"
        return f"{p.name}  {p.status}  t={p.time:.3f}s"

    def findings(self) -> list:
        return self.model.findings() if self.model is not None else []


def pick_object(scene, world, camera, size, x: float, y: float) -> str | None:
    """The object whose posed triangle is nearest the eye under pixel (x, y) of a scene drawn
    ``size`` (w, h) pixels (top-left origin), or None: a CPU ray cast (Moller-Trumbore) against
    every triangle of ``scene`` (a :class:`madview.model.SceneData`) at ``world`` (O, 4, 4)."""
    w, h = int(size[0]), int(size[1])
    if w <= 0 or h <= 0 or world is None:
        return None
    proj = np.asarray(camera.projection_matrix(w / h), np.float64)
    view = np.asarray(camera.view_matrix(), np.float64)
    inv = np.linalg.inv(proj @ view)
    nx, ny = 2.0 * (x + 0.5) / w - 1.0, 1.0 - 2.0 * (y + 0.5) / h
    near = inv @ np.array([nx, ny, -1.0, 1.0])
    far = inv @ np.array([nx, ny, 1.0, 1.0])
    o = near[:3] / near[3]
    d = far[:3] / far[3] - o
    d /= np.linalg.norm(d)
    world = np.asarray(world, np.float64)
    best_t, best = np.inf, None
    for m in scene.meshes:
        if not m.count:
            continue
        M = world[m.object]
        p = np.asarray(m.positions, np.float64) @ M[:3, :3].T + M[:3, 3]
        tri = p[: (len(p) // 3) * 3].reshape(-1, 3, 3)
        e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        pv = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        ok = np.abs(det) > 1e-12
        inv_det = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = o - tri[:, 0]
        u = np.einsum("ij,ij->i", tv, pv) * inv_det
        qv = np.cross(tv, e1)
        v = (qv @ d) * inv_det
        t = np.einsum("ij,ij->i", e2, qv) * inv_det
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        if hit.any():
            tmin = t[hit].min()
            if tmin < best_t:
                best_t, best = tmin, scene.object_names[m.object]
    return best


# ---------------------------------------------------------------------------- compare (A/B)
@dataclass(frozen=True)
class Variant:
    """One side of a comparison: ``open:gun@0.3``, ``close:dock``, ``anim:NAME`` (or a bare
    animation name), ``start:built``, ``lod:1``, ``clock:16``; several joined with commas."""

    text: str = ""
    anim: str | None = None
    action: str | None = None
    kind: str | None = None
    health: float | None = None
    start: str | None = None
    lod: int = 0
    clock: str | None = None


def apply_variant(state: ViewerState, v: Variant, anim: str | None = None) -> None:
    """Set a state up as a variant says (``anim``: the command's ``--anim``, for both sides)."""
    if v.clock:
        state.set_clock(v.clock)
    if v.start:
        state.set_start_mode(v.start)
    if v.health is not None:
        state.set_health(v.health)
    name = v.anim or anim
    if name:
        state._check_anim(name)
        state.select_animation(name)
    if v.action and v.kind:
        state.from_opposite(v.kind, v.action)  # as render --open/--close: from the other end
        state.request(v.kind, v.action)
        if state.model is not None:
            state.model.update(0.0)  # the flagged start: the clip at its startTime, no time moved


#: what a comparison does to both sides at once (one time for both); the rest goes to side A
SYNCED = frozenset(
    {
        "advance",
        "tick",
        "play_pause",
        "step",
        "seek",
        "first_frame",
        "last_frame",
        "next_key",
        "set_speed",
        "set_mode",
        "set_repeat",
        "set_reverse",
        "set_loop_mode",
        "toggle_loop",
        "select_animation",
        "cycle_animation",
        "request",
        "open_kind",
        "close_kind",
        "changed",
    }
)


class StatePair:
    """Two ViewerStates shown side by side with one time: the methods in :data:`SYNCED` act on
    both (side B follows A's clip by name where it has it), everything else reads or sets A's."""

    def __init__(self, a: ViewerState, b: ViewerState):
        self.a, self.b = a, b
        b.display = a.display  # one set of display options

    def __getattr__(self, name):
        value = getattr(self.a, name)
        if name not in SYNCED or not callable(value):
            return value
        b_fn = getattr(self.b, name)

        def both(*args, **kw):
            out = value(*args, **kw)
            try:
                b_fn(*args, **kw)
            except (AnimationNotFound, UsageError) as e:
                self.b.notice = f"B: {e}"
            return out

        return both

    def __setattr__(self, name, value):
        if name in ("a", "b"):
            object.__setattr__(self, name, value)
        else:
            setattr(self.a, name, value)
