"""Bounds-checked little-endian reading shared by the binary format readers.

Every read checks the offset and size against the data length *before* it
reads or allocates, and raises :class:`madview.errors.FormatError` naming the
file, the offset, the field and what was expected.
"""

from __future__ import annotations

import functools
import os
import stat
import struct
import zlib
from pathlib import Path

import numpy as np

from madview.errors import FormatError


def load_bytes(source, kind: str) -> tuple[bytes, str | None]:
    """``source`` is a path, bytes-like, or an object with ``read_bytes()`` and ``display``.

    Returns (data, display_path).
    """
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source), None
    if hasattr(source, "read_bytes") and hasattr(source, "display"):
        return source.read_bytes(), source.display
    p = source if isinstance(source, Path) else Path(os.fspath(source))
    try:
        return _read_file(p), str(p)
    except FileNotFoundError:
        raise FormatError(str(p), None, "", f"no such {kind} file") from None
    except IsADirectoryError:
        raise FormatError(str(p), None, "", f"is a directory, expected a {kind} file") from None
    except OSError as e:
        raise FormatError(str(p), None, "", f"cannot be read: {e.strerror}") from None


_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_BINARY", 0) | getattr(os, "O_CLOEXEC", 0)


def _read_file(p: Path) -> bytes:
    """The file's bytes: for a regular file one ``fstat`` and one ``read`` of that size (what
    ``Path.read_bytes`` does, less its buffered layer, its ``lseek`` calls and the second
    ``read`` that finds the end; a short read goes on to the end); anything else (a pipe, a
    device, an empty file: /proc's report size 0) read to its end."""
    fd = os.open(p, _OPEN_FLAGS)
    try:
        st = os.fstat(fd)
        if stat.S_ISREG(st.st_mode) and st.st_size > 0:
            data = os.read(fd, st.st_size)
            if len(data) < st.st_size:  # a short read: the rest, whatever it is
                parts = [data]
                while chunk := os.read(fd, 1 << 20):
                    parts.append(chunk)
                data = b"".join(parts)
            return data
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(21, os.strerror(21), str(p))
        with os.fdopen(os.dup(fd), "rb", buffering=0) as fh:
            return fh.readall()
    finally:
        os.close(fd)


def only_format_errors(kind: str, what: str):
    """Decorate a reader's ``_read(data, path)`` so that only :class:`FormatError` escapes it.

    Anything else (a madview bug, whatever the bytes) becomes a FormatError with the code
    ``{kind}_INTERNAL`` naming ``what`` the file was read as; numpy's float warnings are off
    while it runs (the readers check values themselves). The one copy of this rule.
    """

    def wrap(fn):
        @functools.wraps(fn)
        def guarded(data, path):
            try:
                with np.errstate(all="ignore"):
                    return fn(data, path)
            except FormatError:
                raise
            except Exception as e:
                raise FormatError(
                    path,
                    None,
                    "",
                    f"cannot be read as {what} ({type(e).__name__}: {e})",
                    code=f"{kind}_INTERNAL",
                ) from e

        return guarded

    return wrap


class BinReader:
    def __init__(self, data: bytes, path: str | None):
        self.data = data
        self.size = len(data)
        self.path = path

    def error(self, offset: int | None, field: str, message: str) -> FormatError:
        return FormatError(self.path, offset, field, message)

    def require(self, offset: int, size: int, field: str) -> None:
        if offset < 0 or size < 0 or offset + size > self.size:
            if offset >= self.size or offset < 0:
                raise self.error(offset, field, f"is past the end of the file ({self.size} bytes)")
            raise self.error(
                offset,
                field,
                f"needs {size} bytes but the file ends after {self.size - offset} ({self.size} bytes)",
            )

    def _unpack(self, fmt: str, offset: int, field: str):
        n = struct.calcsize(fmt)
        self.require(offset, n, field)
        return struct.unpack_from(fmt, self.data, offset)[0]

    def u8(self, offset: int, field: str) -> int:
        return self._unpack("<B", offset, field)

    def u16(self, offset: int, field: str) -> int:
        return self._unpack("<H", offset, field)

    def u32(self, offset: int, field: str) -> int:
        return self._unpack("<I", offset, field)

    def s32(self, offset: int, field: str) -> int:
        return self._unpack("<i", offset, field)

    def f32(self, offset: int, field: str, finite: bool = True) -> float:
        v = self._unpack("<f", offset, field)
        if finite and not np.isfinite(v):
            raise self.error(offset, field, f"is {v}, expected a finite number")
        return v

    def count(self, offset: int, field: str, item_size: int, limit: int | None = None) -> int:
        """A signed 32-bit count that must be >= 0, <= limit, and fit in the file at item_size each."""
        n = self.s32(offset, field)
        if n < 0:
            raise self.error(offset, field, f"is {n}, expected a count >= 0")
        if limit is not None and n > limit:
            raise self.error(offset, field, f"is {n}, expected at most {limit}")
        if item_size and n * item_size > self.size:
            raise self.error(
                offset, field, f"is {n}: {n} x {item_size} bytes cannot fit in the file ({self.size} bytes)"
            )
        return n

    def array(self, offset: int, dtype, count: int, field: str) -> np.ndarray:
        dt = np.dtype(dtype)
        if count < 0:
            raise self.error(offset, field, f"count {count} is negative")
        nbytes = dt.itemsize * count
        if offset < 0 or offset + nbytes > self.size:
            raise self.error(
                offset,
                field,
                f"offset {offset:#x} + {count} x {dt.itemsize} bytes is past the end of the file ({self.size} bytes)",
            )
        return np.frombuffer(self.data, dtype=dt, count=count, offset=offset)

    def cstring(self, offset: int, field: str, start: int = 0, end: int | None = None) -> str:
        """A NUL-terminated string at ``offset`` that must lie within [start, end)."""
        end = self.size if end is None else end
        if offset < start or offset >= end:
            raise self.error(offset, field, f"string offset {offset:#x} is outside [{start:#x}, {end:#x})")
        nul = self.data.find(b"\0", offset, end)
        if nul < 0:
            raise self.error(offset, field, f"string at {offset:#x} has no NUL terminator before {end:#x}")
        return self.data[offset:nul].decode("latin-1")


def name_crc(name: str) -> int:
    """A .mad track's or .geo object's name CRC: the low 16 bits of zlib's CRC-32 of the name's
    latin-1 bytes (no NUL, no case change). FORMATS.md gives both formats this one rule."""
    return zlib.crc32(name.encode("latin-1")) & 0xFFFF
