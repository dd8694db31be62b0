"""Homeworld .MAD mesh animations ("Mellonn", version 0.91): read, write, build.

Layout (FORMATS.md): a 40-byte header, ``nAnimations`` x 16-byte animation
records at offset 40, ``nObjects`` x 48-byte track records at ``objPath``, per
track ``times[n]``, ``tcb[n][3]``, ``x[n] y[n] z[n] h[n] p[n] b[n]``, and the
string block as the last ``stringBlockLength`` bytes of the file.

The reader checks every count, offset and value before it touches the data,
and raises :class:`madview.errors.FormatError` naming the file, the offset of
the offending field, the field and what was expected.  Problems the game
tolerates (a header ``stringBlock`` offset that disagrees with where the game
really finds the strings, a stale nameCRC, a strange fps) are reported as
:class:`madview.findings.Finding` in ``MadFile.findings`` instead.

Arrays returned by :func:`read` are **read-only views** into the file's bytes
(no copy is made; ``values`` is a transposed view when the six channels lie
one after another, as every writer lays them out).  Copy them
(``np.array(track.values)``) before changing them in place.
"""

from __future__ import annotations

import math
import re
import struct
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import overload

import numpy as np

from madview.errors import AnimationNotFound, FormatError, _display_name
from madview.findings import ERROR, INFO, WARNING, Finding
from madview.formats._binary import load_bytes, name_crc, only_format_errors

__all__ = [
    "MAD_IDENT",
    "MAD_VERSION",
    "MAX_ANIMATIONS",
    "HEADER_DTYPE",
    "ANIMATION_DTYPE",
    "TRACK_DTYPE",
    "CHANNELS",
    "MadAnimation",
    "MadTrack",
    "MadFile",
    "read",
    "write",
    "build",
    "frame_time",
    "name_crc",
]

MAD_IDENT = b"Mellonn\0"
MAD_VERSION = np.float32(0.91)
MAD_VERSION_BYTES = b"\xc3\xf5\x68\x3f"
MAX_ANIMATIONS = 32
HEADER_SIZE = 40
CHANNELS = ("x", "y", "z", "h", "p", "b")

HEADER_DTYPE = np.dtype(
    [
        ("identifier", "V8"),
        ("version", "<f4"),
        ("string_block_length", "<i4"),
        ("string_block", "<u4"),
        ("length", "<f4"),
        ("fps", "<f4"),
        ("n_objects", "<i4"),
        ("obj_path", "<u4"),
        ("n_animations", "<i4"),
    ]
)
ANIMATION_DTYPE = np.dtype([("name", "<u4"), ("start", "<f4"), ("end", "<f4"), ("flags", "<u4")])
TRACK_DTYPE = np.dtype(
    [
        ("name", "<u4"),
        ("name_crc", "<u2"),
        ("pad", "V2"),
        ("animation_bits", "<u4"),
        ("n_keyframes", "<i4"),
        ("times", "<u4"),
        ("parameters", "<u4"),
        ("path", "<u4", (6,)),
    ]
)
assert HEADER_DTYPE.itemsize == HEADER_SIZE
assert ANIMATION_DTYPE.itemsize == 16
assert TRACK_DTYPE.itemsize == 48

_F4 = np.dtype("<f4")
_HEADER_STRUCT = struct.Struct("<8sfiIffiIi")  # HEADER_DTYPE, for one unpack_from
_ANIM_STRUCT = struct.Struct("<IffI")  # ANIMATION_DTYPE
_TRACK_STRUCT = struct.Struct("<IH2sIiII6I")  # TRACK_DTYPE
assert _HEADER_STRUCT.size == HEADER_SIZE and _ANIM_STRUCT.size == 16 and _TRACK_STRUCT.size == 48


# --------------------------------------------------------------------------- helpers


@overload
def frame_time(frame: np.ndarray, fps: float | np.floating) -> np.ndarray: ...
@overload
def frame_time(frame: float | np.number, fps: float | np.floating) -> np.float32: ...
def frame_time(frame: np.ndarray | float | np.number, fps: float | np.floating) -> np.ndarray | np.float32:
    """``float32(frame) / float32(fps)``, bit-exact (works element-wise on arrays too)."""
    f = np.asarray(frame).astype(np.float32) / np.float32(fps)
    return f if f.ndim else np.float32(f)


def _f32(x) -> float:
    """A value rounded to float32, held as a Python float."""
    return float(np.float32(x))


# --------------------------------------------------------------------------- data classes


@dataclass
class MadAnimation:
    """One ``[start, end]`` window of the file's timeline (seconds, exact float32 values)."""

    name: str
    start: float
    end: float
    flags: int = 0

    @property
    def loop(self) -> bool:
        return bool(self.flags & 1)


@dataclass(eq=False)
class MadTrack:
    """One object's keys, the two padding keys included."""

    name: str
    animation_bits: int
    times: np.ndarray  # float32 (n,)
    tcb: np.ndarray  # float32 (n, 3): tension, continuity, bias
    values: np.ndarray  # float32 (n, 6): x, y, z, h, p, b
    name_crc: int = 0
    pad: bytes = b"\0\0"

    def takes_part(self, anim_index: int) -> bool:
        return bool((self.animation_bits >> int(anim_index)) & 1) if 0 <= anim_index < 32 else False

    @property
    def n_keys(self) -> int:
        return int(len(self.times))

    @property
    def real_times(self) -> np.ndarray:
        return self.times[1:-1]

    @property
    def real_values(self) -> np.ndarray:
        return self.values[1:-1]

    @property
    def real_tcb(self) -> np.ndarray:
        return self.tcb[1:-1]

    def __eq__(self, other) -> bool:
        if not isinstance(other, MadTrack):
            return NotImplemented
        return (
            self.name == other.name
            and self.animation_bits == other.animation_bits
            and self.name_crc == other.name_crc
            and bytes(self.pad) == bytes(other.pad)
            and np.array_equal(self.times, other.times)
            and np.array_equal(self.tcb, other.tcb)
            and np.array_equal(self.values, other.values)
        )

    # mutable, compared by value; typeshed types object.__hash__ as a method, None is Python's "unhashable"
    __hash__ = None  # type: ignore[assignment]


class _KeyArray:
    """``MadTrack.times`` / ``tcb`` / ``values`` of a track :func:`read` made without building
    them: the reader stores ``_keys = (file bytes, n, offset of times)`` (the writer's layout,
    checked) and the view is made on first use, then kept in the instance (a non-data
    descriptor, like ``functools.cached_property``: after that, or when the field was set by
    ``__init__`` or assignment, the attribute is a plain instance attribute)."""

    __slots__ = ("name", "shape")

    def __init__(self, name: str, shape):
        self.name = name
        self.shape = shape  # (n, data, offset) -> (shape, offset, strides)

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        try:
            data, nk, t = obj._keys
        except AttributeError:
            raise AttributeError(f"{type(obj).__name__!r} object has no attribute {self.name!r}") from None
        shape, offset, strides = self.shape(nk, t)
        a = np.ndarray(shape, _F4, data, offset, strides)
        setattr(obj, self.name, a)  # an instance attribute from now on (not via __dict__: that
        return a  # would give every track a dict of its own)


# the canonical layout per track: times[n] at t, tcb[n][3] at t + 4n, x[n] .. b[n] from t + 16n
for _field, _shape in (
    ("times", lambda n, t: ((n,), t, None)),
    ("tcb", lambda n, t: ((n, 3), t + 4 * n, None)),
    ("values", lambda n, t: ((n, 6), t + 16 * n, (4, 4 * n))),
):
    setattr(MadTrack, _field, _KeyArray(_field, _shape))
del _field, _shape


@dataclass
class MadFile:
    """A whole .MAD file.

    ``length`` is the header's informational total time; ``None`` (only in
    objects built in code) makes :func:`write` store ``sum(end - start)`` as
    float32.  ``path`` and ``findings`` are not compared by ``==``.
    """

    animations: list[MadAnimation]
    tracks: list[MadTrack]
    fps: float = 30.0
    length: float | None = 0.0
    version: float = float(MAD_VERSION)
    path: str | None = field(default=None, compare=False)
    findings: list[Finding] = field(default_factory=list, compare=False, repr=False)
    #: the file offset of the track records (the header's objPath) when read from a file, else None:
    #: track i's record is at ``track_table + 48 * i``, animation i's at ``40 + 16 * i``
    track_table: int | None = field(default=None, compare=False, repr=False)

    def animation_names(self) -> list[str]:
        return [a.name for a in self.animations]

    def find_animation(self, name: str) -> int:
        """Index of the animation called ``name``, compared case-insensitively (as the game does)."""
        want = name.casefold()
        for i, a in enumerate(self.animations):
            if a.name.casefold() == want:
                return i
        where = _display_name(self.path)
        if self.animations:
            have = ", ".join(repr(a.name) for a in self.animations)
            raise AnimationNotFound(f"{where}: no animation {name!r}; the file has {have}")
        raise AnimationNotFound(f"{where}: no animation {name!r}; the file has no animations")

    def track(self, name: str) -> MadTrack | None:
        """The first track called ``name`` (exact, case-sensitive, as the game binds them)."""
        for t in self.tracks:
            if t.name == name:
                return t
        return None

    def total_length(self) -> float:
        """``sum(end - start)`` over the animations, in float32 as the writer computes it."""
        total = np.float32(0.0)
        for a in self.animations:
            total = np.float32(total + (np.float32(a.end) - np.float32(a.start)))
        return float(total)


# --------------------------------------------------------------------------- reader


class _Reader:
    def __init__(self, data: bytes, path: str | None):
        self.data = data
        self.size = len(data)
        self.path = path
        self.findings: list[Finding] = []
        self.reported: set[int] = set()  # field offsets already reported (a name read twice)

    def err(self, offset: int | None, fld: str, message: str, code: str) -> FormatError:
        return FormatError(self.path, offset, fld, message, code=code)

    def finding(self, code: str, severity: str, message: str, offset: int | None = None, objects=()) -> None:
        self.findings.append(
            Finding(code, severity, message, file=self.path, offset=offset, objects=list(objects))
        )

    def past_end(self, offset: int, nbytes: int, what: str) -> str:
        if offset >= self.size:
            return f"{offset:#x} is past the end of the file ({self.size} bytes)"
        return f"{offset:#x} + {nbytes} bytes for {what} runs past the end of the file ({self.size} bytes)"


def read(source) -> MadFile:
    """Read a .MAD from a path, bytes, or a resource with ``read_bytes()`` and ``display``."""
    return _read(*load_bytes(source, "MAD"))


@only_format_errors("MAD", "a MAD file")
def _read(data: bytes, path: str | None) -> MadFile:
    m = _read_canonical(data, path)
    return _read_checked(data, path) if m is None else m


_MAGIC = MAD_IDENT + MAD_VERSION_BYTES
_CONTROL = re.compile("[\x01-\x1f\x7f-\x9f]")  # _UNPRINTABLE less NUL: a string block's separators
_VERSION = float(MAD_VERSION)
_SMALL_SPAN = 1 << 16  # floats: up to this, key order in one pass over all key data (fewer numpy calls)


def _read_canonical(data: bytes, path: str | None) -> MadFile | None:
    """The file every writer makes, read in one pass, or None: then :func:`_read_checked` reads it
    (and says what is wrong). Taken only when nothing can be wrong or worth a finding but a stale
    nameCRC: header fields that agree, printable names, every track in the canonical layout
    (times, tcb, x..b back to back) with the tracks one after another, in record order, between
    the tables and the string block, every key finite, key times strictly increasing. What it
    returns is what ``_read_checked`` returns for the same bytes (tests/formats/test_mad.py
    compares them); the key arrays are made on first use (:class:`_KeyArray`)."""
    size = len(data)
    if size < HEADER_SIZE or data[:12] != _MAGIC:
        return None
    _, _, sb_len, sb_off, length, fps, n_obj, obj_path, n_anim = _HEADER_STRUCT.unpack_from(data, 0)
    table_end = HEADER_SIZE + 16 * n_anim
    rec_end = obj_path + 48 * n_obj
    sb_start = size - sb_len
    if not (
        0 <= n_anim <= MAX_ANIMATIONS
        and n_obj > 0
        and table_end <= obj_path
        and rec_end <= sb_start
        and sb_off == sb_start
        and sb_len >= 0
        and 0.0 < fps < _INF
    ):
        return None
    text = data[sb_start:].decode("latin-1")
    if _CONTROL.search(text):
        return None
    find = text.find
    new = object.__new__
    animations = []
    for name_off, start, end, flags in _ANIM_STRUCT.iter_unpack(data[HEADER_SIZE:table_end]):
        nul = find("\0", name_off) if name_off < sb_len else -1
        if nul < 0 or not -_INF < start <= end < _INF:
            return None
        a = new(MadAnimation)
        a.name = text[name_off:nul]
        a.start = start
        a.end = end
        a.flags = flags
        animations.append(a)
    # the key data: from the first track's times to the string block, every track's keys one
    # after another in record order (checked below, track by track)
    k0 = _TRACK_STRUCT.unpack_from(data, obj_path)[5]
    n = (sb_start - k0) >> 2
    if k0 < rec_end or k0 & 3 or n < 1:
        return None
    keys = np.frombuffer(data, _F4, n, k0)
    # a NaN or an infinity anywhere makes the sum non-finite (so does an overflow: then
    # _read_checked looks closer)
    if not math.isfinite(np.add.reduce(keys)):
        return None
    # key times strictly increasing: one comparison over all the key data, then each track's
    # n - 1 pairs among its times looked up in the bytes of the result (many keys: see below)
    dec = (keys[1:] <= keys[:-1]).tobytes().find if n <= _SMALL_SPAN else None
    findings: list[Finding] = []
    tracks: list[MadTrack] = []
    end = k0
    for name_off, crc, pad, bits, nk, t, p, cx, cy, cz, ch, cp, cb in _TRACK_STRUCT.iter_unpack(
        data[obj_path:rec_end]
    ):
        q = 4 * nk
        if not (
            t == end
            and nk >= 2
            and p == t + q
            and cx == p + 3 * q
            and cy == cx + q
            and cz == cy + q
            and ch == cz + q
            and cp == ch + q
            and cb == cp + q
            and name_off < sb_len
        ):
            return None
        end = cb + q
        if dec is not None:
            o = (t - k0) >> 2
            if dec(b"\1", o, o + nk - 1) >= 0:
                return None
        nul = find("\0", name_off)
        if nul < 0:
            return None
        name = text[name_off:nul]
        if crc and crc != zlib.crc32(data[sb_start + name_off : sb_start + nul]) & 0xFFFF:
            findings.append(_crc_finding(path, len(tracks), name, crc, obj_path))
        tr = new(MadTrack)  # what __init__ sets, but the key arrays: made on first use
        tr.name = name
        tr.animation_bits = bits
        tr.name_crc = crc
        tr.pad = pad
        tr._keys = (data, nk, t)  # type: ignore[attr-defined]
        tracks.append(tr)
    if end != sb_start:
        return None
    if dec is None:  # many keys: only the times, one view per track
        times = np.concatenate([t.times for t in tracks])
        dec_all = times[1:] <= times[:-1]
        dec_all[np.cumsum([t.n_keys for t in tracks[:-1]], dtype=np.int64) - 1] = False  # across two tracks
        if dec_all.any():
            return None
    return MadFile(animations, tracks, fps, length, _VERSION, path, findings, track_table=obj_path)


def _crc_finding(path, i: int, name: str, crc: int, obj_path: int) -> Finding:
    return Finding(
        "MAD_NAME_CRC",
        INFO,
        f"track {i} {name!r} stores nameCRC {crc:#06x}, the name's CRC is {name_crc(name):#06x} "
        "(ignored on load, recomputed on write)",
        file=path,
        offset=obj_path + 48 * i + 4,
        objects=[name],
    )


def _read_checked(data: bytes, path: str | None) -> MadFile:
    r = _Reader(data, path)
    size = r.size

    # ---- header
    if size < HEADER_SIZE:
        raise r.err(
            0, "header", f"needs {HEADER_SIZE} bytes but the file has only {size}", code="MAD_TRUNCATED"
        )
    ident = data[0:8]
    if ident != MAD_IDENT:
        raise r.err(
            0, "identifier", f"is {ident!r}, expected {MAD_IDENT!r} (not a MAD file)", code="MAD_IDENT"
        )
    vbytes = data[8:12]
    if vbytes != MAD_VERSION_BYTES:
        v = float(np.frombuffer(vbytes, _F4)[0])
        raise r.err(
            8,
            "version",
            f"is {v!r} (bytes {vbytes.hex(' ')}), expected 0.91 (bytes {MAD_VERSION_BYTES.hex(' ')})",
            code="MAD_VERSION",
        )
    # one struct call: the header's fields as Python numbers (the float32s widened exactly)
    _, _, sb_len, sb_off, length, fps, n_obj, obj_path, n_anim = _HEADER_STRUCT.unpack_from(data, 0)

    if not 0 <= n_anim <= MAX_ANIMATIONS:
        raise r.err(36, "nAnimations", f"is {n_anim}, expected 0..{MAX_ANIMATIONS}", code="MAD_ANIM_COUNT")
    table_end = HEADER_SIZE + 16 * n_anim
    if table_end > size:
        raise r.err(
            36,
            "nAnimations",
            f"is {n_anim}: the animation table (40 + {n_anim} x 16 = {table_end} bytes) "
            f"runs past the end of the file ({size} bytes)",
            code="MAD_ANIM_COUNT",
        )
    if n_obj < 0:
        raise r.err(28, "nObjects", f"is {n_obj}, expected a count >= 0", code="MAD_OBJ_COUNT")
    if n_obj * TRACK_DTYPE.itemsize > size:
        raise r.err(
            28,
            "nObjects",
            f"is {n_obj}: {n_obj} x 48 bytes cannot fit in the file ({size} bytes)",
            code="MAD_OBJ_COUNT",
        )
    if n_obj:
        if obj_path < table_end:
            raise r.err(
                32,
                "objPath",
                f"is {obj_path:#x}, inside the header and animation table (0..{table_end:#x}); "
                f"expected >= {table_end:#x}",
                code="MAD_OBJ_PATH",
            )
        if obj_path + 48 * n_obj > size:
            raise r.err(
                32, "objPath", r.past_end(obj_path, 48 * n_obj, f"{n_obj} track records"), code="MAD_OBJ_PATH"
            )
    if sb_len < 0:
        raise r.err(12, "stringBlockLength", f"is {sb_len}, expected a length >= 0", code="MAD_STRING_BLOCK")
    if sb_len > size:
        raise r.err(
            12,
            "stringBlockLength",
            f"is {sb_len}, more than the whole file ({size} bytes)",
            code="MAD_STRING_BLOCK",
        )
    sb_start = size - sb_len  # the game takes the LAST sb_len bytes
    if sb_off != sb_start:
        # a plausible offset (past the tables, inside the file) whose block runs past the end:
        # the file was cut short (a failed copy) and the last bytes are not the strings
        cut = sb_off + sb_len > size and max(table_end, obj_path + 48 * n_obj) <= sb_off < size
        r.finding(
            "MAD_STRING_BLOCK_OFFSET",
            ERROR if cut else WARNING,
            f"header stringBlock offset is {sb_off:#x} + stringBlockLength {sb_len} = {sb_off + sb_len:#x}, "
            + (
                f"past the end of the file ({size:#x} bytes): the file is cut short (a failed copy?) and the "
                f"game reads the last {sb_len} bytes, at {sb_start:#x}, as the strings: wrong names"
                if cut
                else f"not the end of the file ({size:#x}); the game ignores the field and reads the last "
                f"{sb_len} bytes, at {sb_start:#x}, as the strings (so does madview); a writer makes both agree"
            ),
            offset=16,
        )
    if not math.isfinite(fps) or fps <= 0:
        r.finding("MAD_FPS", WARNING, f"framesPerSecond is {fps!r}, expected a positive rate", offset=24)

    def string(rel: int, field_offset: int, fld: str) -> str:
        if rel >= sb_len:
            raise r.err(
                field_offset,
                fld,
                f"is {rel:#x}, past the end of the string block ({sb_len} bytes at {sb_start:#x})",
                code="MAD_STRING",
            )
        nul = data.find(b"\0", sb_start + rel, size)
        if nul < 0:
            raise r.err(
                field_offset,
                fld,
                f"{rel:#x} (file offset {sb_start + rel:#x}): the string has no NUL before the end of the file",
                code="MAD_STRING",
            )
        text = data[sb_start + rel : nul].decode("latin-1")
        if _UNPRINTABLE.search(text) and field_offset not in r.reported:
            r.reported.add(field_offset)
            r.finding(
                "MAD_NAME_NOT_PRINTABLE",
                ERROR,
                f"{fld} {rel:#x} (file offset {sb_start + rel:#x}) gives {text[:40]!r}: control bytes in a "
                "name; the string block is damaged or the offset points into other data",
                offset=field_offset,
            )
        return text

    # ---- animation table
    animations: list[MadAnimation] = []
    for i, (name_off, start, end, flags) in enumerate(_ANIM_STRUCT.iter_unpack(data[HEADER_SIZE:table_end])):
        rec = HEADER_SIZE + 16 * i
        s0 = sb_start + name_off
        nul = data.find(b"\0", s0, size) if name_off < sb_len else -1
        name = data[s0:nul].decode("latin-1")
        if nul < 0 or _UNPRINTABLE.search(name):
            name = string(name_off, rec, f"animation {i} name offset")  # raises or reports, saying why
        if -_INF < start <= end < _INF:
            animations.append(MadAnimation(name, start, end, flags))
            continue
        label = f"animation {i} {name!r}"
        if not math.isfinite(start):
            raise r.err(
                rec + 4,
                f"{label} startTime",
                f"is {start!r}, expected a finite number",
                code="MAD_ANIM_TIMES",
            )
        if not math.isfinite(end):
            raise r.err(
                rec + 8, f"{label} endTime", f"is {end!r}, expected a finite number", code="MAD_ANIM_TIMES"
            )
        if start > end:
            raise r.err(
                rec + 4,
                f"{label} startTime",
                f"{start!r} is after its endTime {end!r}",
                code="MAD_ANIM_TIMES",
            )
        animations.append(MadAnimation(name, start, end, flags))

    # ---- track records: every count and offset checked before any key data is read. One pass in
    # Python integers over the records (a ship has a few dozen tracks: cheaper than numpy's per-call
    # cost); a file it finds fault with gets the exact first error from _bad_records.
    tracks: list[MadTrack] = []
    if n_obj:
        rec_end = obj_path + 48 * n_obj
        rows = list(_TRACK_STRUCT.iter_unpack(data[obj_path:rec_end]))
        sound = True
        canon = []  # per track: times, tcb, x..b back to back (every writer's layout)
        # an array overlapping the header and animation table, the records or the string block
        overlap = max(table_end, rec_end) > sb_start
        tiled = True  # canonical tracks one after another: one finiteness pass over all the keys
        span_start = span_end = -1
        for _, _, _, _, nk, t, p, cx, cy, cz, ch, cp, cb in rows:
            q = 4 * nk
            if nk < 2 or q > size:
                sound = False
                break
            if p == t + q and cx == p + 3 * q and cy == cx + q and cz == cy + q and ch == cz + q:
                if cp == ch + q and cb == cp + q:
                    e = cb + q
                    if e > size:
                        sound = False
                        break
                    if t < table_end or e > sb_start or (t < rec_end and e > obj_path):
                        overlap = True
                    if t != span_end:
                        if span_end >= 0:
                            tiled = False
                        span_start = t
                    span_end = e
                    canon.append(True)
                    continue
            tiled = False
            for a, e in ((t, t + q), (p, p + 3 * q), (cx, cx + q), (cy, cy + q), (cz, cz + q), (ch, ch + q)):
                if a < table_end or e > sb_start or (a < rec_end and e > obj_path):
                    overlap = True
                if e > size:
                    sound = False
            e = cp + q
            if cp < table_end or e > sb_start or (cp < rec_end and e > obj_path):
                overlap = True
            e2 = cb + q
            if cb < table_end or e2 > sb_start or (cb < rec_end and e2 > obj_path):
                overlap = True
            if not sound or e > size or e2 > size:
                sound = False
                break
            canon.append(False)
        if not sound or overlap:
            recs = np.frombuffer(data, TRACK_DTYPE, n_obj, obj_path)
            n = recs["n_keyframes"].astype(np.int64)
            if not sound:
                _bad_records(r, recs, n, obj_path, string)  # raises
            # key arrays must lie between the track records / animation table and the string block
            _overlaps(r, _key_arrays(recs), n, recs, obj_path, table_end, sb_start, string)
        if not tiled:
            # the canonical tracks may still tile one region in another order
            blocks = sorted((row[5], row[5] + 40 * row[4]) for row, c in zip(rows, canon) if c)
            tiled = len(blocks) == n_obj and all(a[1] == b[0] for a, b in zip(blocks, blocks[1:]))
            if tiled:
                span_start, span_end = blocks[0][0], blocks[-1][1]
        if tiled:
            span = np.frombuffer(data, _F4, (span_end - span_start) // 4, span_start)
            finite_known = np.count_nonzero(np.isfinite(span)) == span.size
        else:
            finite_known = False

        all_times = []
        ends = []  # index in all the times of each track's last key
        n_keys = -1
        ndarray = np.ndarray
        for i, (name_off, crc, pad, bits, nk, t, p, cx, cy, cz, ch, cp, cb) in enumerate(rows):
            s0 = sb_start + name_off
            nul = data.find(b"\0", s0, size) if name_off < sb_len else -1
            raw = data[s0:nul]
            name = raw.decode("latin-1")
            if nul < 0 or _UNPRINTABLE.search(name):
                name = string(name_off, obj_path + 48 * i, f"track {i} name offset")  # raises or reports
            q = 4 * nk
            if canon[i]:
                times = ndarray((nk,), _F4, data, t)
                tcb = ndarray((nk, 3), _F4, data, p)
                values = ndarray((nk, 6), _F4, data, cx, (4, q))
                if not finite_known and not np.isfinite(ndarray((10 * nk,), _F4, data, t)).all():
                    _raise_nonfinite(
                        r, f"track {i} {name!r}", times, tcb, values, t, p, (cx, cy, cz, ch, cp, cb)
                    )
            else:
                po = (cx, cy, cz, ch, cp, cb)
                times = np.frombuffer(data, _F4, nk, t)
                tcb = np.frombuffer(data, _F4, 3 * nk, p).reshape(nk, 3)
                values = np.stack([np.frombuffer(data, _F4, nk, o) for o in po], axis=1)
                values.flags.writeable = False
                if not (np.isfinite(times).all() and np.isfinite(tcb).all() and np.isfinite(values).all()):
                    _raise_nonfinite(r, f"track {i} {name!r}", times, tcb, values, t, p, po)
            all_times.append(times)
            n_keys += nk
            ends.append(n_keys)
            if crc and crc != zlib.crc32(raw) & 0xFFFF:
                r.findings.append(_crc_finding(path, i, name, crc, obj_path))
            tracks.append(MadTrack(name, bits, times, tcb, values, crc, pad))

        # strictly increasing key times: every track in one comparison (the pairs across two tracks
        # dropped); _key_order says where and why
        flat = np.concatenate(all_times)
        dec = flat[1:] <= flat[:-1]
        ends.pop()
        dec[ends] = False
        if np.count_nonzero(dec):
            _key_order(r, tracks, rows, animations)

    return MadFile(
        animations,
        tracks,
        fps=fps,
        length=length,
        version=float(MAD_VERSION),
        path=path,
        findings=r.findings,
        track_table=obj_path,
    )


_UNPRINTABLE = re.compile("[\x00-\x1f\x7f-\x9f]")
_INF = math.inf


def _key_arrays(recs) -> list[tuple[str, np.ndarray, int, str]]:
    """(field, file offsets of every track, bytes per key, what) for the eight key arrays."""
    checks = [("times", recs["times"].astype(np.int64), 4, "times")]
    checks.append(("parameters", recs["parameters"].astype(np.int64), 12, "tension/continuity/bias"))
    paths = recs["path"].astype(np.int64)
    for k, ch in enumerate(CHANNELS):
        checks.append((f"path {ch}", paths[:, k], 4, f"{ch} values"))
    return checks


def _bad_records(r: _Reader, recs, n, obj_path: int, string) -> None:
    """Raise the first error of the track records' counts and offsets (the one pass found one):
    a count under 2 first, then a count too big for the file, then the first array past the end."""
    size = r.size
    for wrong, why in (
        (n < 2, "is {k}, expected >= 2 (the two padding keys are included)"),
        # an upper bound first, so that the products below cannot be absurd
        (n * 4 > size, "is {k}: {k} keys cannot fit in the file ({size} bytes)"),
    ):
        bad = np.flatnonzero(wrong)
        if bad.size:
            i = int(bad[0])
            raise r.err(
                obj_path + 48 * i + 12,
                f"{_track_label(string, recs, i, obj_path)} nKeyframes",
                why.format(k=int(n[i]), size=size),
                code="MAD_KEY_COUNT",
            )
    first_bad = None
    for j, (fname, offs, per_key, what) in enumerate(_key_arrays(recs)):
        over = offs + n * per_key > size
        if over.any():
            i = int(np.flatnonzero(over)[0])
            if first_bad is None or (i, j) < first_bad[:2]:
                first_bad = (i, j, fname, int(offs[i]), per_key, what)
    if first_bad is None:  # the one pass and this one disagree: a madview bug (MAD_INTERNAL)
        raise AssertionError("the track records were found at fault, but no field is")
    i, j, fname, off, per_key, what = first_bad
    label = _track_label(string, recs, i, obj_path)
    fofs = obj_path + 48 * i + (16 if j == 0 else 20 if j == 1 else 24 + 4 * (j - 2))
    raise r.err(
        fofs,
        f"{label} {fname} offset",
        r.past_end(off, int(n[i]) * per_key, f"{int(n[i])} keys' {what}"),
        code="MAD_KEY_OFFSET",
    )


def _key_order(r: _Reader, tracks: list[MadTrack], rows, animations: list[MadAnimation]) -> None:
    """Key times that do not increase (the one comparison found some): MAD_PADDING findings for
    trailing padding keys placed by FORMATS.md's rule, MAD_KEY_ORDER for the first other one."""
    n = np.array([t.n_keys for t in tracks], np.int64)
    flat = np.concatenate([t.times for t in tracks])
    dec = flat[1:] <= flat[:-1]
    dec[np.cumsum(n)[:-1] - 1] = False
    # FORMATS.md puts the trailing padding key at the TABLE's last animation's end + 1, and the
    # table need not be in time order: a writer that follows the rule to the letter puts that
    # key at or before a later window's keys. The game never checks; accept it, say so.
    if animations and dec.any():
        pad_time = np.float32(np.float32(animations[-1].end) + np.float32(1.0))
        last = np.cumsum(n) - 2  # dec index of (key n-1 vs key n-2) per track
        spec_pad = (n >= 3) & (np.array([t.times[-1] for t in tracks], _F4) == pad_time) & dec[last]
        for i in np.flatnonzero(spec_pad).tolist():
            t = tracks[i]
            r.finding(
                "MAD_PADDING",
                WARNING,
                f"track {i} {t.name!r}: the trailing padding key is at {float(pad_time):g} s (the table's "
                f"last animation {animations[-1].name!r} ends at {animations[-1].end:g} s, + 1), not after "
                f"key {t.n_keys - 2} at {float(t.times[-2]):g} s: the last segment's outgoing tangent uses "
                "it (a padding key after the latest key time keeps the curve smooth)",
                offset=rows[i][5] + 4 * (t.n_keys - 1),
                objects=[t.name],
            )
        dec[last[spec_pad]] = False
    if dec.any():
        j = int(np.flatnonzero(dec)[0]) + 1
        i = int(np.searchsorted(np.cumsum(n), j, side="right"))
        k = j - int(np.cumsum(n)[i - 1] if i else 0)
        times = tracks[i].times
        raise r.err(
            rows[i][5] + 4 * k,
            f"track {i} {tracks[i].name!r} time of key {k}",
            f"is {float(times[k])!r}, not after key {k - 1}'s {float(times[k - 1])!r}: "
            "key times must be strictly increasing",
            code="MAD_KEY_ORDER",
        )


def _overlaps(r: _Reader, checks, n, recs, obj_path: int, table_end: int, sb_start: int, string) -> None:
    """MAD_DATA_OVERLAP (an error finding, the game reads on): a key array that overlaps the
    header and animation table, the track records or the string block."""
    n_obj = len(n)
    regions = [
        (0, table_end, "the header and animation table"),
        (obj_path, obj_path + 48 * n_obj, "the track records"),
    ]
    regions.append((sb_start, r.size, "the string block"))
    seen = 0
    tables_end = max(table_end, obj_path + 48 * n_obj)
    if tables_end > sb_start:
        r.finding(
            "MAD_DATA_OVERLAP",
            ERROR,
            f"the animation table and track records end at {tables_end:#x}, inside the string block "
            f"(the last {r.size - sb_start} bytes, from {sb_start:#x}): the file does not agree with its header",
            offset=12,
        )
        seen += 1
    # one pass over every key array first: the usual file has no overlap at all
    offs_all = np.stack([c[1] for c in checks])
    ends_all = offs_all + np.array([c[2] for c in checks], np.int64)[:, None] * n
    live = n > 0
    if not any(hi > lo and ((offs_all < hi) & (ends_all > lo) & live).any() for lo, hi, _ in regions):
        return
    for j, (fname, offs, per_key, _what) in enumerate(checks):
        ends = offs + n * per_key
        for lo, hi, what in regions:
            if hi <= lo:
                continue
            bad = np.flatnonzero((offs < hi) & (ends > lo) & (n > 0))
            if not bad.size or seen >= 3:
                continue
            seen += 1
            i = int(bad[0])
            fofs = obj_path + 48 * i + (16 if j == 0 else 20 if j == 1 else 24 + 4 * (j - 2))
            r.finding(
                "MAD_DATA_OVERLAP",
                ERROR,
                f"{_track_label(string, recs, i, obj_path)} {fname} offset: {int(offs[i]):#x}..{int(ends[i]):#x} "
                f"overlaps {what} ({lo:#x}..{hi:#x})"
                + (f" ({bad.size} tracks)" if bad.size > 1 else "")
                + ": the file does not agree with its header (cut short, or a damaged offset)",
                offset=fofs,
            )


def _track_label(string, recs, i: int, obj_path: int) -> str:
    """``track 3 'LWing'`` (the name read only when its offset is sound)."""
    try:
        return f"track {i} {string(int(recs['name'][i]), obj_path + 48 * i, f'track {i} name offset')!r}"
    except FormatError:
        return f"track {i}"


def _raise_nonfinite(r: _Reader, label, times, tcb, values, t_off, p_off, po):
    bad = ~np.isfinite(times)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise r.err(
            t_off + 4 * k,
            f"{label} time of key {k}",
            f"is {float(times[k])!r}, expected a finite number",
            code="MAD_NOT_FINITE",
        )
    bad = ~np.isfinite(tcb)
    if bad.any():
        k, c = (int(x) for x in np.argwhere(bad)[0])
        what = ("tension", "continuity", "bias")[c]
        raise r.err(
            p_off + 12 * k + 4 * c,
            f"{label} {what} of key {k}",
            f"is {float(tcb[k, c])!r}, expected a finite number",
            code="MAD_NOT_FINITE",
        )
    bad = ~np.isfinite(values)
    k, c = (int(x) for x in np.argwhere(bad)[0])
    raise r.err(
        po[c] + 4 * k,
        f"{label} {CHANNELS[c]} value of key {k}",
        f"is {float(values[k, c])!r}, expected a finite number",
        code="MAD_NOT_FINITE",
    )


# --------------------------------------------------------------------------- writer


def _encode_name(name: str, what: str) -> bytes:
    try:
        b = name.encode("latin-1")
    except UnicodeEncodeError:
        raise ValueError(
            f"{what} {name!r} cannot be written: only latin-1 characters fit a MAD string"
        ) from None
    if b"\0" in b:
        raise ValueError(f"{what} {name!r} contains a NUL character")
    return b


def write(mad: MadFile) -> bytes:
    """The file's bytes in the canonical layout (FORMATS.md); nameCRC recomputed."""
    n_anim = len(mad.animations)
    if n_anim > MAX_ANIMATIONS:
        raise ValueError(f"a MAD file holds at most {MAX_ANIMATIONS} animations, this one has {n_anim}")
    n_obj = len(mad.tracks)

    # strings: animation names first, then object names
    names = [_encode_name(a.name, "animation name") for a in mad.animations]
    names += [_encode_name(t.name, "track name") for t in mad.tracks]
    name_offsets = []
    pos = 0
    for b in names:
        name_offsets.append(pos)
        pos += len(b) + 1
    string_block = b"".join(b + b"\0" for b in names)

    # key data
    arrays = []
    for i, t in enumerate(mad.tracks):
        times = np.asarray(t.times, dtype=_F4)
        nk = times.shape[0] if times.ndim == 1 else -1
        tcb = np.asarray(t.tcb, dtype=_F4)
        values = np.asarray(t.values, dtype=_F4)
        if nk < 2 or tcb.shape != (nk, 3) or values.shape != (nk, 6):
            raise ValueError(
                f"track {i} {t.name!r}: expected times (n,), tcb (n, 3), values (n, 6) with n >= 2, got "
                f"{times.shape}, {tcb.shape}, {values.shape}"
            )
        arrays.append((nk, times, tcb, values))
    counts = np.array([a[0] for a in arrays], dtype=np.int64)
    obj_path = HEADER_SIZE + 16 * n_anim
    data_start = obj_path + 48 * n_obj
    starts = data_start + 40 * np.concatenate([[0], np.cumsum(counts)[:-1]]) if n_obj else counts
    total_floats = int(counts.sum()) * 10
    sb_offset = data_start + 4 * total_floats
    out = bytearray(sb_offset + len(string_block))
    floats = np.frombuffer(out, _F4, total_floats, data_start)
    pos = 0
    for nk, times, tcb, values in arrays:
        floats[pos : pos + nk] = times
        floats[pos + nk : pos + 4 * nk] = tcb.reshape(-1)
        floats[pos + 4 * nk : pos + 10 * nk].reshape(6, nk)[...] = values.T
        pos += 10 * nk

    # records
    table = np.zeros(n_anim, dtype=ANIMATION_DTYPE)
    if n_anim:
        table["name"] = name_offsets[:n_anim]
        table["start"] = [a.start for a in mad.animations]
        table["end"] = [a.end for a in mad.animations]
        table["flags"] = [int(a.flags) & 0xFFFFFFFF for a in mad.animations]
    recs = np.zeros(n_obj, dtype=TRACK_DTYPE)
    if n_obj:
        recs["name"] = name_offsets[n_anim:]
        recs["name_crc"] = [name_crc(t.name) for t in mad.tracks]
        for i, t in enumerate(mad.tracks):
            pad = bytes(t.pad)
            if len(pad) != 2:
                raise ValueError(f"track {i} {t.name!r}: pad must be 2 bytes, got {len(pad)}")
        recs["pad"] = [np.void(bytes(t.pad)) for t in mad.tracks]
        recs["animation_bits"] = [int(t.animation_bits) & 0xFFFFFFFF for t in mad.tracks]
        recs["n_keyframes"] = counts
        recs["times"] = starts
        recs["parameters"] = starts + 4 * counts
        recs["path"] = starts[:, None] + 16 * counts[:, None] + 4 * counts[:, None] * np.arange(6)

    header = np.zeros(1, dtype=HEADER_DTYPE)
    header["identifier"] = np.void(MAD_IDENT)
    header["version"] = mad.version
    header["string_block_length"] = len(string_block)
    header["string_block"] = sb_offset
    header["length"] = mad.total_length() if mad.length is None else mad.length
    header["fps"] = mad.fps
    header["n_objects"] = n_obj
    header["obj_path"] = obj_path
    header["n_animations"] = n_anim
    out[0:HEADER_SIZE] = header.tobytes()
    out[HEADER_SIZE:obj_path] = table.tobytes()
    out[obj_path:data_start] = recs.tobytes()
    out[sb_offset:] = string_block
    return bytes(out)


# --------------------------------------------------------------------------- build


def _is_integer(x) -> bool:
    if isinstance(x, (bool, np.bool_)):
        return False
    if isinstance(x, (int, np.integer)):
        return True
    a = np.asarray(x)
    return a.dtype.kind in "iu"


def _to_time(x, fps) -> np.float32:
    """Integers are frames (converted with :func:`frame_time`); anything else is seconds."""
    if _is_integer(x):
        return frame_time(x, fps)
    return np.float32(x)


def build(
    animations: Iterable,
    tracks: Iterable,
    fps: float = 30.0,
    *,
    length: float | None = None,
) -> MadFile:
    """A :class:`MadFile` from real keys only; the two padding keys are added here.

    ``animations``: each a :class:`MadAnimation`, a tuple ``(name, start, end[, flags])`` or a
    dict with ``name``, ``start``, ``end`` and optional ``flags`` / ``loop``.  Integer
    ``start``/``end`` are **frames** (converted with ``frame_time(frame, fps)``); floats are
    seconds (rounded to float32).

    ``tracks``: each a dict with ``name``, ``values`` (n, 6) and either ``frames`` (integers)
    or ``times`` (seconds); optional ``tcb`` (n, 3, default zeros), ``animation_bits`` (int) or
    ``animations`` (names or indices of the animations it takes part in), ``pad``.  A tuple
    ``(name, times_or_frames, values[, tcb[, animation_bits]])`` also works (an integer array
    is frames).  Without bits, a track takes part in every animation whose start and end
    times are both among its key times (bit-exact).

    Padding: key 0 copies the first real key at time -1.0; key n-1 copies the last real key
    at time = the table's last animation's endTime + 1.0 (float32; without animations, the
    last real key's time + 1.0).  ``length`` defaults to sum(end - start) in float32.
    """
    anims = [_build_animation(a, fps, i) for i, a in enumerate(animations)]
    if len(anims) > MAX_ANIMATIONS:
        raise ValueError(f"a MAD file holds at most {MAX_ANIMATIONS} animations, got {len(anims)}")
    out_tracks = [_build_track(t, anims, fps, i) for i, t in enumerate(tracks)]
    mad = MadFile(anims, out_tracks, fps=_f32(fps), length=None)
    mad.length = mad.total_length() if length is None else _f32(length)
    return mad


def _build_animation(a, fps, i) -> MadAnimation:
    if isinstance(a, MadAnimation):
        name, start, end, flags = a.name, a.start, a.end, a.flags
    elif isinstance(a, dict):
        name, start, end = a["name"], a["start"], a["end"]
        flags = int(a.get("flags", 0)) | (1 if a.get("loop") else 0)
    else:
        a = tuple(a)
        if len(a) not in (3, 4):
            raise ValueError(f"animation {i}: expected (name, start, end[, flags]), got {a!r}")
        name, start, end = a[:3]
        flags = a[3] if len(a) == 4 else 0
    s, e = _to_time(start, fps), _to_time(end, fps)
    if not (np.isfinite(s) and np.isfinite(e)) or s > e:
        raise ValueError(
            f"animation {i} {name!r}: start {float(s)!r} and end {float(e)!r} must be finite, start <= end"
        )
    return MadAnimation(str(name), float(s), float(e), int(flags))


def _build_track(t, anims: Sequence[MadAnimation], fps, i) -> MadTrack:
    bits = None
    pad = b"\0\0"
    member = None
    if isinstance(t, dict):
        name = t["name"]
        if "frames" in t:
            times = frame_time(np.asarray(t["frames"]), fps)
        else:
            tt = np.asarray(t["times"])
            times = frame_time(tt, fps) if tt.dtype.kind in "iu" else tt.astype(_F4)
        values = t["values"]
        tcb = t.get("tcb")
        bits = t.get("animation_bits")
        member = t.get("animations")
        pad = t.get("pad", pad)
    else:
        t = tuple(t)
        if len(t) < 3:
            raise ValueError(f"track {i}: expected (name, times, values[, tcb[, bits]])")
        name, tt, values = t[:3]
        tt = np.asarray(tt)
        times = frame_time(tt, fps) if tt.dtype.kind in "iu" else tt.astype(_F4)
        tcb = t[3] if len(t) > 3 else None
        bits = t[4] if len(t) > 4 else None
    times = np.atleast_1d(np.asarray(times, dtype=_F4))
    n = times.shape[0]
    values = np.asarray(values, dtype=_F4).reshape(n, 6) if n else np.zeros((0, 6), _F4)
    tcb = np.zeros((n, 3), _F4) if tcb is None else np.asarray(tcb, dtype=_F4).reshape(n, 3)
    if n < 1:
        raise ValueError(f"track {i} {name!r}: needs at least one real key")
    if member is not None:
        bits = 0
        for m in member:
            idx = (
                m
                if isinstance(m, (int, np.integer))
                else next((j for j, a in enumerate(anims) if a.name.casefold() == str(m).casefold()), None)
            )
            if idx is None or not 0 <= idx < len(anims):
                raise ValueError(f"track {i} {name!r}: no animation {m!r}")
            bits |= 1 << int(idx)
    if bits is None:
        bits = 0
        for j, a in enumerate(anims):
            if np.any(times == np.float32(a.start)) and np.any(times == np.float32(a.end)):
                bits |= 1 << j
    last = np.float32(anims[-1].end) if anims else times[-1]
    t_end = np.float32(last + np.float32(1.0))
    full_times = np.concatenate([np.array([-1.0], _F4), times, np.array([t_end], _F4)])
    if not np.isfinite(full_times).all() or np.any(full_times[1:] <= full_times[:-1]):
        raise ValueError(
            f"track {i} {name!r}: key times (with padding keys -1 and {float(t_end)!r}) must be finite and "
            f"strictly increasing: {full_times.tolist()}"
        )
    full_values = np.concatenate([values[:1], values, values[-1:]])
    full_tcb = np.concatenate([tcb[:1], tcb, tcb[-1:]])
    return MadTrack(str(name), int(bits), full_times, full_tcb, full_values, name_crc(str(name)), bytes(pad))
