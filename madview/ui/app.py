"""The interactive viewer: ship + player/state machine + renderer + panel + hot reload.

Python API (what ``madview view`` calls, and what tests drive)::

    app = App("Ships/R1/Defender/Defender.shp", size=(1280, 720), anim="Wings_Open")
    app.feed([("slider", "health", 0.2), ("button", "open:dock"), ("frames", 2)])
    app.run(until_idle=True)            # or exit_after=seconds, screenshot=path
    app.state_rows()                    # what the state machine is doing, per kind
    app.states.last_choice              # the Choice it made (name, damaged, reason)
    app.close()

Each frame: poll input, take a finished background reload, carry out scripted events,
advance the clock, build the panel, draw the scene into the window's offscreen target,
draw the panel over it, blit, swap.

The UI drives a :class:`~madview.anim.player.Player` (and, when the .shp declares
Gun/Dock/Special/Door animations, a :class:`~madview.anim.states.StateMachine` that
drives that player); it never evaluates a spline or reads a file itself.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import AnimationNotFound, MadviewError, UsageError
from madview.ui import input as uinput
from madview.ui.panel import Panel, panel_width
from madview.ui.reload import Reloaded, Reloader, ReloadFailed, describe_error
from madview.ui.window import Window, probe_display

#: seconds between GPU scene rebuilds while a team colour picker is being dragged
TEAM_REBUILD_INTERVAL = 0.12
#: poses sampled per animation for its bounds (the ground grid holds still while it plays)
BOUNDS_SAMPLES = 24
START_MODES = ("rest", "placed", "built")
LOOP_MODES = ("file", "loop", "once")
#: --backend -> (glfw platform, GL context API)
WINDOW_BACKENDS = {
    "auto": ("auto", "auto"),
    "glx": ("x11", "native"),
    "egl": ("auto", "egl"),
    "x11": ("x11", "auto"),
    "wayland": ("wayland", "egl"),
}


def _default_team(which: int) -> tuple[float, float, float]:
    from madview.render.scene import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR

    c = (DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR)[which]
    return tuple(v / 255.0 for v in c)


@dataclass
class DisplayOptions:
    wireframe: bool = False
    normals: bool = False
    grid: bool = True
    axes: bool = True
    pivots: bool = False
    team_base: tuple[float, float, float] = field(default_factory=lambda: _default_team(0))
    team_stripe: tuple[float, float, float] = field(default_factory=lambda: _default_team(1))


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


def _rgb255(c) -> tuple[int, int, int]:
    return tuple(int(round(min(max(float(v), 0.0), 1.0) * 255)) for v in c)


def scene_data(ship, base=None, stripe=None):
    """A ship's draw data (:class:`madview.render.scene.SceneData`), team-coloured (0..255 RGB)."""
    from madview.render.scene import DEFAULT_BASE_COLOR, DEFAULT_STRIPE_COLOR, SceneData

    return SceneData.from_ship(ship, base or DEFAULT_BASE_COLOR, stripe or DEFAULT_STRIPE_COLOR)


def default_samples(ctx) -> int:
    """MSAA samples: 4 on a GPU, none on a software rasteriser (llvmpipe pays dearly for them)."""
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    if any(s in renderer for s in ("llvmpipe", "softpipe", "swrast", "software")):
        return 0
    return 4


def check_findings(source, data=None) -> list | None:
    """``madview check``'s findings for a ship source (None when madview.check is absent).

    They include the loader's own findings (``Ship.findings``)."""
    try:
        from madview.check import check_ship
    except ImportError:
        return None
    try:
        return list(check_ship(source, data=data))
    except Exception as e:  # a checker bug must not take the viewer down
        from madview.findings import WARNING, Finding

        return [Finding("VIEWER_CHECK_FAILED", WARNING, f"madview check failed: {describe_error(e)}")]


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
    ):
        self.stats = FrameStats()
        self.data = list(data or [])
        self.seed = seed
        self._samples_arg = samples
        self.display = DisplayOptions()
        self.health = float(min(max(health, 0.0), 1.0))
        if start is not None and start not in START_MODES:
            raise UsageError(f"start mode {start!r}: expected one of {', '.join(START_MODES)}")
        self.start_mode = start or "rest"
        # no --start and no --anim: a ship the .shp says is built with an animation paused at
        # its start (MadStartInfo flag 2) opens in that pose, as a factory-built ship would
        self._auto_start = start is None and anim is None
        self.error: str | None = None  # the last failed reload, shown until a reload works
        self.notice: str | None = None  # the last action that could not be done
        self.last_screenshot: Path | None = None
        self.selected_object: str | None = None
        self._pending_screenshots: list[Path | None] = []
        self._quit = False
        self._last_time: float | None = None
        self._reload_note: str | None = None
        self._team_dirty_at: float | None = None
        self._bounds_cache: dict = {}
        self._check: list | None = None
        self.generation = 0  # ship swaps so far
        self._scene_key = None  # what the renderer's offscreen framebuffer holds
        self._last_scene_key = None  # what the last frame showed
        self._direct = None  # (window target, framebuffer over it with depth, depth buffer)
        #: draw a changing picture straight into the window's target (False: always offscreen,
        #: then copied in, as before; kept for the viewer benchmark's comparison)
        self.direct_scene = True
        self.scene_draws = 0  # frames whose scene was drawn (not reused)

        if backend not in WINDOW_BACKENDS:
            raise UsageError(f"window backend {backend!r}: expected one of {', '.join(WINDOW_BACKENDS)}")
        platform, gl_api = WINDOW_BACKENDS[backend]
        probe_display(platform)  # no display: say so before spending time on the ship
        self.ship_source = None
        self.ship = None
        try:
            if ship is not None and not _is_ship_object(ship):
                self.ship_source = str(ship)
                ship = self._load(self.ship_source)  # errors here are the user's: exit 2
            elif ship is not None:
                self.ship_source = getattr(ship, "source", None) or None
            if anim is not None:
                mad = getattr(ship, "mad", None)
                if mad is None:
                    raise AnimationNotFound(f"--anim {anim}: {getattr(ship, 'name', 'the ship')} has no .mad")
                from madview.anim.player import resolve_animation

                resolve_animation(mad, anim)
        except BaseException:
            from madview.ui.window import _load_glfw

            _load_glfw().terminate()
            raise

        name = getattr(ship, "name", None)
        self.window = Window(size, title or (f"madview - {name}" if name else "madview"),
                             visible=visible, vsync=vsync, platform=platform, gl_api=gl_api)
        try:
            self.ctx = self.window.ctx
            self.panel = Panel(self)
            self.panel.visible = panel
            self.events = uinput.EventFeed()
            self.camera = None
            self.mouse = uinput.MouseCamera(lambda: self.camera, self._set_camera, lambda: self.window.size[1])
            self.window.handlers.update(
                on_key=self._on_key,
                on_mouse_button=self._on_mouse_button,
                on_cursor=self._on_cursor,
                on_scroll=self._on_scroll,
                on_drop=self._on_drop,
            )
            self._cursor = (0.0, 0.0)
            from madview.render.renderer import Renderer

            self.samples = self._samples_arg if self._samples_arg is not None else default_samples(self.ctx)
            self.renderer = Renderer(self.ctx, self.scene_size(), samples=self.samples)
            self.gpu = None
            self.rig = None
            self.player = None
            self.states = None
            self._setup_ship(ship)
            self.reset_view()
            if anim is not None:
                self.select_animation(anim)
            self._start_check()
            self.reloader = None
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

    def _setup_ship(self, ship) -> None:
        """GPU scene, rig, player and state machine for ``ship`` (None: an empty view)."""
        from madview.anim.player import Player
        from madview.anim.pose import Rig
        from madview.anim.states import StateMachine
        from madview.render.scene import GpuScene

        old_gpu = self.gpu
        self.gpu = GpuScene(self.ctx, self._scene_data(ship)) if ship is not None else None
        self._scene_key = None
        if old_gpu is not None:
            old_gpu.release()
        self.ship = ship
        self._bounds_cache = {}
        self.rig = self.player = self.states = None
        mad = getattr(ship, "mad", None)
        if ship is not None and mad is not None and len(ship.objects):
            self.rig = Rig.from_ship(ship)
            self.player = Player(self.rig)
            shp = getattr(ship, "shp", None)
            if self._auto_start:
                si = getattr(shp, "start_info", None)
                if si is not None and getattr(si, "built", False) and si.built_name:
                    self.start_mode = "built"
                self._auto_start = False
            if shp is not None and getattr(shp, "anims", None):
                self.states = StateMachine.from_shp(
                    shp, mad, health=self.health, seed=self.seed, player=self.player,
                    start_mode=None if self.start_mode == "rest" else self.start_mode,
                )
            elif self.start_mode != "rest":
                self.notice = f"start {self.start_mode}: the ship has no .shp animation groups; rest pose"
        names = self.object_names()
        if self.selected_object not in names:
            self.selected_object = names[0] if names else None

    def _start_reloader(self) -> None:
        self.reloader = Reloader(
            lambda: self._load(self.ship_source),
            self._watch_files(self.ship),
            files_of=self._watch_files,
            interval=self._reload_interval,
        )

    def _scene_data(self, ship):
        return scene_data(ship, _rgb255(self.display.team_base), _rgb255(self.display.team_stripe))

    def _start_check(self) -> None:
        """Run ``madview check`` on the ship in the background; the panel shows it when done."""
        self._check = None
        source, gen = self.ship_source, self.generation
        if source is None:
            return

        def work():
            found = check_findings(source, self.data)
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
        self._rebuild_team_colours()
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
        from PIL import Image

        if path is None:
            folder = self._ship_folder()
            stem = getattr(self.ship, "name", None) or "madview"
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
        win = getattr(self, "window", None)
        if win is not None and not getattr(win, "_terminated", True):
            for obj in (getattr(self, "gpu", None), getattr(self, "renderer", None)):
                if obj is not None:
                    try:
                        obj.release()
                    except Exception:
                        pass
            direct, self._direct = getattr(self, "_direct", None), None
            for obj in direct[1:] if direct is not None else ():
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
        if name.startswith("team_"):
            value = tuple(float(v) for v in value)
            if value != getattr(self.display, name):
                self._team_dirty_at = self._team_dirty_at or time.perf_counter()
        setattr(self.display, name, value)

    def reload_now(self) -> None:
        if self.reloader is not None:
            self.reloader.trigger()

    # playback
    @property
    def current_animation(self) -> str | None:
        """The animation the player has (playing, paused or finished), or None."""
        p = self.player
        return None if p is None else p.name

    def play_pause(self) -> None:
        p = self.player
        if p is None:
            return
        if p.current is None:
            rows = self.animation_rows()
            if rows:
                self.select_animation(rows[0]["name"])
            return
        p.toggle()

    def step(self, frames: int) -> None:
        if self.player is not None:
            self.player.step(frames)

    def seek(self, t: float) -> None:
        """Place the clock ``t`` seconds after the current animation's start (pauses it)."""
        p = self.player
        if p is None or p.current is None:
            return
        p.seek(t)
        p.pause()

    def set_speed(self, speed: float) -> None:
        if self.player is not None:
            self.player.speed = float(speed)

    @property
    def loop_mode(self) -> str:
        p = self.player
        if p is None or p.loop is None:
            return "file"
        return "loop" if p.loop else "once"

    def set_loop_mode(self, mode: str) -> None:
        if mode not in LOOP_MODES:
            raise UsageError(f"loop mode {mode!r}: expected one of {', '.join(LOOP_MODES)}")
        if self.player is not None:
            self.player.loop = {"file": None, "loop": True, "once": False}[mode]

    def toggle_loop(self) -> None:
        p = self.player
        if p is not None:
            p.loop = not p.effective_loop

    def select_animation(self, name: str | None) -> None:
        """Play ``name`` from its start (None: stop, rest pose)."""
        p = self.player
        if p is None:
            if name is not None:
                self.notice = f"{name}: the ship has no animations"
            return
        if name is None:
            p.stop()
            if self.states is not None:
                self.states.active = None
            return
        p.play(name)
        if self.states is not None:
            self.states.active = None  # a clip chosen by hand, not by the state machine
        self._select_participant()

    def _select_participant(self) -> None:
        """Keep the selected object one the current animation moves, when it moves any."""
        rows = {r["name"]: r for r in self.animation_rows()}
        row = rows.get(self.current_animation)
        if row and row["objects"] and self.selected_object not in row["objects"]:
            bound = [o for o in row["objects"] if o in self.object_names()]
            if bound:
                self.selected_object = bound[0]

    def cycle_animation(self, direction: int) -> None:
        names = [r["name"] for r in self.animation_rows()]
        if not names:
            return
        i = names.index(self.current_animation) if self.current_animation in names else (-1 if direction > 0 else 0)
        self.select_animation(names[(i + direction) % len(names)])

    # state machine
    def set_health(self, health: float) -> None:
        self.health = float(min(max(health, 0.0), 1.0))
        if self.states is not None:
            self.states.health = self.health

    def _request(self, kind: str, action: str) -> None:
        if self.states is None:
            self.notice = f"{action} {kind}: the ship declares no Mad*Anims"
            return
        try:
            self.states.request(kind, action)
            self.notice = None
        except MadviewError as e:
            self.notice = str(e)
        self._select_participant()

    def open_kind(self, kind: str) -> None:
        self._request(kind, "open")

    def close_kind(self, kind: str) -> None:
        self._request(kind, "close")

    def set_start_mode(self, mode: str) -> None:
        if mode not in START_MODES:
            raise UsageError(f"start mode {mode!r}: expected one of {', '.join(START_MODES)}")
        self.start_mode = mode
        if self.states is not None:
            try:
                self.states.start(None if mode == "rest" else mode)
                self.notice = None
            except MadviewError as e:
                self.notice = str(e)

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
        lo, hi = self._bounds()
        self.camera = cam.frame_bounds(lo, hi, aspect=self._aspect)

    def reset_view(self) -> None:
        from madview.render.camera import OrbitCamera

        lo, hi = self._bounds(rest=True)
        self.camera = OrbitCamera().frame_bounds(lo, hi, aspect=self._aspect)

    def view_preset(self, name: str) -> None:
        if name not in uinput.VIEW_PRESETS:
            raise UsageError(f"unknown view {name!r}; one of {', '.join(uinput.VIEW_PRESETS)}")
        if self.camera is None:
            self.reset_view()
        az, el = uinput.VIEW_PRESETS[name]
        self.camera = self.camera.with_angles(az, el)

    def select_object(self, name: str) -> None:
        if name not in self.object_names():
            raise UsageError(f"no object {name!r}")
        self.selected_object = name

    # -- what the panel reads -----------------------------------------------------------------
    @property
    def frame_ms(self) -> float:
        return self.stats.ema_ms

    def overlay_text(self) -> str:
        p = self.player
        if p is None or p.current is None:
            return "rest pose"
        return f"{p.name}  {p.status}  t={p.time:.3f}s"

    def summary(self) -> dict:
        ship = self.ship
        if ship is None:
            return {"title": "(no ship loaded)"}
        lines = [f"{len(ship.objects)} object(s)"]
        mad = ship.mad
        if mad is not None:
            lines.append(f"{len(mad.animations)} animation(s), {len(mad.tracks)} track(s) at {mad.fps:g} fps")
        if self.gpu is not None:
            sc = self.gpu.scene
            lines.append(f"{sc.triangle_count} triangles, {len(sc.materials)} material(s), "
                         f"{len(self.gpu.textures)} texture(s)")
        if len(ship.lods) > 1:
            lines.append(f"LOD {ship.lod_index} of {len(ship.lods)}")
        shp = ship.shp
        if shp is not None:
            kinds = ", ".join(sorted(shp.anims)) or "none"
            lines.append(f"animation kinds: {kinds}; BindAnimations {'yes' if shp.bind_animations else 'NO'}")
        return {"title": ship.name, "files": list(ship.files.items()), "lines": lines}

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
            rows.append({"index": i, "name": a.name, "start": float(a.start), "end": float(a.end),
                         "loop": bool(int(a.flags) & 1), "objects": objs})
        return rows

    def timeline(self) -> dict:
        p = self.player
        fps = float(getattr(getattr(self.ship, "mad", None), "fps", 30.0) or 30.0)
        if p is None or p.current is None:
            return {"playing": False, "time": 0.0, "range": (0.0, 1.0), "speed": getattr(p, "speed", 1.0),
                    "loop_mode": self.loop_mode, "fps": fps, "keys": [],
                    "status": "no animations" if p is None else "rest pose", "tau": None}
        return {"playing": p.playing, "time": p.time, "range": (0.0, p.duration), "speed": p.speed,
                "loop_mode": self.loop_mode, "fps": fps, "keys": self.key_times(),
                "status": f"{p.status}, tau {p.tau:.4f}" + (" (loops)" if p.effective_loop else ""),
                "tau": p.tau}

    def key_times(self) -> list[float]:
        """Key times (seconds since the animation's start) of the selected object's track in
        the current animation; [] when it has none."""
        p, rig = self.player, self.rig
        if p is None or rig is None or p.current is None or self.selected_object not in rig.object_names:
            return []
        t = int(rig.object_track[rig.object_names.index(self.selected_object)])
        if t < 0:
            return []
        track = self.ship.mad.tracks[t]
        if not track.animation_bits >> p.current & 1:
            return []
        times = np.asarray(track.times, np.float64)[1:-1] - p.start
        return [float(x) for x in times if -1e-6 <= x <= p.duration + 1e-6]

    def thresholds(self) -> dict:
        shp = getattr(self.ship, "shp", None)
        if shp is None:
            return {}
        out = {}
        kinds = set(getattr(shp, "anims", {}) or {})
        if kinds & {"gun", "special"} or shp.gun_threshold:
            out["gun/special"] = float(shp.gun_threshold)
        if "dock" in kinds or shp.wing_threshold:
            out["dock"] = float(shp.wing_threshold)
        return out

    def start_modes(self) -> list[str]:
        return list(START_MODES) if self.states is not None else []

    def state_rows(self) -> list[dict]:
        """Per declared kind: status, queued request, the last pick and whether it was damaged."""
        m = self.states
        if m is None:
            return []
        from madview.anim.states import CLOSED, CLOSING, KIND_KEYS, OPEN, OPENING

        rows = []
        for kind in m.anims:
            st = m.status[kind]
            last = next((c for c in reversed(m.choices) if c.kind == kind), None)
            q = m.queued.get(kind)
            rows.append({
                "kind": kind,
                "label": kind.capitalize(),
                "key": KIND_KEYS.get(kind, kind),
                "status": st + (f", then {q}" if q else ""),
                "queued": q,
                "picked": f"{last.name} ({last.action})" if last else None,
                "picked_name": last.name if last else None,
                "action": last.action if last else None,
                "damaged": bool(last.damaged) if last else False,
                "reason": last.reason if last else None,
                "can_open": st in (CLOSED, CLOSING),
                "can_close": st in (OPEN, OPENING),
            })
        return rows

    def object_names(self) -> list[str]:
        return list(getattr(self.ship, "objects", []) or [])

    def label_positions(self) -> list[tuple[str, float, float]]:
        """``[(name, x, y)]``: each object's pivot in view, in scene framebuffer pixels (top-left
        origin, x right, y down), where the viewer writes its name; empty when pivots are hidden."""
        if not self.display.pivots or self.gpu is None or self.camera is None:
            return []
        world = self.world_matrices()
        if world is None:
            return []
        from madview.render.labels import anchor_labels

        return anchor_labels(self.gpu.scene.object_names, world, self.camera, self.scene_size())

    def pose(self):
        """The :class:`~madview.anim.pose.Pose` shown now (None: no rig; the rest pose)."""
        if self.player is None:
            return None
        return self.player.pose()

    def world_matrices(self) -> np.ndarray | None:
        pose = self.pose()
        if pose is not None:
            return pose.world
        return self._rest_world()

    def object_matrices(self):
        names = self.object_names()
        if self.ship is None or self.selected_object not in names:
            return None
        i = names.index(self.selected_object)
        pose = self.pose()
        if pose is not None:
            return pose.local[i], pose.world[i], bool(pose.animated[i])
        rest = np.asarray(self.ship.rest, np.float32)
        world = self._rest_world()
        return rest[i], (world[i] if world is not None else rest[i]), False

    def findings(self) -> list:
        """``madview check``'s findings (once it has run; the loader's until then), plus the
        rig's and the state machine's, without repeats."""
        out = list(self._check) if self._check is not None else list(getattr(self.ship, "findings", []) or [])
        if self.rig is not None:
            out += self.rig.findings
        if self.states is not None:
            out += self.states.findings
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

    def _swap_ship(self, ship) -> None:
        """Swap in a reloaded ship, keeping camera, animation, time, speed and loop override."""
        p = self.player
        keep = None
        if p is not None and p.current is not None:
            keep = (p.name, p.time, p.status, p.speed, p.loop)
        elif p is not None:
            keep = (None, 0.0, p.status, p.speed, p.loop)
        old_states = self.states
        old_gpu, old_ship, old_rig, old_player = self.gpu, self.ship, self.rig, self.player
        self.gpu = None  # _setup_ship must not release the old scene until the new one is up
        try:
            self._setup_ship(ship)
        except BaseException:
            self.gpu, self.ship, self.rig, self.player, self.states = old_gpu, old_ship, old_rig, old_player, old_states
            raise
        if old_gpu is not None:
            old_gpu.release()
        self.generation += 1
        self._start_check()
        if self.player is None or keep is None:
            return
        name, t, status, speed, loop = keep
        self.player.speed, self.player.loop = speed, loop
        if old_states is not None and self.states is not None:
            for k, st in old_states.status.items():
                if k in self.states.status:
                    self.states.status[k] = st
                    self.states.queued[k] = old_states.queued.get(k)
            self.states.choices = list(old_states.choices)
        if name is None:
            self.player.stop()
            return
        try:
            self.player.play(name, time=t, paused=status != "playing")
        except AnimationNotFound:
            self.player.stop()
            self.notice = f"animation {name!r} is gone from the reloaded .mad: rest pose"
            return
        if self.states is not None and old_states is not None and old_states.active is not None:
            self.states.active = old_states.active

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
        dt = min(dt, 0.25)  # a stall (window drag, breakpoint) is not a quarter-minute jump
        if self.states is not None:
            self.states.update(dt)
        elif self.player is not None:
            self.player.update(dt)

    def _rebuild_team_colours(self) -> None:
        t = self._team_dirty_at
        if t is None or self.ship is None:
            self._team_dirty_at = None
            return
        if time.perf_counter() - t < TEAM_REBUILD_INTERVAL and self._team_pending_more():
            return
        from madview.render.scene import GpuScene

        old = self.gpu
        self.gpu = GpuScene(self.ctx, self._scene_data(self.ship))
        self._scene_key = None
        if old is not None:
            old.release()
        self._team_dirty_at = None

    def _team_pending_more(self) -> bool:
        # while a colour picker is held, wait for the interval; otherwise rebuild now
        try:
            from imgui_bundle import imgui

            return bool(imgui.is_any_item_active())
        except Exception:
            return False

    def _bounds(self, rest: bool = False):
        """(min, max) of the rest pose, or of every pose the current animation goes through."""
        if self.gpu is None:
            return np.full(3, -1.0, np.float32), np.full(3, 1.0, np.float32)
        p = self.player
        anim = None if (rest or p is None) else p.current
        key = (anim, self.gpu.n_objects)
        b = self._bounds_cache.get(key)
        if b is None:
            scene = self.gpu.scene
            rest_w = scene.rest_world()
            if anim is None or self.rig is None:
                b = scene.bounds(rest_w)
            else:
                taus = np.linspace(p.start, p.end, BOUNDS_SAMPLES)
                worlds = self.rig.pose_batch(anim, taus)
                b = scene.bounds(np.concatenate([worlds, rest_w[None]]))
            self._bounds_cache[key] = b
        return b

    def _draw_scene(self) -> None:
        from madview.render.renderer import RenderOptions

        target = self.window.target
        ctx = self.ctx
        if self.gpu is None or self.camera is None:
            self._clear_target(target)
            return
        d = self.display
        opts = RenderOptions(wireframe=d.wireframe, normals=d.normals, grid=d.grid, axes=d.axes, pivots=d.pivots)
        # the scene fills the window left of the panel: framing and the view centre match what is seen
        size = self.scene_size()
        world = self.world_matrices()
        bounds = self._bounds()
        cam = self.camera
        key = (id(self.gpu), size, np.asarray(world).tobytes(), np.asarray(bounds).tobytes(),
               (cam.azimuth, cam.elevation, cam.distance, cam.fov_y, cam.radius), np.asarray(cam.target).tobytes(),
               (d.wireframe, d.normals, d.grid, d.axes, d.pivots))
        last, self._last_scene_key = self._last_scene_key, key
        if key == self._scene_key:  # a still picture is drawn once, then only copied
            self._clear_target(target)
            ctx.copy_framebuffer(target, self.renderer.framebuffer)  # at the origin; resolves MSAA
            return
        self.scene_draws += 1
        if self.direct_scene and self.renderer.samples == 0 and key != last:
            # the picture changes from frame to frame (playing, orbiting): draw it straight into
            # the window's target (same pixels as drawing offscreen and copying them in, without
            # the full-window clear and the copy); it is drawn offscreen once it holds still
            self.renderer.draw(self.gpu, world, cam, opts, bounds, framebuffer=self._direct_target(target),
                               size=size)
            return
        self.renderer.resize(size)  # only here: a resize loses the offscreen picture _scene_key names
        self.renderer.draw(self.gpu, world, cam, opts, bounds)
        self._scene_key = key
        self._clear_target(target)
        ctx.copy_framebuffer(target, self.renderer.framebuffer)  # at the origin; resolves MSAA

    def _clear_target(self, target) -> None:
        from madview.render.renderer import RenderOptions

        target.use()
        self.ctx.viewport = (0, 0, *target.size)
        self.ctx.clear(*RenderOptions().background)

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
        else:
            self.mouse.release(name)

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
            self.notice = f"cannot open {os.path.basename(source)}: {describe_error(e)}"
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
