"""``view --events FILE``: one JSON line per viewer event, with a monotonic timestamp.

Each line is ``{"t": SECONDS, "event": NAME, ...}``. ``t`` is :func:`time.monotonic`, the
system-wide monotonic clock on Linux, Windows and macOS, so another process (a benchmark, a
test, the Blender add-on) can compare it with its own ``time.monotonic()``. The events:

=================  ==========================================================================
``ready``          the window is up and the first frame is drawn (``mode``: how files are
                   watched, ``events`` or ``polling``)
``change``         a watched file changed (``paths``), before the settle wait
``reload_start``   the reload began (``generation``: the ship it will be)
``reload_done``    it ended (``ok``; ``ms`` or ``error``)
``frame``          the first frame drawn with the new ship (``generation``) or after a control
                   message (``control``: its number)
``control``        a control message was taken (``control``: its number, and what it asked)
``control_refused`` one was refused (``reason``)
=================  ==========================================================================

Lines are written and flushed one at a time (from the reload thread too), so a reader sees
each event as it happens.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from madview.safefile import refuse_existing


class Journal:
    """Append events to ``path`` (created new: an existing file is refused without ``force``)."""

    def __init__(self, path: str | Path, force: bool = False):
        self.path = refuse_existing(path, force)
        self._fh = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 - kept open for the run
        self._lock = threading.Lock()

    def write(self, event: str, fields: dict | None = None) -> None:
        line = json.dumps({"t": time.monotonic(), "event": event, **(fields or {})}, ensure_ascii=False)
        with self._lock:
            if self._fh.closed:
                return
            self._fh.write(line + "\n")
            self._fh.flush()

    def close(self) -> None:
        with self._lock:
            self._fh.close()


def read(path: str | Path) -> list[dict]:
    """The events written so far (a line still being written is skipped)."""
    out = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out
