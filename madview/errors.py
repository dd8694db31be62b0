"""One exception family for everything madview reports to a user.

Every error a user can cause (bad file, missing file, bad argument) is a
:class:`MadviewError`; the CLI prints it on one line and exits 2.
"""

from __future__ import annotations

import os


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
        self, path, offset: int | None, field: str, message: str, line: int | None = None, code: str | None = None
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
            return f"{head}: {self.field} {self.message}"
        return f"{head}: {self.message}"

    def with_path(self, path) -> FormatError:
        """The same error naming another path (a reader given bytes, re-raised by a loader)."""
        return FormatError(path, self.offset, self.field, self.message, self.line, self.code)


class MissingFileError(MadviewError):
    """A file a ship needs that could not be found: says what was looked for and where."""


class AnimationNotFound(MadviewError):
    """An animation name a .mad lacks; the message lists the names it has."""


class RenderError(MadviewError):
    """GL context or rendering failure (missing library, no display, ...)."""


class UsageError(MadviewError):
    """A bad command-line argument."""
