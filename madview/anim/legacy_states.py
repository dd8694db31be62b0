"""DEPRECATED: the first state machine, kept only until the viewer uses :class:`madview.anim.states.ShipState`.

It encodes choices PLAYBACK.md §5 now contradicts (every kind starts at its rest status, per-kind
queues, a replaced kind jumps to its end status, requests start at once). Nothing but the viewer
uses it; it goes away when ``madview/ui`` calls ``ShipState``.

Old description follows.

Each kind the .shp declares (``MadGunAnims``, ``MadDockAnims``,
``MadSpecialCaseAnims``, ``MadMothershipDockingAnims``) has a status
``closed -> opening -> open -> closing -> closed``. Requests:

* open while ``closed`` starts an open clip (status ``opening``);
* open while ``opening`` or ``open`` does nothing;
* open while ``closing`` is **queued** and starts when the close ends;
* close is the mirror image.

When a non-looping clip ends (the :class:`~madview.anim.player.Player`'s
``on_finished``), the status becomes ``open`` / ``closed``, a queued request
starts, and otherwise the game shows:

=========================  ==========================================  ======================
kind                       after *close*                               after *open*
=========================  ==========================================  ======================
gun, dock, special         first open animation, paused at its start   rest pose (rest = open)
door                       rest pose (rest = closed)                   first close animation,
                                                                       paused at its start
=========================  ==========================================  ======================

**Damaged variants**: when ``health < threshold`` (``gun_threshold`` for gun
and special, ``wing_threshold`` for dock; the door has none) and the damaged
group is non-empty, the animation is picked among the damaged group; otherwise
among the normal one. The game picks at random; here the pick is deterministic
— the first listed (``seed=None``) or ``random.Random(seed)`` — and every pick
is recorded as a :class:`Choice` (which name, and why).

**Start pose** (``MadStartInfo``): mode ``"placed"`` (flag 1 / name 1) or
``"built"`` (flag 2 / name 2) starts the named animation paused at its start;
otherwise (no mode, flag 0, no start info) the rest pose.

Choices where PLAYBACK.md is silent (documented here, reported as findings or
in :class:`Choice` / :meth:`StateMachine.shown`):

* The rest pose is taken as every kind's initial state: gun/dock/special
  ``open``, door ``closed``.
* A start animation sets the status of the kind whose group lists it: paused
  at the start of an *open* clip means ``closed``, at the start of a *close*
  clip means ``open`` (both kinds of group, normal or damaged).
* One ship plays one animation at a time. A request for kind B while kind A's
  clip is still running replaces A's clip; A's status jumps to where its clip
  was going (``opening`` -> ``open``, ``closing`` -> ``closed``) and its
  queued request is dropped; this is recorded in ``notes``.
* A looping clip never ends: its kind stays ``opening`` / ``closing`` until
  another request.
* A repeated request (open while ``closing`` with an open already queued, or
  close while ``opening``/``open``) changes nothing; in particular open while
  ``opening`` does not cancel a queued close.
* Names are looked up in the .mad case-insensitively when the machine is built;
  those the .mad lacks are error findings (the game aborts), and a request that
  would play one raises :class:`~madview.errors.AnimationNotFound`. An empty
  group a request needs raises :class:`~madview.errors.MadviewError`.
"""

from __future__ import annotations

import random
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from madview.anim.player import Player, resolve_animation
from madview.anim.states import (  # noqa: E402  (one owner per fact)
    ACTIONS,
    CLOSED,
    CLOSING,
    KIND_KEYS,
    KINDS,
    OPEN,
    OPENING,
    Choice,
)
from madview.errors import AnimationNotFound, MadviewError
from madview.findings import ERROR, INFO, Finding


def rest_status(kind: str) -> str:
    """The status the rest pose stands for: ``open`` (gun, dock, special) or ``closed`` (door)."""
    return CLOSED if kind == "door" else OPEN


@dataclass
class Shown:
    """What the game shows at one moment."""

    anim_index: int | None  # None: the rest pose
    anim_name: str | None
    tau: float | None  # absolute .mad time
    time: float | None  # seconds since the animation started
    paused: bool
    player_status: str
    status: dict[str, str]  # per kind
    queued: dict[str, str | None]
    last_choice: Choice | None


@dataclass
class SimFrame:
    """One sample of :meth:`StateMachine.simulate`."""

    t: float  # seconds since the request
    shown: Shown
    status: str  # the simulated kind's status
    pose: object | None = None  # a Pose when the machine's player has a rig


class StateMachine:
    """Drives a :class:`Player` the way the game's animation state machine does.

    ``anims``: the ShpFile's ``anims`` dict (kind -> AnimGroups with
    ``.open/.close/.damaged_open/.damaged_close``); ``mad``: the MadFile;
    ``gun_threshold`` / ``wing_threshold``: the .shp thresholds (0..1);
    ``health``: 0..1; ``seed``: None = always the first listed animation, an
    int = ``random.Random(seed)``; ``player``: the Player to drive (made from
    ``rig``, or clock-only from ``mad``, when None); ``start_info`` and
    ``start_mode`` (``"placed"``, ``"built"`` or None): MadStartInfo.
    """

    def __init__(self, anims: dict, mad, *, gun_threshold: float = 0.0, wing_threshold: float = 0.0,
                 health: float = 1.0, seed: int | None = None, player: Player | None = None,
                 rig=None, start_info=None, start_mode: str | None = None, file: str | None = None):
        self.anims = dict(anims or {})
        self.mad = mad
        self.gun_threshold = float(gun_threshold)
        self.wing_threshold = float(wing_threshold)
        self.health = float(health)
        self.seed = seed
        self.rng = random.Random(seed) if seed is not None else None
        self.rig = rig if rig is not None else (player.rig if player is not None else None)
        self.player = player if player is not None else Player(self.rig, mad=mad)
        self.player.on_finished.append(self._on_finished)
        self.start_info = start_info
        self.file = file if file is not None else getattr(mad, "path", None)
        self.status: dict[str, str] = {k: rest_status(k) for k in self.anims}
        self.queued: dict[str, str | None] = {k: None for k in self.anims}
        self.active: tuple[str, str] | None = None  # (kind, action) whose clip the player runs
        self.choices: list[Choice] = []
        self.notes: list[str] = []
        self.findings: list[Finding] = []
        self.index: dict[str, int | None] = {}
        for kind, g in self.anims.items():
            if kind not in KINDS:
                raise MadviewError(f"unknown animation kind {kind!r}; expected one of {', '.join(KINDS)}")
            for name in self._all_names(g):
                if name in self.index:
                    continue
                try:
                    self.index[name] = resolve_animation(mad, name)
                except AnimationNotFound as e:
                    self.index[name] = None
                    self.findings.append(Finding(
                        "anim.name-not-in-mad", ERROR,
                        f"{KIND_KEYS[kind]} names animation {name!r} which the .mad lacks (the game aborts): {e}",
                        file=self.file, line=getattr(g, "line", None), animation=name))
        self.start(start_mode)

    @classmethod
    def from_shp(cls, shp, mad, **kw) -> StateMachine:
        """A machine for a ShpFile: its anims, thresholds and MadStartInfo."""
        kw.setdefault("gun_threshold", getattr(shp, "gun_threshold", 0.0))
        kw.setdefault("wing_threshold", getattr(shp, "wing_threshold", 0.0))
        kw.setdefault("start_info", getattr(shp, "start_info", None))
        kw.setdefault("file", getattr(shp, "path", None))
        return cls(shp.anims, mad, **kw)

    # ------------------------------------------------------------- helpers
    @staticmethod
    def _group(g, which: str) -> list[str]:
        return list(getattr(g, which, None) or [])

    def _all_names(self, g) -> list[str]:
        out: list[str] = []
        for w in ("open", "close", "damaged_open", "damaged_close"):
            out.extend(self._group(g, w))
        return out

    def _groups(self, kind: str):
        g = self.anims.get(kind)
        if g is None:
            have = ", ".join(KIND_KEYS[k] for k in self.anims) or "none"
            raise MadviewError(f"the ship has no {KIND_KEYS.get(kind, kind)} (animation kinds it has: {have})")
        return g

    def threshold(self, kind: str) -> float | None:
        """The damaged-variant threshold of a kind (None for the door: no damaged variants)."""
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

    def choose(self, kind: str, action: str) -> Choice:
        """Pick the animation a request plays (records nothing; see :meth:`request`)."""
        if action not in ACTIONS:
            raise ValueError(f"action must be 'open' or 'close', got {action!r}")
        g = self._groups(kind)
        normal = self._group(g, action)
        damaged_group = self._group(g, "damaged_" + action)
        thr = self.threshold(kind)
        # the game holds health fraction and thresholds as float32: compare them so
        h = float(np.float32(self.health))
        thr = None if thr is None else float(np.float32(thr))
        if thr is None:
            damaged, reason = False, "the door has no damaged variants"
        elif h < thr and damaged_group:
            damaged, reason = True, f"health {h:g} < threshold {thr:g} and the damaged group is not empty"
        elif h < thr:
            damaged, reason = False, f"health {h:g} < threshold {thr:g} but the damaged group is empty"
        else:
            damaged, reason = False, f"health {h:g} >= threshold {thr:g}"
        cands = damaged_group if damaged else normal
        if not cands:
            raise MadviewError(f"{KIND_KEYS[kind]}: the {'damaged ' if damaged else ''}{action} group is empty; "
                               f"nothing to play (the game crashes on a missing group)")
        if len(cands) == 1:
            j, pick = 0, "only one listed"
        elif self.rng is None:
            j, pick = 0, f"first of {len(cands)} listed (no seed)"
        else:
            j = self.rng.randrange(len(cands))
            pick = f"random.Random({self.seed}) picked {j + 1} of {len(cands)}"
        name = cands[j]
        return Choice(kind, action, name, self._mad_index(name), damaged, reason, list(cands), pick)

    @property
    def last_choice(self) -> Choice | None:
        return self.choices[-1] if self.choices else None

    # ------------------------------------------------------------ requests
    def open(self, kind: str) -> Choice | None:
        return self.request(kind, "open")

    def close(self, kind: str) -> Choice | None:
        return self.request(kind, "close")

    def request(self, kind: str, action: str) -> Choice | None:
        """Ask a kind to open or close; returns the Choice when a clip starts now, else None."""
        if action not in ACTIONS:
            raise ValueError(f"action must be 'open' or 'close', got {action!r}")
        self._groups(kind)
        st = self.status[kind]
        going, there, other_going = (OPENING, OPEN, CLOSING) if action == "open" else (CLOSING, CLOSED, OPENING)
        if st in (going, there):
            self.notes.append(f"{kind} {action} ignored: already {st}")
            return None
        if st == other_going:
            self.queued[kind] = action
            self.notes.append(f"{kind} {action} queued until the {'close' if action == 'open' else 'open'} ends")
            return None
        return self._start(kind, action)

    def _start(self, kind: str, action: str) -> Choice:
        choice = self.choose(kind, action)
        if self.active is not None and self.active[0] != kind:
            other, oact = self.active
            self.status[other] = OPEN if oact == "open" else CLOSED
            if self.queued.get(other):
                self.notes.append(f"{other}: queued {self.queued[other]} dropped")
            self.queued[other] = None
            self.notes.append(f"{other} {oact} interrupted by {kind} {action}: {other} is now {self.status[other]}")
        self.active = (kind, action)
        self.status[kind] = OPENING if action == "open" else CLOSING
        self.choices.append(choice)
        self.player.play(choice.index)
        return choice

    def _show_closed_or_open_pose(self, kind: str, ended_action: str) -> None:
        """What the game shows after a clip of ``kind`` that did ``ended_action`` ended."""
        pause_first = ("close" if kind != "door" else "open") == ended_action
        if not pause_first:
            self.player.stop()
            return
        g = self._groups(kind)
        first_of = "open" if kind != "door" else "close"
        names = self._group(g, first_of)
        if not names:
            self.player.stop()
            self.findings.append(Finding(
                "anim.empty-group", ERROR,
                f"{KIND_KEYS[kind]}: no {first_of} animation to pause at its start after the {ended_action}",
                file=self.file, line=getattr(g, "line", None)))
            return
        self.player.play(self._mad_index(names[0]), paused=True)

    def _on_finished(self, player, anim_index) -> None:
        if self.active is None:
            return
        kind, action = self.active
        self.active = None
        self.status[kind] = OPEN if action == "open" else CLOSED
        pending = self.queued.get(kind)
        self.queued[kind] = None
        if pending is not None:
            self._start(kind, pending)
            return
        self._show_closed_or_open_pose(kind, action)

    # ---------------------------------------------------------- start pose
    def start(self, mode: str | None) -> Choice | None:
        """Apply MadStartInfo for ``mode`` ``"placed"`` / ``"built"`` (None: the rest pose).

        Returns a Choice (``reason`` says which flag) when an animation is paused at its start.
        """
        self.player.stop()
        self.active = None
        for k in self.status:
            self.status[k] = rest_status(k)
            self.queued[k] = None
        if mode is None:
            return None
        if mode not in ("placed", "built"):
            raise ValueError(f"start mode must be 'placed', 'built' or None, got {mode!r}")
        si = self.start_info
        if si is None:
            self.notes.append(f"start ({mode}): no MadStartInfo, rest pose")
            return None
        flag = si.placed if mode == "placed" else si.built
        name = si.placed_name if mode == "placed" else si.built_name
        if not flag or not name:
            self.notes.append(f"start ({mode}): MadStartInfo flag {1 if mode == 'placed' else 2} not set, rest pose")
            return None
        idx = resolve_animation(self.mad, name)  # the game aborts on a missing name
        self.player.play(idx, paused=True)
        kind_status = None
        for kind, g in self.anims.items():
            for which in ("open", "damaged_open", "close", "damaged_close"):
                if any(n.casefold() == name.casefold() for n in self._group(g, which)):
                    kind_status = (kind, CLOSED if "open" in which else OPEN)
                    break
            if kind_status:
                break
        if kind_status:
            self.status[kind_status[0]] = kind_status[1]
        flagno = 1 if mode == "placed" else 2
        ch = Choice(kind_status[0] if kind_status else "", "start", name, idx, False,
                    f"MadStartInfo {mode} (flag {flagno} = 1): paused at the start of {name!r}",
                    [name], "named by MadStartInfo")
        self.choices.append(ch)
        if kind_status is None:
            self.findings.append(Finding(
                "anim.start-anim-unlisted", INFO,
                f"MadStartInfo names {name!r}, which no Mad*Anims group lists; kind statuses stay at rest",
                file=self.file, line=getattr(si, "line", None), animation=name))
        return ch

    # --------------------------------------------------------------- clock
    def update(self, dt: float) -> None:
        self.player.update(dt)

    def shown(self) -> Shown:
        p = self.player
        idx = p.showing
        return Shown(
            idx, None if idx is None else p.mad.animations[idx].name,
            None if idx is None else p.tau, None if idx is None else p.time,
            p.status == "paused", p.status, dict(self.status), dict(self.queued), self.last_choice)

    def pose(self):
        return self.player.pose()

    # ------------------------------------------------------------ simulate
    def fresh(self) -> StateMachine:
        """A new machine with the same configuration and a new player (same rig), in the rest pose."""
        player = Player(self.rig, mad=self.mad, hold_end=self.player.hold_end) if self.rig is not None else None
        return StateMachine(self.anims, self.mad, gun_threshold=self.gun_threshold,
                            wing_threshold=self.wing_threshold, health=self.health, seed=self.seed,
                            player=player, rig=self.rig, start_info=self.start_info, file=self.file)

    def set_state(self, kind: str, status: str) -> None:
        """Put ``kind`` at rest in ``status`` (``open`` / ``closed``), showing what the game shows then."""
        self._groups(kind)
        if status not in (OPEN, CLOSED):
            raise ValueError(f"status must be 'open' or 'closed', got {status!r}")
        self.player.stop()
        self.active = None
        self.queued[kind] = None
        self.status[kind] = status
        if status != rest_status(kind):
            # the non-rest end state: the game shows the first open (door: close) clip paused at its start
            self._show_closed_or_open_pose(kind, "close" if kind != "door" else "open")

    def simulate(self, kind: str, action: str, health: float | None = None,
                 times: Iterable[float] = (0.0,), *, with_pose: bool = True) -> list[SimFrame]:
        """``madview pose --open/--close``: from the opposite state, request ``action`` at t = 0.

        Runs on a :meth:`fresh` machine (this one is left alone). Returns one
        :class:`SimFrame` per time in ``times`` (seconds after the request, >= 0),
        in the order given.
        """
        if action not in ACTIONS:
            raise ValueError(f"action must be 'open' or 'close', got {action!r}")
        ts = [float(t) for t in times]
        if any(t < 0 for t in ts):
            raise ValueError("simulate: times must be >= 0 (seconds after the request)")
        m = self.fresh()
        if health is not None:
            m.health = float(health)
        m.set_state(kind, CLOSED if action == "open" else OPEN)
        m.request(kind, action)
        frames: dict[float, SimFrame] = {}
        now = 0.0
        for t in sorted(set(ts)):
            if t > now:
                m.update(t - now)
                now = t
            pose = m.player.pose() if (with_pose and m.player.rig is not None) else None
            frames[t] = SimFrame(t, m.shown(), m.status[kind], pose)
        return [frames[t] for t in ts]


def simulate(anims: dict, mad, kind: str, action: str, health: float = 1.0, times: Iterable[float] = (0.0,),
             *, rig=None, gun_threshold: float = 0.0, wing_threshold: float = 0.0,
             seed: int | None = None) -> list[SimFrame]:
    """One-call :meth:`StateMachine.simulate` (see there)."""
    m = StateMachine(anims, mad, gun_threshold=gun_threshold, wing_threshold=wing_threshold, health=health,
                     seed=seed, rig=rig)
    return m.simulate(kind, action, health, times)
