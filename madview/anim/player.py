"""The animation clock, advancing exactly as the game does (PLAYBACK.md §4).

The game keeps the animation time tau on the .mad timeline as a float32 that
starts at the animation's startTime; each tick adds the elapsed time.

* **Loop flag set** (or ``loop=True``): when tau would pass endTime it wraps,
  ``tau = start + fmod(tau - end, end - start)``, the fmod in double.
* **No loop**: tau is clamped to endTime, then the animation **stops** and the
  objects fall back to their rest matrices (``status == "finished"``,
  :meth:`Player.pose` gives the rest pose; set ``hold_end=True`` to keep
  showing the last frame instead). The ``on_finished`` callbacks run then: the
  state machine uses them to pause a rest pose of its own choosing.
* **Paused**: the pose at the current tau is held.

Choices where the game has no counterpart (a viewer's extras):

* ``speed`` scales the elapsed time; a **negative speed plays backwards**,
  symmetrically: looping wraps at the start, ``tau = end - fmod(start - tau,
  end - start)``; without looping tau clamps at startTime and the animation
  finishes there. :meth:`Player.play` starts a backwards player at endTime.
* ``seek(t)`` places tau at ``start + t`` (float32 addition, as a game tick
  does) and wraps (looping) or clamps (not looping) into the window; it never
  finishes an animation, and a finished one becomes paused at that time.
* ``step(n)`` pauses and moves n frames at the file's fps, snapped to the
  file's frame grid on the absolute timeline (``float32(frame) /
  float32(fps)``, the way key times are made), then wraps or clamps like seek.
* ``resume()`` after an animation finished plays it again from its start
  (its end when playing backwards).

:meth:`Player.tick` is the game's own tick (§4 to the letter, no speed); :meth:`Player.update`
the smooth clock above. Neither raises on degenerate numbers (fps 1e-45, a window at
-3.4e38, inf, nan): a move that cannot be represented does not happen, a non-finite time
draws at startTime.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import AnimationNotFound

if TYPE_CHECKING:
    from madview.anim.pose import Pose

F32 = np.float32

STOPPED = "stopped"
PLAYING = "playing"
PAUSED = "paused"
FINISHED = "finished"


def resolve_animation(mad, anim) -> int:
    """Index of ``anim`` (a name, case-insensitive, or an index) in ``mad``; AnimationNotFound on a miss."""
    anims = list(mad.animations)
    if isinstance(anim, (int, np.integer)) and not isinstance(anim, bool):
        i = int(anim)
        if 0 <= i < len(anims):
            return i
        names = ", ".join(repr(a.name) for a in anims) or "no animations"
        raise AnimationNotFound(f"no animation number {i}; the file has {len(anims)}: {names}")
    name = str(anim)
    finder = getattr(mad, "find_animation", None)
    if callable(finder):
        return int(finder(name))
    want = name.casefold()
    for i, a in enumerate(anims):
        if a.name.casefold() == want:
            return i
    names = ", ".join(repr(a.name) for a in anims) or "no animations"
    raise AnimationNotFound(f"no animation {name!r}; the file has {names}")


def _finite(*xs) -> bool:
    return all(math.isfinite(float(x)) for x in xs)


def wrap_forward(tau: float | np.floating, start: float, end: float) -> np.float32:
    """The game's loop wrap past endTime: ``start + fmod(tau - end, end - start)`` in double.

    Never raises: a non-finite time or window, or an empty one, gives startTime (0 when that is
    not finite either)."""
    if not _finite(start):
        return F32(0)
    span = float(end) - float(start)
    if not _finite(tau, end, span) or span <= 0:
        return F32(start)
    return F32(float(start) + math.fmod(float(tau) - float(end), span))


def wrap_backward(tau: float | np.floating, start: float, end: float) -> np.float32:
    """The mirror image for reverse play, below startTime: ``end - fmod(start - tau, end - start)``
    (never raises, like :func:`wrap_forward`)."""
    if not _finite(start):
        return F32(0)
    span = float(end) - float(start)
    if not _finite(tau, end, span) or span <= 0:
        return F32(start)
    return F32(float(end) - math.fmod(float(start) - float(tau), span))


def clock_findings(mad, hz: float = 16.0, file: str | None = None) -> list:
    """``ANIM_DEGENERATE_CLOCK`` findings for numbers the clock cannot work with (the player never
    raises on them; these say what the user will see): a frame too long or short to step, an
    animation window that is not finite, or times where float32 cannot add the game's tick."""
    from madview.findings import make

    out = []
    file = file if file is not None else getattr(mad, "path", None)
    fps = float(getattr(mad, "fps", 30.0) or 0.0)
    if math.isfinite(fps) and fps > 0:
        with np.errstate(over="ignore", divide="ignore", under="ignore"):
            frame = float(F32(1.0) / F32(fps))
        if not math.isfinite(frame) or frame > 1e6 or frame < 1e-6:
            out.append(
                make(
                    "ANIM_DEGENERATE_CLOCK",
                    f"framesPerSecond {fps:g}: one frame lasts {1.0 / fps:g} s; stepping by frames cannot "
                    "move (the player stays put; playback by time works)",
                    file=file,
                )
            )
    dt = F32(1.0 / float(hz))
    for a in getattr(mad, "animations", []) or []:
        s, e = float(F32(a.start)), float(F32(a.end))
        if not (math.isfinite(s) and math.isfinite(e)):
            out.append(
                make(
                    "ANIM_DEGENERATE_CLOCK",
                    f"animation {a.name!r}: its window {a.start:g}..{a.end:g} is not finite; madview shows "
                    "its start (time cannot move through it)",
                    file=file,
                    animation=a.name,
                )
            )
            continue
        with np.errstate(over="ignore"):
            stuck_start = F32(F32(s) + dt) == F32(s)
            stuck_end = F32(F32(e) + dt) == F32(e)
        if stuck_start or stuck_end:
            where = "at its start" if stuck_start else f"before its end ({e:g} s)"
            out.append(
                make(
                    "ANIM_DEGENERATE_CLOCK",
                    f"animation {a.name!r}: float32 cannot add the game's 1/{hz:g} s tick to a time of "
                    f"{s if stuck_start else e:g} s, so the game's clip stops advancing {where} and never "
                    "ends",
                    file=file,
                    animation=a.name,
                )
            )
    return out


class Player:
    """Plays the animations of a rig's .mad (or, clock only, of a bare ``mad``).

    ``Player(rig)``; ``Player(mad=mad)`` keeps time without poses. ``on_finished``
    is a list of callables ``f(player, anim_index)`` run when a non-looping clip
    ends.
    """

    def __init__(self, rig=None, *, mad=None, hold_end: bool = False):
        if rig is None and mad is None:
            raise ValueError("Player needs a rig or a mad")
        self.rig = rig
        self.mad = mad if mad is not None else rig.mad
        self.hold_end = hold_end
        self.speed: float = 1.0
        self.loop: bool | None = None
        self.on_finished: list[Callable] = []
        self.current: int | None = None
        self._tau = F32(0)
        self._status = STOPPED
        self._cache_key: tuple[int | None, float | None] | None = None
        self._cache_pose: Pose | None = None

    # ------------------------------------------------------------ properties
    @property
    def fps(self) -> float:
        fps = float(getattr(self.mad, "fps", 30.0) or 30.0)
        return fps if fps > 0 and math.isfinite(fps) else 30.0

    @property
    def animation_names(self) -> list[str]:
        return [a.name for a in self.mad.animations]

    @property
    def animation(self):
        return None if self.current is None else self.mad.animations[self.current]

    @property
    def name(self) -> str | None:
        a = self.animation
        return None if a is None else a.name

    @property
    def start(self) -> float:
        a = self.animation
        return 0.0 if a is None else float(F32(a.start))

    @property
    def end(self) -> float:
        a = self.animation
        return 0.0 if a is None else float(F32(a.end))

    @property
    def duration(self) -> float:
        return self.end - self.start

    @property
    def effective_loop(self) -> bool:
        if self.loop is not None:
            return bool(self.loop)
        a = self.animation
        return bool(a is not None and int(a.flags) & 1)

    @property
    def tau(self) -> float:
        """Absolute time on the .mad timeline (the exact float32 value)."""
        return float(self._tau)

    @property
    def time(self) -> float:
        """Seconds since the animation started (``tau - start``)."""
        return float(self._tau) - self.start if self.current is not None else 0.0

    @time.setter
    def time(self, t: float) -> None:
        self.seek(t)

    @property
    def status(self) -> str:
        """``"stopped"`` (no animation), ``"playing"``, ``"paused"`` or ``"finished"``."""
        return self._status

    @property
    def playing(self) -> bool:
        return self._status == PLAYING

    @property
    def paused(self) -> bool:
        return self._status == PAUSED

    @property
    def finished(self) -> bool:
        return self._status == FINISHED

    @property
    def showing(self) -> int | None:
        """The animation whose pose is shown now, or None for the rest pose."""
        if self.current is None:
            return None
        if self._status == FINISHED and not self.hold_end:
            return None
        return self.current

    # --------------------------------------------------------------- control
    def play(self, anim, time: float | None = None, paused: bool = False) -> int:
        """Start ``anim`` (name, case-insensitive, or index) at its start (its end if speed < 0).

        ``time`` (seconds since start) starts elsewhere; ``paused`` holds it there.
        Returns the animation index.
        """
        i = resolve_animation(self.mad, anim)
        self.current = i
        if time is None or not math.isfinite(float(time)):
            self._tau = F32(self.end if self.speed < 0 else self.start)
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                self._tau = self._place(F32(F32(self.start) + F32(time)))
        self._status = PAUSED if paused else PLAYING
        return i

    def stop(self) -> None:
        """No animation: the rest pose."""
        self.current = None
        self._tau = F32(0)
        self._status = STOPPED

    def pause(self) -> None:
        if self._status == PLAYING:
            self._status = PAUSED

    def resume(self) -> None:
        if self._status == PAUSED:
            self._status = PLAYING
        elif self._status == FINISHED and self.current is not None:
            self.play(self.current)

    def toggle(self) -> None:
        if self._status == PLAYING:
            self.pause()
        else:
            self.resume()

    def seek(self, t: float) -> None:
        """Place tau at ``start + t`` (seconds since start), wrapped or clamped into the window."""
        if self.current is None or not math.isfinite(float(t)):
            return
        with np.errstate(over="ignore", invalid="ignore"):
            self._tau = self._place(F32(F32(self.start) + F32(t)))
        if self._status == FINISHED:
            self._status = PAUSED

    def step(self, frames: int = 1) -> None:
        """Pause and move ``frames`` frames (negative: back) on the file's frame grid.

        Never raises: where the grid is not representable (an fps so small or a time so large
        that a frame number or time overflows float32) it stays put."""
        if self.current is None:
            return
        self._status = PAUSED
        fps = F32(self.fps)
        here = float(self._tau) * float(fps)
        if not (math.isfinite(here) and float(fps) > 0):
            return
        frame = round(here) + int(frames)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            tau = F32(F32(frame) / fps) if abs(frame) < 3.0e38 else F32("nan")
        if not math.isfinite(float(tau)):
            return
        self._tau = self._place(tau)

    def _place(self, tau: np.float32) -> np.float32:
        """``tau`` wrapped (looping) or clamped (not) into the window; never non-finite when the
        window is finite (nan -> startTime)."""
        start, end = self.start, self.end
        if math.isnan(float(tau)):
            return F32(start) if math.isfinite(start) else F32(0)
        if tau > end:
            return wrap_forward(tau, start, end) if self.effective_loop else F32(end)
        if tau < start:
            return wrap_backward(tau, start, end) if self.effective_loop else F32(start)
        return F32(tau)

    @property
    def draw_tau(self) -> np.float32:
        """The time the pose is evaluated at: the clip time, wrapped by the fmod rule when a game
        tick left it past endTime (a tick longer than the loop); a non-finite time draws at startTime."""
        tau = self._tau
        if self.current is None:
            return tau
        end = self.end
        if not math.isfinite(float(tau)):
            return F32(self.start) if math.isfinite(self.start) else F32(0)
        if tau > end and self.effective_loop:
            return wrap_forward(tau, self.start, end)
        return tau

    def tick(self, dt) -> bool:
        """One game tick of PLAYBACK.md §4 (no speed, no reverse): ``time + dt`` in float32; past
        endTime a looping clip wraps by one float32 subtraction (``time + dt - end + start``), a
        non-looping one **stops** (nothing current, the rest pose). Returns True when it stopped.
        Paused, stopped, or a dt that is not a finite float32 >= 0: nothing moves."""
        if self._status != PLAYING or self.current is None:
            return False
        d = F32(dt)
        if not math.isfinite(float(d)) or d < 0:
            return False
        start, end = F32(self.start), F32(self.end)
        with np.errstate(over="ignore", invalid="ignore"):
            new = F32(self._tau + d)
            if new > end:
                if self.effective_loop:
                    self._tau = F32(F32(new - end) + start)
                    return False
                self.stop()
                return True
        self._tau = new
        return False

    def update(self, dt: float) -> None:
        """Advance the clock by ``dt`` seconds of wall time (times ``speed``), as a game tick."""
        if self._status != PLAYING or self.current is None:
            return
        d = float(dt) * float(self.speed)
        if d == 0 or not math.isfinite(d):  # a non-finite dt or speed moves nothing
            return
        with np.errstate(over="ignore", invalid="ignore"):
            new = F32(self._tau + F32(d))
        if not math.isfinite(float(new)):  # past float32's range: the window's edge
            new = F32(self.end if d > 0 else self.start)
            if not math.isfinite(float(new)):
                return
        start, end = self.start, self.end
        if d > 0 and new > end:
            if self.effective_loop:
                self._tau = wrap_forward(new, start, end)
            else:
                self._finish(F32(end))
        elif d < 0 and new < start:
            if self.effective_loop:
                self._tau = wrap_backward(new, start, end)
            else:
                self._finish(F32(start))
        else:
            self._tau = new

    def _finish(self, tau: np.float32) -> None:
        self._tau = tau
        self._status = FINISHED
        idx = self.current
        for cb in list(self.on_finished):
            cb(self, idx)

    # ------------------------------------------------------------------ pose
    def set_rig(self, rig) -> None:
        """Pose with ``rig`` from now on (another level of detail's binding): time and status kept."""
        self.rig = rig
        self._cache_key = self._cache_pose = None

    def pose(self) -> Pose:
        """The :class:`~madview.anim.pose.Pose` shown now (the rest pose when no animation shows)."""
        if self.rig is None:
            raise ValueError("this Player keeps time only (no rig): no pose")
        showing = self.showing
        key = (showing, float(self._tau) if showing is not None else None)
        if key != self._cache_key or self._cache_pose is None:
            self._cache_pose = (
                self.rig.rest_pose() if showing is None else self.rig.pose(showing, self.draw_tau)
            )
            self._cache_key = key
        return self._cache_pose

    def __repr__(self) -> str:
        return (
            f"Player({self.name!r}, status={self._status}, time={self.time:.4f}, "
            f"speed={self.speed}, loop={self.effective_loop})"
        )
