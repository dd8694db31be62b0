"""The Dear ImGui panel: what the viewer shows about the ship and the controls that drive it.

The panel reads the viewer's state (``app.state``, a :class:`~madview.ui.state.ViewerState`)
and calls its methods; the app's own only for what needs the window (screenshot, reload,
camera, labels, findings). It never touches a file format, a spline or GL itself. Every interactive widget has a stable id, which is what a
scripted event names (``("slider", "health", 0.3)``, ``("button", "open:dock")``):

=================  ==========  ===============================================
id                 kind        what
=================  ==========  ===============================================
``anim``           select      animation name (or ``""`` for none / rest pose)
``play``           button      play / pause
``step:-1``        button      one frame back (``step:+1`` forward)
``time``           slider      scrub: time in seconds on the file's timeline
``speed``          slider      playback speed factor
``playback``       select      ``file``, ``once``, ``loop``, ``pingpong``, ``repeat``
                               (smooth clock; ``loop`` is the older id)
``repeat``         slider      repeat N times (``playback repeat``)
``clock``          select      ``smooth``, ``16``, ``64``
``health``         slider      ship health 0..1
``open:KIND``      button      open Gun/Dock/Special/Door (``close:KIND``)
``start``          select      start pose: ``rest``, ``placed``, ``built``
``lod``            select      ``game`` (the camera's distance picks) or a level
``lod_scale``      slider      the game's lodScaleFactor (default 0.6)
``lod_still``      checkbox    tint the parts the level leaves still
``team:base``      color       team base colour (``team:stripe``)
``wireframe``      checkbox    display toggles: also ``normals``, ``grid``,
                               ``axes``, ``pivots``
``object``         select      the object whose matrices/keys are shown
``frame_all``      button      camera: frame everything (``reset_view``)
``reload``         button      reload the ship now
``screenshot``     button      F12's screenshot
=================  ==========  ===============================================
"""

from __future__ import annotations

import math
import time

import numpy as np

from madview.ui.input import ScriptError
from madview.ui.state import CLOCK_LABELS, CLOCKS, PLAYBACK_LABELS, PLAYBACK_MODES

PANEL_WIDTH = 390
#: older widget ids scripts may still use -> the widget's id now
ALIASES = {"loop": "playback"}
#: seconds between updates of the frame-time readout (a number that changes every frame would
#: make the UI layer be rasterised every frame)
FRAME_TEXT_INTERVAL = 0.5
#: frames a scripted widget event may wait for its widget to be drawn
INJECT_PATIENCE = 4

ERROR_RGBA = (1.0, 0.35, 0.3, 1.0)
WARN_RGBA = (1.0, 0.8, 0.3, 1.0)
DIM_RGBA = (0.6, 0.6, 0.6, 1.0)
OK_RGBA = (0.45, 0.9, 0.5, 1.0)


#: characters the panel's font (ImGui's default: ASCII and Latin-1) lacks -> what is written instead
PLAIN = str.maketrans(
    {"√": "sqrt", "≤": "<=", "≥": ">=", "−": "-", "…": "...", "→": "->", "≠": "!=", "—": "-"}
)


def plain(text: str) -> str:
    """``text`` in the glyphs the panel's font has ("√(bOff0 · 0.6)" -> "sqrt(bOff0 · 0.6)")."""
    return str(text).translate(PLAIN)


def _imgui():
    from imgui_bundle import imgui

    return imgui


def panel_width(display_width: float) -> float:
    """The panel's width (screen coordinates) in a window this wide."""
    return float(min(PANEL_WIDTH, max(200.0, display_width * 0.45)))


class Panel:
    """Draws the panel and overlays each frame (between ``new_ui_frame`` and ``present``)."""

    def __init__(self, app):
        self.app = app
        self.visible = True
        self.pending: dict[str, tuple[str, object, int]] = {}  # id -> (kind, value, frames waited)
        self.seen: set[str] = set()
        self.consumed: list[tuple[str, str, object]] = []
        self.rect = (0.0, 0.0, 0.0, 0.0)  # x, y, w, h of the panel last frame (screen coords)
        self._error: str | None = None
        self.labels_drawn: list[tuple[str, float, float]] = []  # (name, screen x, y) of last frame's labels
        self.curve_hover: str | None = None  # the curves window's key tooltip last frame
        self.curve_keys: list[tuple[str, int, float, float]] = []  # (channel, key, screen x, y) drawn
        self._frame_text: tuple[float, str] | None = None  # the curves window's key tooltip last frame
        #: id -> (label, its width, the room right of the widget, moved to a line of its own): last frame
        self.labels: dict[str, tuple[str, float, float, bool]] = {}

    # -- scripted widget events -------------------------------------------------------------
    def inject(self, kind: str, wid: str, value=None) -> None:
        """Queue a widget event; it applies when the widget is next drawn."""
        wid = ALIASES.get(wid, wid)
        self.pending[wid] = (kind, value, 0)

    def _take(self, wid: str, kind: str):
        """(True, value) when a scripted event for this widget is waiting."""
        self.seen.add(wid)
        ev = self.pending.get(wid)
        if ev is None:
            return False, None
        if ev[0] != kind:
            del self.pending[wid]
            self._fail(f"scripted {ev[0]} event for {wid!r}, but {wid!r} is a {kind}")
            return False, None
        del self.pending[wid]
        self.consumed.append((kind, wid, ev[1]))
        return True, ev[1]

    def _fail(self, message: str) -> None:
        # raised after the frame (end_frame), never in the middle of ImGui calls
        if self._error is None:
            self._error = message

    def end_frame(self) -> None:
        """Age the scripted events not consumed this frame; fail the ones nothing drew."""
        err, self._error = self._error, None
        if err is not None:
            self.pending.clear()
            raise ScriptError(err)
        for wid, (kind, value, age) in list(self.pending.items()):
            if age + 1 >= INJECT_PATIENCE:
                del self.pending[wid]
                known = ", ".join(sorted(self.seen)) or "none"
                raise ScriptError(
                    f"scripted {kind} event: the panel has no widget {wid!r} now (it has: {known})"
                )
            self.pending[wid] = (kind, value, age + 1)
        self._last_seen = self.seen
        self.seen = set()

    def widgets_seen(self) -> set[str]:
        """The widget ids the panel drew in its last frame."""
        return set(self.seen) | set(getattr(self, "_last_seen", set()))

    def _dim_wrapped(self, text: str) -> None:
        imgui = _imgui()
        imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*DIM_RGBA))
        imgui.text_wrapped(text)
        imgui.pop_style_color()

    # -- widget helpers ---------------------------------------------------------------------
    def button(self, label: str, wid: str, enabled: bool = True, reason: str = "") -> bool:
        """A button; a scripted press of a disabled one is an error naming ``reason``."""
        imgui = _imgui()
        if not enabled:
            imgui.begin_disabled()
        clicked = imgui.button(f"{label}##{wid}")
        if not enabled:
            imgui.end_disabled()
            if reason and imgui.is_item_hovered(imgui.HoveredFlags_.allow_when_disabled.value):
                imgui.set_tooltip(reason)
        got, _ = self._take(wid, "button")
        if got and not enabled:
            self._fail(f"scripted button {wid!r} is disabled: {reason or 'not available now'}")
            got = False
        return bool(clicked or got)

    def _label(self, label: str, wid: str) -> str:
        """The ImGui label of a widget whose label goes right of it: the label itself when it fits
        in the room the item width leaves; else the label on a line of its own above the widget
        (ImGui would cut it at the panel's edge: "onion skin +-fra")."""
        imgui = _imgui()
        room = (
            imgui.get_content_region_avail().x
            - imgui.calc_item_width()
            - imgui.get_style().item_inner_spacing.x
        )
        width = imgui.calc_text_size(label).x
        moved = width > room
        self.labels[wid] = (label, float(width), float(room), moved)
        if not moved:
            return f"{label}##{wid}"
        imgui.text(label)
        return f"##{wid}"

    def slider_int(self, label: str, wid: str, value: int, lo: int, hi: int):
        imgui = _imgui()
        changed, v = imgui.slider_int(self._label(label, wid), int(value), int(lo), int(hi))
        got, inj = self._take(wid, "slider")
        if got:
            return True, int(round(float(inj)))
        return bool(changed), int(v)

    def slider(self, label: str, wid: str, value: float, lo: float, hi: float, fmt: str = "%.3f"):
        imgui = _imgui()
        changed, v = imgui.slider_float(self._label(label, wid), float(value), float(lo), float(hi), fmt)
        got, inj = self._take(wid, "slider")
        if got:
            return True, float(inj)
        return bool(changed), float(v)

    def checkbox(self, label: str, wid: str, value: bool):
        imgui = _imgui()
        changed, v = imgui.checkbox(f"{label}##{wid}", bool(value))
        got, inj = self._take(wid, "checkbox")
        if got:
            return True, bool(inj)
        return bool(changed), bool(v)

    def select(self, label: str, wid: str, current: str, options: list[str], labels: list[str] | None = None):
        imgui = _imgui()
        labels = labels or options
        idx = options.index(current) if current in options else -1
        preview = labels[idx] if idx >= 0 else "-"
        changed, value = False, current
        if imgui.begin_combo(self._label(label, wid), preview):
            for i, (opt, lab) in enumerate(zip(options, labels)):
                sel, _ = imgui.selectable(f"{lab}##{wid}{i}", i == idx)
                if sel and opt != current:
                    changed, value = True, opt
            imgui.end_combo()
        got, inj = self._take(wid, "select")
        if got:
            if str(inj) not in options:
                self._fail(
                    f"scripted select for {wid!r}: {inj!r} is not one of {', '.join(map(repr, options))}"
                )
                return changed, value
            return True, str(inj)
        return changed, value

    def color(self, label: str, wid: str, rgb):
        imgui = _imgui()
        changed, v = imgui.color_edit3(self._label(label, wid), [float(c) for c in rgb])
        got, inj = self._take(wid, "color")
        if got:
            return True, tuple(float(c) for c in inj)
        return bool(changed), tuple(float(c) for c in v)

    def section(self, title: str, default_open: bool = True) -> bool:
        imgui = _imgui()
        if self.pending:  # a scripted event may target a widget inside: show every section
            imgui.set_next_item_open(True)
        flags = imgui.TreeNodeFlags_.default_open.value if default_open else 0
        return bool(imgui.collapsing_header(title, flags))

    # -- drawing ----------------------------------------------------------------------------
    def draw(self) -> None:
        imgui = _imgui()
        app = self.app
        self._pivot_labels()
        self._view_titles()
        self._overlay_frame_time()
        if app.error:
            self._error_banner(app.error)
        if app.state.show_curves:
            self._curves_window()
        if not self.visible:
            self.rect = (0.0, 0.0, 0.0, 0.0)
            return
        io = imgui.get_io()
        w, h = io.display_size.x, io.display_size.y
        pw = panel_width(w)
        imgui.set_next_window_pos(imgui.ImVec2(w - pw, 0), imgui.Cond_.always.value)
        imgui.set_next_window_size(imgui.ImVec2(pw, h), imgui.Cond_.always.value)
        imgui.set_next_window_bg_alpha(1.0)  # opaque: the cached UI layer is copied there, not blended
        flags = (
            imgui.WindowFlags_.no_move.value
            | imgui.WindowFlags_.no_resize.value
            | imgui.WindowFlags_.no_collapse.value
            | imgui.WindowFlags_.no_saved_settings.value
        )
        imgui.begin("madview##panel", None, flags)
        self.rect = (w - pw, 0.0, pw, h)
        try:
            self._body()
        finally:
            imgui.end()

    def _body(self) -> None:
        imgui = _imgui()
        app = self.app
        if app.error:
            imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*ERROR_RGBA))
            imgui.text_wrapped(plain(f"Reload failed (showing the last good ship): {app.error}"))
            imgui.pop_style_color()
            imgui.separator()
        if app.state.notice:
            imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*WARN_RGBA))
            imgui.text_wrapped(plain(app.state.notice))
            imgui.pop_style_color()
            if self.button("OK", "notice:ok"):
                app.state.notice = None
            imgui.separator()
        imgui.push_item_width(-110)
        try:
            self._sections()
        finally:
            imgui.pop_item_width()

    def _sections(self) -> None:
        findings = self.app.findings()
        for title, draw, default_open in (
            ("File", self._file_summary, True),
            ("Animations", self._animations, True),
            ("Timeline", self._timeline, True),
            ("State machine", self._states, True),
            ("Level of detail", self._lod, True),
            ("Display", self._display, True),
            ("Object", self._object, False),
            (f"Check ({len(findings)})###check", lambda: self._findings(findings), bool(findings)),
        ):
            if self.section(title, default_open):
                draw()

    # -- sections ---------------------------------------------------------------------------
    def _file_summary(self) -> None:
        imgui = _imgui()
        app = self.app
        s = app.summary()
        imgui.text(s.title)
        for line in s.lines:
            imgui.bullet_text(line)
        files = s.files
        if files and imgui.tree_node(f"files ({len(files)})###files"):
            for role, path in files:
                imgui.text_colored(imgui.ImVec4(*DIM_RGBA), f"{role:>5}")
                imgui.same_line()
                imgui.text_wrapped(path)
            imgui.tree_pop()
        status = app.reload_status()
        if status:
            imgui.text_colored(imgui.ImVec4(*DIM_RGBA), status)
        if self.button("Reload", "reload"):
            app.reload_now()
        imgui.same_line()
        if self.button("Screenshot (F12)", "screenshot"):
            app.screenshot()
        if app.last_screenshot:
            imgui.same_line()
            imgui.text_colored(imgui.ImVec4(*DIM_RGBA), app.last_screenshot.name)

    def _animations(self) -> None:
        imgui = _imgui()
        app = self.app
        rows = app.state.animation_rows()
        if not rows:
            imgui.text_colored(imgui.ImVec4(*DIM_RGBA), "no animations")
            return
        names = [r.name for r in rows]
        changed, value = self.select(
            "animation", "anim", app.state.current_animation or "", ["", *names], ["(rest pose)", *names]
        )
        if changed:
            app.state.select_animation(value or None)
        tflags = (
            imgui.TableFlags_.borders_inner_h.value
            | imgui.TableFlags_.row_bg.value
            | imgui.TableFlags_.sizing_fixed_fit.value
        )
        if imgui.begin_table("anims", 5, tflags):
            for head in ("name", "start", "end", "dur", "loop"):
                imgui.table_setup_column(head)
            imgui.table_headers_row()
            for r in rows:
                imgui.table_next_row()
                imgui.table_next_column()
                sel, _ = imgui.selectable(
                    f"{r.name}##row",
                    r.name == app.state.current_animation,
                    imgui.SelectableFlags_.span_all_columns.value,
                )
                if sel:
                    app.state.select_animation(r.name)
                if imgui.is_item_hovered() and r.objects:
                    imgui.set_tooltip("objects: " + ", ".join(r.objects))
                for v in (
                    f"{r.start:.4f}",
                    f"{r.end:.4f}",
                    f"{r.duration:.4f}",
                    "yes" if r.loop else "no",
                ):
                    imgui.table_next_column()
                    imgui.text(v)
            imgui.end_table()
        cur = next((r for r in rows if r.name == app.state.current_animation), None)
        if cur is not None:
            imgui.text_wrapped("objects: " + (", ".join(cur.objects) or "none"))

    def _timeline(self) -> None:
        imgui = _imgui()
        app = self.app
        st = app.state
        changed, v = self.select("clock", "clock", st.clock, list(CLOCKS), [CLOCK_LABELS[c] for c in CLOCKS])
        if changed:
            st.set_clock(v)
        t = st.timeline()
        has = t.tau is not None or st.game_clock  # a game clock steps its ticks at rest too
        for label, wid, fn in (
            ("|<", "first", st.first_frame),
            ("<K", "key:-1", lambda: st.next_key(-1)),
            ("<", "step:-1", lambda: st.step(-1)),
        ):
            if self.button(label, wid, has, "no clip is playing"):
                fn()
            imgui.same_line()
        if self.button("Pause" if t.playing else "Play", "play"):
            app.state.play_pause()
        for label, wid, fn in (
            (">", "step:+1", lambda: st.step(+1)),
            ("K>", "key:+1", lambda: st.next_key(+1)),
            (">|", "last", st.last_frame),
        ):
            imgui.same_line()
            if self.button(label, wid, has, "no clip is playing"):
                fn()
        imgui.text_wrapped(t.status)
        lo, hi = t.range
        if hi <= lo:
            hi = lo + 1e-3
        changed, v = self.slider("time", "time", t.time, lo, hi, "%.4f s")
        if changed:
            app.state.seek(v)
        self._key_markers(list(t.keys), lo, hi, t.time)
        changed, v = self.checkbox("keys of all objects", "keys_all", app.state.keys_all)
        if changed:
            app.set_display("keys_all", v)
        imgui.text(f"frame {t.time * t.fps:8.2f} at {t.fps:g} fps")
        changed, v = self.slider("speed", "speed", t.speed, 0.0, 4.0, "%.2fx")
        if changed:
            app.state.set_speed(v)
        if st.game_clock:
            self._dim_wrapped("game clock: the clip's loop flag rules, as in the game")
            return
        changed, v = self.select(
            "playback", "playback", t.mode, list(PLAYBACK_MODES), [PLAYBACK_LABELS[m] for m in PLAYBACK_MODES]
        )
        if changed:
            st.set_mode(v)
        if t.mode == "repeat":
            changed, v = self.slider_int("times", "repeat", t.repeat, 1, 10)
            if changed:
                st.set_repeat(max(1, v))
        changed, v = self.checkbox("reverse", "reverse", t.reverse)
        if changed:
            st.set_reverse(v)

    def _key_markers(self, keys, lo: float, hi: float, now: float) -> None:
        """A strip under the time slider: a tick per key of the selected object, a line for now."""
        imgui = _imgui()
        dl = imgui.get_window_draw_list()
        p = imgui.get_cursor_screen_pos()
        width = imgui.calc_item_width()
        height = 12.0
        imgui.invisible_button("##keystrip", imgui.ImVec2(max(width, 1.0), height))
        if imgui.is_item_active() and hi > lo:  # click or drag on the strip: scrub there
            mx = imgui.get_io().mouse_pos.x
            self.app.state.seek(lo + min(max((mx - p.x) / max(width, 1.0), 0.0), 1.0) * (hi - lo))
        col_bg = imgui.get_color_u32(imgui.ImVec4(0.2, 0.2, 0.25, 1.0))
        col_key = imgui.get_color_u32(imgui.ImVec4(1.0, 0.85, 0.3, 1.0))
        col_now = imgui.get_color_u32(imgui.ImVec4(0.4, 0.8, 1.0, 1.0))
        dl.add_rect_filled(p, imgui.ImVec2(p.x + width, p.y + height), col_bg)
        span = hi - lo
        for k in keys:
            if lo - 1e-6 <= k <= hi + 1e-6:
                x = p.x + (k - lo) / span * width
                dl.add_line(imgui.ImVec2(x, p.y + 1), imgui.ImVec2(x, p.y + height - 1), col_key, 2.0)
        x = p.x + (min(max(now, lo), hi) - lo) / span * width
        dl.add_line(imgui.ImVec2(x, p.y), imgui.ImVec2(x, p.y + height), col_now, 1.5)
        if imgui.is_item_hovered() and keys:
            imgui.set_tooltip(
                f"{len(keys)} key(s) of {self.app.state.selected_object or 'the selected object'}"
            )

    def _states(self) -> None:
        imgui = _imgui()
        app = self.app
        thresholds = app.state.thresholds()
        changed, v = self.slider("health", "health", app.state.health, 0.0, 1.0, "%.2f")
        if changed:
            app.state.set_health(v)
        self._threshold_marks(thresholds)
        for name, value in thresholds.items():
            below = app.state.health < value
            imgui.text_colored(
                imgui.ImVec4(*(WARN_RGBA if below else DIM_RGBA)),
                f"{name} threshold {value:.2f}" + ("  (damaged)" if below else ""),
            )
        modes = app.state.start_modes()
        if modes:
            changed, v = self.select("start", "start", app.state.start_mode, modes)
            if changed:
                app.state.set_start_mode(v)
        if app.state.start_error:
            imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*ERROR_RGBA))
            imgui.text_wrapped(plain(f"error: {app.state.start_error}"))
            imgui.pop_style_color()
        m = app.state.machine_row()
        dim = imgui.ImVec4(*DIM_RGBA)
        imgui.text_wrapped(
            f"current: {m.current or '(rest pose)'}" + ("  paused" if m.paused and m.current else "")
        )
        imgui.text_wrapped(f"cued:    {m.cued or '-'}")
        imgui.text_wrapped(f"follow-up: {m.follow_up or '(empty)'}")
        if m.clock != "smooth":
            imgui.text_colored(dim, f"game clock {m.clock} Hz, tick {m.tick}")
        kinds = app.state.kind_rows()
        if not kinds:
            imgui.text_colored(dim, "no ship")
            return
        for row in kinds:
            kind = row.kind
            imgui.push_id(kind)
            imgui.separator()
            imgui.text(f"{row.label:<8}")
            imgui.same_line()
            if self.button("Open", f"open:{kind}", row.can_open, row.open_reason):
                app.state.open_kind(kind)
            imgui.same_line()
            if self.button("Close", f"close:{kind}", row.can_close, row.close_reason):
                app.state.close_kind(kind)
            imgui.same_line()
            colour = DIM_RGBA if not row.declared else (WARN_RGBA if row.damaged else OK_RGBA)
            imgui.text_colored(imgui.ImVec4(*colour), row.status)
            imgui.push_style_color(imgui.Col_.text.value, dim)
            imgui.text_wrapped(f"{row.key}: {row.trigger}" if row.declared else f"{row.key}: not declared")
            if row.picked_name:
                what = "damaged variant" if row.damaged else "normal"
                imgui.text_wrapped(f"picked {row.picked_name} ({row.action}, {what})")
                if row.reason and imgui.is_item_hovered():
                    imgui.set_tooltip(row.reason)
            if row.note:
                imgui.text_wrapped(plain(row.note))
            imgui.pop_style_color()
            imgui.pop_id()
        other = app.other_side()
        if other:
            imgui.separator()
            imgui.text("side B")
            for line in other:
                imgui.text_colored(dim, "  ")
                imgui.same_line()
                imgui.text_wrapped(line)

    def _lod(self) -> None:
        imgui = _imgui()
        app = self.app
        st = app.state
        opts = st.lod_options()
        if len(opts) < 2:
            imgui.text_colored(imgui.ImVec4(*DIM_RGBA), "no levels")
            return
        changed, v = self.select("LOD", "lod", st.lod_mode, [o for o, _ in opts], [lab for _, lab in opts])
        if changed:
            st.set_lod(v)
        changed, v = self.slider("scale", "lod_scale", st.lod_scale, 0.05, 2.0, "%.2f")
        if changed and v > 0:
            st.set_lod_scale(v)
        for line in st.lod_lines():
            imgui.text_wrapped(plain(line))
        still = st.still_parts()
        if st.lod_table is not None and st.lod_table.n > 1:
            changed, on = self.checkbox("highlight parts left still", "lod_still", app.show_still)
            if changed:
                app.show_still = on
                st.changed()
        for sp in still:
            where = f"here it is {sp.near!r}" if sp.near else "no object of its name here"
            imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*ERROR_RGBA))
            imgui.text_wrapped(f"still: {sp.track} ({where}; moves in {', '.join(sp.animations)} at LOD 0)")
            imgui.pop_style_color()
        if not still and st.lod_drawn > 0:
            imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*OK_RGBA))
            imgui.text_wrapped("every part LOD 0 animates moves here too")
            imgui.pop_style_color()

    def _threshold_marks(self, thresholds: dict) -> None:
        if not thresholds:
            return
        imgui = _imgui()
        dl = imgui.get_window_draw_list()
        p = imgui.get_cursor_screen_pos()
        width = imgui.calc_item_width()
        imgui.dummy(imgui.ImVec2(width, 8.0))
        col = imgui.get_color_u32(imgui.ImVec4(*WARN_RGBA))
        for value in thresholds.values():
            x = p.x + min(max(value, 0.0), 1.0) * width
            dl.add_triangle_filled(
                imgui.ImVec2(x, p.y), imgui.ImVec2(x - 4, p.y + 8), imgui.ImVec2(x + 4, p.y + 8), col
            )

    def _display(self) -> None:
        imgui = _imgui()
        app = self.app
        d = app.state.display
        for i, (wid, label) in enumerate(
            (
                ("wireframe", "wireframe (W)"),
                ("normals", "normals (N)"),
                ("grid", "grid (G)"),
                ("axes", "axes"),
                ("pivots", "pivots"),
                ("curves", "curves (V)"),
            )
        ):
            if i % 2:
                imgui.same_line(imgui.get_content_region_avail().x * 0.5 + imgui.get_cursor_pos_x() * 0)
            changed, v = self.checkbox(label, wid, app.state.display_option(wid))
            if changed:
                app.set_display(wid, v)
        changed, v = self.slider_int("onion skin +-frames (O)", "ghosts", d.ghosts, 0, 8)
        if changed:
            app.set_display("ghosts", max(0, v))
        from madview.render.renderer import LIGHT_PRESETS

        presets = list(LIGHT_PRESETS)
        changed, v = self.select("light", "light", d.light, presets)
        if changed:
            app.set_display("light", v)
        changed, v = self.color("team base", "team:base", d.team_base)
        if changed:
            app.set_display("team_base", v)
        changed, v = self.color("team stripe", "team:stripe", d.team_stripe)
        if changed:
            app.set_display("team_stripe", v)
        if self.button("Frame all (F)", "frame_all"):
            app.do("frame_all")
        imgui.same_line()
        if self.button("Reset view (R)", "reset_view"):
            app.do("reset_view")

    def _object(self) -> None:
        imgui = _imgui()
        app = self.app
        names = app.state.object_names()
        if not names:
            imgui.text_colored(imgui.ImVec4(*DIM_RGBA), "no objects")
            return
        changed, v = self.select("object", "object", app.state.selected_object or "", names)
        if changed:
            app.state.select_object(v)
        mats = app.object_matrices()
        if mats is None:
            return
        local, world, animated = mats
        imgui.text_colored(
            imgui.ImVec4(*(OK_RGBA if animated else DIM_RGBA)),
            "animated by the current animation" if animated else "rest matrix (not animated now)",
        )
        for title, m in (("local", local), ("world", world)):
            imgui.text(title)
            for row in np.asarray(m, np.float64):
                imgui.text("  " + " ".join(f"{x:9.4f}" for x in row))

    def _findings(self, findings: list) -> None:
        imgui = _imgui()
        if not findings:
            imgui.text_colored(imgui.ImVec4(*OK_RGBA), "no findings")
            return
        from madview.findings import by_severity

        colours = {"error": ERROR_RGBA, "warning": WARN_RGBA}
        shown = 0
        for sev, group in by_severity(findings):  # errors first, then warnings, then info
            imgui.text_colored(imgui.ImVec4(*colours.get(sev, DIM_RGBA)), f"{sev} ({len(group)})")
            for f in group[: max(0, 200 - shown)]:
                imgui.text_colored(imgui.ImVec4(*colours.get(sev, DIM_RGBA)), f"  {sev[:4]:<4}")
                imgui.same_line()
                imgui.text_wrapped(plain(f"{getattr(f, 'code', '')}: {getattr(f, 'message', f)}"))
            shown += len(group)

    # -- curves -----------------------------------------------------------------------------
    def _curves_window(self) -> None:
        """The selected object's six channels over the clip (ImPlot), over the bottom of the scene."""
        imgui = _imgui()
        from imgui_bundle import implot

        app = self.app
        io = imgui.get_io()
        w, h = io.display_size.x, io.display_size.y
        right = w - (panel_width(w) if self.visible else 0.0)
        ch = min(300.0, h * 0.45)
        imgui.set_next_window_pos(imgui.ImVec2(0, h - ch), imgui.Cond_.always.value)
        imgui.set_next_window_size(imgui.ImVec2(right, ch), imgui.Cond_.always.value)
        flags = (
            imgui.WindowFlags_.no_move.value
            | imgui.WindowFlags_.no_resize.value
            | imgui.WindowFlags_.no_collapse.value
            | imgui.WindowFlags_.no_saved_settings.value
        )
        imgui.set_next_window_bg_alpha(0.88)
        imgui.begin("Curves##curves", None, flags)
        try:
            c = app.state.curves()
            self.seen.add("curves")
            if c is None:
                imgui.text_colored(
                    imgui.ImVec4(*DIM_RGBA),
                    f"{app.state.selected_object or 'no object'}: no track in the current clip "
                    "(select a clip and an object it moves)",
                )
                return
            pad = "   ".join(
                f"t={t:g}: " + " ".join(f"{v:.4g}" for v in vals)
                for t, vals in zip(c.padding_times, c.padding_values)
            )
            imgui.text(
                f"{c.object} in {c.animation}  ({len(c.key_times)} keys; file units, h p b in radians)"
            )
            imgui.text_colored(imgui.ImVec4(*DIM_RGBA), f"padding keys  {pad}")
            avail = imgui.get_content_region_avail()
            half = imgui.ImVec2((avail.x - 8) / 2, avail.y)
            self.curve_hover = None
            self.curve_keys = []
            for n, (title, chans) in enumerate(
                (("position x y z##cpos", (0, 1, 2)), ("rotation h p b (rad)##crot", (3, 4, 5)))
            ):
                if n:
                    imgui.same_line()
                self._curve_plot(implot, title, c, chans, half)
        finally:
            imgui.end()

    def _curve_plot(self, implot, title, c, chans, size) -> None:
        imgui = _imgui()
        from madview.ui.state import CHANNELS

        if not implot.begin_plot(title, size):
            return
        try:
            implot.setup_axes("time (s)", "", 0, implot.AxisFlags_.auto_fit.value)
            implot.setup_legend(
                implot.Location_.north_east.value,
                implot.LegendFlags_.horizontal.value | implot.LegendFlags_.outside.value,
            )
            span = max(c.end - c.start, 1e-6)
            implot.setup_axis_limits(
                implot.ImAxis_.x1.value, c.start - 0.03 * span, c.end + 0.03 * span, implot.Cond_.always.value
            )
            xs = np.ascontiguousarray(c.sample_times, np.float64)
            kx = np.ascontiguousarray(c.key_times, np.float64)
            for ch in chans:
                implot.plot_line(CHANNELS[ch], xs, np.ascontiguousarray(c.samples[:, ch], np.float64))
                col = implot.get_last_item_color()
                spec = implot.Spec(
                    marker=implot.Marker_.circle.value,
                    marker_size=4,
                    marker_fill_color=col,
                    marker_line_color=col,
                )
                # the same label: the keys share the curve's legend entry and colour
                implot.plot_scatter(
                    CHANNELS[ch], kx, np.ascontiguousarray(c.key_values[:, ch], np.float64), spec
                )
            implot.plot_inf_lines("##now", np.array([c.now], np.float64))
            for ch in chans:  # where each key dot is drawn (screen coordinates), for hover and tests
                for k in range(len(kx)):
                    p = implot.plot_to_pixels(float(kx[k]), float(c.key_values[k, ch]))
                    self.curve_keys.append((CHANNELS[ch], k, float(p.x), float(p.y)))
            if implot.is_plot_hovered() and len(kx):
                mouse = imgui.get_io().mouse_pos
                best, best_d = None, 64.0  # within 8 px
                for ch in chans:
                    for k in range(len(kx)):
                        p = implot.plot_to_pixels(float(kx[k]), float(c.key_values[k, ch]))
                        d = (p.x - mouse.x) ** 2 + (p.y - mouse.y) ** 2
                        if d < best_d:
                            best, best_d = (k, ch), d
                if best is not None:
                    k, ch = best
                    t, cc, b = c.key_tcb[k]
                    text = (
                        f"{CHANNELS[ch]} key at frame {c.key_frames[k]:g} (t {c.key_times[k]:.4f} s)\n"
                        f"value {c.key_values[k, ch]:.6g}\ntension {t:.3f}  continuity {cc:.3f}  bias {b:.3f}"
                    )
                    self.curve_hover = text
                    imgui.set_tooltip(text)
        finally:
            implot.end_plot()

    # -- overlays ---------------------------------------------------------------------------
    def _overlay_frame_time(self) -> None:
        imgui = _imgui()
        ms = self.app.stats.ema_ms
        flags = (
            imgui.WindowFlags_.no_decoration.value
            | imgui.WindowFlags_.no_inputs.value
            | imgui.WindowFlags_.always_auto_resize.value
            | imgui.WindowFlags_.no_saved_settings.value
            | imgui.WindowFlags_.no_focus_on_appearing.value
            | imgui.WindowFlags_.no_nav.value
        )
        imgui.set_next_window_pos(imgui.ImVec2(8, 8), imgui.Cond_.always.value)
        imgui.set_next_window_bg_alpha(0.45)
        imgui.begin("##frametime", None, flags)
        now = time.perf_counter()
        if self._frame_text is None or now - self._frame_text[0] >= FRAME_TEXT_INTERVAL:
            fps = 1000.0 / ms if ms > 0 and math.isfinite(ms) else 0.0
            self._frame_text = (now, f"{ms:6.2f} ms  {fps:6.1f} fps")
        imgui.text(self._frame_text[1])
        extra = self.app.state.overlay_text()
        if extra:
            imgui.text(extra)
        imgui.end()

    def _pivot_labels(self) -> None:
        """Object names beside their pivots (when pivots are shown), behind every imgui window,
        clipped to the scene left of the panel; the selected object's name in amber."""
        app = self.app
        labels = app.label_positions()
        self.labels_drawn = []
        if not labels:
            return
        imgui = _imgui()
        fw, fh = app.scene_size()
        fbw, fbh = app.window.framebuffer_size
        ww, wh = app.window.size
        sx, sy = ww / max(1, fbw), wh / max(1, fbh)  # framebuffer pixels -> screen coordinates
        dl = imgui.get_background_draw_list()
        dl.push_clip_rect(imgui.ImVec2(0, 0), imgui.ImVec2(fw * sx, fh * sy), True)
        dark = imgui.get_color_u32(imgui.ImVec4(0.05, 0.05, 0.06, 1.0))
        light = imgui.get_color_u32(imgui.ImVec4(0.92, 0.92, 0.94, 1.0))
        amber = imgui.get_color_u32(imgui.ImVec4(*WARN_RGBA))
        try:
            for name, x, y in labels:
                tx, ty = x * sx + 6.0, y * sy - 7.0
                for ox, oy in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                    dl.add_text(imgui.ImVec2(tx + ox, ty + oy), dark, name)
                dl.add_text(imgui.ImVec2(tx, ty), amber if name == app.state.selected_object else light, name)
                self.labels_drawn.append((name, tx, ty))
        finally:
            dl.pop_clip_rect()

    def _view_titles(self) -> None:
        titles = self.app.view_titles()
        if not titles:
            return
        imgui = _imgui()
        fbw, fbh = self.app.window.framebuffer_size
        ww, wh = self.app.window.size
        sx, sy = ww / max(1, fbw), wh / max(1, fbh)
        dl = imgui.get_background_draw_list()
        col = imgui.get_color_u32(imgui.ImVec4(0.92, 0.92, 0.94, 1.0))
        for x, y, text in titles:
            dl.add_text(imgui.ImVec2(x * sx, y * sy), col, text)

    def _error_banner(self, message: str) -> None:
        imgui = _imgui()
        io = imgui.get_io()
        flags = (
            imgui.WindowFlags_.no_decoration.value
            | imgui.WindowFlags_.no_inputs.value
            | imgui.WindowFlags_.always_auto_resize.value
            | imgui.WindowFlags_.no_saved_settings.value
            | imgui.WindowFlags_.no_nav.value
        )
        right = io.display_size.x - (panel_width(io.display_size.x) if self.visible else 0)
        wrap = max(160.0, min(720.0, right - 40.0))
        imgui.set_next_window_pos(
            imgui.ImVec2(8, io.display_size.y - 8), imgui.Cond_.always.value, imgui.ImVec2(0.0, 1.0)
        )
        imgui.set_next_window_bg_alpha(0.85)
        imgui.begin("##reloaderror", None, flags)
        imgui.push_style_color(imgui.Col_.text.value, imgui.ImVec4(*ERROR_RGBA))
        imgui.push_text_wrap_pos(wrap)
        imgui.text(f"reload failed (the last good ship is shown): {message}")
        imgui.pop_text_wrap_pos()
        imgui.pop_style_color()
        imgui.end()
