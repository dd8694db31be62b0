"""Hot reload: watch a ship's loose files, reload in the background, hand over the result.

:class:`Reloader` polls the modification time and size of every watched file from a
daemon thread. When one changes (and has stopped changing for ``settle`` seconds, so a
file caught half-written is not read), it calls ``load()`` on that same thread. The main
thread picks the outcome up with :meth:`Reloader.poll` once per frame:

* :class:`Reloaded` — the new object; the caller swaps it in. The watched file list is
  replaced by ``files_of(new)`` (a reload may bring new textures or LODs).
* :class:`ReloadFailed` — the error (one line) ; the caller keeps its last good object
  and shows the error. The watch list stays, so fixing the file triggers another try.

The thread never touches GL. Nothing here knows what a ship is: ``load`` and
``files_of`` are callables.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from madview.errors import MadviewError, escape_controls, os_error_message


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


def _signature(path: Path):
    try:
        st = os.stat(path)
    except OSError:
        return None  # missing (deleted, or mid-rename): a change too
    return (st.st_mtime_ns, st.st_size)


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
    successful reload (default: keep the list). ``interval`` — seconds between polls;
    ``settle`` — how long a changed file must stay unchanged before it is read.
    """

    def __init__(
        self,
        load: Callable[[], object],
        files: Iterable,
        *,
        files_of: Callable[[object], Iterable] | None = None,
        interval: float = 0.25,
        settle: float = 0.1,
        start: bool = True,
    ):
        self.load = load
        self.files_of = files_of
        self.interval = float(interval)
        self.settle = float(settle)
        self._lock = threading.Lock()
        self._files: list[Path] = []
        self._sigs: dict[Path, object] = {}
        self._result: Reloaded | ReloadFailed | None = None
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None
        self.generation = 0
        self.loading = False
        self.last_error: str | None = None
        self.set_files(files)
        if start:
            self.start()

    # -- watch list --------------------------------------------------------------------------
    @property
    def files(self) -> list[Path]:
        with self._lock:
            return list(self._files)

    def set_files(self, files: Iterable, keep_baseline: bool = False) -> None:
        """Replace the watch list; current states become the baseline (no reload triggered).

        ``keep_baseline``: files already watched keep the state last seen, so a change made
        while a reload was running still triggers the next one.
        """
        paths = []
        for f in files:
            if f is None:
                continue
            p = Path(f)
            if p not in paths:
                paths.append(p)
        with self._lock:
            old = self._sigs if keep_baseline else {}
            self._files = paths
            self._sigs = {p: old[p] if p in old else _signature(p) for p in paths}

    # -- thread ------------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name="madview-reload", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        self._wake.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(timeout)
        self._thread = None

    close = stop

    def trigger(self) -> None:
        """Reload now, changed or not (the panel's Reload button)."""
        with self._lock:
            self._sigs = {p: ("forced",) for p in self._files}
        self._wake.set()

    def _changed(self) -> list[Path]:
        with self._lock:
            files, sigs = list(self._files), dict(self._sigs)
        return [p for p in files if _signature(p) != sigs.get(p)]

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(self.interval)
            self._wake.clear()
            if self._stop.is_set():
                break
            changed = self._changed()
            if not changed:
                continue
            # settle: wait until the changed files stop changing (an editor mid-save)
            before = {p: _signature(p) for p in changed}
            deadline = time.monotonic() + 5.0
            while not self._stop.is_set() and time.monotonic() < deadline:
                if self._stop.wait(self.settle):
                    return
                now = {p: _signature(p) for p in changed}
                if now == before:
                    break
                before = now
            with self._lock:
                watched = list(self._files)
                self._sigs = {p: _signature(p) for p in watched}
            self._do_load(changed)

    def _do_load(self, changed: list[Path]) -> None:
        self.loading = True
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
