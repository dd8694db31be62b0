"""OpenGL contexts for madview: headless EGL, headless OSMesa, or a window's own.

One strategy class per backend (in the manner of pyrender's ``platforms/``)::

    ctx = create_context("auto")        # EGL, else OSMesa
    ctx = create_context("egl")         # surfaceless EGL (Mesa llvmpipe on a GPU-less box)
    ctx = create_context("osmesa")      # libOSMesa core 3.3+ context via moderngl.init_context(loader=...)
    ctx = create_context("window")      # the GL context current on this thread (a glfw window)
    ctx = create_context(existing_ctx)  # a moderngl.Context is returned unchanged

Every backend gives a ``moderngl.Context`` of at least OpenGL 3.3 core. A missing
system library is reported as one :class:`~madview.errors.RenderError` line naming
the Debian package that provides it.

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
import weakref

import moderngl

from madview.errors import RenderError

BACKENDS = ("auto", "egl", "osmesa", "window")
GL_REQUIRE = 330

__all__ = [
    "BACKENDS",
    "ContextStrategy",
    "EGLStrategy",
    "OSMesaStrategy",
    "WindowStrategy",
    "backend_name",
    "create_context",
    "preload",
    "strategy_for",
]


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


_LIVE: list[tuple[str, weakref.ref]] = []  # contexts this process made: (backend, ref)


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
    """The backend a context came from ('egl', 'osmesa', 'window', or 'external')."""
    extra = getattr(ctx, "extra", None)
    if isinstance(extra, dict):
        return str(extra.get("madview_backend", "external"))
    return "external"


class ContextStrategy:
    """One way of getting a moderngl context."""

    name = "?"
    #: Debian packages that provide the libraries this backend needs
    packages: tuple[str, ...] = ()

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:  # pragma: no cover - abstract
        raise NotImplementedError


class EGLStrategy(ContextStrategy):
    """Surfaceless EGL through moderngl/glcontext (``libEGL.so.1`` + ``libGL.so.1``)."""

    name = "egl"
    packages = ("libegl1", "libgl1")

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:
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

    def __init__(self, lib, handle: int, size: tuple[int, int]):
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

    def __enter__(self):
        self.make_current()

    def __exit__(self, *args):
        pass

    def release(self) -> None:
        if self._handle:
            self._lib.OSMesaDestroyContext(self._handle)
            self._handle = 0


class OSMesaStrategy(ContextStrategy):
    """A core-profile 3.3+ context from libOSMesa (``OSMesaCreateContextAttribs``), handed to moderngl."""

    name = "osmesa"
    packages = ("libosmesa6",)

    def _load(self):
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


class WindowStrategy(ContextStrategy):
    """The GL context already current on this thread (e.g. a glfw window madview opened)."""

    name = "window"
    packages = ("libgl1",)

    def create(self, size: tuple[int, int] = (16, 16)) -> moderngl.Context:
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
    "window": WindowStrategy,
}


def strategy_for(backend: str) -> ContextStrategy:
    """The strategy object for a backend name ('egl', 'osmesa', 'window')."""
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


#: libraries a backend's first context loads (the DRI driver is found in :func:`_dri_driver`);
#: names as dlopen takes them
_PRELOAD = {
    "egl": ("libEGL.so.1", "libGL.so.1", "libEGL_mesa.so.0"),
    "osmesa": ("libOSMesa.so.8",),
}


def _dri_driver() -> str | None:
    """Mesa's software DRI driver, which EGL loads for llvmpipe (with LLVM: most of the 40 ms
    the first context takes): ``$LIBGL_DRIVERS_PATH``, then the usual library folders."""
    dirs = [d for d in os.environ.get("LIBGL_DRIVERS_PATH", "").split(":") if d]
    arch = getattr(sys.implementation, "_multiarch", None)  # e.g. x86_64-linux-gnu (Debian's folders)
    dirs += [f"/usr/lib/{arch}/dri"] if arch else []
    dirs += ["/usr/lib64/dri", "/usr/lib/dri", "/usr/local/lib/dri"]
    for d in dirs:
        path = os.path.join(d, "swrast_dri.so")
        if os.path.isfile(path):
            return path
    return None


def preload(backend: str = "auto"):
    """Start loading ``backend``'s shared libraries (the GL dispatch, Mesa's driver and LLVM)
    on a background thread, and return it (None when there is nothing to load).

    Loading them is most of what the first context costs (relocating about 160 MB of
    libraries). libc's ``dlopen`` is called as a ctypes foreign function, which releases the
    GIL (``ctypes.CDLL()`` itself holds it), so a command that imports and reads meanwhile gets
    its context sooner; the handles stay open for the process's life. A library that does not
    load is skipped (:func:`create_context` reports what is missing). Call it after the
    command's extension modules are imported: ``dlopen`` holds the loader's lock."""
    name = _chosen(backend) if isinstance(backend, str) else ""
    names = list(_PRELOAD["egl"] if name in ("auto", "egl") else _PRELOAD.get(name, ()))
    if name in ("auto", "egl"):
        driver = _dri_driver()
        if driver:
            names.append(driver)
    if not names:
        return None
    try:
        dlopen = ctypes.CDLL(None).dlopen
    except (OSError, AttributeError):
        return None
    dlopen.argtypes, dlopen.restype = [ctypes.c_char_p, ctypes.c_int], ctypes.c_void_p
    flags = os.RTLD_NOW | os.RTLD_GLOBAL
    import threading

    def load() -> None:
        for lib in names:
            dlopen(os.fsencode(lib), flags)  # NULL when it does not load: skipped

    t = threading.Thread(target=load, name="madview-preload", daemon=True)
    t.start()
    return t


def create_context(
    backend: str | moderngl.Context = "auto", size: tuple[int, int] = (16, 16)
) -> moderngl.Context:
    """A moderngl context (OpenGL >= 3.3 core) from ``backend``.

    ``backend``: ``"auto"`` (EGL, then OSMesa; the environment variable ``MADVIEW_BACKEND``
    overrides the choice), ``"egl"``, ``"osmesa"``, ``"window"``, or an existing
    ``moderngl.Context`` (returned unchanged). ``size`` is the size of the context's own
    default framebuffer where a backend has one (OSMesa); madview renders into its own
    framebuffers, so it rarely matters. Raises :class:`RenderError` with a one-line message.
    """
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
    for candidate in ("egl", "osmesa"):
        try:
            _check_mix(candidate)
            return strategy_for(candidate).create(size)
        except RenderError as exc:
            errors.append(str(exc))
    raise RenderError("no headless OpenGL: " + "; ".join(errors))
