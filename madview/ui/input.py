"""Input for the viewer: mouse -> camera, keys -> actions, and a scripted event feed.

Three small pieces, none of which draws anything or knows about ships:

* :class:`MouseCamera` turns drags and the wheel into camera moves (left drag orbits,
  right or middle drag pans, the wheel zooms).
* :data:`KEYMAP` / :func:`key_action` name what a key does (``"play_pause"``,
  ``"view:front"``, ...); the app carries the actions out.
* :class:`EventFeed` queues scripted events for tests and QA scripts (``--script FILE``
  or ``App.feed([...])``). Events are tuples::

      ("key", "SPACE")                 # a key press, as if typed (mods: "shift+TAB")
      ("slider", "health", 0.3)        # a panel widget set to a value
      ("button", "open:dock")          # a panel button pressed
      ("checkbox", "wireframe", True)
      ("select", "anim", "Wings_Open") # a list/combo choice
      ("color", "team:base", (1, 0, 0))
      ("drag", "left", 40, -10)        # a mouse drag in pixels (left|right|middle)
      ("scroll", 2)                    # wheel notches (positive: zoom in)
      ("wait", 0.5)                    # let 0.5 s of wall time pass, frames drawn meanwhile
      ("frames", 3)                    # let 3 frames be drawn
      ("screenshot", "out.png")        # the whole window, panel included, as the events
                                       # before it left it (later ones wait a frame)
      ("click", 320, 200)              # select the object under window pixel (320, 200)
      ("state", "now.json")            # what the viewer shows, as JSON (ViewerState.state_json)
      ("call", fn)                     # fn(app): Python API only
      ("quit",)

  Widget events are handed to the panel one per frame, so they apply in order; one the
  panel never draws is an error naming the widgets it has (a typo in a script fails loudly).
"""

from __future__ import annotations

import json
import shlex
import time
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path

from madview.errors import UsageError

# ---------------------------------------------------------------------------------------
# keyboard

#: key name (glfw's, without ``KEY_``) -> action. ``shift+`` prefixes a shifted binding.
KEYMAP: dict[str, str] = {
    "SPACE": "play_pause",
    "LEFT": "step_back",
    "RIGHT": "step_forward",
    "shift+LEFT": "previous_key",
    "shift+RIGHT": "next_key",
    "COMMA": "previous_key_any",
    "PERIOD": "next_key_any",
    "HOME": "first_frame",
    "END": "last_frame",
    "C": "cycle_clock",
    "V": "toggle_curves",
    "O": "toggle_ghosts",
    "L": "toggle_loop",
    "W": "toggle_wireframe",
    "G": "toggle_grid",
    "N": "toggle_normals",
    "H": "toggle_panel",
    "TAB": "next_animation",
    "shift+TAB": "previous_animation",
    "F12": "screenshot",
    "F": "frame_all",
    "R": "reset_view",
    "ESCAPE": "quit",
    "1": "view:front",
    "2": "view:back",
    "3": "view:left",
    "4": "view:right",
    "5": "view:top",
    "6": "view:bottom",
    "7": "view:three_quarter",
    "KP_1": "view:front",
    "KP_2": "view:back",
    "KP_3": "view:left",
    "KP_4": "view:right",
    "KP_5": "view:top",
    "KP_6": "view:bottom",
    "KP_7": "view:three_quarter",
}

#: what each preset looks from: (azimuth, elevation) in degrees as
#: :class:`madview.render.camera.OrbitCamera` means them (azimuth 0 = in front of the nose,
#: +90 = from the ship's right, elevation + = from above)
VIEW_PRESETS: dict[str, tuple[float, float]] = {
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "left": (-90.0, 0.0),
    "right": (90.0, 0.0),
    "top": (0.0, 89.0),
    "bottom": (0.0, -89.0),
    "three_quarter": (-35.0, 25.0),
}

#: keys the step actions repeat on while held
REPEATING = {"step_back", "step_forward", "previous_key", "next_key", "previous_key_any", "next_key_any"}


def _glfw():
    from madview.ui.window import _load_glfw

    return _load_glfw()


def key_name(key: int) -> str | None:
    """glfw key code -> the name used in :data:`KEYMAP` (``"SPACE"``, ``"F12"``, ``"KP_1"``)."""
    glfw = _glfw()
    for name in dir(glfw):
        if name.startswith("KEY_") and getattr(glfw, name) == key:
            return name[4:]
    return None


def key_code(name: str) -> int:
    glfw = _glfw()
    code = getattr(glfw, "KEY_" + name.upper(), None)
    if code is None:
        raise UsageError(f"unknown key {name!r} (use glfw names: SPACE, LEFT, F12, A, 1, KP_1, ...)")
    return int(code)


def split_mods(spec: str) -> tuple[str, set[str]]:
    """``"shift+TAB"`` -> ``("TAB", {"shift"})``."""
    parts = spec.split("+")
    if len(parts) > 1 and parts[-1] == "":  # "shift++" is not a thing; keep the plus
        parts = parts[:-2] + ["+"]
    return parts[-1].upper(), {p.lower() for p in parts[:-1]}


def key_action(name: str, mods: Iterable[str] = ()) -> str | None:
    """What the key does (None: nothing). Shifted bindings first, then the plain one."""
    mods = {m.lower() for m in mods}
    name = name.upper()
    if "shift" in mods and f"shift+{name}" in KEYMAP:
        return KEYMAP[f"shift+{name}"]
    if mods & {"ctrl", "control", "alt", "super"}:
        return None
    return KEYMAP.get(name)


def mods_from_bits(bits: int) -> set[str]:
    glfw = _glfw()
    out = set()
    if bits & glfw.MOD_SHIFT:
        out.add("shift")
    if bits & glfw.MOD_CONTROL:
        out.add("ctrl")
    if bits & glfw.MOD_ALT:
        out.add("alt")
    if bits & glfw.MOD_SUPER:
        out.add("super")
    return out


# ---------------------------------------------------------------------------------------
# mouse -> camera

ORBIT_DEG_PER_PX = 0.4
ZOOM_PER_NOTCH = 0.88


@dataclass
class DragState:
    button: str | None = None
    x: float = 0.0
    y: float = 0.0


def pan_camera(camera, dx_px: float, dy_px: float, height_px: float):
    """The camera moved so the scene follows a drag of (dx, dy) pixels (screen y down)."""
    import numpy as np

    view = np.asarray(camera.view_matrix(), np.float64)
    right, up = view[0, :3], view[1, :3]
    k = camera.pixel_size(max(1, int(round(height_px))))
    target = np.asarray(camera.target, np.float64) - right * dx_px * k + up * dy_px * k
    return replace(camera, target=target)


class MouseCamera:
    """Drags and wheel notches to camera moves.

    The camera is an :class:`madview.render.camera.OrbitCamera` (immutable style: its
    ``orbit``/``zoom`` return a new camera); ``get_camera()`` / ``set_camera(cam)`` reach
    the app's. Left drag orbits (the ship turns with the mouse), right or middle drag pans
    (the ship follows the mouse), the wheel zooms (up = closer).
    ``viewport_height()`` is the window height in screen coordinates (mouse units).
    """

    BUTTONS = {0: "left", 1: "right", 2: "middle"}

    def __init__(self, get_camera, set_camera, viewport_height=lambda: 720):
        self.get_camera = get_camera
        self.set_camera = set_camera
        self.viewport_height = viewport_height
        self.drag = DragState()
        self.moves = 0

    def press(self, button: str, x: float, y: float) -> None:
        self.drag = DragState(button, x, y)

    def release(self, button: str) -> None:
        if self.drag.button == button:
            self.drag = DragState()

    def move(self, x: float, y: float) -> None:
        if self.drag.button is None:
            return
        dx, dy = x - self.drag.x, y - self.drag.y
        self.drag.x, self.drag.y = x, y
        self.apply_drag(self.drag.button, dx, dy)

    def apply_drag(self, button: str, dx: float, dy: float) -> None:
        """A drag of (dx, dy) pixels with ``button`` (screen y grows downwards)."""
        if button not in ("left", "right", "middle"):
            raise UsageError(f"unknown mouse button {button!r} (left, right or middle)")
        cam = self.get_camera()
        if cam is None or (dx == 0 and dy == 0):
            return
        if button == "left":
            cam = cam.orbit(dx * ORBIT_DEG_PER_PX, dy * ORBIT_DEG_PER_PX)
        else:
            cam = pan_camera(cam, dx, dy, self.viewport_height())
        self.set_camera(cam)
        self.moves += 1

    def scroll(self, notches: float) -> None:
        cam = self.get_camera()
        if cam is None or notches == 0:
            return
        self.set_camera(cam.zoom(ZOOM_PER_NOTCH**notches))
        self.moves += 1


# ---------------------------------------------------------------------------------------
# scripted events

WIDGET_EVENTS = ("slider", "button", "checkbox", "select", "color")
EVENT_ARITY = {
    "key": (1, 1),
    "slider": (2, 2),
    "button": (1, 1),
    "checkbox": (2, 2),
    "select": (2, 2),
    "color": (2, 2),
    "drag": (3, 3),
    "scroll": (1, 1),
    "wait": (1, 1),
    "frames": (1, 1),
    "screenshot": (0, 1),
    "call": (1, 1),
    "click": (2, 2),
    "state": (1, 1),
    "quit": (0, 0),
}
#: how each event is written in a script file (``view --help`` lists them all)
EVENT_SYNTAX = {
    "key": "key NAME (SPACE, shift+TAB, F12...)",
    "slider": "slider ID VALUE",
    "button": "button ID",
    "checkbox": "checkbox ID on|off",
    "select": "select ID OPTION",
    "color": "color ID R G B",
    "drag": "drag left|right|middle DX DY",
    "scroll": "scroll NOTCHES",
    "wait": "wait SECONDS",
    "frames": "frames N",
    "screenshot": "screenshot [PATH] (the frame as the events before it left it)",
    "call": "call FN (Python API only)",
    "click": "click X Y (select the object under window pixel X,Y)",
    "state": "state PATH (write what the viewer shows as JSON: clip, tick, statuses, LOD...)",
    "quit": "quit",
}


def check_event(ev) -> tuple:
    """Validate one event tuple (or list, from JSON); returns it as a tuple."""
    if isinstance(ev, str):
        ev = (ev,)
    ev = tuple(ev)
    if not ev or ev[0] not in EVENT_ARITY:
        raise UsageError(f"unknown script event {ev!r}; expected one of {', '.join(EVENT_ARITY)}")
    lo, hi = EVENT_ARITY[ev[0]]
    if not lo <= len(ev) - 1 <= hi:
        raise UsageError(
            f"script event {ev!r}: {ev[0]!r} takes {lo if lo == hi else f'{lo}-{hi}'} argument(s)"
        )
    kind = ev[0]
    try:
        if kind in ("slider",):
            ev = (kind, str(ev[1]), float(ev[2]))
        elif kind in ("wait",):
            ev = (kind, float(ev[1]))
        elif kind == "frames":
            ev = (kind, int(ev[1]))
        elif kind == "scroll":
            ev = (kind, float(ev[1]))
        elif kind == "drag":
            ev = (kind, str(ev[1]), float(ev[2]), float(ev[3]))
        elif kind == "click":
            ev = (kind, float(ev[1]), float(ev[2]))
        elif kind == "checkbox":
            v = ev[2]
            if isinstance(v, str):
                v = v.lower() in ("1", "true", "on", "yes")
            ev = (kind, str(ev[1]), bool(v))
        elif kind == "color":
            v = ev[2]
            if isinstance(v, str):
                v = [float(c) for c in v.replace(",", " ").split()]
            v = tuple(float(c) for c in v)
            if len(v) != 3:
                raise ValueError("a colour is three numbers 0..1")
            ev = (kind, str(ev[1]), v)
        elif kind == "state":
            ev = (kind, str(ev[1]))
        elif kind == "call" and not callable(ev[1]):
            raise ValueError("needs a callable")
    except (TypeError, ValueError) as e:
        raise UsageError(f"script event {ev!r}: {e}") from None
    return ev


def parse_script(text: str, name: str = "<script>") -> list[tuple]:
    """A script file: a JSON list of events, or one event a line (``slider health 0.3``; ``#`` comments)."""
    stripped = text.strip()
    if stripped.startswith("["):
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as e:
            raise UsageError(f"{name}: line {e.lineno}: not valid JSON: {e.msg}") from None
        return [check_event(ev) for ev in data]
    events = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            words = shlex.split(line)
        except ValueError as e:
            raise UsageError(f"{name}: line {lineno}: {e}") from None
        if words and words[0] == "color" and len(words) > 3:
            words = [words[0], words[1], " ".join(words[2:])]
        try:
            events.append(check_event(words))
        except UsageError as e:
            raise UsageError(f"{name}: line {lineno}: {e}") from None
    return events


def load_script(path) -> list[tuple]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise UsageError(f"cannot read script {p}: {e.strerror or e}") from None
    return parse_script(text, p.name)


class ScriptError(UsageError):
    """A scripted event that could not be carried out (a widget the panel does not have...)."""


class EventFeed:
    """A queue of scripted events the app drains once per frame.

    :meth:`next_events` returns the events to carry out this frame: everything up to the
    first blocking one (``wait``, ``frames``) or the first widget event (one per frame).
    """

    def __init__(self, clock=time.perf_counter):
        self.queue: deque[tuple] = deque()
        self.clock = clock
        self._wait_until: float | None = None
        self._frames_left = 0
        self.done_count = 0

    def extend(self, events: Iterable) -> None:
        for ev in events:
            self.queue.append(check_event(ev))

    @property
    def idle(self) -> bool:
        """Nothing queued and nothing being waited for."""
        return not self.queue and self._wait_until is None and self._frames_left <= 0

    def next_events(self) -> list[tuple]:
        now = self.clock()
        if self._wait_until is not None:
            if now < self._wait_until:
                return []
            self._wait_until = None
        if self._frames_left > 0:
            self._frames_left -= 1
            return []
        out: list[tuple] = []
        while self.queue:
            ev = self.queue.popleft()
            self.done_count += 1
            if ev[0] == "wait":
                self._wait_until = now + ev[1]
                break
            if ev[0] == "frames":
                self._frames_left = max(0, ev[1] - 1)
                break
            out.append(ev)
            # a widget event applies while the panel is drawn: one a frame; a screenshot is
            # the frame as the events before it left it, so the events after it wait a frame
            if ev[0] in WIDGET_EVENTS or ev[0] == "screenshot":
                break
        return out
