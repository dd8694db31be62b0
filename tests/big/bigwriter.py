"""An independent .big writer, LZSS compressor and reference decoder for the tests.

Written straight from BIG.md with ``struct`` and plain loops, sharing no code with
``madview.formats.big`` / ``madview.formats.lzss``, so that the reader is checked against
something other than its own writer. Slow on purpose: small inputs only.
"""

from __future__ import annotations

import struct
import zlib

HEADER = 15

# field offsets inside a TOC entry (both layouts share 0..27)
F_CRC1, F_CRC2, F_NAMELEN, F_STORED, F_REAL, F_OFFSET, F_TIME = 0, 4, 8, 12, 16, 20, 24


def f_compression(entry_size: int) -> int:
    return 28 if entry_size == 32 else 32


def xor_name(plain: bytes) -> bytes:
    prev = 0xD5
    out = bytearray()
    for p in plain:
        out.append(p ^ prev)
        prev = p
    return bytes(out)


def key_of(name: bytes) -> bytes:
    k = bytearray()
    for c in name:
        if 65 <= c <= 90:
            c += 32
        if c == 0x2F:
            c = 0x5C
        k.append(c)
    i = 0
    while i < len(k) - 1:
        if k[i] == 0x5C and k[i + 1] == 0x5C:
            del k[i]
        i += 1
    return bytes(k)


def crcs(name: bytes, variant: str = "shipped") -> tuple[int, int]:
    k = key_of(name)
    h = len(k) // 2
    second = k[h : 2 * h] if variant == "shipped" else k[h:]
    return zlib.crc32(k[:h]), zlib.crc32(second)


# ----------------------------------------------------------------------------- LZSS


class Bits:
    def __init__(self):
        self.bits: list[int] = []

    def put(self, value: int, n: int) -> None:
        for i in range(n - 1, -1, -1):
            self.bits.append((value >> i) & 1)

    def literal(self, b: int) -> None:
        self.put(1, 1)
        self.put(b, 8)

    def match(self, p: int, length: int) -> None:
        self.put(0, 1)
        self.put(p, 12)
        self.put(length - 2, 4)

    def end(self) -> bytes:
        self.put(0, 13)
        while len(self.bits) % 8:
            self.bits.append(0)
        out = bytearray()
        for i in range(0, len(self.bits), 8):
            v = 0
            for b in self.bits[i : i + 8]:
                v = (v << 1) | b
            out.append(v)
        return bytes(out)


def naive_compress(data: bytes, reach: int = 600) -> bytes:
    """Greedy longest match by brute force over the last ``reach`` bytes (P = (s+1) % 4096, never 0)."""
    bw = Bits()
    i = 0
    n = len(data)
    while i < n:
        best, src = 1, -1
        for s in range(max(0, i - reach), i):
            if (s + 1) % 4096 == 0:
                continue
            ln = 0
            while ln < 17 and i + ln < n and data[s + ln] == data[i + ln]:
                ln += 1
            if ln > best:
                best, src = ln, s
        if best >= 2:
            bw.match((src + 1) % 4096, best)
            i += best
        else:
            bw.literal(data[i])
            i += 1
    return bw.end()


def ref_decode(stream: bytes, limit: int = 1 << 24) -> tuple[bytes, int]:
    """BIG.md §6 verbatim, one bit at a time. Returns (output, bytes touched). Raises ValueError."""
    ring = bytearray(4096)
    cur = 1
    out = bytearray()
    pos = 0

    def get(n: int) -> int:
        nonlocal pos
        v = 0
        for _ in range(n):
            if pos >> 3 >= len(stream):
                raise ValueError("stream ends early")
            v = (v << 1) | ((stream[pos >> 3] >> (7 - (pos & 7))) & 1)
            pos += 1
        return v

    while True:
        if get(1):
            b = get(8)
            out.append(b)
            ring[cur] = b
            cur = (cur + 1) & 0xFFF
        else:
            p = get(12)
            if p == 0:
                break
            length = get(4) + 2
            for k in range(length):
                b = ring[(p + k) & 0xFFF]
                out.append(b)
                ring[cur] = b
                cur = (cur + 1) & 0xFFF
        if len(out) > limit:
            raise ValueError("too long")
    return bytes(out), (pos + 7) // 8


# ----------------------------------------------------------------------------- archives


def build(
    files,
    *,
    sort: bool = True,
    variant: str = "shipped",
    entry_size: int = 32,
    gap: int = 0,
    compressor=naive_compress,
) -> bytes:
    """files: dicts with ``name`` (str) and ``data``; optional ``compress`` (bool, default False),
    ``timestamp``, ``stored`` (bytes to store instead), ``real`` / ``name_length`` / ``compression``
    (TOC values instead of the true ones). ``gap`` junk bytes sit between the TOC and the blobs."""
    n = len(files)
    pos = HEADER + n * entry_size + gap
    toc = []
    blobs = bytearray()
    for f in files:
        nb = f["name"].encode("latin-1")
        data = f["data"]
        comp = 1 if f.get("compress") else 0
        stored = f.get("stored", compressor(data) if comp else data)
        c1, c2 = crcs(nb, variant)
        e = bytearray(b"\xee" * entry_size)  # junk padding
        struct.pack_into("<IIH", e, 0, *f.get("crcs", (c1, c2)), f.get("name_length", len(nb)))
        struct.pack_into("<IIII", e, 12, len(stored), f.get("real", len(data)), pos, f.get("timestamp", 0))
        e[f_compression(entry_size)] = f.get("compression", comp)
        toc.append((c1, c2, bytes(e)))
        blob = xor_name(nb) + b"\0" + stored
        blobs += blob
        pos += len(blob)
    if sort:
        toc.sort(key=lambda t: (t[0], t[1]))
    head = b"RBF1.23" + struct.pack("<ii", n, 1 if sort else 0)
    return head + b"".join(t[2] for t in toc) + b"\x5a" * gap + bytes(blobs)


def to_remastered(classic: bytes) -> bytes:
    """The same archive with 36-byte TOC entries (u32 unknown at +28, compression at +32)."""
    n, flags = struct.unpack_from("<ii", classic, 7)
    shift = 4 * n
    out = bytearray(classic[:HEADER])
    for i in range(n):
        e = classic[HEADER + 32 * i : HEADER + 32 * (i + 1)]
        off = struct.unpack_from("<I", e, F_OFFSET)[0] + shift
        ne = bytearray(e[:28]) + struct.pack("<I", 0xDEADBEEF) + bytes([e[28]]) + b"\x01\x02\x03"
        struct.pack_into("<I", ne, F_OFFSET, off)
        out += ne
    out += classic[HEADER + 32 * n :]
    return bytes(out)


def toc_offset(index: int, field: int, entry_size: int = 32) -> int:
    return HEADER + index * entry_size + field


def patch(data: bytes, offset: int, fmt: str, value) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, offset, value)
    return bytes(b)


def toc_index_of(data: bytes, name: str, entry_size: int = 32) -> int:
    """The TOC position of a name in an archive made by :func:`build` (found by its name offset)."""
    n = struct.unpack_from("<i", data, 7)[0]
    nb = xor_name(name.encode("latin-1"))
    for i in range(n):
        nl = struct.unpack_from("<H", data, toc_offset(i, F_NAMELEN, entry_size))[0]
        off = struct.unpack_from("<I", data, toc_offset(i, F_OFFSET, entry_size))[0]
        if data[off : off + nl] == nb:
            return i
    raise KeyError(name)


SHIP_FILES = [
    {"name": "R1\\Foo.shp", "data": b"LODFile Foo.lod\r\nBindAnimations TRUE\r\n" * 3, "compress": True},
    {"name": "R1\\Foo.lod", "data": b"Mesh Foo\\Rl0\\LOD0\\Foo.geo\r\n"},
    {"name": "R1\\Foo\\Rl0\\LOD0\\Foo.geo", "data": bytes(range(256)) * 6 + b"\0" * 700, "compress": True},
    {"name": "Misc\\Empty.txt", "data": b""},
    {"name": "Misc\\Shell.txt", "data": b"Shell " * 40, "compress": True},
]
