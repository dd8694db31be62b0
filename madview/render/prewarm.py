"""The GL pipeline made on a second thread while the first goes on: what ``madview render`` starts
before it imports and loads anything, so that the first image does not wait for Mesa's start-up.

Light on purpose (no numpy, no GL at import): the thread imports what it needs.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from madview.render.offscreen import Offscreen

Settings = Callable[[], "tuple[int, bool, tuple[int, int]]"]


class Prewarmed:
    """An :class:`~madview.render.offscreen.Offscreen` (EGL context, shader programs and
    framebuffers) made on a second thread. ``settings()`` runs on that thread and gives
    ``(MSAA samples, FXAA, (width, height))``; if it raises, nothing is made.

    :meth:`take` hands the pipeline over, its context made current on the calling thread, or
    gives None when it could not be made that way: the caller then makes its own, and any
    error is reported there, exactly as without this. Only EGL contexts are made like this
    (OSMesa's make-current is per thread and has no hand-over here); ``backend`` is kept for
    the caller's own attempt.
    """

    def __init__(self, backend, settings: Settings):
        self.backend = backend
        self._off: Offscreen | None = None
        self._thread: threading.Thread | None = None
        name = str(backend).lower() if isinstance(backend, str) else ""
        if name == "auto":
            name = os.environ.get("MADVIEW_BACKEND", "auto").lower() or "auto"
        if name in ("auto", "egl"):
            self._thread = threading.Thread(
                target=self._make, args=(settings,), name="madview-gl", daemon=True
            )
            self._thread.start()

    def _make(self, settings: Settings) -> None:
        off = None
        try:
            samples, fxaa, size = settings()
            from madview.render.context import release_current_egl
            from madview.render.offscreen import Offscreen

            off = Offscreen("egl", samples=samples, fxaa=fxaa)
            off.renderer_for(size)
            if release_current_egl():
                self._off, off = off, None
        except Exception:  # the caller's own Offscreen reports what is wrong
            pass
        finally:
            if off is not None:  # made but not handed over: close it here, where it is current
                try:
                    off.close()
                except Exception:
                    pass

    def take(self) -> Offscreen | None:
        """The pipeline, current on this thread, or None (then make one as usual)."""
        if self._thread is None:
            return None
        self._thread.join()
        self._thread = None
        off, self._off = self._off, None
        if off is not None:
            off.make_current()
        return off

    def discard(self) -> None:
        """Release what was made and not taken (a run that stopped before it drew)."""
        off = self.take()
        if off is not None:
            off.close()
