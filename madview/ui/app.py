"""The interactive viewer: ship + player/state machine + renderer + panel + hot reload.

Python API (what ``madview view`` calls, and what tests drive)::

    app = App("Ships/R1/Defender/Defender.shp", size=(1280, 720), anim="Wings_Open")
    app.feed([("slider", "health", 0.2), ("button", "open:dock"), ("frames", 2)])
    app.run(until_idle=True)            # or exit_after=seconds, screenshot=path
    app.state_rows()                    # what the state machine is doing, per kind
    app.close()

Each frame: poll input, take a finished background reload, carry out scripted events,
advance the clock, build the panel, draw the scene into the window's offscreen target,
draw the panel over it, blit, swap.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import MadviewError, UsageError
from madview.ui import input as uinput
from madview.ui.panel import Panel
from madview.ui.reload import Reloaded, Reloader, ReloadFailed
from madview.ui.window import Window, probe_display

BACKGROUND = (0.08, 0.09, 0.11, 1.0)


@dataclass
class DisplayOptions:
    wireframe: bool = False
    normals: bool = False
    grid: bool = True
    axes: bool = True
    pivots: bool = False
    team_base: tuple[float, float, float] = (0.78, 0.78, 0.80)
    team_stripe: tuple[float, float, float] = (0.80, 0.20, 0.15)


@dataclass
class FrameStats:
    """Frame-to-frame intervals (seconds) and when the first frame was shown."""

    started: float = field(default_factory=time.perf_counter)
    first_frame: float | None = None
    intervals: list[float] = field(default_factory=list)
    ema_ms: float = 0.0

    def add(self, dt: float) -> None:
        self.intervals.append(dt)
        if len(self.intervals) > 100_000:
            del self.intervals[:50_000]
        ms = dt * 1000.0
        self.ema_ms = ms if self.ema_ms == 0.0 else self.ema_ms * 0.9 + ms * 0.1


def next_screenshot_path(folder: Path, stem: str) -> Path:
    """``folder/stem_001.png``, ``_002`` ... : the first name not taken."""
    folder.mkdir(parents=True, exist_ok=True)
    n = 1
    while True:
        p = folder / f"{stem}_{n:03d}.png"
        if not p.exists():
            return p
        n += 1


class App:
    """The viewer. ``ship``: a path (or ``ARCHIVE.big:PATH``), a loaded Ship, or None (empty)."""

    def __init__(
        self,
        ship=None,
        *,
        size: tuple[int, int] = (1280, 720),
        anim: str | None = None,
        health: float = 1.0,
        start: str | None = None,
        data=None,
        backend: str = "auto",
        visible: bool = True,
        vsync: bool = True,
        watch: bool = True,
        panel: bool = True,
        title: str | None = None,
        seed: int = 0,
    ):
        self.stats = FrameStats()
        self.data = list(data or [])
        self.seed = seed
        self.display = DisplayOptions()
        self.health = float(min(max(health, 0.0), 1.0))
        self.start_mode = start or "rest"
        self.error: str | None = None
        self.last_screenshot: Path | None = None
        self.selected_object: str | None = None
        self.current_animation: str | None = None
        self._pending_screenshots: list[Path | None] = []
        self._quit = False
        self._last_time: float | None = None
        self._reload_note: str | None = None

        probe_display(backend)  # no display: say so before spending time on the ship
        self.ship_source = None
        self.ship = None
        if ship is not None and not _is_ship_object(ship):
            self.ship_source = str(ship)
            try:
                self.ship = self._load(self.ship_source)  # errors here are the user's: exit 2
            except BaseException:
                from madview.ui.window import _load_glfw

                _load_glfw().terminate()
                raise
        elif ship is not None:
            self.ship = ship
            self.ship_source = getattr(ship, "source", None) or None

        name = getattr(self.ship, "name", None)
        self.window = Window(
            size,
            title or (f"madview - {name}" if name else "madview"),
            visible=visible,
            vsync=vsync,
            platform=backend,
        )
        try:
            self.ctx = self.window.ctx
            self.panel = Panel(self)
            self.panel.visible = panel
            self.events = uinput.EventFeed()
            self.camera = None
            self.mouse = uinput.MouseCamera(None, lambda: self.window.size[1])
            self.window.handlers.update(
                on_key=self._on_key,
                on_mouse_button=self._on_mouse_button,
                on_cursor=self._on_cursor,
                on_scroll=self._on_scroll,
                on_drop=self._on_drop,
            )
            self._cursor = (0.0, 0.0)
            self.renderer = None
            self.scene = None
            self.player = None
            self.states = None
            self._setup_ship(self.ship, first=True, anim=anim)
            self.reloader = None
            if watch and self.ship_source is not None:
                self.reloader = Reloader(
                    lambda: self._load(self.ship_source),
                    self._watch_files(self.ship),
                    files_of=self._watch_files,
                )
        except BaseException:
            self.window.close()
            raise

    # -- ship ----------------------------------------------------------------------------------
    def _load(self, source: str):
        from madview.ship import load_ship

        return load_ship(source, data=self.data)

    @staticmethod
    def _watch_files(ship) -> list[Path]:
        files = [Path(p) for p in getattr(ship, "watch", []) or []]
        if not files:
            for v in (getattr(ship, "files", {}) or {}).values():
                if v and os.path.exists(v):
                    files.append(Path(v))
        return files

    def _setup_ship(self, ship, first: bool, anim: str | None = None) -> None:
        """Build the GPU scene, player and state machine for ``ship`` (None: an empty view)."""
        self.ship = ship
        names = self.object_names()
        if self.selected_object not in names:
            self.selected_object = names[0] if names else None
        if first and anim is not None:
            self.select_animation(anim, strict=True)

    # -- public API --------------------------------------------------------------------------
    def feed(self, events) -> None:
        """Queue scripted events (see :mod:`madview.ui.input`)."""
        self.events.extend(events)

    def run(
        self,
        exit_after: float | None = None,
        screenshot: str | os.PathLike | None = None,
        until_idle: bool = False,
        max_frames: int | None = None,
        timeout: float | None = None,
    ) -> int:
        """The main loop. Ends when the window closes, ``quit`` is asked, ``exit_after``
        seconds have passed since the first frame, the script is done (``until_idle``) or
        ``max_frames`` frames were drawn; then saves ``screenshot`` (the whole window)."""
        t0 = None
        frames = 0
        while not self._quit and not self.window.should_close:
            self.frame()
            frames += 1
            if t0 is None:
                t0 = time.perf_counter()
            elapsed = time.perf_counter() - t0
            if exit_after is not None and elapsed >= exit_after:
                break
            if until_idle and self.events.idle and not self.panel.pending:
                break
            if max_frames is not None and frames >= max_frames:
                break
            if timeout is not None and elapsed >= timeout:
                raise MadviewError(f"viewer: scripted run did not finish within {timeout:g} s")
        if screenshot is not None:
            self.window.save_png(screenshot)
            self.last_screenshot = Path(screenshot)
        return 0

    def frame(self) -> None:
        """Draw one frame (input, reload, script, clock, panel, scene, present)."""
        now = time.perf_counter()
        dt = 0.0 if self._last_time is None else now - self._last_time
        self._last_time = now
        self.window.poll()
        self._take_reload()
        self._run_events()
        self._advance(dt)
        self.window.new_ui_frame()
        self.panel.draw()
        self._draw_scene()
        self.window.present()
        if dt > 0:
            self.stats.add(dt)
        if self.stats.first_frame is None:
            self.stats.first_frame = time.perf_counter()
        for p in self._pending_screenshots:
            self._save_screenshot(p)
        self._pending_screenshots.clear()
        self.panel.end_frame()

    def screenshot(self, path: str | os.PathLike | None = None) -> None:
        """Save this frame (after it is drawn): to ``path``, or ``Name_NNN.png`` beside the ship."""
        self._pending_screenshots.append(Path(path) if path is not None else None)

    def _save_screenshot(self, path: Path | None) -> Path:
        if path is None:
            folder = self._ship_folder()
            stem = getattr(self.ship, "name", None) or "madview"
            image = self.window.read_image()
            for _ in range(100):  # never overwrite: create the file exclusively
                path = next_screenshot_path(folder, stem)
                try:
                    with open(path, "xb") as fh:
                        from PIL import Image

                        Image.fromarray(image).save(fh, format="PNG")
                    break
                except FileExistsError:
                    continue
        else:
            self.window.save_png(path)
        self.last_screenshot = path
        return path

    def _ship_folder(self) -> Path:
        for p in self._watch_files(self.ship) if self.ship is not None else []:
            return p.parent
        return Path.cwd()

    def close(self) -> None:
        if getattr(self, "reloader", None) is not None:
            self.reloader.stop()
            self.reloader = None
        if getattr(self, "window", None) is not None:
            self.window.close()

    def __enter__(self) -> App:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- actions (keys, panel, scripts) -------------------------------------------------------
    def do(self, action: str) -> None:
        """Carry out a named action (the values of :data:`madview.ui.input.KEYMAP`)."""
        if action.startswith("view:"):
            self.view_preset(action[5:])
            return
        fn = {
            "play_pause": self.play_pause,
            "step_back": lambda: self.step(-1),
            "step_forward": lambda: self.step(+1),
            "toggle_loop": self.toggle_loop,
            "toggle_wireframe": lambda: self.set_display("wireframe", not self.display.wireframe),
            "toggle_grid": lambda: self.set_display("grid", not self.display.grid),
            "toggle_normals": lambda: self.set_display("normals", not self.display.normals),
            "toggle_panel": self.toggle_panel,
            "next_animation": lambda: self.cycle_animation(+1),
            "previous_animation": lambda: self.cycle_animation(-1),
            "screenshot": self.screenshot,
            "frame_all": self.frame_all,
            "reset_view": self.reset_view,
            "quit": self.quit,
        }.get(action)
        if fn is None:
            raise UsageError(f"unknown viewer action {action!r}")
        fn()

    def quit(self) -> None:
        self._quit = True

    def toggle_panel(self) -> None:
        self.panel.visible = not self.panel.visible

    def set_display(self, name: str, value) -> None:
        if not hasattr(self.display, name):
            raise UsageError(f"unknown display option {name!r}")
        setattr(self.display, name, value)

    def reload_now(self) -> None:
        if self.reloader is not None:
            self.reloader.trigger()

    # playback (filled in by the player integration)
    def play_pause(self) -> None:
        pass

    def step(self, frames: int) -> None:
        pass

    def seek(self, t: float) -> None:
        pass

    def set_speed(self, speed: float) -> None:
        pass

    def set_loop_mode(self, mode: str) -> None:
        pass

    def toggle_loop(self) -> None:
        pass

    def select_animation(self, name: str | None, strict: bool = False) -> None:
        self.current_animation = name

    def cycle_animation(self, direction: int) -> None:
        names = [r["name"] for r in self.animation_rows()]
        if not names:
            return
        i = names.index(self.current_animation) if self.current_animation in names else -1
        self.select_animation(names[(i + direction) % len(names)])

    # state machine
    def set_health(self, health: float) -> None:
        self.health = float(min(max(health, 0.0), 1.0))

    def open_kind(self, kind: str) -> None:
        pass

    def close_kind(self, kind: str) -> None:
        pass

    def set_start_mode(self, mode: str) -> None:
        self.start_mode = mode

    # camera
    def frame_all(self) -> None:
        pass

    def reset_view(self) -> None:
        pass

    def view_preset(self, name: str) -> None:
        if name not in uinput.VIEW_PRESETS:
            raise UsageError(f"unknown view {name!r}; one of {', '.join(uinput.VIEW_PRESETS)}")

    def select_object(self, name: str) -> None:
        self.selected_object = name

    # -- what the panel reads -----------------------------------------------------------------
    @property
    def frame_ms(self) -> float:
        return self.stats.ema_ms

    def overlay_text(self) -> str:
        return ""

    def summary(self) -> dict:
        ship = self.ship
        if ship is None:
            return {"title": "(no ship loaded)"}
        lines = []
        n_obj = len(getattr(ship, "objects", []) or [])
        lines.append(f"{n_obj} object(s)")
        mad = getattr(ship, "mad", None)
        if mad is not None:
            lines.append(f"{len(mad.animations)} animation(s), {len(mad.tracks)} track(s) at {mad.fps:g} fps")
        geo = getattr(ship, "geo", None)
        if geo is not None:
            nv = sum(len(o.vertices) for o in geo.objects)
            nt = sum(len(o.polygons) for o in geo.objects)
            lines.append(f"{nv} vertices, {nt} triangles, {len(geo.materials)} material(s)")
        lods = getattr(ship, "lods", []) or []
        if len(lods) > 1:
            lines.append(f"LOD {getattr(ship, 'lod_index', 0)} of {len(lods)}")
        files = list((getattr(ship, "files", {}) or {}).items())
        return {"title": ship.name, "files": files, "lines": lines}

    def reload_status(self) -> str:
        r = self.reloader
        if r is None:
            return ""
        if r.loading:
            return "reloading..."
        return self._reload_note or f"watching {len(r.files)} file(s)"

    def animation_rows(self) -> list[dict]:
        mad = getattr(self.ship, "mad", None)
        if mad is None:
            return []
        rows = []
        for i, a in enumerate(mad.animations):
            objs = [t.name for t in mad.tracks if t.animation_bits >> i & 1]
            rows.append(
                {
                    "index": i,
                    "name": a.name,
                    "start": float(a.start),
                    "end": float(a.end),
                    "loop": bool(a.flags & 1),
                    "objects": objs,
                }
            )
        return rows

    def timeline(self) -> dict:
        mad = getattr(self.ship, "mad", None)
        return {
            "playing": False,
            "time": 0.0,
            "range": (0.0, 1.0),
            "speed": 1.0,
            "loop_mode": "file",
            "fps": getattr(mad, "fps", 30.0),
            "keys": [],
            "status": "no player",
        }

    def thresholds(self) -> dict:
        shp = getattr(self.ship, "shp", None)
        if shp is None:
            return {}
        out = {}
        if getattr(shp, "gun_threshold", 0.0):
            out["gun/special"] = float(shp.gun_threshold)
        if getattr(shp, "wing_threshold", 0.0):
            out["dock"] = float(shp.wing_threshold)
        return out

    def start_modes(self) -> list[str]:
        return []

    def state_rows(self) -> list[dict]:
        return []

    def object_names(self) -> list[str]:
        return list(getattr(self.ship, "objects", []) or [])

    def object_matrices(self):
        ship = self.ship
        if ship is None or self.selected_object not in self.object_names():
            return None
        i = self.object_names().index(self.selected_object)
        rest = np.asarray(ship.rest, np.float32)
        local = rest[i]
        world = local
        p = int(ship.parents[i])
        while p >= 0:
            world = rest[p] @ world
            p = int(ship.parents[p])
        return local, world, False

    def findings(self) -> list:
        return list(getattr(self.ship, "findings", []) or [])

    # -- per frame ----------------------------------------------------------------------------
    def _take_reload(self) -> None:
        if self.reloader is None:
            return
        r = self.reloader.poll()
        if r is None:
            return
        if isinstance(r, ReloadFailed):
            self.error = r.error
            self._reload_note = f"reload failed at {time.strftime('%H:%M:%S')}"
            return
        if isinstance(r, Reloaded):
            self._swap_ship(r.value)
            self.error = None
            self._reload_note = f"reloaded at {time.strftime('%H:%M:%S')} ({r.seconds * 1000:.0f} ms)"

    def _swap_ship(self, ship) -> None:
        """Swap in a reloaded ship, keeping camera, animation and time."""
        anim = self.current_animation
        self._setup_ship(ship, first=False)
        if anim is not None and anim in [r["name"] for r in self.animation_rows()]:
            self.current_animation = anim
        else:
            self.current_animation = None

    def _run_events(self) -> None:
        for ev in self.events.next_events():
            kind = ev[0]
            if kind in uinput.WIDGET_EVENTS:
                self.panel.inject(kind, ev[1], ev[2] if len(ev) > 2 else None)
            elif kind == "key":
                name, mods = uinput.split_mods(ev[1])
                action = uinput.key_action(name, mods)
                if action is None:
                    uinput.key_code(name)  # an unknown key name is an error, an unbound one is not
                else:
                    self.do(action)
            elif kind == "drag":
                self.mouse.apply_drag(ev[1], ev[2], ev[3])
            elif kind == "scroll":
                self.mouse.scroll(ev[1])
            elif kind == "screenshot":
                self.screenshot(ev[1] if len(ev) > 1 else None)
            elif kind == "call":
                ev[1](self)
            elif kind == "quit":
                self.quit()

    def _advance(self, dt: float) -> None:
        pass

    def _draw_scene(self) -> None:
        target = self.window.target
        target.use()
        self.ctx.viewport = (0, 0, *target.size)
        self.ctx.clear(*BACKGROUND, depth=1.0)

    # -- real input -----------------------------------------------------------------------------
    def _on_key(self, key: int, scancode: int, action: int, mods: int) -> None:
        glfw = self.window.glfw
        if action not in (glfw.PRESS, glfw.REPEAT):
            return
        if self.window.want_capture_keyboard:
            return
        name = uinput.key_name(key)
        if name is None:
            return
        act = uinput.key_action(name, uinput.mods_from_bits(mods))
        if act is None or (action == glfw.REPEAT and act not in uinput.REPEATING):
            return
        self.do(act)

    def _on_mouse_button(self, button: int, action: int, mods: int) -> None:
        glfw = self.window.glfw
        name = uinput.MouseCamera.BUTTONS.get(button)
        if name is None:
            return
        if action == glfw.PRESS:
            if not self.window.want_capture_mouse:
                self.mouse.press(name, *self._cursor)
        else:
            self.mouse.release(name)

    def _on_cursor(self, x: float, y: float) -> None:
        self._cursor = (x, y)
        self.mouse.move(x, y)

    def _on_scroll(self, dx: float, dy: float) -> None:
        if not self.window.want_capture_mouse:
            self.mouse.scroll(dy)

    def _on_drop(self, paths: list[str]) -> None:
        pass


def _is_ship_object(obj) -> bool:
    return hasattr(obj, "objects") and hasattr(obj, "name") and not isinstance(obj, (str, os.PathLike))
