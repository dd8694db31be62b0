"""One exception family for everything madview reports to a user.

Every error a user can cause (bad file, missing file, bad argument) is a
:class:`MadviewError`; the CLI prints it on one line and exits 2.
"""

from __future__ import annotations

import errno
import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from madview.findings import Finding

# C0 controls, DEL and C1 controls: bytes from a file (an ESC sequence, a bare CR) must never reach
# the terminal raw, where they could rewrite the screen or split a one-line message
_NAMED = {"\t": "\\t", "\n": "\\n", "\r": "\\r"}
_C0_C1 = [*range(0x20), *range(0x7F, 0xA0)]
# Unicode's bidirectional controls (embeddings and overrides U+202A..U+202E, isolates
# U+2066..U+2069, the marks U+200E, U+200F and U+061C): a name holding U+202E shows the rest of the
# line reversed ("evil\u202egpj.exe" reads as "evilexe.jpg"), so they are written as \uXXXX
_BIDI = [0x061C, 0x200E, 0x200F, *range(0x202A, 0x202F), *range(0x2066, 0x206A)]


_TABLES: dict[str, dict[int, str]] = {}


def escape_controls(text: str, keep: str = "") -> str:
    """``text`` with every control character written as an escape (``\\x1b``, ``\\r``, ...): the
    C0 and C1 controls, DEL and the bidirectional controls (``\\u202e``). The one escaper of
    text for display: the CLI's stdout and stderr and the viewer's reload errors go through it.

    ``keep``: control characters to leave as they are (e.g. ``"\\n\\t"`` for multi-line output).
    """
    s = str(text)
    table = _TABLES.get(keep)
    if table is None:
        table = {c: _NAMED.get(chr(c)) or f"\\x{c:02x}" for c in _C0_C1 if chr(c) not in keep}
        table.update({c: f"\\u{c:04x}" for c in _BIDI if chr(c) not in keep})
        _TABLES[keep] = table
    return s.translate(table)


def _os_path(p) -> str:
    if isinstance(p, bytes):
        p = p.decode("utf-8", "backslashreplace")
    return escape_controls(os.fspath(p))


_OS_HINTS = {
    errno.ENAMETOOLONG: "a file or folder name is over the system's limit, 255 bytes on most disks",
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EACCES: "check the file's and its folder's permissions",
    errno.EPERM: "check the file's and its folder's permissions",
    errno.EROFS: "the disk is read-only",
    errno.ELOOP: "too many symbolic links (a link that points at itself?)",
    errno.EISDIR: "a folder is where a file is expected",
    errno.ENOTDIR: "a file is where a folder is expected",
}


def os_error_message(exc: OSError, doing: str | None = None) -> str:
    """One line for an OS error: the path(s), what went wrong, and a hint; control characters escaped.

    ``doing``: what madview was doing, e.g. ``"cannot write"``.
    """
    what = exc.strerror or str(exc) or type(exc).__name__
    hint = _OS_HINTS.get(exc.errno) if exc.errno is not None else None
    if exc.errno == errno.ENOENT and exc.filename is not None and os.path.islink(exc.filename):
        hint = f"it is a symbolic link to {_os_path(os.readlink(exc.filename))!r}, which does not exist"
    parts = []
    if exc.filename is not None:
        where = _os_path(exc.filename)
        if getattr(exc, "filename2", None) is not None:
            where += f" -> {_os_path(exc.filename2)}"
        parts.append(where)
    if doing:
        parts.append(doing)
    parts.append(escape_controls(what))
    msg = ": ".join(parts)
    if hint and hint.lower() not in what.lower():
        msg += f" ({hint})"
    return msg


class MadviewError(Exception):
    """Base of all user-facing errors: ``str(err)`` is a complete one-line message."""


def _display_name(path) -> str:
    if path is None:
        return "<bytes>"
    s = str(path)
    # archive members read "Homeworld.big:R1\Defender.shp": keep as given
    if ".big:" in s.lower():
        return s
    return os.path.basename(s) or s


class FormatError(MadviewError):
    """A file that cannot be read as what it claims to be.

    ``path``   the file (a path, an ``ARCHIVE.big:ENTRY`` string, or None for bytes)
    ``offset`` byte offset of the problem (binary files), or None
    ``field``  the field being read, e.g. ``"track 3 'LWing' times offset"``
    ``message`` what was wrong / expected
    ``line``   1-based line number (text files), or None
    ``code``   optional stable finding code (``madview check`` reports it), e.g. ``MAD_KEY_ORDER``
    """

    def __init__(
        self,
        path,
        offset: int | None,
        field: str,
        message: str,
        line: int | None = None,
        code: str | None = None,
    ):
        self.code = code
        self.path = path
        self.offset = offset
        self.field = field
        self.message = message
        self.line = line
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = [_display_name(self.path)]
        if self.line is not None:
            where.append(f"line {self.line}")
        if self.offset is not None:
            where.append(f"offset {self.offset:#x}")
        head = ": ".join(where)
        if self.field:
            return escape_controls(f"{head}: {self.field} {self.message}")
        return escape_controls(f"{head}: {self.message}")

    def with_path(self, path) -> FormatError:
        """The same error naming another path (a reader given bytes, re-raised by a loader)."""
        return FormatError(path, self.offset, self.field, self.message, self.line, self.code)


class MissingFileError(MadviewError):
    """A file a ship needs that could not be found: says what was looked for and where."""

    #: the finding it stands for, where the loader knows one (MESH_MISSING at the .lod line, ...):
    #: what ``madview check`` reports (:func:`madview.ship.finding_of`)
    finding: Finding | None = None


class AnimationNotFound(MadviewError):
    """An animation name a .mad lacks; the message lists the names it has."""


class RenderError(MadviewError):
    """GL context or rendering failure (missing library, no display, ...)."""


class UsageError(MadviewError):
    """A bad command-line argument."""
