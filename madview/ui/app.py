"""The interactive viewer: ship + player/state machine + renderer + panel + hot reload.

Python API (what ``madview view`` calls, and what tests drive)::

    app = App("Ships/R1/Defender/Defender.shp", size=(1280, 720), anim="Wings_Open")
    app.feed([("slider", "health", 0.2), ("button", "open:dock"), ("frames", 2)])
    app.run(until_idle=True)            # or exit_after=seconds, screenshot=path
    app.state.kind_rows()               # every kind's game status (typed rows)
    app.close()

Each frame: poll input, take a finished background reload, carry out scripted events,
advance the clock, build the panel, draw the scene into the window's offscreen target,
draw the panel over it, blit, swap.

What the viewer knows and does (ship, game model, clock, selection, display options,
panel rows) is :class:`madview.ui.state.ViewerState` (``app.state``), which needs no
window; the App keeps the window, the renderer, the camera, the panel and the hot reload.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from madview.errors import MadviewError, UsageError
from madview.ui import input as uinput
from madview.ui.panel import Panel, panel_width
from madview.ui.reload import Reloaded, Reloader, ReloadFailed, describe_error
from madview.ui.state import START_MODES, ViewerState
from madview.ui.window import Window, probe_display

if TYPE_CHECKING:
    from madview.findings import Finding
    from madview.render.camera import OrbitCamera
    from madview.render.offscreen import Up
    from madview.render.scene import GpuScene
    from madview.ui.control import ControlServer
    from madview.ui.journal import Journal

#: ``check(source, data)``: the findings of ``madview check`` for a ship source
Check = Callable[[str, list[str]], Iterable["Finding"]]

#: seconds between GPU scene rebuilds while a team colour picker is being dragged
TEAM_REBUILD_INTERVAL = 0.12
#: while nothing but time and the frame-time readout changes, the panel is built and rasterised
#: at most this often (s); input, an action, a scripted event or a screenshot do it at once
UI_REFRESH_INTERVAL = 0.1
#: frames the panel is still built after a change, so ImGui's and ImPlot's layouts settle
UI_SETTLE_FRAMES = 3
#: MSAA samples of a still picture on a software rasteriser (drawn once, then copied each frame)
REFINE_SAMPLES = 4
#: poses sampled per animation for its bounds (the ground grid holds still while it plays)
BOUNDS_SAMPLES = 24
#: the tint over the parts a level of detail leaves still (where LOD 0's animation moves them)
STILL_RGB = (1.0, 0.2, 0.2)
#: seconds one turntable turn takes when no clip plays (with one: the clip's length)
TURNTABLE_PERIOD = 8.0
#: --backend -> (glfw platform, GL context API)
WINDOW_BACKENDS = {
    "auto": ("auto", "auto"),
    "glx": ("x11", "native"),
    "egl": ("auto", "egl"),
    "x11": ("x11", "auto"),
    "wayland": ("wayland", "egl"),
}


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

    @property
    def launch_to_first_frame(self) -> float | None:
        return None if self.first_frame is None else self.first_frame - self.started


def next_screenshot_path(folder: Path, stem: str) -> Path:
    """``folder/stem_001.png``, ``_002`` ... : the first name not taken."""
    folder.mkdir(parents=True, exist_ok=True)
    n = 1
    while True:
        p = folder / f"{stem}_{n:03d}.png"
        if not p.exists():
            return p
        n += 1


def scene_data(ship, base=None, stripe=None):
    """A ship's draw data (:class:`madview.model.SceneData`), team-coloured (0..255 RGB)."""
    from madview.model import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData

    return SceneData.from_ship(ship, base or DEFAULT_BASE_COLOR, stripe or DEFAULT_STRIPE_COLOR)


def software_rasteriser(ctx) -> bool:
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(s in renderer for s in ("llvmpipe", "softpipe", "swrast", "software"))


def default_samples(ctx) -> int:
    """MSAA samples of a changing picture: 4 on a GPU, none on a software rasteriser (llvmpipe
    pays dearly for them; a still picture is refined with :data:`REFINE_SAMPLES` there)."""
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    if any(s in renderer for s in ("llvmpipe", "softpipe", "swrast", "software")):
        return 0
    return 4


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
        seed: int | None = None,
        samples: int | None = None,
        reload_interval: float = 0.25,
        poll_files: bool = False,
        journal: Journal | None = None,
        control: ControlServer | None = None,
        check: Check | None = None,
        up: Up | None = None,
        focus: str | None = None,
        isolate: str | None = None,
        turntable: bool = False,
    ):
        self.stats = FrameStats()
        #: ``view --events``: what happened when (madview.ui.journal); ``view --control``: the link
        self.journal = journal
        self.control = control
        self._poll_files = poll_files
        self._frame_note: dict | None = None  # what the next drawn frame is the first to show
        self._check_due = False
        self.data = list(data or [])
        from madview.render.offscreen import Up, up_matrix

        #: as ``render``'s options: the ship axis shown as up, the object framed, the one drawn
        self.up = up if up is not None else Up.PLUS_X
        self._up = up_matrix(self.up)
        self.focus = focus
        self.isolate = isolate
        #: the camera orbits the up axis: one turn over the clip playing (else over TURNTABLE_PERIOD s)
        self.turntable = bool(turntable)
        self._masks: dict[tuple[int, str, bool], np.ndarray] = {}
        self.seed = seed
        self._samples_arg = samples
        if start is not None and start not in START_MODES:
            raise UsageError(f"start mode {start!r}: expected one of {', '.join(START_MODES)}")
        self.error: str | None = None  # the last failed reload, shown until a reload works
        self.last_screenshot: Path | None = None
        self._pending_screenshots: list[Path | None] = []
        #: a named screenshot (a script's ``screenshot PATH``) replaces an existing file only when
        #: this is set (``view --force``); it is never written through a symbolic link
        self.overwrite_screenshots = False
        self._quit = False
        self._last_time: float | None = None
        self._reload_note: str | None = None
        self._team_dirty_at: float | None = None
        self._bounds_cache: dict = {}
        self._check: list | None = None
        #: what ``madview check`` finds in a ship source (injected by the command: ui/ does not
        #: reach into qa/); None: the panel shows the loader's findings only
        self._check_fn = check
        self.generation = 0  # ship swaps so far
        self._scene_key: tuple[object, ...] | None = None  # what the renderer's offscreen framebuffer holds
        self._last_scene_key: tuple[object, ...] | None = None  # what the last frame showed
        self._direct: tuple[Any, Any, Any] | None = (
            None  # (window target, framebuffer over it with depth, depth buffer)
        )
        #: draw a changing picture straight into the window's target (False: always offscreen,
        #: then copied in, as before; kept for the viewer benchmark's comparison)
        self.direct_scene = True
        self.scene_draws = 0  # frames whose scene was drawn (not reused)
        self.refined_draws = 0  # still pictures drawn offscreen (with MSAA when refining)
        self._ui_state: tuple[object, ...] | None = (
            None  # what the panel last saw (input, state revision, messages)
        )
        self._ui_drawn_at = 0.0
        self._ui_settle = 0  # frames still built after a change (see _ui_refresh)

        if backend not in WINDOW_BACKENDS:
            raise UsageError(f"window backend {backend!r}: expected one of {', '.join(WINDOW_BACKENDS)}")
        platform, gl_api = WINDOW_BACKENDS[backend]
        probe_display(platform)  # no display: say so before spending time on the ship
        self.ship_source: str | None = None
        try:
            if ship is not None and not _is_ship_object(ship):
                self.ship_source = str(ship)
                ship = self._load(self.ship_source)  # errors here are the user's: exit 2
            elif ship is not None:
                self.ship_source = getattr(ship, "source", None) or None
            #: what the viewer knows and does, without the window (madview.ui.state)
            self.state = ViewerState(ship, health=health, start=start, seed=seed, anim=anim)
        except BaseException:
            from madview.ui.window import _load_glfw

            _load_glfw().terminate()
            raise

        name = getattr(ship, "name", None)
        self.window = Window(
            size,
            title or (f"madview - {name}" if name else "madview"),
            visible=visible,
            vsync=vsync,
            platform=platform,
            gl_api=gl_api,
        )
        try:
            self.ctx = self.window.ctx
            self.panel = Panel(self)
            self.panel.visible = panel
            self.events = uinput.EventFeed()
            self.camera: OrbitCamera | None = None
            self.mouse = uinput.MouseCamera(
                lambda: self.camera, self._set_camera, lambda: self.window.size[1]
            )
            self.window.handlers.update(
                on_key=self._on_key,
                on_mouse_button=self._on_mouse_button,
                on_cursor=self._on_cursor,
                on_scroll=self._on_scroll,
                on_drop=self._on_drop,
            )
            self._cursor = (0.0, 0.0)
            self._press_at: tuple[float, float] | None = None
            from madview.render.renderer import Renderer

            self.samples = self._samples_arg if self._samples_arg is not None else default_samples(self.ctx)
            #: fast frames while the picture changes (no MSAA, straight into the window's target),
            #: then one refined frame (MSAA) once it holds still: on a software rasteriser by default
            self.refine = self._samples_arg is None and software_rasteriser(self.ctx)
            still_samples = REFINE_SAMPLES if self.refine else self.samples
            self.renderer = Renderer(self.ctx, self.scene_size(), samples=still_samples)
            self._still: tuple[tuple[int, int], Any, Any] | None = (
                None  # (size, framebuffer, renderbuffer): the refined still picture, resolved
            )
            self.gpu: GpuScene | None = None
            self._gpu_levels: dict[int, GpuScene] = {}  # level -> its scene (the one drawn among them)
            self._gpu_level = 0
            #: highlight the parts the level drawn leaves still (where LOD 0 moves them)
            self.show_still = True
            self._setup_gpu(ship)
            self._mask(self.focus, True, "--focus")  # a name the ship lacks: one line, exit 2
            self._mask(self.isolate, False, "--isolate")
            self.reset_view()
            self._start_check()
            self.reloader: Reloader | None = None
            self._watch = watch
            self._reload_interval = reload_interval
            if watch and self.ship_source is not None:
                self._start_reloader()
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

    def _setup_gpu(self, ship) -> None:
        """The GPU scene for ``ship``'s level drawn (None: an empty view); the scenes of the ship
        before (every level's) are released once the new one is up."""
        from madview.render.scene import GpuScene

        new = GpuScene(self.ctx, self._scene_data(ship)) if ship is not None else None
        old = [g for g in (self.gpu, *self._gpu_levels.values()) if g is not None and g is not new]
        self.gpu = new
        self._gpu_level = int(getattr(ship, "lod_index", 0))
        self._gpu_levels = {self._gpu_level: new} if new is not None else {}
        self._scene_key = None
        for g in {id(g): g for g in old}.values():
            g.release()
        self._bounds_cache = {}

    def _update_lod(self) -> None:
        """The level of detail the camera's distance picks (game mode), and its mesh on the GPU
        (one scene per level, kept: a switch back is cheap)."""
        st = self.state
        if self.camera is not None:
            st.set_camera_distance(float(np.linalg.norm(self.camera.eye())))  # the ship's origin: 0
        if st.ship is None or self.gpu is None or st.lod_drawn == self._gpu_level:
            return
        from madview.render.scene import GpuScene

        level = st.lod_drawn
        g = self._gpu_levels.get(level)
        if g is None:
            g = self._gpu_levels[level] = GpuScene(self.ctx, self._scene_data(st.ship))
        self.gpu, self._gpu_level = g, level
        self._scene_key = None

    def _reload_source(self):
        """The ship at :attr:`ship_source` (what it is now: a dropped file changes it)."""
        if self.ship_source is None:
            raise MadviewError("viewer: no ship file to reload")
        return self._load(self.ship_source)

    def _start_reloader(self) -> None:
        self.reloader = Reloader(
            self._reload_source,
            self._watch_files(self.state.ship),
            files_of=self._watch_files,
            interval=self._reload_interval,
            poll=self._poll_files,
            on_event=self._journal_event,
        )

    def _journal_event(self, name: str, fields: dict) -> None:
        if self.journal is not None:
            self.journal.write(name, fields)

    def _scene_data(self, ship):
        return scene_data(ship, *self.state.display.team_colors())

    def _start_check(self) -> None:
        """Run ``madview check`` on the ship in the background; the panel shows it when done."""
        self._check = None
        source, gen, check = self.ship_source, self.generation, self._check_fn
        if source is None or check is None:
            return

        def work():
            try:
                found = list(check(source, self.data))
            except Exception as e:  # a checker bug must not take the viewer down
                from madview.findings import WARNING, Finding

                found = [
                    Finding("VIEWER_CHECK_FAILED", WARNING, f"madview check failed: {describe_error(e)}")
                ]
            if self.generation == gen:
                self._check = found

        threading.Thread(target=work, name="madview-check", daemon=True).start()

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
        if self.panel.pending:  # a widget event the panel never drew (a script that quit at once)
            wid, (what, _value, _age) = next(iter(self.panel.pending.items()))
            self.panel.pending.clear()
            known = ", ".join(sorted(self.panel.widgets_seen())) or "none"
            raise uinput.ScriptError(
                f"scripted {what} event: the panel has no widget {wid!r} now (it has: {known})"
            )
        if screenshot is not None:
            self.window.save_png(screenshot)
            self.last_screenshot = Path(screenshot)
        return 0

    def write_state(self, path: str | os.PathLike) -> Path:
        """What the viewer shows now as JSON (:meth:`ViewerState.state_json`) to ``path``; an
        existing file is replaced only with :attr:`overwrite_screenshots` (``view --force``)."""
        import json

        from madview.safefile import write_new

        self._update_lod()
        doc = self.state.state_json()
        data = (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8")
        return write_new(path, data, self.overwrite_screenshots)

    def frame(self) -> None:
        """Draw one frame (input, reload, script, clock, panel, scene, present)."""
        now = time.perf_counter()
        dt = 0.0 if self._last_time is None else now - self._last_time
        self._last_time = now
        self.window.poll()
        self._take_reload()
        self._take_control()
        ran = self._run_events()
        self.state.advance(dt)
        self._turn_table(dt)
        self._update_lod()
        # the panel is built (ImGui frame, widgets, draw data) only when it may look different:
        # after input, an action, a scripted event, or every UI_REFRESH_INTERVAL while time runs;
        # other frames show the cached UI layer (a software rasteriser's frame is mostly the scene)
        build = not self.window.ui_cache or self._ui_refresh(now, ran)
        if build:
            self.window.new_ui_frame()
            self.panel.draw()
        else:
            self.window.keep_ui_frame()
        self._rebuild_team_colours()
        self._draw_scene()
        if build:
            self.window.ui_opaque = self._opaque_ui_rects()
        self.window.present(True)
        if dt > 0:
            self.stats.add(dt)
        if self.stats.first_frame is None:
            self.stats.first_frame = time.perf_counter()
            mode = self.reloader.mode if self.reloader is not None else "off"
            self._journal_event("ready", {"mode": mode, "generation": self.generation})
        if self._frame_note is not None:
            self._journal_event("frame", self._frame_note)
            self._frame_note = None
        if self._check_due:
            self._check_due = False
            self._start_check()
        for p in self._pending_screenshots:
            self._save_screenshot(p)
        self._pending_screenshots.clear()
        if build:
            self.panel.end_frame()

    def _turn_table(self, dt: float) -> None:
        """``--turntable``: the camera orbits the up axis, one turn over the clip playing."""
        if not self.turntable or self.camera is None or dt <= 0:
            return
        p = self.state.player
        period = (
            p.duration if p is not None and p.current is not None and p.duration > 0 else TURNTABLE_PERIOD
        )
        self.camera = self.camera.orbit(360.0 * min(dt, 0.25) / period, 0.0)

    def _opaque_ui_rects(self) -> list[tuple[int, int, int, int]]:
        """The panel's rectangle in framebuffer pixels (its window is opaque), when shown."""
        x, y, w, h = self.panel.rect
        if w <= 0 or h <= 0:
            return []
        fbw, fbh = self.window.framebuffer_size
        ww, wh = self.window.size
        sx, sy = fbw / max(1, ww), fbh / max(1, wh)
        return [
            (int(x * sx), int(y * sy), min(fbw, int(round((x + w) * sx))), min(fbh, int(round((y + h) * sy))))
        ]

    def _ui_refresh(self, now: float, ran: bool) -> bool:
        """Whether the panel is built this frame (else the cached UI layer is shown as it is).

        Built on input, an action, a scripted event, a screenshot, a changed state or message,
        and for :data:`UI_SETTLE_FRAMES` frames after any of those (ImGui and ImPlot lay a
        window or a plot out over a frame or two); else every :data:`UI_REFRESH_INTERVAL`."""
        win = self.window
        key = (win.input_serial, self.state.revision, self.error, self.state.notice, self.panel.visible)
        force = ran or bool(self._pending_screenshots) or bool(self.panel.pending) or key != self._ui_state
        self._ui_state = key
        if force:
            self._ui_settle = UI_SETTLE_FRAMES
        elif self._ui_settle > 0:
            self._ui_settle -= 1
            force = True
        if force or now - self._ui_drawn_at >= UI_REFRESH_INTERVAL:
            self._ui_drawn_at = now
            return True
        return False

    def screenshot(self, path: str | os.PathLike | None = None) -> None:
        """Save this frame (after it is drawn): to ``path``, or ``Name_NNN.png`` beside the ship."""
        self._pending_screenshots.append(Path(path) if path is not None else None)

    def _save_screenshot(self, path: Path | None) -> Path | None:
        from PIL import Image

        if path is None:
            folder = self._ship_folder()
            stem = getattr(self.state.ship, "name", None) or "madview"
            image = self.window.read_image()
            for _ in range(1000):  # never overwrite: create the file exclusively
                path = next_screenshot_path(folder, stem)
                try:
                    with open(path, "xb") as fh:
                        Image.fromarray(image).save(fh, format="PNG")
                    break
                except FileExistsError:
                    continue
        else:
            from madview.safefile import png_bytes, write_new

            path = write_new(path, png_bytes(self.window.read_image()), self.overwrite_screenshots)
        self.last_screenshot = path
        return path

    def _ship_folder(self) -> Path:
        for p in self._watch_files(self.state.ship) if self.state.ship is not None else []:
            return p.parent
        return Path.cwd()

    def close(self) -> None:
        reloader = getattr(self, "reloader", None)
        if reloader is not None:
            reloader.stop()
            self.reloader = None
        for link in (getattr(self, "control", None), getattr(self, "journal", None)):
            if link is not None:
                link.close()
        self.control = self.journal = None
        win = getattr(self, "window", None)
        if win is not None and not getattr(win, "_terminated", True):
            scenes = {
                id(g): g for g in (getattr(self, "gpu", None), *getattr(self, "_gpu_levels", {}).values())
            }
            self._gpu_levels = {}
            for obj in (*scenes.values(), getattr(self, "renderer", None)):
                if obj is not None:
                    try:
                        obj.release()
                    except Exception:
                        pass
            direct, self._direct = getattr(self, "_direct", None), None
            still, self._still = getattr(self, "_still", None), None
            for obj in [
                *(direct[1:] if direct is not None else ()),
                *(still[1:] if still is not None else ()),
            ]:
                try:
                    obj.release()
                except Exception:
                    pass
            self.gpu = None
            win.close()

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
        d = self.state.display
        fn = {
            "play_pause": self.state.play_pause,
            "step_back": lambda: self.state.step(-1),
            "step_forward": lambda: self.state.step(+1),
            "previous_key": lambda: self.state.next_key(-1),
            "next_key": lambda: self.state.next_key(+1),
            "previous_key_any": lambda: self.state.next_key(-1, all_objects=True),
            "next_key_any": lambda: self.state.next_key(+1, all_objects=True),
            "first_frame": self.state.first_frame,
            "last_frame": self.state.last_frame,
            "cycle_clock": self.state.cycle_clock,
            "toggle_curves": lambda: self.set_display("curves", not self.state.show_curves),
            "toggle_ghosts": lambda: self.set_display("ghosts", 0 if d.ghosts else 2),
            "toggle_loop": self.state.toggle_loop,
            "toggle_wireframe": lambda: self.set_display("wireframe", not d.wireframe),
            "toggle_grid": lambda: self.set_display("grid", not d.grid),
            "toggle_normals": lambda: self.set_display("normals", not d.normals),
            "toggle_panel": self.toggle_panel,
            "next_animation": lambda: self.state.cycle_animation(+1),
            "previous_animation": lambda: self.state.cycle_animation(-1),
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
        """:meth:`ViewerState.set_display <madview.ui.state.ViewerState.set_display>`, and a new
        scene when a team colour changed (at most every :data:`TEAM_REBUILD_INTERVAL` while dragged)."""
        if self.state.set_display(name, value):
            self._team_dirty_at = self._team_dirty_at or time.perf_counter()

    def reload_now(self) -> None:
        if self.reloader is not None:
            self.reloader.trigger()

    # camera
    def _set_camera(self, cam) -> None:
        self.camera = cam

    def scene_size(self) -> tuple[int, int]:
        """Framebuffer pixels the scene is drawn in: the window left of the panel."""
        w, h = self.window.framebuffer_size
        if self.panel.visible:
            ww = max(1, self.window.size[0])
            w -= int(round(panel_width(ww) * w / ww))
        return max(16, w), max(16, h)

    @property
    def _aspect(self) -> float:
        w, h = self.scene_size()
        return w / h

    def _rest_world(self) -> np.ndarray | None:
        if self.gpu is None:
            return None
        return self.gpu.scene.rest_world()

    def frame_all(self) -> None:
        """Aim at everything the current animation (or the rest pose) covers; keep the angles."""
        from madview.render.camera import OrbitCamera

        cam = self.camera or OrbitCamera()
        self.camera = self._framed(cam, rest=False)

    def _framed(self, cam, rest: bool):
        """``cam`` aimed at the ship (``--focus``: at that object), its clip planes keeping all of it."""
        lo, hi = self._bounds(rest=rest, focus=self.focus is not None)
        cam = cam.frame_bounds(lo, hi, aspect=self._aspect)
        if self.focus is not None:
            from dataclasses import replace

            from madview.render.offscreen import focus_radius

            cam = replace(cam, radius=focus_radius(cam, *self._bounds(rest=rest)))
        return cam

    def reset_view(self) -> OrbitCamera:
        from madview.render.camera import OrbitCamera

        self.camera = cam = self._framed(OrbitCamera(), rest=True)
        return cam

    def view_preset(self, name: str) -> None:
        if name not in uinput.VIEW_PRESETS:
            raise UsageError(f"unknown view {name!r}; one of {', '.join(uinput.VIEW_PRESETS)}")
        cam = self.camera or self.reset_view()
        az, el = uinput.VIEW_PRESETS[name]
        self.camera = cam.with_angles(az, el)

    def click(self, x: float, y: float) -> str | None:
        """A click at window point (x, y) (screen coordinates): select the object under it."""
        if self.gpu is None or self.camera is None:
            return None
        fbw, fbh = self.window.framebuffer_size
        ww, wh = self.window.size
        px, py = x * fbw / max(1, ww), y * fbh / max(1, wh)
        size = self.scene_size()
        if not (0 <= px < size[0] and 0 <= py < size[1]):
            return None
        return self.state.pick(self.gpu.scene, self.camera, size, px, py, world=self.world_matrices())

    # -- what the panel reads -----------------------------------------------------------------
    def summary(self):
        n_tex = len(self.gpu.textures) if self.gpu is not None else 0
        return self.state.summary(self.gpu.scene if self.gpu is not None else None, n_tex)

    def reload_status(self) -> str:
        r = self.reloader
        if r is None:
            return ""
        if r.loading:
            return "reloading..."
        return self._reload_note or f"watching {len(r.files)} file(s)"

    def other_side(self) -> list[str]:
        """Lines about the other side of a comparison (its clip, statuses, picks); none here."""
        return []

    def view_titles(self) -> list[tuple[float, float, str]]:
        """``[(x, y, text)]`` in scene pixels written over the scene (a comparison names its halves)."""
        return []

    def label_positions(self) -> list[tuple[str, float, float]]:
        """``[(name, x, y)]``: each object's pivot in view, in scene framebuffer pixels (top-left
        origin, x right, y down), where the viewer writes its name; empty when pivots are hidden."""
        if not self.state.display.pivots or self.gpu is None or self.camera is None:
            return []
        world = self.world_matrices()
        if world is None:
            return []
        from madview.render.labels import anchor_labels

        return anchor_labels(self.gpu.scene.object_names, world, self.camera, self.scene_size())

    def world_matrices(self) -> np.ndarray | None:
        """The world matrices drawn now (turned so :attr:`up` points up)."""
        pose = self.state.pose()
        return self._turned(pose.world if pose is not None else self._rest_world())

    def _turned(self, world):
        if world is None or self.up.value == "+x":
            return world
        from madview.render.offscreen import apply_up

        return apply_up(world, self.up)

    def _mask(self, name: str | None, children: bool, what: str) -> np.ndarray | None:
        """``--focus``/``--isolate``'s objects in the scene drawn now (None: not asked)."""
        if name is None or self.gpu is None:
            return None
        key = (id(self.gpu), name, children)
        m = self._masks.get(key)
        if m is None:
            from madview.render.offscreen import object_mask

            m = self._masks[key] = object_mask(self.gpu.scene, name, children=children, what=what)
        return m

    def object_matrices(self):
        r = self.state.object_row()
        if r is None:
            return None
        if self.state.pose() is None:
            world = self._turned(self._rest_world())
            i = self.state.object_names().index(r.name)
            return r.local, (world[i] if world is not None else r.world), False
        return r.local, r.world, r.animated

    def findings(self) -> list:
        """``madview check``'s findings (once it has run; the loader's until then), plus the
        rig's and the state machine's, without repeats."""
        out = (
            list(self._check)
            if self._check is not None
            else list(getattr(self.state.ship, "findings", []) or [])
        )
        out += self.state.findings()
        seen, unique = set(), []
        for f in out:
            key = (getattr(f, "code", None), getattr(f, "message", str(f)))
            if key not in seen:
                seen.add(key)
                unique.append(f)
        return unique

    # -- per frame ----------------------------------------------------------------------------
    def _take_reload(self) -> None:
        if self.reloader is None:
            return
        r = self.reloader.poll()
        if r is None:
            return
        stamp = time.strftime("%H:%M:%S")
        if isinstance(r, ReloadFailed):
            self.error = r.error
            self._reload_note = f"reload failed at {stamp}"
            return
        if isinstance(r, Reloaded):
            try:
                self._swap_ship(r.value)
            except Exception as e:  # e.g. a GPU upload of a broken mesh: keep the old ship
                self.error = describe_error(e)
                self._reload_note = f"reload failed at {stamp}"
                return
            self.error = None
            self._reload_note = f"reloaded at {stamp} ({r.seconds * 1000:.0f} ms)"
            self._frame_note = {**(self._frame_note or {}), "generation": self.generation}

    def _take_control(self) -> None:
        """Carry out the control link's messages (``view --control``)."""
        if self.control is None:
            return
        taken, refused = self.control.poll()
        for why in refused:
            self._journal_event("control_refused", {"reason": why})
        first = self.control.count - len(taken) + 1  # the number of this poll's first message
        for n, m in enumerate(taken, first):
            self._journal_event("control", {"control": n, **m.as_json()})
            if m.reload:
                self.reload_now()
            st = self.state
            if m.clip is not None and m.clip != st.current_animation:
                st.select_animation(m.clip)
            if m.time is not None:
                st.seek(m.time)
            if m.play and st.player is not None and not st.timeline().playing:
                st.play_pause()  # the timeline's own sense: on a game clock, its clock runs
            if m.state is not None:
                try:
                    self.write_state(m.state)
                except (MadviewError, OSError) as e:
                    self._journal_event("control_refused", {"control": n, "reason": describe_error(e)})
            if m.screenshot is not None:
                self.screenshot(m.screenshot)
            self._frame_note = {**(self._frame_note or {}), "control": n}

    def _swap_ship(self, ship) -> None:
        """Swap in a reloaded ship, keeping camera, animation, time, speed and loop override."""
        self._setup_gpu(ship)  # the old scenes stay up until the new one is (a failure keeps them)
        self.state.swap_ship(ship)
        self.generation += 1
        self._check = None
        self._check_due = True  # started after the first frame with the new ship: it shares the GIL

    def _run_events(self) -> bool:
        """Carry out this frame's scripted events; True when there were any."""
        evs = self.events.next_events()
        for ev in evs:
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
            elif kind == "click":
                self.click(ev[1], ev[2])
            elif kind == "screenshot":
                self.screenshot(ev[1] if len(ev) > 1 else None)
            elif kind == "state":
                self.write_state(ev[1])
            elif kind == "call":
                ev[1](self)
            elif kind == "quit":
                self.quit()
        return bool(evs)

    def _rebuild_team_colours(self) -> None:
        t = self._team_dirty_at
        if t is None or self.state.ship is None:
            self._team_dirty_at = None
            return
        if time.perf_counter() - t < TEAM_REBUILD_INTERVAL and self._team_pending_more():
            return
        self._setup_gpu(self.state.ship)  # every level's scene again, in the new colours
        self._team_dirty_at = None

    def _team_pending_more(self) -> bool:
        # while a colour picker is held, wait for the interval; otherwise rebuild now
        try:
            from imgui_bundle import imgui

            return bool(imgui.is_any_item_active())
        except Exception:
            return False

    def _bounds(self, rest: bool = False, focus: bool = False):
        """(min, max) of the rest pose, or of every pose the current animation goes through
        (``focus``: of the ``--focus`` object and its children only, what the camera frames)."""
        if self.gpu is None:
            return np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
        p = self.state.player
        anim = None if (rest or p is None) else p.current
        key = (anim, id(self.gpu), focus)
        b = self._bounds_cache.get(key)
        if b is None:
            scene = self.gpu.scene
            rest_w = self._turned(scene.rest_world())
            rig = self.state.rig
            if anim is None or p is None or rig is None:
                worlds = rest_w[None]
            else:
                taus = np.linspace(p.start, p.end, BOUNDS_SAMPLES)
                worlds = np.concatenate([self._turned(rig.pose_batch(anim, taus)), rest_w[None]])
            mask = self._mask(self.focus, True, "--focus") if focus else None
            if mask is not None:
                from madview.render.offscreen import subset_bounds

                b = subset_bounds(scene, worlds, mask)
            else:
                b = scene.bounds(worlds)
            self._bounds_cache[key] = b
        return b

    def _draw_scene(self) -> None:

        target = self.window.target
        ctx = self.ctx
        if self.gpu is None or self.camera is None:
            self._clear_target(target)
            return
        d = opts = self.state.display
        # the scene fills the window left of the panel: framing and the view centre match what is seen
        size = self.scene_size()
        world = self.world_matrices()
        bounds = self._bounds()
        cam = self.camera
        ghosts = self.ghosts()
        still = self.state.still_mask() if self.show_still else None
        if still is not None and world is not None and len(still) == len(world) and still.any():
            from madview.render.renderer import Ghost

            ghosts = [*ghosts, Ghost(world, still, STILL_RGB, 0.55)]  # red over the parts left still
        visible = self._mask(self.isolate, False, "--isolate")
        key = (
            id(self.gpu),
            size,
            np.asarray(world).tobytes(),
            np.asarray(bounds).tobytes(),
            (cam.azimuth, cam.elevation, cam.distance, cam.fov_y, cam.radius),
            np.asarray(cam.target).tobytes(),
            (d.wireframe, d.normals, d.grid, d.axes, d.pivots, d.light, d.ghosts),
            b"".join(np.asarray(g.world).tobytes() for g in ghosts),
            None if visible is None else visible.tobytes(),
        )
        last, self._last_scene_key = self._last_scene_key, key
        if key == self._scene_key:  # a still picture is drawn once, then only copied
            self._clear_target(target)
            ctx.copy_framebuffer(target, self._still_fbo(size))  # at the origin, resolved once
            return
        self.scene_draws += 1
        fast = self.renderer.samples == 0 or self.refine
        if self.direct_scene and fast and key != last:
            # the picture changes from frame to frame (playing, orbiting): draw it straight into
            # the window's target (same pixels as drawing offscreen and copying them in, without
            # the full-window clear and the copy); it is drawn offscreen once it holds still
            self.renderer.draw(
                self.gpu,
                world,
                cam,
                opts,
                bounds,
                framebuffer=self._direct_target(target),
                size=size,
                ghosts=ghosts,
                visible=visible,
            )
            return
        self.renderer.resize(size)  # only here: a resize loses the offscreen picture _scene_key names
        self.renderer.draw(self.gpu, world, cam, opts, bounds, ghosts=ghosts, visible=visible)
        still = self._still_fbo(size)
        self._scene_key = key
        ctx.copy_framebuffer(still, self.renderer.framebuffer)  # resolves MSAA, once
        self.refined_draws += 1
        self._clear_target(target)
        ctx.copy_framebuffer(target, still)

    def _still_fbo(self, size):
        s = self._still
        if s is not None and s[0] == size:
            return s[1]
        if s is not None:
            s[1].release()
            s[2].release()
        rb = self.ctx.renderbuffer(size, 4)
        fbo = self.ctx.framebuffer([rb])
        self._still = (size, fbo, rb)
        self._scene_key = None
        return fbo

    def ghosts(self) -> list:
        """Onion skin: :class:`madview.render.renderer.Ghost` of the objects the clip moves, at
        -N..+N frames (``display.ghosts``); earlier ones blue, later ones orange, fainter further off."""
        n = self.state.display.ghosts
        pose = self.state.pose()
        if n <= 0 or pose is None or not np.any(pose.animated):
            return []
        from madview.render.renderer import Ghost

        moving = np.asarray(pose.animated, bool)
        out = []
        for k, world in self.state.ghost_poses(n):
            fade = 1.0 - 0.6 * (abs(k) - 1) / max(1, n)
            colour = (0.35, 0.7, 1.0) if k < 0 else (1.0, 0.62, 0.25)
            out.append(Ghost(self._turned(world), moving, colour, 0.32 * fade))
        return out

    def _clear_target(self, target) -> None:
        target.use()
        w, h = target.size
        self.ctx.viewport = (0, 0, w, h)
        self.ctx.clear(*self.state.display.background)

    def _direct_target(self, target):
        """A framebuffer over the window target's colour texture with a depth buffer of its own."""
        d = self._direct
        if d is not None and d[0] is target:
            return d[1]
        if d is not None:
            d[1].release()
            d[2].release()
        depth = self.ctx.depth_renderbuffer(target.size)
        fbo = self.window.target_framebuffer(depth)  # stored as the target is (rows, channel order)
        self._direct = (target, fbo, depth)  # holds the target, so its id and texture stay ours
        return fbo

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
                if name == "left":
                    self._press_at = self._cursor
        else:
            self.mouse.release(name)
            at, self._press_at = self._press_at, None
            if name == "left" and at is not None and math.dist(at, self._cursor) < 4.0:
                self.click(*self._cursor)  # a click, not a drag: select what is under it

    def _on_cursor(self, x: float, y: float) -> None:
        self._cursor = (x, y)
        self.mouse.move(x, y)

    def _on_scroll(self, dx: float, dy: float) -> None:
        if not self.window.want_capture_mouse:
            self.mouse.scroll(dy)

    def _on_drop(self, paths: list[str]) -> None:
        """A file dropped on the window: open it (as a reload would: the old ship stays on failure)."""
        if not paths:
            return
        source = paths[0]
        try:
            ship = self._load(source)
        except Exception as e:
            self.state.notice = f"cannot open {os.path.basename(source)}: {describe_error(e)}"
            return
        self.ship_source = source
        self._swap_ship(ship)
        self.reset_view()
        self.window.set_title(f"madview - {ship.name}")
        if self.reloader is not None:
            self.reloader.set_files(self._watch_files(ship))
        elif self._watch:
            self._start_reloader()


def _is_ship_object(obj) -> bool:
    return hasattr(obj, "objects") and hasattr(obj, "name") and not isinstance(obj, (str, os.PathLike))
