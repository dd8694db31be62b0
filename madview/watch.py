"""Watching a ship's files: wake on the system's file events, never read a half-written file.

:class:`Watch` is the one owner of "has a watched file changed, and is it done changing". Its
:meth:`Watch.wait` blocks until one of the files changes and then holds still for ``settle``
seconds (an editor or exporter mid-save is never read), and returns the changed paths.

- **Events** (the default): `watchfiles <https://watchfiles.helpmanual.io>`_ reports changes from
  the system (inotify on Linux, ReadDirectoryChangesW on Windows, FSEvents on macOS) in the
  folders of the watched files. A slow poll (:data:`SAFETY_POLL` seconds) still runs beside it,
  for the changes a system does not report (some network drives).
- **Polling** (``poll=True``, or when watchfiles is not installed or cannot watch a folder):
  the modification time and size of each file are read every ``interval`` seconds.

A file's state is its (mtime, size); a missing file is a state too (deleted, or mid-rename).
The viewer's hot reload (:mod:`madview.ui.reload`), ``render --watch`` and ``snapshot compare
--watch`` all wait here.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path

#: seconds between the safety polls while the system's file events are in use
SAFETY_POLL = 1.0
#: the longest a file may keep changing before it is read anyway
SETTLE_LIMIT = 5.0

Signature = tuple[int, int] | tuple[str] | None


def signature(path: Path) -> Signature:
    """(mtime_ns, size) of ``path``, or None when it cannot be read (missing, mid-rename)."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size)


def _key(path: Path | str) -> str:
    """A path as the file events and the watch list are compared (absolute, normalised)."""
    return os.path.normcase(os.path.abspath(os.fspath(path)))


class Watch:
    """Wait for changes to a list of files (see the module docstring).

    ``on_event(name, fields)``: told ``"change"`` (the paths) when a change is seen, before the
    settle wait; ``mode`` says ``"events"`` or ``"polling"``.
    """

    def __init__(
        self,
        files: Iterable,
        *,
        poll: bool = False,
        interval: float = 0.25,
        settle: float = 0.1,
        on_event: Callable[[str, dict], None] | None = None,
    ):
        self.interval = float(interval)
        self.settle = float(settle)
        self.on_event = on_event
        self._lock = threading.Lock()
        self._files: list[Path] = []
        self._sigs: dict[Path, Signature] = {}
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._dirs: tuple[str, ...] = ()
        self._restart = threading.Event()
        self.mode = "polling"
        self.set_files(files)
        if not poll:
            self._start_events()

    # -- the watch list ------------------------------------------------------------------------
    @property
    def files(self) -> list[Path]:
        with self._lock:
            return list(self._files)

    def set_files(self, files: Iterable, keep_baseline: bool = False) -> None:
        """Replace the watch list; the files' states now are the baseline (no change seen).

        ``keep_baseline``: files already watched keep the state last seen, so a change made
        meanwhile is still reported by the next :meth:`wait`."""
        paths: list[Path] = []
        for f in files:
            if f is None:
                continue
            p = Path(f)
            if p not in paths:
                paths.append(p)
        with self._lock:
            old = self._sigs if keep_baseline else {}
            self._files = paths
            self._sigs = {p: old[p] if p in old else signature(p) for p in paths}
            dirs = tuple(sorted({_key(p.parent) for p in paths}))
            if dirs != self._dirs:
                self._dirs = dirs
                self._restart.set()

    def trigger(self) -> None:
        """Make the next :meth:`wait` report every file as changed (a Reload button)."""
        with self._lock:
            self._sigs = {p: ("forced",) for p in self._files}
        self._wake.set()

    def changed(self) -> list[Path]:
        with self._lock:
            files, sigs = list(self._files), dict(self._sigs)
        return [p for p in files if signature(p) != sigs.get(p)]

    # -- waiting ---------------------------------------------------------------------------------
    def wait(self, timeout: float | None = None, stop: threading.Event | None = None) -> list[Path]:
        """Block until a watched file changed and held still for ``settle`` seconds; return the
        changed files (their new states become the baseline). [] when ``timeout`` passed, when
        ``stop`` was set or the watch was closed."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._stopped(stop):
            step = SAFETY_POLL if self.mode == "events" else self.interval
            if deadline is not None:
                step = min(step, max(0.0, deadline - time.monotonic()))
            self._wake.wait(step)
            self._wake.clear()
            if self._stopped(stop):
                break
            changed = self.changed()
            if changed:
                self._tell("change", {"paths": [str(p) for p in changed], "mode": self.mode})
                self._hold_still(changed, stop)
                with self._lock:
                    self._sigs = {p: signature(p) for p in self._files}
                return changed
            if deadline is not None and time.monotonic() >= deadline:
                break
        return []

    def _hold_still(self, changed: list[Path], stop: threading.Event | None) -> None:
        before = {p: signature(p) for p in changed}
        limit = time.monotonic() + SETTLE_LIMIT
        while not self._stopped(stop) and time.monotonic() < limit:
            if self._stop.wait(self.settle):
                return
            now = {p: signature(p) for p in changed}
            if now == before:
                return
            before = now

    def _stopped(self, stop: threading.Event | None) -> bool:
        return self._stop.is_set() or (stop is not None and stop.is_set())

    def wake(self) -> None:
        """End a :meth:`wait` that is in progress early (it checks the files once more)."""
        self._wake.set()

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(2.0)
        self._thread = None

    def _tell(self, name: str, fields: dict) -> None:
        if self.on_event is not None:
            self.on_event(name, fields)

    # -- the system's file events -----------------------------------------------------------------
    def _start_events(self) -> None:
        try:
            import watchfiles  # noqa: F401  (only whether it is there)
        except ImportError:
            return
        self.mode = "events"
        self._thread = threading.Thread(target=self._events, name="madview-watch", daemon=True)
        self._thread.start()

    def _events(self) -> None:
        import watchfiles

        while not self._stop.is_set():
            self._restart.clear()
            with self._lock:
                dirs = [d for d in self._dirs if os.path.isdir(d)]
            if not dirs:
                self._restart.wait(SAFETY_POLL)
                continue
            try:
                for batch in watchfiles.watch(
                    *dirs,
                    watch_filter=None,
                    step=30,
                    stop_event=self._stop,
                    rust_timeout=500,
                    yield_on_timeout=True,
                    recursive=False,
                    raise_interrupt=False,
                ):
                    if batch:
                        with self._lock:
                            keys = {_key(p) for p in self._files}
                        if any(_key(path) in keys for _change, path in batch):
                            self._wake.set()
                    if self._restart.is_set() or self._stop.is_set():
                        break
            except Exception:  # a folder the system cannot watch: the files are polled instead
                self.mode = "polling"
                return
