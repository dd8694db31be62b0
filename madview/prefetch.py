"""Read a ship's big mesh file on another core while the command starts up.

A render of the 1M-triangle ship reads its 72 MB ``.geo`` after its imports (numpy, the GL
modules, madview's own), which keep one core busy for about 0.1 s and leave the other idle.
:func:`start` reads the file on a thread of its own: ``os.read`` releases the GIL, so the copy
out of the page cache, and the first touch of the memory it fills, happen on the idle core.
When the loader reads that file, :func:`take` hands it the bytes instead of reading again,
but only when they are the file's bytes now: the same file (device and inode), with the same
size, modification and change times as when the thread opened it and when it finished. A file
changed, replaced or removed meanwhile is read again as usual (and its errors reported as
usual); so is anything the thread could not read. (A file system that keeps times to the
second could hide a rewrite of the same size within that second, in the 0.1 s between the
two reads.) :func:`drop` lets go of what nobody took
(a guess of the mesh's path that was wrong), so it does not sit in memory.

Only a command that reads one ship and exits (``madview render``) uses it; ``MADVIEW_PREFETCH=0``
turns it off.
"""

from __future__ import annotations

import os
import stat
import threading

#: files smaller than this are read when asked (a thread costs more than it saves)
MIN_SIZE = 4 << 20
#: nor is anything larger than this read ahead (the loader's own checks apply when it reads)
MAX_SIZE = 1 << 30

_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)


class _Fetch:
    __slots__ = ("path", "file", "thread", "result")

    def __init__(self, path: str, file: tuple[int, int]):
        self.path = path
        self.file = file  # (device, inode) when it was started
        self.result: tuple[tuple, bytes] | None = None  # (the file's identity, its bytes)
        self.thread = threading.Thread(target=self._read, name="madview-prefetch", daemon=True)

    def _read(self) -> None:
        try:
            fd = os.open(self.path, _OPEN_FLAGS)
        except OSError:
            return
        try:
            before = os.fstat(fd)
            if not stat.S_ISREG(before.st_mode) or not MIN_SIZE <= before.st_size <= MAX_SIZE:
                return
            parts = []
            left = before.st_size
            while left > 0:
                chunk = os.read(fd, left)
                if not chunk:
                    return  # shorter than it was: read again when asked
                parts.append(chunk)
                left -= len(chunk)
            after = os.fstat(fd)
        except (OSError, MemoryError):
            return
        finally:
            os.close(fd)
        if _identity(before) == _identity(after):
            self.result = (_identity(before), parts[0] if len(parts) == 1 else b"".join(parts))


_pending: dict[str, _Fetch] = {}
taken = 0  #: files whose bytes a reader took from here (for tests and curiosity)
ENV = "MADVIEW_PREFETCH"


def enabled() -> bool:
    """False when ``MADVIEW_PREFETCH=0`` (every file is then read when asked)."""
    return os.environ.get(ENV, "").strip().lower() not in ("0", "off", "no", "false")


def _identity(st: os.stat_result) -> tuple:
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def start(path) -> bool:
    """Start reading ``path`` on a thread (when it is a regular file of :data:`MIN_SIZE` to
    :data:`MAX_SIZE` bytes); True when a read was started."""
    p = os.fspath(path)
    try:
        st = os.stat(p)
    except OSError:
        return False
    if not stat.S_ISREG(st.st_mode) or not MIN_SIZE <= st.st_size <= MAX_SIZE or p in _pending:
        return False
    f = _Fetch(p, (st.st_dev, st.st_ino))
    try:
        f.thread.start()
    except RuntimeError:  # no thread to be had: the loader reads it
        return False
    _pending[p] = f
    return True


def take(path) -> bytes | None:
    """The bytes of ``path`` if they were read ahead and the file is still that file, unchanged
    (waits for the read to finish); None otherwise: read it as usual."""
    global taken
    if not _pending:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    for key, f in list(_pending.items()):
        if f.file == (st.st_dev, st.st_ino):
            del _pending[key]
            f.thread.join()
            if f.result is not None and f.result[0] == _identity(st):
                taken += 1
                return f.result[1]
            return None
    return None


def drop() -> None:
    """Forget every read ahead nobody took (waiting for those still reading)."""
    while _pending:
        _, f = _pending.popitem()
        f.thread.join()
        f.result = None
