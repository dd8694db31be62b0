"""The viewer's window: glfw (GL 3.3 core) + moderngl + Dear ImGui (imgui-bundle's own backends).

Every frame is drawn into an offscreen framebuffer (:attr:`Window.target`): the scene first,
then the ImGui draw data on top; the result is blitted to the window. Screenshots read
that framebuffer, so they are the whole window (panel included) and do not depend on the
window system's default framebuffer.

Where the driver lets it (Mesa's ``GL_MESA_framebuffer_flip_y``; see
:attr:`Window.window_layout`), the target is stored the way the window's own buffer is: BGRA texels, top row first. The blit to the window is then a
plain copy (Mesa's ``resource_copy_region``, ~0.25 ms at 1280x720 on llvmpipe) instead of a
textured-quad draw that flips the rows and swaps red and blue (~1.7 ms). GL sees the same
picture either way: drawing, scissors, ``glReadPixels`` and blits are flipped by the driver,
so screenshots keep their orientation and colours (but see :attr:`Window.window_layout` on
rounding). Only sampling the target's texture would see it upside down;
nothing does, and every framebuffer over that texture must come from
:meth:`Window.target_framebuffer` so that it is stored the same way.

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
from typing import TYPE_CHECKING

import numpy as np

from madview.errors import RenderError

if TYPE_CHECKING:
    import moderngl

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
    """Whether this process has already loaded libEGL (a headless EGL context, e.g.): read from
    Linux's ``/proc/self/maps`` (EGL is a Linux backend; elsewhere False)."""
    if not sys.platform.startswith("linux"):
        return False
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


def context_hints(glfw, gl_api: str) -> list[tuple[int, int]]:
    """The glfw window hints for the viewer's OpenGL 3.3 core context, ``gl_api`` ``native`` or ``egl``.

    Forward-compatible on every system: macOS makes a 3.2+ core context only when it is
    forward-compatible, and a core 3.3 context elsewhere loses nothing by it."""
    return [
        (glfw.CONTEXT_VERSION_MAJOR, 3),
        (glfw.CONTEXT_VERSION_MINOR, 3),
        (glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE),
        (glfw.OPENGL_FORWARD_COMPAT, True),
        (glfw.CONTEXT_CREATION_API, glfw.EGL_CONTEXT_API if gl_api == "egl" else glfw.NATIVE_CONTEXT_API),
    ]


def egl_fallback() -> bool:
    """Whether a window whose native (GLX) context fails is tried again with EGL: an X server
    without GLX is a Linux/BSD case; Windows (WGL) and macOS (CGL) have no EGL to fall back on."""
    return sys.platform not in ("win32", "cygwin", "darwin")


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


_GL_TEXTURE_2D = 0x0DE1
_GL_TEXTURE0 = 0x84C0
_GL_ACTIVE_TEXTURE = 0x84E0
_GL_TEXTURE_BINDING_2D = 0x8069
_GL_RGBA = 0x1908
_GL_BGRA = 0x80E1
_GL_UNSIGNED_BYTE = 0x1401
_GL_FRAMEBUFFER = 0x8D40
_GL_READ_FRAMEBUFFER = 0x8CA8
_GL_DRAW_FRAMEBUFFER = 0x8CA9
_GL_READ_FRAMEBUFFER_BINDING = 0x8CAA
_GL_DRAW_FRAMEBUFFER_BINDING = 0x8CA6
_GL_FRAMEBUFFER_FLIP_Y_MESA = 0x8BBB
_GL_COLOR_BUFFER_BIT = 0x4000
_GL_NEAREST = 0x2600


def set_uniform(prog: moderngl.Program, name: str, value: float) -> None:
    """``prog[name].value = value`` for a uniform (``prog[name]`` may be any kind of member)."""
    import moderngl

    member = prog[name]
    if not isinstance(member, moderngl.Uniform):
        raise RenderError(f"the shader's {name!r} is not a uniform")
    member.value = value


def _release_framebuffer(fbo: moderngl.Framebuffer) -> None:
    for att in fbo.color_attachments:
        att.release()
    fbo.release()


_UI_VS = """
#version 330
in vec2 in_pos;
out vec2 uv;
void main() { uv = in_pos * 0.5 + 0.5; gl_Position = vec4(in_pos, 0.0, 1.0); }
"""
_UI_FS = """
#version 330
uniform sampler2D ui;
uniform float flip;  // 1: the layer's texels are stored top row first
in vec2 uv;
out vec4 color;
void main() { color = texture(ui, vec2(uv.x, mix(uv.y, 1.0 - uv.y, flip))); }
"""
_DRAW_VERT = np.dtype([("pos", "<f4", (2,)), ("uv", "<f4", (2,)), ("col", "<u4")])  # ImDrawVert, 20 B


def _draw_data_signature(dd) -> tuple[int, list]:
    """(a hash of the ImGui draw data's vertices and commands, the pixel rectangles they cover)."""
    import zlib

    crc = 0
    rects = []
    sx, sy = dd.framebuffer_scale.x, dd.framebuffer_scale.y
    ox, oy = dd.display_pos.x, dd.display_pos.y
    for dl in dd.cmd_lists:
        vb = dl.vtx_buffer
        n = vb.size()
        if n == 0:
            continue
        raw = ctypes.string_at(vb.data_address(), n * _DRAW_VERT.itemsize)
        crc = zlib.crc32(raw, crc)
        cmds = []
        for cmd in dl.cmd_buffer:
            r = cmd.clip_rect
            cmds.append((cmd.elem_count, cmd.idx_offset, cmd.vtx_offset, r.x, r.y, r.z, r.w))
        crc = zlib.crc32(repr(cmds).encode(), crc)
        pos = np.frombuffer(raw, _DRAW_VERT)["pos"]
        lo, hi = pos.min(axis=0), pos.max(axis=0)
        rects.append(
            (
                float((lo[0] - ox) * sx) - 1,
                float((lo[1] - oy) * sy) - 1,
                float((hi[0] - ox) * sx) + 1,
                float((hi[1] - oy) * sy) + 1,
            )
        )
    return crc, rects


class _WindowLayout:
    """Stores a texture and its framebuffers the way Mesa stores a window's buffer (see the module doc).

    Why: Mesa keeps a window's buffer top row first and in BGRA order, a texture bottom row
    first and (for ``GL_RGBA8``) in RGBA order. ``glBlitFramebuffer`` between the two must flip
    and swizzle, which Mesa does by drawing a textured quad (on llvmpipe ~1.7 ms at 1280x720);
    with both alike it is ``resource_copy_region``, a memcpy (~0.25 ms). An unsized ``GL_RGBA``
    image specified from ``GL_BGRA``/``GL_UNSIGNED_BYTE`` data gets Mesa's BGRA8 format (a sized
    ``GL_RGBA8`` does not), and ``GL_FRAMEBUFFER_FLIP_Y_MESA`` makes a framebuffer top row first.
    """

    def __init__(self, glfw):
        u, i = ctypes.c_uint, ctypes.c_int

        def fn(name, *args):
            addr = glfw.get_proc_address(name)
            if not addr:
                raise RenderError(f"no {name}")
            return ctypes.CFUNCTYPE(None, *args)(addr)

        self._active_texture = fn("glActiveTexture", u)
        self._bind_texture = fn("glBindTexture", u, u)
        self._tex_image_2d = fn("glTexImage2D", u, i, i, i, i, i, u, u, ctypes.c_void_p)
        self._bind_framebuffer = fn("glBindFramebuffer", u, u)
        self._blit_framebuffer = fn("glBlitFramebuffer", i, i, i, i, i, i, i, i, u, u)
        self._framebuffer_parameteri = fn("glFramebufferParameteri", u, u, i)
        self._get_integerv = fn("glGetIntegerv", u, ctypes.POINTER(i))

    def _get(self, pname: int) -> int:
        v = ctypes.c_int(0)
        self._get_integerv(pname, ctypes.byref(v))
        return v.value

    def respecify_as_bgra(self, texture) -> None:
        """Re-specify a moderngl RGBA8 texture's image as Mesa's BGRA8 (contents undefined)."""
        unit = self._get(_GL_ACTIVE_TEXTURE)
        self._active_texture(_GL_TEXTURE0)
        bound = self._get(_GL_TEXTURE_BINDING_2D)
        w, h = texture.size
        self._bind_texture(_GL_TEXTURE_2D, texture.glo)
        self._tex_image_2d(_GL_TEXTURE_2D, 0, _GL_RGBA, w, h, 0, _GL_BGRA, _GL_UNSIGNED_BYTE, None)
        self._bind_texture(_GL_TEXTURE_2D, bound)
        self._active_texture(unit)

    def blit(self, src, dst, rects, height: int) -> None:
        """Copy pixel rectangles (x0, y0, x1, y1; top-left origin) from framebuffer ``src`` to the
        same place in ``dst`` (both ``height`` pixels tall; GL coordinates, the driver flips)."""
        draw, read = self._get(_GL_DRAW_FRAMEBUFFER_BINDING), self._get(_GL_READ_FRAMEBUFFER_BINDING)
        self._bind_framebuffer(_GL_READ_FRAMEBUFFER, src.glo)
        self._bind_framebuffer(_GL_DRAW_FRAMEBUFFER, dst.glo)
        for x0, y0, x1, y1 in rects:
            gy0, gy1 = height - y1, height - y0
            self._blit_framebuffer(x0, gy0, x1, gy1, x0, gy0, x1, gy1, _GL_COLOR_BUFFER_BIT, _GL_NEAREST)
        self._bind_framebuffer(_GL_DRAW_FRAMEBUFFER, draw)
        self._bind_framebuffer(_GL_READ_FRAMEBUFFER, read)

    def flip(self, framebuffer) -> None:
        """Make a framebuffer store rows top first (GL coordinates are unchanged)."""
        draw, read = self._get(_GL_DRAW_FRAMEBUFFER_BINDING), self._get(_GL_READ_FRAMEBUFFER_BINDING)
        self._bind_framebuffer(_GL_FRAMEBUFFER, framebuffer.glo)
        self._framebuffer_parameteri(_GL_FRAMEBUFFER, _GL_FRAMEBUFFER_FLIP_Y_MESA, 1)
        self._bind_framebuffer(_GL_DRAW_FRAMEBUFFER, draw)
        self._bind_framebuffer(_GL_READ_FRAMEBUFFER, read)


def _platform_hint(glfw, platform: str) -> None:
    if platform == "auto" or not hasattr(glfw, "PLATFORM"):
        return
    plat = {"x11": glfw.PLATFORM_X11, "wayland": glfw.PLATFORM_WAYLAND, "null": glfw.PLATFORM_NULL}
    if platform not in plat:
        raise RenderError(f"unknown window platform {platform!r}; expected one of {', '.join(PLATFORMS)}")
    glfw.init_hint(glfw.PLATFORM, plat[platform])


#: seconds slept before each further try of glfw.init when X refused the connection: under Xvfb a
#: window closed and another opened at once is sometimes refused once (bench_viewer --ui met it in
#: about one App in ten; a connection made right after succeeds)
INIT_RETRIES = (0.1, 0.3)


def _init_glfw(glfw, platform: str) -> None:
    """glfw.init(), tried again after :data:`INIT_RETRIES` when X refused to open the display;
    :class:`NoDisplayError` with glfw's own reason when it still fails."""
    for wait in (*INIT_RETRIES, None):
        _glfw_errors.clear()
        _platform_hint(glfw, platform)
        if glfw.init():
            return
        reason = _last_glfw_error("glfw could not initialise")
        if wait is None or "open display" not in reason:
            raise NoDisplayError(reason)
        time.sleep(wait)


def probe_display(platform: str = "auto") -> None:
    """Raise :class:`NoDisplayError` unless glfw can talk to a display (opens no window).

    glfw stays initialised; :class:`Window` reuses that.
    """
    reason = display_problem() if platform != "null" else None
    if reason:
        raise NoDisplayError(reason)
    _init_glfw(_load_glfw(), platform)


class Window:
    """A glfw window with a moderngl context, an ImGui context and an offscreen target.

    Per frame::

        win.poll()                      # input events -> callbacks
        win.new_ui_frame()              # imgui.new_frame(); build the UI after this
        win.target.use(); ...draw the scene into win.target...
        win.present()                   # imgui over the scene, blit, swap

    (``win.keep_ui_frame()`` instead of ``new_ui_frame`` shows the cached UI layer unchanged.)

    ``handlers`` receive input *after* ImGui has seen it: ``on_key(key, scancode, action, mods)``,
    ``on_char(codepoint)``, ``on_mouse_button(button, action, mods)``, ``on_cursor(x, y)``,
    ``on_scroll(dx, dy)``, ``on_drop(paths)``, ``on_resize(w, h)``.
    """

    _sizes: tuple[tuple[int, int], tuple[int, int]] | None = None  # (framebuffer, window) until the next poll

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
        _init_glfw(glfw, platform)
        self._terminated = False
        try:
            glfw.default_window_hints()
            glfw.window_hint(glfw.VISIBLE, bool(visible))
            self.gl_api = choose_gl_api(gl_api)
            for hint, value in context_hints(glfw, self.gl_api):
                glfw.window_hint(hint, value)
            # the default framebuffer is only a blit target: no samples, depth or stencil
            glfw.window_hint(glfw.SAMPLES, 0)
            glfw.window_hint(glfw.DEPTH_BITS, 0)
            glfw.window_hint(glfw.STENCIL_BITS, 0)
            w, h = int(size[0]), int(size[1])
            self.handle = glfw.create_window(w, h, title, None, None)
            if (
                not self.handle
                and self.gl_api == "native"
                and (gl_api or "auto") == "auto"
                and egl_fallback()
            ):
                first = _last_glfw_error("cannot create a GL 3.3 core window")
                glfw.window_hint(
                    glfw.CONTEXT_CREATION_API, glfw.EGL_CONTEXT_API
                )  # e.g. an X server without GLX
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
            address = ctypes.cast(self.handle, ctypes.c_void_p).value
            assert address is not None  # the handle is not NULL: checked above
            self._address: int = address
            self._init_imgui(imgui_ini)
        except BaseException:
            self._terminate()
            raise
        self.handlers: dict[str, Callable] = {}
        self.input_serial = 0  # bumped by every input event (the UI may look different after one)
        self._install_callbacks()
        #: store the target like the window's buffer, so the blit is a copy (module doc): 1.2x
        #: the frame rate on llvmpipe. A scene drawn
        #: straight into a top-row-first target is rasterised mirrored in memory, and llvmpipe
        #: then rounds a few hundred of a 1280x720 frame's pixels differently (mostly by 1/255)
        #: from the same scene drawn offscreen: invisible, and far inside the image tolerance.
        self.window_layout = False
        self._layout: _WindowLayout | None = None
        if "GL_MESA_framebuffer_flip_y" in self.ctx.extensions:
            try:
                self._layout = _WindowLayout(glfw)
            except RenderError:
                self._layout = None
            self.window_layout = self._layout is not None
        self.target: moderngl.Framebuffer = self._new_target()
        self._ui_frame_open = False
        self.frame_index = 0
        #: rasterise the UI into a layer only when it changed, composite the layer each frame
        self.ui_cache = True
        self.ui_draws = 0  # frames whose UI was rasterised (not composited from the layer)
        self._ui_layer: moderngl.Framebuffer | None = None
        self._ui_texture: moderngl.Texture | None = None  # the layer's colour
        self._ui_layer_layout = False
        self._ui_key: int | None = None
        self._ui_rects: list[tuple[float, float, float, float]] = []
        self._ui_prog: moderngl.Program | None = None
        self._ui_quads: tuple[moderngl.Buffer, moderngl.VertexArray] | None = None
        #: pixel rectangles (top-left origin) the UI covers with opaque pixels (the panel): the
        #: cached layer is copied there (a blit) instead of blended
        self.ui_opaque: list[tuple[int, int, int, int]] = []
        self._gl: _WindowLayout | None
        try:
            self._gl = self._layout or _WindowLayout(glfw)
        except RenderError:
            self._gl = None

    # -- setup -----------------------------------------------------------------------------
    def _init_imgui(self, ini: str | None) -> None:
        from imgui_bundle import imgui

        self.imgui = imgui
        self.imgui_context = imgui.create_context()
        from imgui_bundle import implot

        self.implot = implot
        self.implot_context = implot.create_context()  # the curves panel's plots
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
            self.input_serial += 1
            b.glfw_key_callback(addr, key, scancode, action, mods)
            call("on_key", key, scancode, action, mods)

        def on_char(_w, c):
            self.input_serial += 1
            b.glfw_char_callback(addr, c)
            call("on_char", c)

        def on_button(_w, button, action, mods):
            self.input_serial += 1
            b.glfw_mouse_button_callback(addr, button, action, mods)
            call("on_mouse_button", button, action, mods)

        def on_cursor(_w, x, y):
            self.input_serial += 1
            b.glfw_cursor_pos_callback(addr, x, y)
            call("on_cursor", x, y)

        def on_scroll(_w, dx, dy):
            self.input_serial += 1
            b.glfw_scroll_callback(addr, dx, dy)
            call("on_scroll", dx, dy)

        def on_enter(_w, entered):
            self.input_serial += 1
            b.glfw_cursor_enter_callback(addr, entered)

        def on_focus(_w, focused):
            self.input_serial += 1
            b.glfw_window_focus_callback(addr, focused)

        def on_drop(_w, paths):
            call("on_drop", list(paths))

        def on_fb(_w, w, h):
            self._sizes = None
            self.input_serial += 1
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

    def _target_wanted(self) -> tuple[tuple[int, int], _WindowLayout | None]:
        """The target's size (the window's framebuffer) and layout (None: GL's own)."""
        size = self.framebuffer_size
        return (max(1, size[0]), max(1, size[1])), self._layout if self.window_layout else None

    def _new_target(self) -> moderngl.Framebuffer:
        size, layout = self._target_wanted()
        self._target_size, self._target_layout = size, layout is not None
        # colour only: the scene is drawn elsewhere (the renderer's own framebuffer) and
        # copied in; a depth attachment here would make every blit to the window copy depth too
        return self._colour_framebuffer(size, layout)[0]

    def _colour_framebuffer(
        self, size: tuple[int, int], layout: _WindowLayout | None
    ) -> tuple[moderngl.Framebuffer, moderngl.Texture]:
        """A framebuffer over a new RGBA texture, and the texture; stored as ``layout`` says."""
        texture = self.ctx.texture(size, 4)
        if layout is not None:
            layout.respecify_as_bgra(texture)
        fbo = self.ctx.framebuffer(color_attachments=[texture])
        if layout is not None:
            layout.flip(fbo)
        return fbo, texture

    def _ensure_target(self) -> None:
        size, layout = self._target_wanted()
        if size == self._target_size and (layout is not None) == self._target_layout:
            return
        _release_framebuffer(self.target)
        self.target = self._new_target()

    def target_framebuffer(self, depth_attachment=None) -> moderngl.Framebuffer:
        """A new framebuffer over the target's colour texture (a depth buffer of the caller's,
        say), stored the way the target is: draw into the target through no other."""
        fbo = self.ctx.framebuffer(self.target.color_attachments, depth_attachment)
        if self._target_layout and self._layout is not None:
            self._layout.flip(fbo)
        return fbo

    # -- properties --------------------------------------------------------------------------
    @property
    def framebuffer_size(self) -> tuple[int, int]:
        """The window's framebuffer in pixels (asked of the display once per :meth:`poll`: on X
        each question is a round trip to the server)."""
        if self._sizes is None:
            self._sizes = self._query_sizes()
        return self._sizes[0]

    @property
    def size(self) -> tuple[int, int]:
        """Window size in screen coordinates (mouse positions use these)."""
        if self._sizes is None:
            self._sizes = self._query_sizes()
        return self._sizes[1]

    def _query_sizes(self) -> tuple[tuple[int, int], tuple[int, int]]:
        fw, fh = self.glfw.get_framebuffer_size(self.handle)
        w, h = self.glfw.get_window_size(self.handle)
        return (int(fw), int(fh)), (int(w), int(h))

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
        self._sizes = None  # a resize arrives while events are polled
        self.glfw.poll_events()
        self._sizes = None

    def new_ui_frame(self) -> None:
        """Start an ImGui frame (and resize the target to the window if needed)."""
        self._ensure_target()
        b = self.imgui.backends
        b.opengl3_new_frame()
        b.glfw_new_frame()
        self.imgui.new_frame()
        self._ui_frame_open = True

    def keep_ui_frame(self) -> None:
        """A frame without an ImGui frame: :meth:`present` shows the cached UI layer as it is
        (with :attr:`ui_cache`; resizes the target to the window if needed)."""
        self._ensure_target()
        if self._ui_layer is not None and self._ui_layer.size != self._target_size:
            self._ui_key = None  # the layer no longer matches the window: nothing to show

    def render_ui(self, refresh: bool = True) -> None:
        """Draw the ImGui frame over whatever the scene drew in the target.

        With :attr:`ui_cache` (the default; the tests and benchmarks turn it off) the UI is
        rasterised into a layer of its own only when its draw data differ from the layer's
        (vertices, draw commands) and ``refresh`` allows it, and the layer is composited
        (premultiplied "over", only the rectangles the UI covers) every frame: on a software
        rasteriser the ImGui pass is the dearest part of a frame and most frames repeat it.
        """
        if not self._ui_frame_open:
            if self.ui_cache and self._ui_layer is not None and self._ui_key is not None:
                self._composite_ui(self._ui_rects)  # no ImGui frame this time: the layer as it was
            return
        imgui = self.imgui
        imgui.render()
        self._ui_frame_open = False
        dd = imgui.get_draw_data()
        if not self.ui_cache:
            self.target.use()
            imgui.backends.opengl3_render_draw_data(dd)
            return
        key, rects = _draw_data_signature(dd)
        pending = any(t.status != imgui.ImTextureStatus.ok for t in dd.textures)
        layer = self._ensure_ui_layer()
        if key != self._ui_key and (refresh or self._ui_key is None) or pending:
            layer.use()
            self.ctx.viewport = (0, 0, *layer.size)
            self.ctx.clear(0.0, 0.0, 0.0, 0.0)
            imgui.backends.opengl3_render_draw_data(dd)
            self._ui_key, self._ui_rects = key, rects
            self.ui_draws += 1
        self._composite_ui(self._ui_rects)

    def _ensure_ui_layer(self) -> moderngl.Framebuffer:
        size = self._target_size
        layout = self._target_layout
        if self._ui_layer is not None and self._ui_layer.size == size and self._ui_layer_layout == layout:
            return self._ui_layer
        if self._ui_layer is not None:
            _release_framebuffer(self._ui_layer)
        # stored as the target is (window layout: BGRA, top row first), so copying the panel's
        # rectangle into the target is a plain copy; sampling it then reads rows flipped
        self._ui_layer, self._ui_texture = self._colour_framebuffer(size, self._layout if layout else None)
        self._ui_layer_layout = layout
        self._ui_key = None
        return self._ui_layer

    def _composite_ui(self, rects) -> None:
        """The UI layer over the target, premultiplied "over", within ``rects`` (pixels, y down);
        a rectangle inside one of :attr:`ui_opaque` (the panel) is copied, not blended."""
        layer, texture = self._ui_layer, self._ui_texture
        if not rects or layer is None or texture is None:
            return
        w, h = self._target_size
        opaque = [tuple(int(round(v)) for v in r) for r in self.ui_opaque] if self._gl is not None else []
        if opaque and self._gl is not None:

            def inside(r):
                return any(
                    r[0] >= o[0] - 2 and r[1] >= o[1] - 2 and r[2] <= o[2] + 2 and r[3] <= o[3] + 2
                    for o in opaque
                )

            rects = [
                (max(0.0, r[0]), max(0.0, r[1]), min(float(w), r[2]), min(float(h), r[3])) for r in rects
            ]
            rects = [r for r in rects if not inside(r)]
            self._gl.blit(layer, self.target, opaque, h)
            if not rects:
                return
        quads = []
        for x0, y0, x1, y1 in rects:
            x0, x1 = max(0.0, x0), min(float(w), x1)
            y0, y1 = max(0.0, y0), min(float(h), y1)
            if x1 <= x0 or y1 <= y0:
                continue
            # pixel rect (y down) -> GL clip space (y up)
            a, b = 2 * x0 / w - 1, 2 * x1 / w - 1
            c, d = 1 - 2 * y1 / h, 1 - 2 * y0 / h
            quads += [a, c, b, c, b, d, a, c, b, d, a, d]
        if not quads:
            return
        ctx = self.ctx
        if self._ui_prog is None:
            self._ui_prog = ctx.program(vertex_shader=_UI_VS, fragment_shader=_UI_FS)
        prog = self._ui_prog
        data = np.asarray(quads, np.float32).tobytes()
        if self._ui_quads is None or self._ui_quads[0].size < len(data):
            if self._ui_quads is not None:
                self._ui_quads[1].release()
                self._ui_quads[0].release()
            vbo = ctx.buffer(reserve=max(len(data), 4096), dynamic=True)
            self._ui_quads = (vbo, ctx.vertex_array(prog, [(vbo, "2f", "in_pos")]))
        vbo, vao = self._ui_quads
        vbo.write(data)
        self.target.use()
        ctx.viewport = (0, 0, w, h)
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        texture.use(0)
        set_uniform(prog, "ui", 0)
        set_uniform(prog, "flip", 1.0 if self._ui_layer_layout else 0.0)
        vao.render(vertices=len(quads) // 2)
        ctx.disable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA

    def present(self, refresh_ui: bool = True) -> None:
        """Finish the frame: UI over the scene in the target, blit to the window, swap.
        ``refresh_ui`` False: a changed UI may wait (the cached layer is shown; see render_ui)."""
        self.render_ui(refresh_ui)
        self._blit_to_screen()
        self.glfw.swap_buffers(self.handle)
        self.frame_index += 1

    def _blit_to_screen(self) -> None:
        # glBlitFramebuffer of a colour-only framebuffer, same size, GL_NEAREST. Mesa draws a
        # textured quad for it (rows flipped: a texture is bottom row first, the window's buffer
        # top row first; R and B swapped: RGBA8 vs the X visual's BGRA8; ~1.7 ms at 1280x720 on
        # llvmpipe) unless the target is stored like the window's buffer (window_layout): then
        # it is a memcpy (~0.25 ms)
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
            del self.target
        for obj in (
            *reversed(getattr(self, "_ui_quads", None) or ()),  # vao, vbo
            getattr(self, "_ui_prog", None),
            getattr(self, "_ui_layer", None),
        ):
            if obj is not None:
                try:
                    obj.release()
                except Exception:
                    pass
        self._terminate()

    def _terminate(self) -> None:
        if getattr(self, "_terminated", True):
            return
        self._terminated = True
        if getattr(self, "_imgui_ready", False):
            try:
                self.imgui.backends.opengl3_shutdown()
                self.imgui.backends.glfw_shutdown()
                self.implot.destroy_context(self.implot_context)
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
