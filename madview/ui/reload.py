"""Hot reload: watch a ship's loose files, reload in the background, hand over the result.

:class:`Reloader` waits on a :class:`madview.watch.Watch` of the ship's files (the system's
file events, or polling) from a daemon thread. When one changes (and has stopped changing for
``settle`` seconds, so a file caught half-written is not read), it calls ``load()`` on that
same thread. The main
thread picks the outcome up with :meth:`Reloader.poll` once per frame:

* :class:`Reloaded` — the new object; the caller swaps it in. The watched file list is
  replaced by ``files_of(new)`` (a reload may bring new textures or LODs).
* :class:`ReloadFailed` — the error (one line) ; the caller keeps its last good object
  and shows the error. The watch list stays, so fixing the file triggers another try.

The thread never touches GL. Nothing here knows what a ship is: ``load`` and
``files_of`` are callables.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from madview.errors import MadviewError, escape_controls, os_error_message
from madview.watch import Watch


@dataclass
class Reloaded:
    value: object
    changed: list[Path]
    seconds: float  # time the load took
    generation: int


@dataclass
class ReloadFailed:
    error: str
    changed: list[Path]
    exception: BaseException | None = field(default=None, repr=False)
    generation: int = 0


def describe_error(exc: BaseException) -> str:
    """One line for the panel: a MadviewError's own message, else the type and message."""
    if isinstance(exc, MadviewError):
        return escape_controls(str(exc))
    if isinstance(exc, OSError):  # name too long, permission, a dangling link...: the path, one line
        return os_error_message(exc)
    return escape_controls(f"{type(exc).__name__}: {exc}")


class Reloader:
    """Watch ``files`` and call ``load()`` in the background when one changes.

    ``files`` — the paths to watch now; ``files_of(value)`` — the paths to watch after a
    successful reload (default: keep the list). ``poll``: read the files' states every
    ``interval`` seconds instead of using the system's file events (:mod:`madview.watch`);
    ``settle`` — how long a changed file must stay unchanged before it is read.
    ``on_event(name, fields)``: told ``change``, ``reload_start`` and ``reload_done`` (on the
    reload thread; ``view --events`` writes them down).
    """

    def __init__(
        self,
        load: Callable[[], object],
        files: Iterable,
        *,
        files_of: Callable[[object], Iterable] | None = None,
        interval: float = 0.25,
        settle: float = 0.1,
        poll: bool = False,
        on_event: Callable[[str, dict], None] | None = None,
        start: bool = True,
    ):
        self.load = load
        self.files_of = files_of
        self.on_event = on_event
        self.watch = Watch(files, poll=poll, interval=interval, settle=settle, on_event=on_event)
        self._lock = threading.Lock()
        self._result: Reloaded | ReloadFailed | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.generation = 0
        self.loading = False
        self.last_error: str | None = None
        if start:
            self.start()

    # -- watch list --------------------------------------------------------------------------
    @property
    def files(self) -> list[Path]:
        return self.watch.files

    @property
    def mode(self) -> str:
        """``events`` (the system's file events) or ``polling``."""
        return self.watch.mode

    def set_files(self, files: Iterable, keep_baseline: bool = False) -> None:
        """Replace the watch list (see :meth:`madview.watch.Watch.set_files`)."""
        self.watch.set_files(files, keep_baseline)

    # -- thread ------------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name="madview-reload", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self.watch.wake()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(timeout)
        self._thread = None
        self.watch.close()

    close = stop

    def trigger(self) -> None:
        """Reload now, changed or not (the panel's Reload button)."""
        self.watch.trigger()

    def _run(self) -> None:
        while not self._stop.is_set():
            changed = self.watch.wait(stop=self._stop)
            if changed and not self._stop.is_set():
                self._do_load(changed)

    def _tell(self, name: str, fields: dict) -> None:
        if self.on_event is not None:
            self.on_event(name, fields)

    def _do_load(self, changed: list[Path]) -> None:
        self.loading = True
        self._tell("reload_start", {"generation": self.generation + 1})
        t0 = time.perf_counter()
        try:
            value = self.load()
        except BaseException as e:  # noqa: BLE001 - any failure keeps the last good ship
            if isinstance(e, (KeyboardInterrupt, SystemExit)):
                raise
            msg = describe_error(e)
            with self._lock:
                self.generation += 1
                self._result = ReloadFailed(msg, changed, e, self.generation)
                self.last_error = msg
            self.loading = False
            self._tell("reload_done", {"generation": self.generation, "ok": False, "error": msg})
            return
        dt = time.perf_counter() - t0
        if self.files_of is not None:
            try:
                new_files = [Path(f) for f in self.files_of(value) if f is not None]
            except Exception:
                new_files = self.files
            # keep watching the old files too: one that vanished from the list may come back
            self.set_files([*new_files, *[p for p in self.files if p not in new_files]], keep_baseline=True)
        with self._lock:
            self.generation += 1
            self._result = Reloaded(value, changed, dt, self.generation)
            self.last_error = None
        self.loading = False
        self._tell("reload_done", {"generation": self.generation, "ok": True, "ms": round(dt * 1000, 1)})

    # -- main thread ------------------------------------------------------------------------
    def poll(self) -> Reloaded | ReloadFailed | None:
        """The newest outcome since the last poll (older ones are superseded), or None."""
        with self._lock:
            r, self._result = self._result, None
        return r

    def __enter__(self) -> Reloader:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
