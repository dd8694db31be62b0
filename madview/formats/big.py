"""Homeworld ``.big`` archives ("RBF1.23", BIG.md): a read-only reader and a small writer.

Opening an archive reads the 15-byte header, the TOC (one read, parsed with a structured
dtype) and the encrypted names (one small read each); nothing else. An entry's data is read,
and expanded when it is LZSS, only when asked for.

Lookups accept any case and either slash: the name is normalised to the game's lookup key
(:func:`lookup_key`) and found in a dict of the normalised decrypted names, which works
whichever CRC variant wrote the archive. :meth:`BigArchive.find_crc` reproduces the game's
own search on (CRC1, CRC2) for callers that need to know what the game would find.

Stored names with ``..`` components, absolute or drive paths, ``:`` or control characters are
reported as findings (``BIG_UNSAFE_NAME``); :mod:`madview.datasource` never serves them and
``madview extract`` never writes them.
"""

from __future__ import annotations

import fnmatch
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from madview.errors import FormatError
from madview.findings import INFO, WARNING, Finding
from madview.formats import lzss

MAGIC = b"RBF1.23"
HEADER_SIZE = 15
CLASSIC_ENTRY_SIZE = 32
REMASTERED_ENTRY_SIZE = 36
REMASTERED_COUNT = 13887  # the Remastered Collection's classic Homeworld.big (HomeworldSDL's test)
MAX_NAME_LENGTH = 255
NAME_KEY = 0xD5
FLAG_SORTED = 1
STORE_RATIO = 0.95  # biggie's fast create keeps an entry stored when compressed/real > 0.95
#: the most :meth:`BigArchive.read` expands of one LZSS entry into memory (a game file is a few MB;
#: a 16 MiB stream of repeats expands to 128 MiB): larger ones are read in pieces (extract)
MAX_READ = 32 << 20
_PIECE = 8 << 20  # bytes of a stored entry read at a time by read_chunks

#: a TOC entry's fields (BIG.md §3); the Remastered Collection's entry adds 4 unknown bytes before
#: the compression flag
_ENTRY_HEAD = [
    ("crc1", "<u4"),
    ("crc2", "<u4"),
    ("name_length", "<u2"),
    ("pad0", "V2"),
    ("stored", "<u4"),
    ("real", "<u4"),
    ("offset", "<u4"),
    ("timestamp", "<u4"),
]
_ENTRY_TAIL = [("compression", "u1"), ("pad1", "V3")]
CLASSIC_DTYPE = np.dtype(_ENTRY_HEAD + _ENTRY_TAIL)
REMASTERED_DTYPE = np.dtype(_ENTRY_HEAD + [("unknown", "<u4")] + _ENTRY_TAIL)
assert CLASSIC_DTYPE.itemsize == CLASSIC_ENTRY_SIZE and REMASTERED_DTYPE.itemsize == REMASTERED_ENTRY_SIZE

CRC_SHIPPED = "shipped"  # Relic's game and biggie: CRC2 over key[h:2h] (odd length: last byte uncovered)
CRC_SDL = "sdl"  # HomeworldSDL's biggie: CRC2 over key[h:n]
CRC_VARIANTS = (CRC_SHIPPED, CRC_SDL)


# --------------------------------------------------------------------------- names and keys


def lookup_key(name: str | bytes) -> bytes:
    """The game's lookup key (BIG.md §4): ASCII lower case, ``/`` -> ``\\``, one squeeze pass.

    The squeeze deletes ``key[i]`` when ``key[i]`` and ``key[i + 1]`` are both ``\\`` and
    advances either way, so runs of 2 become 1, runs of 3 or 4 become 2.
    A ``str`` is encoded as latin-1 (the names' own encoding); other characters raise
    ``UnicodeEncodeError`` (no stored name can contain them).
    """
    b = name.encode("latin-1") if isinstance(name, str) else bytes(name)
    b = b.lower().replace(b"/", b"\\")
    if b"\\\\" not in b:
        return b
    k = bytearray(b)
    i = 0
    while i < len(k) - 1:
        if k[i] == 0x5C and k[i + 1] == 0x5C:
            del k[i]
        i += 1
    return bytes(k)


def name_crcs(key: bytes, variant: str = CRC_SHIPPED) -> tuple[int, int]:
    """(nameCRC1, nameCRC2) of a lookup key: zlib CRC-32 of its halves (see :data:`CRC_VARIANTS`)."""
    n = len(key)
    h = n // 2
    if variant == CRC_SHIPPED:
        second = key[h : 2 * h]
    elif variant == CRC_SDL:
        second = key[h:]
    else:
        raise ValueError(f"unknown CRC variant {variant!r}: expected one of {CRC_VARIANTS}")
    return zlib.crc32(key[:h]), zlib.crc32(second)


def encrypt_name(plain: bytes) -> bytes:
    """Chained XOR: each cipher byte is the plain byte XOR the previous plain byte (0xD5 first)."""
    p = np.frombuffer(plain, np.uint8)
    prev = np.concatenate([np.array([NAME_KEY], np.uint8), p[:-1]])
    return (p ^ prev).tobytes()


def decrypt_name(cipher: bytes) -> bytes:
    """Inverse of :func:`encrypt_name`: p[i] = c[i] ^ p[i-1] = 0xD5 ^ c[0] ^ ... ^ c[i]."""
    c = np.frombuffer(cipher, np.uint8)
    return (np.bitwise_xor.accumulate(c) ^ np.uint8(NAME_KEY)).tobytes() if len(c) else b""


_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


def unsafe_reason(name: str) -> str | None:
    """Why a stored name must not become a path (None when it is a plain relative path)."""
    if not name:
        return "is empty"
    if _CONTROL.search(name):
        return "contains control characters"
    s = name.replace("/", "\\")
    if s.startswith("\\"):
        return "is an absolute path"
    if ":" in s:
        return "names a drive or stream (contains ':')"
    if ".." in s.split("\\"):
        return "climbs out with '..'"
    return None


def _q(name: str) -> str:
    """A name quoted for a one-line message: backslashes as they are, control characters escaped."""
    if _CONTROL.search(name):
        return repr(name)
    return f"'{name}'"


def key_text(key: bytes) -> str:
    return key.decode("latin-1")


# --------------------------------------------------------------------------- entries


class _Toc:
    """An archive's TOC as arrays and its names as two byte strings (stored and lowered), which
    the entries read from: a few tens of bytes per entry, not a Python object per field."""

    __slots__ = ("crc1", "crc2", "name_length", "stored", "real", "offset", "timestamp", "compression",
                 "plain", "lowered", "starts")  # fmt: skip

    def __init__(self, toc: np.ndarray, plain: bytes, lowered: bytes, starts: np.ndarray):
        def col(name, dtype=np.uint32):  # native order: a memoryview item is a Python int (fast)
            return np.ascontiguousarray(toc[name], dtype).data

        self.crc1, self.crc2 = col("crc1"), col("crc2")
        self.name_length = col("name_length", np.uint16)
        self.stored, self.real = col("stored"), col("real")
        self.offset, self.timestamp = col("offset"), col("timestamp")
        self.compression = col("compression", np.uint8)
        self.plain, self.lowered = plain, lowered
        self.starts = np.ascontiguousarray(starts, np.int64).data

    def key(self, i: int) -> bytes:
        key = self.lowered[self.starts[i] : self.starts[i + 1]]
        return lookup_key(key) if b"\\\\" in key else key


class BigEntry:
    """One TOC entry, read from the archive's TOC arrays on use. ``name`` is the decrypted stored
    name (latin-1), ``key`` its lookup key. An archive makes each entry once: ``is`` compares them."""

    __slots__ = ("_toc", "index")

    def __init__(self, toc: _Toc, index: int):
        self._toc = toc
        self.index = index  # position in the TOC

    @property
    def name(self) -> str:
        t, i = self._toc, self.index
        return t.plain[t.starts[i] : t.starts[i + 1]].decode("latin-1")

    @property
    def key(self) -> bytes:
        return self._toc.key(self.index)

    @property
    def crc1(self) -> int:
        return self._toc.crc1[self.index]

    @property
    def crc2(self) -> int:
        return self._toc.crc2[self.index]

    @property
    def name_length(self) -> int:
        return self._toc.name_length[self.index]

    @property
    def stored_size(self) -> int:
        return self._toc.stored[self.index]

    @property
    def real_size(self) -> int:
        return self._toc.real[self.index]

    @property
    def compression(self) -> int:
        """0 = stored; anything else is LZSS (the game tests non-zero)."""
        return self._toc.compression[self.index]

    @property
    def timestamp(self) -> int:
        """Unix seconds: the source file's mtime."""
        return self._toc.timestamp[self.index]

    @property
    def name_offset(self) -> int:
        return self._toc.offset[self.index]

    @property
    def compressed(self) -> bool:
        return self.compression != 0

    @property
    def data_offset(self) -> int:
        return self.name_offset + self.name_length + 1

    @property
    def unsafe(self) -> str | None:
        return unsafe_reason(self.name)

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "stored_size": self.stored_size,
            "real_size": self.real_size,
            "compressed": self.compressed,
            "timestamp": self.timestamp,
        }

    def __repr__(self) -> str:
        kind = "lzss" if self.compressed else "stored"
        return f"BigEntry({self.name!r}, {kind}, {self.stored_size} -> {self.real_size})"


class _FileSource:
    def __init__(self, path: Path):
        self.path = path
        try:
            st = os.stat(path)
        except FileNotFoundError:
            raise FormatError(str(path), None, "", "no such archive") from None
        except OSError as e:
            raise FormatError(str(path), None, "", f"cannot be read: {e.strerror}") from None
        if not os.path.isfile(path):
            raise FormatError(str(path), None, "", "is not a file, expected a .big archive")
        self.size = st.st_size
        self.stamp = (st.st_size, st.st_mtime_ns)

    def check_unchanged(self) -> None:
        try:
            st = os.stat(self.path)
        except OSError as e:
            raise FormatError(str(self.path), None, "", f"cannot be read: {e.strerror}") from None
        if (st.st_size, st.st_mtime_ns) != self.stamp:
            raise FormatError(str(self.path), None, "", "changed on disk since it was opened; open it again")

    def open(self):
        try:
            return open(self.path, "rb", buffering=0)
        except OSError as e:
            raise FormatError(str(self.path), None, "", f"cannot be read: {e.strerror}") from None

    def read_many(self, spans) -> list[bytes]:
        with self.open() as f:
            fd = f.fileno()
            if hasattr(os, "pread"):
                return [os.pread(fd, n, off) for off, n in spans]
            out = []
            for off, n in spans:
                f.seek(off)
                out.append(f.read(n))
            return out

    def read_at(self, offset: int, n: int) -> bytes:
        self.check_unchanged()
        return self.read_many([(offset, n)])[0]


class _BytesSource:
    def __init__(self, data: bytes):
        self.data = bytes(data)
        self.size = len(self.data)

    def read_many(self, spans) -> list[bytes]:
        d = self.data
        return [d[off : off + n] for off, n in spans]

    def read_at(self, offset: int, n: int) -> bytes:
        return self.data[offset : offset + n]


class BigArchive:
    """A ``.big`` archive opened for reading (the TOC and names only; data on demand).

    ``BigArchive(path)`` or ``BigArchive.from_bytes(data, name)``. Raises :class:`FormatError`
    (naming the archive, the TOC entry and what was expected) for everything BIG.md §8 refuses.
    """

    def __init__(self, path, *, _data: bytes | None = None, _name: str | None = None):
        if _data is not None:
            self.path = Path(_name or "<bytes>.big")
            self._src: _FileSource | _BytesSource = _BytesSource(_data)
        else:
            self.path = Path(os.fspath(path))
            self._src = _FileSource(self.path)
        self.display = self.path.name or str(self.path)
        self._findings: list[Finding] | None = None
        self._parse()

    @classmethod
    def from_bytes(cls, data: bytes, name: str = "<bytes>.big") -> BigArchive:
        return cls(None, _data=data, _name=name)

    # ------------------------------------------------------------------ parsing

    def _error(self, offset, field, message, entry: BigEntry | None = None) -> FormatError:
        where = self.member_display(entry) if entry is not None else str(self.path)
        return FormatError(where, offset, field, message)

    def _parse(self) -> None:
        size = self._src.size
        head = self._src.read_many([(0, HEADER_SIZE)])[0]
        if len(head) < HEADER_SIZE:
            raise self._error(0, "header", f"is {len(head)} bytes, expected {HEADER_SIZE} (a short header)")
        if head[:7] != MAGIC:
            raise self._error(
                0, "magic", f"is {head[:7]!r}, expected {MAGIC!r} (not a Homeworld .big archive)"
            )
        count, flags = struct.unpack_from("<ii", head, 7)
        if count < 0:
            raise self._error(7, "numFiles", f"is {count}, expected a count >= 0")
        if HEADER_SIZE + count * CLASSIC_ENTRY_SIZE > size:
            raise self._error(
                HEADER_SIZE,
                "TOC",
                f"of {count} entries needs {count * CLASSIC_ENTRY_SIZE} bytes but the archive ends after "
                f"{size - HEADER_SIZE} (a short TOC)",
            )
        self.count = count
        self.flags = flags
        self.sorted = bool(flags & FLAG_SORTED)
        want = count * REMASTERED_ENTRY_SIZE
        raw = self._src.read_many([(HEADER_SIZE, min(want, size - HEADER_SIZE))])[0]
        self.layout, dtype = self._detect_layout(raw, count, size)
        self.entry_size = dtype.itemsize
        if len(raw) < count * dtype.itemsize:  # count == 13887 fallback on a too-short file
            raise self._error(
                HEADER_SIZE,
                "TOC",
                f"of {count} {self.layout} entries needs {count * dtype.itemsize} bytes but the archive ends after "
                f"{size - HEADER_SIZE} (a short TOC)",
            )
        toc = np.frombuffer(raw, dtype=dtype, count=count)
        nl = toc["name_length"].astype(np.int64)
        off = toc["offset"].astype(np.int64)
        stored = toc["stored"].astype(np.int64)
        self._refuse_first(
            (nl == 0) | (nl > MAX_NAME_LENGTH),
            8,
            "nameLength",
            lambda i: f"is {int(nl[i])}, expected 1..{MAX_NAME_LENGTH}",
        )
        name_end = off + nl + 1
        self._refuse_first(
            name_end > size,
            20,
            "name",
            lambda i: (
                f"at offset {int(off[i]):#x} + {int(nl[i])} + 1 runs past the end of the archive ({size} bytes)"
            ),
        )
        parts, ends, blobs = [], [], []
        for k in range(0, count, 8192):  # a few thousand names at a time: no object per name kept
            blobs = self._src.read_many(zip(off[k : k + 8192].tolist(), (nl[k : k + 8192] + 1).tolist()))
            parts.append(b"".join(b[:-1] for b in blobs))
            ends.append(bytes(b[-1] for b in blobs))
        del blobs
        plain = self._decrypt_all(b"".join(parts), nl)
        del parts
        lowered = plain.lower().replace(b"/", b"\\")  # steps 1-2 of the key for every name at once
        terminators = b"".join(ends)
        t = self._t = _Toc(toc, plain, lowered, np.concatenate([[0], np.cumsum(nl)]))
        del toc, raw  # the TOC's bytes: _Toc holds its fields
        entries = [BigEntry(t, i) for i in range(count)]
        self.entries: list[BigEntry] = entries
        # one name (case and slash aside) twice: found through the keys' hashes, sorted (not a dict
        # of every key); find() searches the same sorted hashes
        hashes = np.fromiter((hash(t.key(i)) for i in range(count)), np.int64, count)
        self._order = np.argsort(hashes, kind="stable")
        self._hashes = hashes[self._order]
        dups: dict[bytes, list[BigEntry]] = {}
        for k in np.flatnonzero(self._hashes[1:] == self._hashes[:-1]).tolist():
            for j in (int(self._order[k]), int(self._order[k + 1])):
                group = dups.setdefault(t.key(j), [])
                if entries[j] not in group:
                    group.append(entries[j])
        #: entry index -> the entry of the same name (case and slash aside) the game's lookup finds
        self.shadowed: dict[int, BigEntry] = {}
        self._duplicates: list[tuple[list[BigEntry], BigEntry, str]] = []
        for key, group in dups.items():
            if len(group) < 2:  # the hashes agree, the keys do not
                continue
            group.sort(key=lambda e: e.index)
            win, why = self._duplicate_winner(key, group)
            self._duplicates.append((group, win, why))
            for e in group:
                if e is not win:
                    self.shadowed[e.index] = win
        data_end = name_end + stored
        bad = np.flatnonzero(data_end > size)
        if len(bad):
            e = entries[int(bad[0])]
            raise self._error(
                e.data_offset,
                f"TOC entry {e.index} data",
                f"of {e.stored_size} bytes at {e.data_offset:#x} runs past the end of the archive ({size} bytes)",
                entry=e,
            )
        self._crc_index: dict[tuple[int, ...], BigEntry] | None = None
        self._terminators = terminators

    def _duplicate_winner(self, key: bytes, group: list[BigEntry]) -> tuple[BigEntry, str]:
        """Which of entries with one lookup key the game reads, and why (BIG.md §4)."""
        ids = {e.index for e in group}
        if self.sorted:
            for v in CRC_VARIANTS:
                c1, c2 = name_crcs(key, v)
                mid = int(self.search(np.array([(c1 << 32) | c2], np.uint64))[0])
                if mid < 0:
                    continue
                if mid in ids:
                    return self.entries[mid], (
                        f"the game's binary search of the sorted TOC on the name's CRCs lands on entry {mid}"
                    )
                break
        else:
            for e in self.entries:  # the game's linear scan: the first with the length and CRCs
                if (
                    e.index in ids
                    and e.name_length == len(key)
                    and any((e.crc1, e.crc2) == name_crcs(key, v) for v in CRC_VARIANTS)
                ):
                    return e, "the game scans the unsorted TOC in order and stops at the first match"
        first = min(group, key=lambda e: e.index)
        return first, "the game's lookup finds none of them by its CRCs; madview reads the first in the TOC"

    def _column(self, name: str) -> np.ndarray:
        """A TOC field of every entry (crc1, crc2, name_length, stored, real, offset, timestamp,
        compression), a read-only array over the archive's own copy."""
        mv = getattr(self._t, name)
        return np.frombuffer(mv, mv.format)

    @property
    def pair_array(self) -> np.ndarray:
        """(CRC1 << 32) | CRC2 of every entry, uint64 in TOC order: the order the game compares."""
        p = getattr(self, "_pair_array", None)
        if p is None:
            p = self._pair_array = (self._column("crc1").astype(np.uint64) << np.uint64(32)) | self._column(
                "crc2"
            ).astype(np.uint64)
        return p

    def key_crcs(self, variant: str) -> np.ndarray:
        """(CRC1 << 32) | CRC2 of every entry's own lookup key in ``variant`` (what the game
        computes to find it), uint64 in TOC order; computed once per variant."""
        cache = self.__dict__.setdefault("_key_crcs", {})
        if variant not in cache:
            out = np.empty(len(self.entries), np.uint64)
            for i, e in enumerate(self.entries):
                c1, c2 = name_crcs(e.key, variant)
                out[i] = (c1 << 32) | c2
            cache[variant] = out
        return cache[variant]

    def key_lengths(self) -> np.ndarray:
        """len(key) of every entry (nameLength unless the name doubles a backslash)."""
        k = getattr(self, "_key_lengths", None)
        if k is None:
            k = self._key_lengths = np.fromiter(
                (len(e.key) for e in self.entries), np.int64, len(self.entries)
            )
        return k

    def search(self, targets: np.ndarray) -> np.ndarray:
        """The game's binary search of the TOC (low/high/(low+high)//2 on the unsigned (CRC1, CRC2)
        pair) for each of ``targets`` (uint64 pairs) at once: the entry it lands on, or -1."""
        pairs = self.pair_array
        t = np.asarray(targets, np.uint64)
        lo = np.zeros(len(t), np.int32)  # a TOC has under 2**31 entries
        hi = np.full(len(t), len(pairs) - 1, np.int32)
        found = np.full(len(t), -1, np.int32)
        live = np.flatnonzero(lo <= hi)
        while len(live):
            mid = (lo[live] + hi[live]) // 2
            pm, tl = pairs[mid], t[live]
            eq = pm == tl
            found[live[eq]] = mid[eq]
            up = ~eq & (tl > pm)
            down = ~eq & ~up
            lo[live[up]] = mid[up] + 1
            hi[live[down]] = mid[down] - 1
            live = live[~eq]
            live = live[lo[live] <= hi[live]]
        return found

    def finds_itself(self, variant: str) -> np.ndarray:
        """bool per entry: the game's lookup of its own name in ``variant`` can read this entry (a
        sorted TOC: the binary search lands on it; unsorted: its length and CRC pair are the key's)."""
        if self.sorted:
            return self.lookup(variant)[0] == np.arange(len(self.entries))
        return (self.pair_array == self.key_crcs(variant)) & (
            self._column("name_length").astype(np.int64) == self.key_lengths()
        )

    def lookup(self, variant: str) -> tuple[np.ndarray, np.ndarray]:
        """Where the game's lookup of each entry's own name lands, for all entries at once: ``(first,
        other)``, int arrays in TOC order. ``first[i]``: the entry it reads (-1: none); ``other[i]``:
        an entry other than ``i`` it may read instead (-1: none; the smallest index). A sorted TOC
        is binary-searched on the CRC pair; an unsorted one is scanned for the first entry with the
        key's length and CRC pair."""
        targets = self.key_crcs(variant)
        idx = np.arange(len(self.entries))
        if self.sorted:
            first = self.search(targets)
            return first, np.where(first != idx, first, -1)
        # the first entry (in TOC order) with the key's length and CRC pair: entries ranked by
        # (pair, length, index), the pair replaced by its rank among the distinct pairs
        pairs, lengths = self.pair_array, self._column("name_length").astype(np.int64)
        distinct, rank = np.unique(pairs, return_inverse=True)
        table = rank.astype(np.int64) * 256 + lengths  # nameLength <= 255
        order = np.lexsort((idx, table))
        st = table[order]
        at = np.minimum(np.searchsorted(distinct, targets), max(len(distinct) - 1, 0))
        known = (distinct[at] == targets) if len(distinct) else np.zeros(len(idx), bool)
        query = np.where(known, at.astype(np.int64) * 256 + self.key_lengths(), -1)
        lo = np.searchsorted(st, query, "left")
        hi = np.searchsorted(st, query, "right")
        hit = known & (hi > lo)
        first = np.where(hit, order[np.minimum(lo, len(order) - 1)] if len(order) else -1, -1)
        second = np.where(
            hit & (hi - lo > 1), order[np.minimum(lo + 1, len(order) - 1)] if len(order) else -1, -1
        )
        other = np.where(first != idx, first, second)
        return first, other

    @property
    def findings(self) -> list[Finding]:
        """Problems the game may trip on that do not stop reading (computed on first use)."""
        if self._findings is None:
            self._findings = self._check(self._terminators)
        return self._findings

    def _toc_offset(self, i: int, field_offset: int) -> int:
        return HEADER_SIZE + i * getattr(self, "entry_size", CLASSIC_ENTRY_SIZE) + field_offset

    def _refuse_first(
        self, wrong: np.ndarray, field_offset: int, field: str, why: Callable[[int], str]
    ) -> None:
        """The error for the first TOC entry ``wrong`` marks (at its field's offset), if any."""
        bad = np.flatnonzero(wrong)
        if len(bad):
            i = int(bad[0])
            raise self._error(self._toc_offset(i, field_offset), f"TOC entry {i} {field}", why(i))

    @staticmethod
    def _detect_layout(raw: bytes, count: int, size: int | None = None) -> tuple[str, np.dtype]:
        """BIG.md §2: biggie puts the first blob right after the TOC. When neither layout
        says so (a gap before the first blob), the layout whose every entry is sound (name
        length 1..255, blob after the TOC and inside the file) wins; when both or neither
        are, the 13887 rule decides."""
        if count == 0:
            return "classic", CLASSIC_DTYPE
        layouts = (("classic", CLASSIC_DTYPE), ("remastered", REMASTERED_DTYPE))
        sound = []
        for name, dt in layouts:
            if len(raw) < count * dt.itemsize:
                continue
            toc = np.frombuffer(raw, dtype=dt, count=count)
            offsets = toc["offset"].astype(np.int64)
            toc_end = HEADER_SIZE + count * dt.itemsize
            if int(offsets.min()) == toc_end:
                return name, dt
            if size is not None:
                nl = toc["name_length"].astype(np.int64)
                end = offsets + nl + 1 + toc["stored"].astype(np.int64)
                if bool(np.all((nl >= 1) & (nl <= MAX_NAME_LENGTH) & (offsets >= toc_end) & (end <= size))):
                    sound.append((name, dt))
        if len(sound) == 1:
            return sound[0]
        if count == REMASTERED_COUNT:
            return "remastered", REMASTERED_DTYPE
        return "classic", CLASSIC_DTYPE

    @staticmethod
    def _decrypt_all(cipher: bytes, nl: np.ndarray) -> bytes:
        """Every name at once: a prefix XOR over the concatenation, restarted at each name."""
        if not cipher:
            return b""
        c = np.frombuffer(cipher, np.uint8)
        acc = np.bitwise_xor.accumulate(c)
        starts = np.concatenate([[0], np.cumsum(nl)[:-1]])
        before = np.zeros(len(nl), np.uint8)
        before[1:] = acc[starts[1:] - 1]
        reset = np.repeat(before ^ np.uint8(NAME_KEY), nl)
        return (acc ^ reset).tobytes()

    def _check(self, terminators: bytes) -> list[Finding]:
        f: list[Finding] = []
        for group, win, why in self._duplicates:
            others = ", ".join(f"{e.index} {_q(e.name)}" for e in group if e is not win)
            f.append(
                Finding(
                    "BIG_DUPLICATE_NAME",
                    WARNING,
                    f"entries {win.index} {_q(win.name)} and {others} are one name to the game (case and "
                    f"slashes do not matter): {why}, so entry {win.index} is read and the other(s) never are; "
                    "remove the duplicate or rename it",
                    file=self.display,
                    offset=self._toc_offset(max(e.index for e in group), 0),
                )
            )
        for e in self.entries:
            unsafe = unsafe_reason(e.name)
            if unsafe:
                f.append(
                    Finding(
                        "BIG_UNSAFE_NAME",
                        WARNING,
                        f"entry {e.index} {_q(e.name)} {unsafe}: madview never extracts it or serves it as a file",
                        file=self.display,
                        offset=e.name_offset,
                    )
                )
        if any(terminators):
            n = sum(1 for t in terminators if t)
            first = next(i for i, t in enumerate(terminators) if t)
            f.append(
                Finding(
                    "BIG_NAME_TERMINATOR",
                    INFO,
                    f"{n} name(s) not followed by a 0 byte (first: entry {first} {_q(self.entries[first].name)})",
                    file=self.display,
                )
            )
        odd = [e for e in self.entries if e.compression not in (0, 1)]
        if odd:
            f.append(
                Finding(
                    "BIG_COMPRESSION_TYPE",
                    INFO,
                    f"{len(odd)} entr(ies) with compressionType other than 0/1, read as LZSS like the game "
                    f"(first: {_q(odd[0].name)} type {odd[0].compression})",
                    file=self.display,
                )
            )
        pair = self.pair_array
        if self.sorted and self.count > 1:
            if np.any(pair[1:] < pair[:-1]):
                f.append(
                    Finding(
                        "BIG_NOT_SORTED",
                        WARNING,
                        "flags say the TOC is sorted but it is not in (CRC1, CRC2) order: "
                        "the game's binary search can miss entries",
                        file=self.display,
                    )
                )
        # entries sharing a CRC pair: each after the first, against the first (sorted, not a dict)
        order = np.lexsort((np.arange(len(pair)), pair))
        sp = pair[order]
        steps = np.arange(len(sp))
        head = np.maximum.accumulate(np.where(np.r_[True, sp[1:] != sp[:-1]], steps, 0)) if len(sp) else steps
        shared = np.flatnonzero(head != steps)
        later = sorted(zip(order[shared].tolist(), order[head[shared]].tolist()))
        for i, j in later:
            e, other = self.entries[i], self.entries[j]
            if other.key != e.key:  # one name twice: BIG_DUPLICATE_NAME says it
                f.append(
                    Finding(
                        "BIG_CRC_COLLISION",
                        WARNING,
                        f"entries {other.index} {_q(other.name)} and {e.index} {_q(e.name)} share name CRCs "
                        f"({e.crc1:#010x}, {e.crc2:#010x}): the game finds only one of them",
                        file=self.display,
                    )
                )
        variant = self.crc_variant
        if variant in ("mixed", "mismatch"):
            ok = (pair == self.key_crcs(CRC_SHIPPED)) | (pair == self.key_crcs(CRC_SDL))
            bad = [self.entries[int(i)] for i in np.flatnonzero(~ok)]
            if bad:
                f.append(
                    Finding(
                        "BIG_CRC_MISMATCH",
                        WARNING,
                        f"{len(bad)} entr(ies) whose name CRCs match neither variant: the game cannot find them "
                        f"(first: {_q(bad[0].name)})",
                        file=self.display,
                    )
                )
        return f

    # ------------------------------------------------------------------ CRCs

    @staticmethod
    def _crc_ok(e: BigEntry) -> bool:
        return any((e.crc1, e.crc2) == name_crcs(e.key, v) for v in CRC_VARIANTS)

    @property
    def crc_variant(self) -> str:
        """Which name-CRC variant wrote the archive.

        ``"shipped"`` or ``"sdl"`` when every entry matches exactly that one; ``"both"`` when
        every entry matches both (all keys of even length, or no entries); ``"mixed"`` when each
        entry matches one of them; ``"mismatch"`` when some entry matches neither.
        """
        v = getattr(self, "_variant", None)
        if v is None:
            pair = self.pair_array
            a, b = pair == self.key_crcs(CRC_SHIPPED), pair == self.key_crcs(CRC_SDL)
            shipped, sdl, ok = bool(a.all()), bool(b.all()), bool((a | b).all())
            if shipped and sdl:
                v = "both"
            elif shipped:
                v = CRC_SHIPPED
            elif sdl:
                v = CRC_SDL
            else:
                v = "mixed" if ok else "mismatch"
            self._variant = v
        return v

    def find_crc(self, name: str | bytes, variants=(CRC_SHIPPED, CRC_SDL)) -> BigEntry | None:
        """What the game finds: by (CRC1, CRC2) when the TOC is sorted (its binary search), else the
        first entry matching nameLength, CRC1 and CRC2; each variant in turn (Relic's game knows only
        ``"shipped"``; HomeworldSDL tries shipped, then its own)."""
        if self._crc_index is None:
            idx: dict[tuple[int, ...], BigEntry] = {}
            for e in self.entries:
                k = (e.crc1, e.crc2) if self.sorted else (e.name_length, e.crc1, e.crc2)
                idx.setdefault(k, e)
            self._crc_index = idx
        try:
            key = lookup_key(name)
        except UnicodeEncodeError:
            return None
        for v in variants:
            c1, c2 = name_crcs(key, v)
            hit = self._crc_index.get((c1, c2) if self.sorted else (len(key), c1, c2))
            if hit is not None:
                return hit
        return None

    # ------------------------------------------------------------------ lookups and data

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self):
        return iter(self.entries)

    def __contains__(self, name) -> bool:
        return self.find(name) is not None

    def __repr__(self) -> str:
        return f"BigArchive({str(self.path)!r}, {len(self.entries)} entries, {self.layout})"

    def find(self, name: str | bytes) -> BigEntry | None:
        """The entry whose name matches ``name`` in any case, with ``/`` or ``\\`` (of entries with
        one name, the one the game reads)."""
        try:
            key = lookup_key(name)
        except UnicodeEncodeError:
            return None
        h = hash(key)
        lo, hi = int(np.searchsorted(self._hashes, h, "left")), int(np.searchsorted(self._hashes, h, "right"))
        for j in sorted(int(x) for x in self._order[lo:hi]):
            e = self.entries[j]
            if e.key == key:
                return self.shadowed.get(j, e)
        return None

    def member_display(self, entry: BigEntry | str) -> str:
        name = entry.name if isinstance(entry, BigEntry) else entry
        return f"{self.display}:{name}"

    def glob(self, pattern: str | None = None) -> list[BigEntry]:
        """Entries whose names match a shell pattern (any case, either slash), sorted by name; of
        entries with one name (case and slash aside) only the one the game reads."""
        entries = sorted((e for e in self.entries if e.index not in self.shadowed), key=lambda e: e.key)
        if not pattern:
            return entries
        try:
            pat = key_text(lookup_key(pattern))
        except UnicodeEncodeError:
            return []
        return [e for e in entries if fnmatch.fnmatchcase(key_text(e.key), pat)]

    def _entry(self, entry: BigEntry | str | bytes) -> BigEntry:
        if isinstance(entry, BigEntry):
            return entry
        e = self.find(entry)
        if e is None:
            raise FormatError(self.member_display(str(entry)), None, "", "is not in the archive")
        return e

    def read(self, entry: BigEntry | str | bytes) -> bytes:
        """The entry's bytes, expanded when it is LZSS; exactly ``real_size`` of them. An LZSS entry
        whose realLength is over :data:`MAX_READ` is refused before it is expanded (see
        :meth:`read_chunks`)."""
        e = self._entry(entry)
        if not e.compressed:
            return self._stored(e, 0, e.stored_size)
        if e.real_size > MAX_READ:
            raise FormatError(
                self.member_display(e),
                self._toc_offset(e.index, 16),
                "realLength",
                f"is {e.real_size:,} bytes, over the {MAX_READ >> 20} MiB madview expands of one entry at once "
                "(a game file is a few MB); 'madview extract' writes it out in pieces",
            )
        return lzss.decode(self._stored(e, 0, e.stored_size), e.real_size, path=self.member_display(e))

    def read_chunks(self, entry: BigEntry | str | bytes) -> Iterator[bytes]:
        """:meth:`read`'s bytes in pieces, whatever the entry's size: memory is the stored bytes and
        one piece. Errors come after the pieces before them: drop those on an error."""
        e = self._entry(entry)
        if e.compressed:
            yield from lzss.decode_chunks(
                self._stored(e, 0, e.stored_size), e.real_size, self.member_display(e)
            )
            return
        for at in range(0, e.stored_size, _PIECE):
            yield self._stored(e, at, min(_PIECE, e.stored_size - at))

    def _stored(self, e: BigEntry, at: int, n: int) -> bytes:
        """``n`` of the entry's stored bytes from ``at``: an uncompressed entry must hold realLength."""
        where = self.member_display(e)
        if not e.compressed and e.stored_size != e.real_size:
            raise FormatError(
                where,
                e.data_offset,
                "realLength",
                f"is {e.real_size} but the stored (uncompressed) entry holds {e.stored_size} bytes",
            )
        raw = self._src.read_at(e.data_offset + at, n)
        if len(raw) != n:
            raise FormatError(
                where, e.data_offset, "data", f"is {at + len(raw)} bytes, expected {e.stored_size}"
            )
        return raw


def open_archive(path) -> BigArchive:
    return BigArchive(path)


# --------------------------------------------------------------------------- writer


@dataclass
class BigFile:
    """One file for :func:`write_archive`. ``compress``: True, False, or None = biggie's rule
    (LZSS unless compressed/real > 0.95, so empty and incompressible files are stored)."""

    name: str
    data: bytes
    compress: bool | None = None
    timestamp: int = 0


def write_archive(
    files,
    *,
    sort: bool = True,
    crc_variant: str = CRC_SHIPPED,
    layout: str = "classic",
    compress: bool | None = None,
    timestamp: int = 0,
    junk_padding: bool = True,
) -> bytes:
    """An archive as biggie lays it out: header, TOC (sorted by (CRC1, CRC2) when ``sort``),
    then each file's encrypted name, a 0 byte and its data, in the order given.

    ``files``: :class:`BigFile` objects or ``(name, data)`` pairs (those take ``compress`` and
    ``timestamp`` from the keywords). Names are stored as given (latin-1). ``junk_padding`` fills
    the struct padding with bytes real archives show, which a reader must ignore.
    """
    items = [f if isinstance(f, BigFile) else BigFile(f[0], bytes(f[1]), compress, timestamp) for f in files]
    if layout == "classic":
        dtype = CLASSIC_DTYPE
    elif layout == "remastered":
        dtype = REMASTERED_DTYPE
    else:
        raise ValueError(f"unknown layout {layout!r}: expected 'classic' or 'remastered'")
    n = len(items)
    cols: dict[str, list[int]] = {
        k: [] for k in ("crc1", "crc2", "name_length", "stored", "real", "offset", "timestamp", "compression")
    }
    blob_parts = []
    pos = HEADER_SIZE + n * dtype.itemsize
    for f in items:
        nb = f.name.encode("latin-1")
        if not 0 < len(nb) <= MAX_NAME_LENGTH:
            raise ValueError(f"name {f.name!r}: length {len(nb)}, expected 1..{MAX_NAME_LENGTH}")
        c1, c2 = name_crcs(lookup_key(nb), crc_variant)
        data = bytes(f.data)
        comp, stored = 0, data
        if f.compress or f.compress is None:
            enc = lzss.encode(data)
            if f.compress or (len(data) and len(enc) <= STORE_RATIO * len(data)):
                comp, stored = 1, enc
        for k, v in zip(cols, (c1, c2, len(nb), len(stored), len(data), pos, f.timestamp, comp)):
            cols[k].append(v)
        blob_parts += [encrypt_name(nb), b"\0", stored]
        pos += len(nb) + 1 + len(stored)
    toc = np.zeros(n, dtype)
    for k, col in cols.items():
        toc[k] = col
    if junk_padding:
        toc["pad0"] = np.void(b"\x56\x51")
        toc["pad1"] = np.void(b"\xc9\xca\xcb")
        if layout == "remastered":
            toc["unknown"] = 0x0BADF00D
    if sort:
        toc = toc[np.lexsort((toc["crc2"], toc["crc1"]))]
    header = MAGIC + struct.pack("<ii", n, FLAG_SORTED if sort else 0)
    return header + toc.tobytes() + b"".join(blob_parts)
