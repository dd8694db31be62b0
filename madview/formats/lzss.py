"""The LZSS of Homeworld ``.big`` archives (BIG.md §6): a vectorised decoder and a simple encoder.

Bitstream (Nelson & Gailly's LZSS): MSB-first bits; a 1 flag is followed by an
8-bit literal, a 0 flag by a 12-bit *absolute* ring index ``P`` and a 4-bit
length ``L`` (copy ``L + 2`` bytes, byte by byte, from ``W[P], W[P+1], ...``);
``P == 0`` (13 zero bits) ends the stream. The 4096-byte ring starts at write
position 1, so output byte ``j`` lives at ``W[(j + 1) % 4096]``.

The decoder never loops per bit or per byte in Python:

1. Every token is 9 or 17 bits, both ``1 (mod 8)``, so token ``k`` starts at bit
   ``k % 8`` of some byte. A *cycle* of 8 tokens starting at byte ``b`` (bit 0)
   ends at byte ``b + 9 + (number of matches)``: that jump is computed for every
   byte at once with byte-parallel bit arithmetic; squaring the jump table twice
   lets a short Python walk find every 4th cycle, the rest are filled in vectorised.
2. The fields of all tokens are then read at once from 24-bit windows.
3. Every match byte copies the byte ``d`` (1..4096) before it, byte by byte, so an
   overlapping copy repeats fresh bytes; a byte before the start of the output is a
   ring slot never written and reads as 0. The output is resolved in 16 KiB blocks,
   in order: pointers into earlier blocks are final, pointers inside the block are
   followed by pointer doubling (``q = q[q]``) until nothing moves.

Nothing is allocated from ``realLength``: the output is sized from the tokens and
refused before it is built when it would exceed the expected length; the working
arrays are proportional to the stream and the (checked) output.
"""

from __future__ import annotations

import numpy as np

from madview.errors import FormatError

WINDOW = 4096
INDEX_BITS = 12
LENGTH_BITS = 4
MIN_MATCH = 2  # BREAK_EVEN + 1
MAX_MATCH = 17  # 15 + MIN_MATCH
MAX_DISTANCE = WINDOW - MAX_MATCH - 1  # how far back the encoder reaches (4078)

_PAD = 64  # zero bytes after the stream: vectorised reads past the end see zeros, never out of bounds
_LEVELS = 2  # jump-table squarings: the Python walk advances 2**_LEVELS cycles (x 8 tokens) per step
_PRE = WINDOW  # output array offset: the slots before the first byte (never written, read as 0)
_BLOCK = 16384  # output block resolved at a time (pointer chasing stays in cache)
_UNCHECKED = 3  # doublings before the first convergence test (real data needs at least ~6)


def _err(path, offset, message) -> FormatError:
    return FormatError(path, offset, "LZSS stream", message)


def _select(s: np.ndarray, arrs: list[np.ndarray], lo: int) -> np.ndarray:
    """``arrs[s - lo]`` element-wise for uint8 ``s`` in ``[lo, lo + len(arrs))``, branch-free."""
    out = arrs[-1]
    for k in range(len(arrs) - 2, -1, -1):
        m = np.negative((s == lo + k).view(np.uint8))  # 0xFF where s == lo + k
        out = out ^ ((arrs[k] ^ out) & m)
    return out


def _compose(a: np.ndarray, b: np.ndarray, lo: int, width: int, length: int) -> np.ndarray:
    """``a[x] + b[x + a[x]]`` for x < length, ``a`` in ``[lo, lo + width)``."""
    return a[:length] + _select(a[:length], [b[lo + k : lo + k + length] for k in range(width)], lo)


def _cycle_jump(buf: np.ndarray, n: int) -> np.ndarray:
    """Bytes spanned by the 8 tokens that start at bit 0 of byte b, for every b < n (8..16, uint8).

    All in byte-parallel bit arithmetic: for the phase pairs (0,1), (2,3), (4,5), (6,7) the first
    flag is bit r of byte b and the second is bit r+1 of byte b+1 (after a literal) or b+2.
    """
    m = n + 24
    x, y, z = buf[:m], buf[1 : m + 1], buf[2 : m + 2]
    hi = x & 0xAA
    sel = hi >> 1
    g = hi | (((y & sel) | (z & ~sel)) & 0x55)
    adv = []
    for r in (0, 2, 4, 6):
        f = g >> (6 - r)
        adv.append(4 - ((f >> 1) & 1) - (f & 1))  # 2..4 bytes for two tokens
    first = _compose(adv[0], adv[1], 2, 3, m - 6)  # tokens 0-3: 4..8
    second = _compose(adv[2], adv[3], 2, 3, m - 6)  # tokens 4-7 from phase 4: 4..8
    return _compose(first, second, 4, 5, m - 16)[:n]


def _cycle_starts(buf: np.ndarray, n: int) -> np.ndarray:
    """Byte offsets (bit 0) of every 8-token cycle from the start of the stream, in order."""
    jump = np.arange(1, n + 2, dtype=np.int64)  # index n is a sink: "at or past the end"
    jump[:n] += _cycle_jump(buf, n)
    np.minimum(jump, n, out=jump)
    levels = [jump]
    for _ in range(_LEVELS):
        g = levels[-1]
        levels.append(g[g])
    top = memoryview(levels[-1])  # indexing a memoryview yields Python ints, fast
    starts = []
    b = 0
    while b < n:
        starts.append(b)
        b = top[b]
    s = np.array(starts, dtype=np.int64)
    for g in reversed(levels[:-1]):
        s = np.stack([s, g[s]], axis=1).ravel()
    return s[s < n]


def _tokens(data: bytes, path) -> np.ndarray:
    """The 17-bit windows of every token before the end marker (flag in bit 16), int64."""
    n = len(data)
    if n == 0:
        raise _err(path, 0, "is empty: no end marker")
    buf = np.zeros(n + _PAD, np.uint8)
    buf[:n] = np.frombuffer(data, np.uint8)
    cycles = _cycle_starts(buf, n)
    c = len(cycles)
    tb = np.empty((c, 8), np.int64)
    cur = cycles
    for r in range(8):
        tb[:, r] = cur
        cur = cur + 2 - ((buf[cur] >> (7 - r)) & 1)
    w24 = buf[:-2].astype(np.int32) << 16
    w24 |= buf[1:-1].astype(np.int32) << 8
    w24 |= buf[2:]
    tok = w24[tb] >> np.arange(7, -1, -1, dtype=np.int32)
    tok &= 0x1FFFF
    tok = tok.ravel()
    end = tok < 16  # flag 0 and P == 0
    if not end.any():
        raise _err(path, n, "ends before its end marker")
    k = int(np.argmax(end))
    bit = int(tb.ravel()[k]) * 8 + (k & 7)
    if bit + 13 > 8 * n:
        raise _err(path, min(bit // 8, n), "ends before its end marker")
    return tok[:k].astype(np.int64)


def decode(data: bytes, expected_length: int | None, path=None) -> bytes:
    """Expand ``data`` (a whole stream, end marker included) to exactly ``expected_length`` bytes.

    Raises :class:`FormatError` (field "LZSS stream", ``offset`` = byte offset in the stream)
    when the stream ends before its end marker, would expand past ``expected_length``, or
    stops short of it. ``expected_length=None`` accepts any length (at most 8 x the input).
    Memory is bounded by the input and by the decoded length, never by ``expected_length``.
    """
    data = bytes(data)
    tok = _tokens(data, path)
    is_lit = tok >= 0x10000
    lengths = (tok & 0xF) + MIN_MATCH
    lengths[is_lit] = 1
    ends = np.cumsum(lengths)
    total = int(ends[-1]) if len(ends) else 0
    if expected_length is not None and total > expected_length:
        k = int(np.searchsorted(ends, expected_length, side="right"))
        raise _err(
            path,
            None,
            f"expands past realLength {expected_length} (token {k} would end at byte {int(ends[k])})",
        )
    if expected_length is not None and total != expected_length:
        raise _err(path, None, f"ends after {total} bytes, realLength is {expected_length}")
    if total == 0:
        return b""
    return _expand(tok, is_lit, lengths, ends, total)


def _expand(tok, is_lit, lengths, ends, total) -> bytes:
    starts = ends - lengths
    out = np.zeros(_PRE + total, np.uint8)  # below _PRE: ring slots never written (they read 0)
    out[_PRE + starts[is_lit]] = (tok[is_lit] >> 8).astype(np.uint8)
    if is_lit.all():
        return out[_PRE:].tobytes()
    # distance back from each match byte to the byte it copies (1..4096): output j sits at ring
    # slot (j + 1) % 4096 and a match at output o (cur = o + 1) reads slot P first
    d = ((starts - (tok >> 4)) & 0xFFF) + 1
    d[is_lit] = 0
    dist = np.repeat(d, lengths)
    ar = np.arange(_BLOCK, dtype=np.int64)
    for lo in range(0, total, _BLOCK):
        hi = min(lo + _BLOCK, total)
        db = dist[lo:hi]
        if not db.any():
            continue  # literals only
        a = ar[: hi - lo]
        q = a - db  # block-local index of the byte copied; < 0: an earlier block, already resolved
        v = out[q + (_PRE + lo)]  # resolved values (and the literals themselves)
        q = np.where(q >= 0, q, a)  # finished elements point at themselves
        for _ in range(_UNCHECKED):  # pointer doubling inside the block (it stays in cache)
            q = q[q]
        while True:
            q2 = q[q]
            if np.array_equal(q2, q):
                break
            q = q2
        out[_PRE + lo : _PRE + hi] = v[q]
    return out[_PRE:].tobytes()


# --------------------------------------------------------------------------- encoder


def pack_tokens(tokens) -> bytes:
    """Bit-pack tokens, then the end marker and zero padding (a helper for tests and :func:`encode`).

    ``tokens``: ``int`` = a literal byte; ``(P, n)`` = a match of ``n`` (2..17) bytes from ring index
    ``P`` (1..4095; 0 would be the end marker). No checks beyond the field widths.
    """
    codes = []
    widths = []
    for t in tokens:
        if isinstance(t, int):
            codes.append(0x100 | (t & 0xFF))
            widths.append(9)
        else:
            p, n = t
            codes.append(((p & 0xFFF) << 4) | ((n - MIN_MATCH) & 0xF))
            widths.append(17)
    codes.append(0)
    widths.append(13)
    return _pack(np.array(codes, np.int64), np.array(widths, np.int64))


def _pack(codes: np.ndarray, widths: np.ndarray) -> bytes:
    shifts = np.arange(16, -1, -1, dtype=np.int64)
    left = codes << (17 - widths)  # left-align in 17 bits
    bits = ((left[:, None] >> shifts) & 1).astype(np.uint8)
    mask = np.arange(17)[None, :] < widths[:, None]
    return np.packbits(bits[mask]).tobytes()


def encode(data: bytes, max_chain: int = 16) -> bytes:
    """Greedy LZSS: the longest match (2..17 bytes) among recent candidates, else a literal.

    Positions obey §6: source position ``s`` is coded as ``P = (s + 1) % 4096``, never 0
    (sources with ``s % 4096 == 4095`` are skipped), at most :data:`MAX_DISTANCE` back.
    """
    data = bytes(data)
    n = len(data)
    codes: list[int] = []
    widths: list[int] = []
    heads3: dict[bytes, list[int]] = {}
    heads2: dict[bytes, int] = {}
    i = 0
    while i < n:
        best_len = 0
        best_src = -1
        if i + 2 <= n:
            limit = min(MAX_MATCH, n - i)
            cands = heads3.get(data[i : i + 3]) if i + 3 <= n else None
            if cands:
                target = data[i : i + limit]
                for s in reversed(cands[-max_chain:]):
                    if i - s > MAX_DISTANCE:
                        break
                    if (s & 0xFFF) == 0xFFF:
                        continue
                    ln = 3
                    while ln < limit and data[s + ln] == target[ln]:
                        ln += 1
                    if ln > best_len:
                        best_len, best_src = ln, s
                        if ln == limit:
                            break
            if best_len < 2:
                s = heads2.get(data[i : i + 2], -1)
                if s >= 0 and i - s <= MAX_DISTANCE and (s & 0xFFF) != 0xFFF:
                    best_len, best_src = 2, s
        step = best_len if best_len >= MIN_MATCH else 1
        if step == 1:
            codes.append(0x100 | data[i])
            widths.append(9)
        else:
            codes.append((((best_src + 1) & 0xFFF) << 4) | (best_len - MIN_MATCH))
            widths.append(17)
        for j in range(i, min(i + step, n - 1)):
            heads2[data[j : j + 2]] = j
            if j + 3 <= n:
                key = data[j : j + 3]
                lst = heads3.get(key)
                if lst is None:
                    heads3[key] = [j]
                else:
                    lst.append(j)
                    if len(lst) > 4 * max_chain:
                        del lst[: 2 * max_chain]
        i += step
    codes.append(0)
    widths.append(13)
    return _pack(np.array(codes, np.int64), np.array(widths, np.int64))
