"""OpenGL contexts for madview: headless EGL, OSMesa or standalone, or a window's own.

One strategy class per backend (in the manner of pyrender's ``platforms/``)::

    ctx = create_context("auto")        # Linux: EGL, else OSMesa; Windows, macOS: standalone
    ctx = create_context("egl")         # surfaceless EGL (Mesa llvmpipe on a GPU-less box; Linux)
    ctx = create_context("osmesa")      # libOSMesa core 3.3+ context via moderngl.init_context(loader=...)
    ctx = create_context("standalone")  # moderngl's own hidden context: WGL, CGL (GLX on Linux)
    ctx = create_context("window")      # the GL context current on this thread (a glfw window)
    ctx = create_context(existing_ctx)  # a moderngl.Context is returned unchanged

Every backend gives a ``moderngl.Context`` of at least OpenGL 3.3 core. EGL and OSMesa are
Linux's (libraries found by their ``.so`` names); on Windows and macOS, which have neither,
``auto`` is the standalone context. A missing library or driver is reported as one
:class:`~madview.errors.RenderError` line that names what to install on that system.

Note: OSMesa drives Mesa's GL dispatch directly (not through libglvnd), so GL calls do not
switch reliably between a live OSMesa context and a live EGL (or window) context in one
process: :func:`create_context` refuses to make one while the other kind is alive
(:class:`RenderError`); release the first, or use another process (the test suite runs its
OSMesa checks in a subprocess).
"""

from __future__ import annotations

import ctypes
import os
import sys
import threading
import weakref
from pathlib import Path
from typing import TYPE_CHECKING, Any

from madview.errors import RenderError

if TYPE_CHECKING:  # moderngl is imported where a context is made: `--backend`'s choices come from here
    import moderngl

#: what ``--backend`` offers a headless command (``render``, ``snapshot``; SPEC files)
HEADLESS_BACKENDS = ("auto", "egl", "osmesa", "standalone")
BACKENDS = (*HEADLESS_BACKENDS, "window")
GL_REQUIRE = 330

__all__ = [
    "BACKENDS",
    "HEADLESS_BACKENDS",
    "ContextStrategy",
    "EGLStrategy",
    "OSMesaStrategy",
    "StandaloneStrategy",
    "WindowStrategy",
    "backend_name",
    "create_context",
    "preload",
    "strategy_for",
]


def _unix_libraries() -> bool:
    """Whether EGL and OSMesa can exist here: shared libraries found by their ``.so`` names
    (Linux, the BSDs); Windows and macOS have neither."""
    return sys.platform not in ("win32", "cygwin", "darwin")


def auto_order() -> tuple[str, ...]:
    """The backends ``auto`` tries, in order, on this system."""
    return ("egl", "osmesa") if _unix_libraries() else ("standalone",)


def _linux_only(backend: str) -> None:
    if not _unix_libraries():
        raise RenderError(
            f"{backend} backend: only on Linux (it loads {backend}'s .so libraries); "
            "here use --backend standalone (or auto)"
        )


def _find_lib(names: tuple[str, ...], short: str) -> str | None:
    """First of ``names`` that dlopen accepts, else what ``find_library(short)`` finds."""
    for name in names:
        try:
            ctypes.CDLL(name)
            return name
        except OSError:
            continue
    from ctypes.util import find_library  # only when no name above loads (it imports subprocess)

    found = find_library(short)
    if found:
        try:
            ctypes.CDLL(found)
            return found
        except OSError:
            return None
    return None


_LIVE: list[tuple[str, weakref.ref[Any]]] = []  # contexts this process made: (backend, ref)


def _tag(ctx: moderngl.Context, backend: str) -> moderngl.Context:
    # moderngl.Context has an ``extra`` slot meant for user data
    extra = ctx.extra if isinstance(ctx.extra, dict) else {}
    extra["madview_backend"] = backend
    ctx.extra = extra
    try:
        _LIVE.append((backend, weakref.ref(ctx)))
    except TypeError:
        pass
    return ctx


def _live_backends() -> set[str]:
    """Backends of contexts made here that are neither released nor garbage."""
    alive = []
    for name, ref in _LIVE:
        c = ref()
        if c is not None and type(getattr(c, "mglo", None)).__name__ != "InvalidObject":
            alive.append((name, ref))
    _LIVE[:] = alive
    return {name for name, _ in alive}


def _check_mix(backend: str) -> None:
    """OSMesa drives Mesa's GL dispatch directly, bypassing libglvnd: beside a live EGL or window
    context in the same process, GL calls silently reach the wrong context. Refuse instead."""
    live = _live_backends()
    clash = (
        {"egl", "window"} & live
        if backend == "osmesa"
        else ({"osmesa"} & live if backend in ("egl", "window") else set())
    )
    if clash:
        other = sorted(clash)[0]
        raise RenderError(
            f"{backend} backend: cannot run beside a live {other} context in one process "
            f"(Mesa shares one GL dispatch); release it first or render in another process"
        )


def backend_name(ctx: moderngl.Context) -> str:
    """The backend a context came from ('egl', 'osmesa', 'standalone', 'window', or 'external')."""
    extra = getattr(ctx, "extra", None)
    if isinstance(extra, dict):
        return str(extra.get("madview_backend", "external"))
    return "external"


class ContextStrategy:
    """One way of getting a moderngl context."""

    name = "?"

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:  # pragma: no cover - abstract
        raise NotImplementedError


class EGLStrategy(ContextStrategy):
    """Surfaceless EGL through moderngl/glcontext (``libEGL.so.1`` + ``libGL.so.1``)."""

    name = "egl"

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:
        _linux_only("EGL")
        libegl = _find_lib(("libEGL.so.1", "libEGL.so"), "EGL")
        if libegl is None:
            raise RenderError("EGL backend: libEGL.so.1 not found; install the Debian package libegl1")
        libgl = _find_lib(("libGL.so.1", "libGL.so"), "GL")
        if libgl is None:
            raise RenderError("EGL backend: libGL.so.1 not found; install the Debian package libgl1")
        try:
            # glcontext's EGL context, handed to moderngl: what create_standalone_context(
            # backend="egl") does, less its backend lookup, which imports ctypes.util (and with
            # it subprocess, tempfile, random: about 10 ms of a render's start-up)
            import moderngl
            from glcontext import egl

            settings = {"device_index": int(os.environ.get("GLCONTEXT_DEVICE_INDEX", "0") or 0)}
            raw = egl.create_context(
                mode="standalone", glversion=GL_REQUIRE, libgl=libgl, libegl=libegl, **settings
            )
            ctx = moderngl.create_context(require=GL_REQUIRE, standalone=True, context=raw)  # type: ignore[arg-type]
        except Exception as exc:  # glcontext raises bare Exceptions with C messages
            msg = " ".join(str(exc).split()) or type(exc).__name__
            raise RenderError(
                f"EGL backend: cannot create an OpenGL {GL_REQUIRE // 100}.{GL_REQUIRE // 10 % 10} "
                f"context ({msg}); install the Debian packages libegl1 and libegl-mesa0 "
                "(or use --backend osmesa)"
            ) from None
        return _tag(ctx, self.name)


# OSMesa constants (GL/osmesa.h)
_OSMESA_FORMAT = 0x22
_OSMESA_RGBA = 0x1908
_OSMESA_DEPTH_BITS = 0x30
_OSMESA_STENCIL_BITS = 0x31
_OSMESA_ACCUM_BITS = 0x32
_OSMESA_PROFILE = 0x33
_OSMESA_CORE_PROFILE = 0x34
_OSMESA_CONTEXT_MAJOR_VERSION = 0x36
_OSMESA_CONTEXT_MINOR_VERSION = 0x37
_GL_UNSIGNED_BYTE = 0x1401


class _OSMesaLoader:
    """The object ``moderngl.init_context(loader=...)`` drives: function lookup, make-current, release."""

    def __init__(self, lib: ctypes.CDLL, handle: int, size: tuple[int, int]):
        self._lib = lib
        self._handle = handle
        self._size = (max(1, int(size[0])), max(1, int(size[1])))
        # the context's default framebuffer; madview draws into its own FBOs
        self._buffer = (ctypes.c_ubyte * (4 * self._size[0] * self._size[1]))()

    def make_current(self) -> None:
        if not self._handle:
            raise RenderError("OSMesa backend: the context was released")
        ok = self._lib.OSMesaMakeCurrent(
            self._handle, self._buffer, _GL_UNSIGNED_BYTE, self._size[0], self._size[1]
        )
        if not ok:
            raise RenderError("OSMesa backend: OSMesaMakeCurrent failed")

    def load_opengl_function(self, name: str) -> int:
        return self._lib.OSMesaGetProcAddress(name.encode("ascii")) or 0

    def __enter__(self) -> None:
        self.make_current()

    def __exit__(self, *args: object) -> None:
        pass

    def release(self) -> None:
        if self._handle:
            self._lib.OSMesaDestroyContext(self._handle)
            self._handle = 0


class OSMesaStrategy(ContextStrategy):
    """A core-profile 3.3+ context from libOSMesa (``OSMesaCreateContextAttribs``), handed to moderngl."""

    name = "osmesa"

    def _load(self) -> ctypes.CDLL:
        _linux_only("OSMesa")
        path = _find_lib(("libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"), "OSMesa")
        if path is None:
            raise RenderError(
                "OSMesa backend: libOSMesa.so.8 not found; install the Debian package libosmesa6"
            )
        lib = ctypes.CDLL(path)
        if not hasattr(lib, "OSMesaCreateContextAttribs"):
            raise RenderError(
                f"OSMesa backend: {path} lacks OSMesaCreateContextAttribs (needs Mesa >= 10.6); "
                "install a newer libosmesa6"
            )
        lib.OSMesaCreateContextAttribs.restype = ctypes.c_void_p
        lib.OSMesaCreateContextAttribs.argtypes = [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        lib.OSMesaMakeCurrent.restype = ctypes.c_ubyte
        lib.OSMesaMakeCurrent.argtypes = [
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_uint,
            ctypes.c_int,
            ctypes.c_int,
        ]
        lib.OSMesaGetProcAddress.restype = ctypes.c_void_p
        lib.OSMesaGetProcAddress.argtypes = [ctypes.c_char_p]
        lib.OSMesaDestroyContext.restype = None
        lib.OSMesaDestroyContext.argtypes = [ctypes.c_void_p]
        return lib

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:
        lib = self._load()
        attrs = [
            _OSMESA_FORMAT, _OSMESA_RGBA,
            _OSMESA_DEPTH_BITS, 24,
            _OSMESA_STENCIL_BITS, 8,
            _OSMESA_ACCUM_BITS, 0,
            _OSMESA_PROFILE, _OSMESA_CORE_PROFILE,
            _OSMESA_CONTEXT_MAJOR_VERSION, 3,
            _OSMESA_CONTEXT_MINOR_VERSION, 3,
            0,
        ]  # fmt: skip
        handle = lib.OSMesaCreateContextAttribs((ctypes.c_int * len(attrs))(*attrs), None)
        if not handle:
            raise RenderError("OSMesa backend: OSMesaCreateContextAttribs could not make a core 3.3 context")
        loader = _OSMesaLoader(lib, handle, size)
        import moderngl

        try:
            loader.make_current()
            moderngl.init_context(loader=loader)
            ctx = moderngl.get_context()
        except RenderError:
            loader.release()
            raise
        except Exception as exc:
            loader.release()
            raise RenderError(f"OSMesa backend: moderngl could not use the context ({exc})") from None
        if ctx.version_code < GL_REQUIRE:
            version = ctx.version_code
            ctx.release()
            raise RenderError(
                f"OSMesa backend: got OpenGL {version // 100}.{version // 10 % 10}, need 3.3 core"
            )
        return _tag(ctx, self.name)


#: what the standalone backend needs, per system: (the context API, what to install)
_STANDALONE_NEEDS = {
    "win32": (
        "WGL",
        "install your graphics card's driver (on a machine without one, Mesa's opengl32.dll "
        "from mesa-dist-win beside python.exe)",
    ),
    "darwin": ("CGL", "it needs macOS 10.9 or newer, in a logged-in session"),
}


class StandaloneStrategy(ContextStrategy):
    """moderngl's own hidden context for this system (``moderngl.create_standalone_context``):
    WGL on Windows, CGL on macOS, GLX on Linux (which needs an X display)."""

    name = "standalone"

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:
        import moderngl

        try:
            ctx = moderngl.create_standalone_context(require=GL_REQUIRE)
        except Exception as exc:  # glcontext raises bare Exceptions with C messages
            msg = " ".join(str(exc).split()) or type(exc).__name__
            api, need = _STANDALONE_NEEDS.get(
                sys.platform,
                (
                    "GLX",
                    "it needs an X display (DISPLAY) and the Debian package libgl1; or use --backend egl",
                ),
            )
            raise RenderError(
                f"standalone backend: cannot create an OpenGL {GL_REQUIRE // 100}.{GL_REQUIRE // 10 % 10} "
                f"core context through {api} ({msg}); {need}"
            ) from None
        return _tag(ctx, self.name)


class WindowStrategy(ContextStrategy):
    """The GL context already current on this thread (e.g. a glfw window madview opened)."""

    name = "window"

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:
        import moderngl

        errors = []
        try:  # GLX detection (a glfw window on X11)
            return _tag(moderngl.create_context(require=GL_REQUIRE), self.name)
        except Exception as exc:
            errors.append(" ".join(str(exc).split()))
        try:  # moderngl's own loader: the current EGL context, else GLX
            from _moderngl import DefaultLoader

            moderngl.init_context(loader=DefaultLoader())
            ctx = moderngl.get_context()
        except Exception as exc:
            errors.append(" ".join(str(exc).split()))
            raise RenderError(
                f"window backend: no current OpenGL context on this thread ({'; '.join(errors)})"
            ) from None
        if ctx.version_code < GL_REQUIRE:
            raise RenderError(f"window backend: the current context is OpenGL {ctx.version_code}, need 330")
        return _tag(ctx, self.name)


_STRATEGIES: dict[str, type[ContextStrategy]] = {
    "egl": EGLStrategy,
    "osmesa": OSMesaStrategy,
    "standalone": StandaloneStrategy,
    "window": WindowStrategy,
}


def strategy_for(backend: str) -> ContextStrategy:
    """The strategy object for a backend name ('egl', 'osmesa', 'standalone', 'window')."""
    try:
        return _STRATEGIES[backend.lower()]()
    except KeyError:
        raise RenderError(
            f"unknown render backend {backend!r}; choose one of {', '.join(BACKENDS)}"
        ) from None


def _chosen(backend: str) -> str:
    """The backend name asked for, lower case; ``"auto"`` gives way to ``$MADVIEW_BACKEND``."""
    name = backend.lower()
    if name == "auto":
        name = os.environ.get("MADVIEW_BACKEND", "auto").lower() or "auto"
    return name


def preload(backend: str = "auto") -> threading.Thread | None:
    """Linux: start loading EGL's libraries and Mesa's software driver (with LLVM: most of what
    the first context costs) on the other core, and return the thread; elsewhere, or for another
    backend, None. libc's ``dlopen`` is called through ctypes, which lets go of the GIL (loading
    with ``ctypes.CDLL`` would not). dlopen holds the loader's lock, so the extension modules the
    context needs are imported first, and a command calls this once its own imports are done.
    Kestrel's first PNG: about 5 % sooner on the 2-core machine (docs/performance.md)."""
    if not sys.platform.startswith("linux") or _chosen(backend) not in ("auto", "egl"):
        return None
    try:
        import moderngl  # noqa: F401 - imported before the lock is taken
        from glcontext import egl  # noqa: F401

        dlopen = ctypes.CDLL("libc.so.6").dlopen  # glibc's name; elsewhere nothing is preloaded
    except (ImportError, OSError, AttributeError):
        return None
    dlopen.argtypes, dlopen.restype = [ctypes.c_char_p, ctypes.c_int], ctypes.c_void_p
    arch = getattr(sys.implementation, "_multiarch", "")  # Debian's x86_64-linux-gnu
    folders = (f"/usr/lib/{arch}/dri", "/usr/lib64/dri", "/usr/lib/dri")  # none there: EGL's own only
    driver = next((str(f) for f in (Path(d) / "swrast_dri.so" for d in folders) if f.is_file()), None)
    names = ["libEGL.so.1", "libGL.so.1", "libEGL_mesa.so.0", *([driver] if driver else [])]
    flags = os.RTLD_NOW | os.RTLD_GLOBAL
    thread = threading.Thread(target=lambda: [dlopen(os.fsencode(n), flags) for n in names], daemon=True)
    thread.start()
    return thread


def create_context(
    backend: str | moderngl.Context = "auto", size: tuple[int, int] = (16, 16)
) -> moderngl.Context:
    """A moderngl context (OpenGL >= 3.3 core) from ``backend``.

    ``backend``: ``"auto"`` (:func:`auto_order`: EGL, then OSMesa on Linux, the standalone
    context on Windows and macOS; the environment variable ``MADVIEW_BACKEND`` overrides the
    choice), ``"egl"``, ``"osmesa"``, ``"standalone"``, ``"window"``, or an existing
    ``moderngl.Context`` (returned unchanged). ``size`` is the size of the context's own
    default framebuffer where a backend has one (OSMesa); madview renders into its own
    framebuffers, so it rarely matters. Raises :class:`RenderError` with a one-line message.
    """
    import moderngl

    if isinstance(backend, moderngl.Context):
        return backend
    if not isinstance(backend, str):
        raise RenderError(
            f"render backend must be a name or a moderngl.Context, not {type(backend).__name__}"
        )
    name = _chosen(backend)
    if name != "auto":
        strategy = strategy_for(name)
        _check_mix(strategy.name)
        return strategy.create(size)
    errors = []
    for candidate in auto_order():
        try:
            _check_mix(candidate)
            return strategy_for(candidate).create(size)
        except RenderError as exc:
            errors.append(str(exc))
    raise RenderError("no headless OpenGL: " + "; ".join(errors))
