"""The viewer's window: glfw (GL 3.3 core) + moderngl + Dear ImGui (imgui-bundle's own backends).

Every frame is drawn into an offscreen framebuffer (:attr:`Window.target`): the scene first,
then the ImGui draw data on top; the result is blitted to the window. Screenshots read
that framebuffer, so they are the whole window (panel included) and do not depend on the
window system's default framebuffer.

Import order matters: imgui-bundle ships its own ``libglfw`` and its glfw backend must
see the same library as the ``glfw`` Python package. Importing :mod:`imgui_bundle` first
points ``glfw`` at it (``PYGLFW_LIBRARY``); :func:`_load_glfw` checks that it did.

Nothing here knows about ships, animations or file formats.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from madview.errors import RenderError

HEADLESS_HINT = "use 'madview render SHIP -o out.png' for headless images"


class NoDisplayError(RenderError):
    """No window can be opened here (no display, no GL 3.3, no glfw). One line, exit code 2."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(f"no display available ({reason}); {HEADLESS_HINT}")


def display_problem() -> str | None:
    """Why no window can be opened, judged from the environment alone (None: try it)."""
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            return "DISPLAY is not set"
    return None


_glfw = None
_glfw_errors: list[str] = []


def _load_glfw():
    """Import imgui_bundle, then glfw, so both use imgui-bundle's libglfw."""
    global _glfw
    if _glfw is not None:
        return _glfw
    try:
        import imgui_bundle  # noqa: F401  (sets PYGLFW_LIBRARY before glfw loads)

        glfw = importlib.import_module("glfw")  # after imgui_bundle, whatever isort thinks
    except Exception as e:  # missing native library, broken install
        raise NoDisplayError(f"cannot load glfw: {e}") from None
    want = os.environ.get("PYGLFW_LIBRARY")
    have = getattr(getattr(glfw, "_glfw", None), "_name", None)
    if want and have and os.path.realpath(want) != os.path.realpath(have):
        raise RenderError(
            f"glfw was imported before imgui_bundle and loaded {have}, not imgui-bundle's {want}; "
            "import madview.ui (or imgui_bundle) before glfw"
        )

    def on_error(code, description):
        if isinstance(description, bytes):
            description = description.decode("utf-8", "replace")
        _glfw_errors.append(str(description))

    glfw.set_error_callback(on_error)
    _glfw = glfw
    return glfw


def _last_glfw_error(default: str) -> str:
    return _glfw_errors[-1] if _glfw_errors else default


PLATFORMS = ("auto", "x11", "wayland", "null")
GL_APIS = ("auto", "native", "egl")


def _egl_in_use() -> bool:
    """Whether this process has already loaded libEGL (a headless EGL context, e.g.)."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            return "libEGL" in fh.read()
    except OSError:
        return False


def choose_gl_api(gl_api: str = "auto") -> str:
    """``native`` (GLX on X11) or ``egl`` for the window's context.

    ``auto``: ``$MADVIEW_GL_API`` if set, else EGL when the process already uses EGL (with
    Mesa, a GLX context after a surfaceless EGL one fails with an X error that ends the
    process), else native.
    """
    api = (gl_api or "auto").lower()
    if api == "glx":
        api = "native"
    if api == "auto":
        env = os.environ.get("MADVIEW_GL_API", "").lower()
        api = {"glx": "native"}.get(env, env) if env in ("glx", "native", "egl") else ""
        if not api:
            api = "egl" if _egl_in_use() else "native"
    if api not in GL_APIS:
        raise RenderError(f"unknown GL context API {gl_api!r}; expected one of auto, glx, egl")
    return api


class _GlfwLoader:
    """What ``moderngl.init_context(loader=...)`` needs: GL entry points of the current context."""

    def __init__(self, glfw):
        self.glfw = glfw

    def load_opengl_function(self, name: str) -> int:
        return int(self.glfw.get_proc_address(name) or 0)

    def release(self) -> None:
        pass

    def __enter__(self):
        return None

    def __exit__(self, *exc) -> None:
        pass


def _platform_hint(glfw, platform: str) -> None:
    if platform == "auto" or not hasattr(glfw, "PLATFORM"):
        return
    plat = {"x11": glfw.PLATFORM_X11, "wayland": glfw.PLATFORM_WAYLAND, "null": glfw.PLATFORM_NULL}
    if platform not in plat:
        raise RenderError(f"unknown window platform {platform!r}; expected one of {', '.join(PLATFORMS)}")
    glfw.init_hint(glfw.PLATFORM, plat[platform])


def probe_display(platform: str = "auto") -> None:
    """Raise :class:`NoDisplayError` unless glfw can talk to a display (opens no window).

    glfw stays initialised; :class:`Window` reuses that.
    """
    reason = display_problem() if platform != "null" else None
    if reason:
        raise NoDisplayError(reason)
    glfw = _load_glfw()
    _glfw_errors.clear()
    _platform_hint(glfw, platform)
    if not glfw.init():
        raise NoDisplayError(_last_glfw_error("glfw could not initialise"))


class Window:
    """A glfw window with a moderngl context, an ImGui context and an offscreen target.

    Per frame::

        win.poll()                      # input events -> callbacks
        win.new_ui_frame()              # imgui.new_frame(); build the UI after this
        win.target.use(); ...draw the scene into win.target...
        win.present()                   # imgui over the scene, blit, swap

    ``handlers`` receive input *after* ImGui has seen it: ``on_key(key, scancode, action, mods)``,
    ``on_char(codepoint)``, ``on_mouse_button(button, action, mods)``, ``on_cursor(x, y)``,
    ``on_scroll(dx, dy)``, ``on_drop(paths)``, ``on_resize(w, h)``.
    """

    def __init__(
        self,
        size: tuple[int, int] = (1280, 720),
        title: str = "madview",
        *,
        visible: bool = True,
        vsync: bool = True,
        platform: str = "auto",
        gl_api: str = "auto",
        imgui_ini: str | None = None,
    ):
        reason = display_problem() if platform != "null" else None
        if reason:
            raise NoDisplayError(reason)
        glfw = _load_glfw()
        self.glfw = glfw
        _glfw_errors.clear()
        _platform_hint(glfw, platform)
        if not glfw.init():
            raise NoDisplayError(_last_glfw_error("glfw could not initialise"))
        self._terminated = False
        try:
            glfw.default_window_hints()
            glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
            glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
            glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
            glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
            glfw.window_hint(glfw.VISIBLE, bool(visible))
            self.gl_api = choose_gl_api(gl_api)
            glfw.window_hint(
                glfw.CONTEXT_CREATION_API,
                glfw.EGL_CONTEXT_API if self.gl_api == "egl" else glfw.NATIVE_CONTEXT_API,
            )
            # the default framebuffer is only a blit target: no samples, depth or stencil
            glfw.window_hint(glfw.SAMPLES, 0)
            glfw.window_hint(glfw.DEPTH_BITS, 0)
            glfw.window_hint(glfw.STENCIL_BITS, 0)
            w, h = int(size[0]), int(size[1])
            self.handle = glfw.create_window(w, h, title, None, None)
            if not self.handle and self.gl_api == "native" and (gl_api or "auto") == "auto":
                first = _last_glfw_error("cannot create a GL 3.3 core window")
                glfw.window_hint(glfw.CONTEXT_CREATION_API, glfw.EGL_CONTEXT_API)  # e.g. an X server without GLX
                self.handle = glfw.create_window(w, h, title, None, None)
                if self.handle:
                    self.gl_api = "egl"
                else:
                    _glfw_errors.append(first)
            if not self.handle:
                raise NoDisplayError(_last_glfw_error("cannot create a GL 3.3 core window"))
            glfw.make_context_current(self.handle)
            glfw.swap_interval(1 if vsync else 0)
            import moderngl

            try:
                # entry points through glfw: works for GLX and EGL contexts alike
                moderngl.init_context(loader=_GlfwLoader(glfw))
                self.ctx = moderngl.get_context()
            except Exception as e:
                raise NoDisplayError(f"no OpenGL 3.3 context: {e}") from None
            if self.ctx.version_code < 330:
                raise NoDisplayError(f"got OpenGL {self.ctx.version_code / 100:.1f}, need 3.3 core")
            extra = self.ctx.extra if isinstance(self.ctx.extra, dict) else {}
            extra["madview_backend"] = "window"
            self.ctx.extra = extra
            self._address = ctypes.cast(self.handle, ctypes.c_void_p).value
            self._init_imgui(imgui_ini)
        except BaseException:
            self._terminate()
            raise
        self.handlers: dict[str, Callable] = {}
        self._install_callbacks()
        self.target = None
        self._target_size = (0, 0)
        self._ensure_target()
        self._ui_frame_open = False
        self.frame_index = 0

    # -- setup -----------------------------------------------------------------------------
    def _init_imgui(self, ini: str | None) -> None:
        from imgui_bundle import imgui

        self.imgui = imgui
        self.imgui_context = imgui.create_context()
        io = imgui.get_io()
        io.set_ini_filename(ini or "")  # no imgui.ini litter beside the user's ship
        # no keyboard navigation: with it, a click on the panel would make ImGui take Space and the
        # arrows (want_capture_keyboard) and the viewer's keys would stop working until the next click
        imgui.style_colors_dark()
        if not imgui.backends.glfw_init_for_opengl(self._address, False):
            raise NoDisplayError("imgui glfw backend failed to initialise")
        if not imgui.backends.opengl3_init("#version 330"):
            imgui.backends.glfw_shutdown()
            raise NoDisplayError("imgui OpenGL3 backend failed to initialise")
        self._imgui_ready = True

    def _install_callbacks(self) -> None:
        glfw, b, addr = self.glfw, self.imgui.backends, self._address

        def call(name, *args):
            fn = self.handlers.get(name)
            if fn is not None:
                fn(*args)

        def on_key(_w, key, scancode, action, mods):
            b.glfw_key_callback(addr, key, scancode, action, mods)
            call("on_key", key, scancode, action, mods)

        def on_char(_w, c):
            b.glfw_char_callback(addr, c)
            call("on_char", c)

        def on_button(_w, button, action, mods):
            b.glfw_mouse_button_callback(addr, button, action, mods)
            call("on_mouse_button", button, action, mods)

        def on_cursor(_w, x, y):
            b.glfw_cursor_pos_callback(addr, x, y)
            call("on_cursor", x, y)

        def on_scroll(_w, dx, dy):
            b.glfw_scroll_callback(addr, dx, dy)
            call("on_scroll", dx, dy)

        def on_enter(_w, entered):
            b.glfw_cursor_enter_callback(addr, entered)

        def on_focus(_w, focused):
            b.glfw_window_focus_callback(addr, focused)

        def on_drop(_w, paths):
            call("on_drop", list(paths))

        def on_fb(_w, w, h):
            call("on_resize", w, h)

        # keep references: pyglfw holds them too, but be explicit
        self._callbacks = (
            on_key,
            on_char,
            on_button,
            on_cursor,
            on_scroll,
            on_enter,
            on_focus,
            on_drop,
            on_fb,
        )
        h = self.handle
        glfw.set_key_callback(h, on_key)
        glfw.set_char_callback(h, on_char)
        glfw.set_mouse_button_callback(h, on_button)
        glfw.set_cursor_pos_callback(h, on_cursor)
        glfw.set_scroll_callback(h, on_scroll)
        glfw.set_cursor_enter_callback(h, on_enter)
        glfw.set_window_focus_callback(h, on_focus)
        glfw.set_drop_callback(h, on_drop)
        glfw.set_framebuffer_size_callback(h, on_fb)

    def _ensure_target(self) -> None:
        size = self.framebuffer_size
        size = (max(1, size[0]), max(1, size[1]))
        if self.target is not None and size == self._target_size:
            return
        if self.target is not None:
            for att in self.target.color_attachments:
                att.release()
            self.target.release()
        # colour only: the scene is drawn elsewhere (the renderer's own framebuffer) and
        # copied in; a depth attachment here would make every blit to the window copy depth too
        self.target = self.ctx.framebuffer(color_attachments=[self.ctx.texture(size, 4)])
        self._target_size = size

    # -- properties --------------------------------------------------------------------------
    @property
    def framebuffer_size(self) -> tuple[int, int]:
        w, h = self.glfw.get_framebuffer_size(self.handle)
        return int(w), int(h)

    @property
    def size(self) -> tuple[int, int]:
        """Window size in screen coordinates (mouse positions use these)."""
        w, h = self.glfw.get_window_size(self.handle)
        return int(w), int(h)

    @property
    def should_close(self) -> bool:
        return bool(self.glfw.window_should_close(self.handle))

    def request_close(self) -> None:
        self.glfw.set_window_should_close(self.handle, True)

    def set_title(self, title: str) -> None:
        self.glfw.set_window_title(self.handle, title)

    @property
    def want_capture_mouse(self) -> bool:
        return bool(self.imgui.get_io().want_capture_mouse)

    @property
    def want_capture_keyboard(self) -> bool:
        return bool(self.imgui.get_io().want_capture_keyboard)

    @staticmethod
    def time() -> float:
        return time.perf_counter()

    # -- frame -----------------------------------------------------------------------------
    def poll(self) -> None:
        self.glfw.poll_events()

    def new_ui_frame(self) -> None:
        """Start an ImGui frame (and resize the target to the window if needed)."""
        self._ensure_target()
        b = self.imgui.backends
        b.opengl3_new_frame()
        b.glfw_new_frame()
        self.imgui.new_frame()
        self._ui_frame_open = True

    def render_ui(self) -> None:
        """Draw the ImGui frame into the target (over whatever the scene drew)."""
        if not self._ui_frame_open:
            return
        self.imgui.render()
        self._ui_frame_open = False
        self.target.use()
        self.imgui.backends.opengl3_render_draw_data(self.imgui.get_draw_data())

    def present(self) -> None:
        """Finish the frame: UI over the scene in the target, blit to the window, swap."""
        self.render_ui()
        self._blit_to_screen()
        self.glfw.swap_buffers(self.handle)
        self.frame_index += 1

    def _blit_to_screen(self) -> None:
        # glBlitFramebuffer of a colour-only framebuffer: the cheapest path on Mesa
        # (a textured quad costs several times more on llvmpipe)
        self.ctx.copy_framebuffer(self.ctx.screen, self.target)

    # -- capture ---------------------------------------------------------------------------
    def read_image(self, alpha: bool = False) -> np.ndarray:
        """The last finished frame (scene + UI) as uint8 (h, w, 3|4), top row first."""
        comps = 4 if alpha else 3
        w, h = self._target_size
        data = self.target.read(components=comps, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(h, w, comps)[::-1].copy()

    def save_png(self, path: str | os.PathLike, image: np.ndarray | None = None) -> Path:
        from PIL import Image

        path = Path(path)
        if path.parent and not path.parent.exists():
            path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(self.read_image() if image is None else image).save(path)
        return path

    # -- teardown --------------------------------------------------------------------------
    def close(self) -> None:
        if getattr(self, "_terminated", True):
            return
        if getattr(self, "target", None) is not None:
            try:
                self.target.release()
            except Exception:
                pass
            self.target = None
        self._terminate()

    def _terminate(self) -> None:
        if getattr(self, "_terminated", True):
            return
        self._terminated = True
        if getattr(self, "_imgui_ready", False):
            try:
                self.imgui.backends.opengl3_shutdown()
                self.imgui.backends.glfw_shutdown()
                self.imgui.destroy_context(self.imgui_context)
            except Exception:
                pass
            self._imgui_ready = False
        if getattr(self, "ctx", None) is not None:
            try:
                self.ctx.release()
            except Exception:
                pass
        if getattr(self, "handle", None):
            self.glfw.destroy_window(self.handle)
            self.handle = None
        self.glfw.terminate()

    def __enter__(self) -> Window:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
