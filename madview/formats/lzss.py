"""The LZSS of Homeworld ``.big`` archives (BIG.md §6): a vectorised decoder and a simple encoder.

Bitstream (Nelson & Gailly's LZSS): MSB-first bits; a 1 flag is followed by an
8-bit literal, a 0 flag by a 12-bit *absolute* ring index ``P`` and a 4-bit
length ``L`` (copy ``L + 2`` bytes, byte by byte, from ``W[P], W[P+1], ...``);
``P == 0`` (13 zero bits) ends the stream. The 4096-byte ring starts at write
position 1, so output byte ``j`` lives at ``W[(j + 1) % 4096]``.

The decoder never loops per bit, per token or per byte in Python:

1. Every token is 9 or 17 bits, both ``1 (mod 8)``, so token ``k`` starts at bit
   ``k % 8`` of some byte. For every byte ``b`` the 8 flags of the *cycle* of 8 tokens
   that would start at bit 0 of ``b`` are found at once with byte-parallel bit arithmetic
   (pairs of tokens, then quads, then the cycle: one flag byte per ``b``); the cycle ends
   at byte ``b + 17 - popcount(flags)``. The advances of 2, 4 and 8 cycles are composed
   as uint8 offsets, chunk by chunk so the temporaries stay in cache; a short Python walk
   takes 8 cycles (64 tokens) per step and the cycles between are filled in vectorised.
2. A cycle's flag byte gives the byte of each of its tokens (``b + 2r - literals before``,
   one table row per flag byte), so 4096 cycles at a time every token is read from a
   24-bit window in one gather, across byte boundaries: literal runs come out as whole
   columns of bytes, and only the match tokens are kept as 17-bit fields.
3. Every match byte copies the byte ``d`` (1..4096) before it, byte by byte, so an
   overlapping copy repeats fresh bytes; a byte before the start of the output is a
   ring slot never written and reads as 0. Literals are placed in one masked store. The
   match bytes are then resolved in blocks, in order: sources in earlier blocks are
   final, sources inside the block are followed by pointer doubling (``q = q[q]``) until
   nothing moves. When match bytes are a minority (nearly incompressible data) only the
   match bytes take part (overlapping copies folded onto their period first); otherwise
   the whole output is resolved densely in 16 KiB blocks.

Nothing is allocated from ``realLength``: the output is sized from the tokens and
refused before it is built when it would exceed the expected length. :func:`decode_chunks`
gives the output in pieces of one segment (at most 8 x :data:`_SEG` bytes) after the last 4096
bytes, so its memory is the stream and one segment's working set, whatever the output's length.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from madview.errors import FormatError

WINDOW = 4096
INDEX_BITS = 12
LENGTH_BITS = 4
MIN_MATCH = 2  # BREAK_EVEN + 1
MAX_MATCH = 17  # 15 + MIN_MATCH
MAX_DISTANCE = WINDOW - MAX_MATCH - 1  # how far back the encoder reaches (4078)

_PAD = 512  # zero bytes after the stream: vectorised reads past the end see zeros, never out of bounds
_PRE = WINDOW  # output array offset: the slots before the first byte (never written, read as 0)
_CHUNK = 1 << 15  # stream bytes whose cycle tables are built at a time
_SEG = 1 << 18  # stream bytes read and expanded at a time: a piece is at most 2 MiB of output
_LOOK = 512  # real bytes past a segment that its tables and reads look at
_AHEAD = 128  # extra bytes per chunk: 8 cycles reach at most 8 x 17 = 136 bytes (less 8) ahead
_REACH = 160  # cycle tables also cover this many bytes past the end (the walk's last jumps)
_CYC = 4096  # cycles (x 8 tokens) whose fields are read at a time
_BLOCK = 16384  # output bytes (or match bytes) resolved at a time (pointer chasing stays in cache)
_UNCHECKED = 3  # dense doublings before the first convergence test
_SPARSE = 3  # resolve only the match bytes when they are under 1/_SPARSE of the output

_SH32 = np.arange(7, -1, -1, dtype=np.int32)  # token r of a cycle starts at bit r of its byte
# for each cycle flag byte: where its tokens start, in bytes from the cycle (2r - literals before r)
_OFFSETS = np.array(
    [[2 * r - bin(f >> (8 - r)).count("1") for r in range(8)] for f in range(256)], dtype=np.int64
)


def _err(path, offset, message) -> FormatError:
    return FormatError(path, offset, "LZSS stream", message)


def _cycle_flags(buf: np.ndarray, n: int) -> np.ndarray:
    """For every byte b < n: the flags (MSB = first) of the 8 tokens starting at bit 0 of b.

    Byte-parallel: ``g`` holds, for the phase pairs (0,1), (2,3), (4,5), (6,7), the flag at bit r
    of byte b and the next one at bit r+1 of byte b+1 (after a literal) or b+2. A pair advances
    2..4 bytes; the quads at phases 0 and 4 take their second pair from byte b+2..b+4 (``h``);
    the cycle takes its second quad (phases 4-7) from byte b+4..b+8.
    """
    m = n + 24
    x, y, z = buf[:m], buf[1 : m + 1], buf[2 : m + 2]
    hi = x & 0xAA
    sel = hi >> 1
    g = hi | (((y & sel) | (z & ~sel)) & 0x55)
    g1 = g << 1
    both = g & g1 & 0x88  # pair at phase 0 / 4 is two literals: second pair 2 bytes on
    mid = (g ^ g1) & 0x88  # one literal: 3 bytes on
    none = 0x88 & ~(g | g1)  # two matches: 4 bytes on
    k = m - 4
    s = g[2 : 2 + k] & ((both >> 2) | (both >> 3))[:k]
    s |= g[3 : 3 + k] & ((mid >> 2) | (mid >> 3))[:k]
    s |= g[4 : 4 + k] & ((none >> 2) | (none >> 3))[:k]
    h = (g[:k] & 0xCC) | (s & 0x33)  # high nibble: tokens 0-3 from phase 0; low: 4-7 from phase 4
    lit4 = np.bitwise_count(h[:n] >> 4)  # literals among tokens 0-3: the quad advances 8 - lit4
    lo = h[4 : 4 + n].copy()
    for lit in (3, 2, 1, 0):
        msk = np.negative((lit4 == lit).view(np.uint8))
        lo ^= (h[8 - lit : 8 - lit + n] ^ lo) & msk
    lo &= 0x0F
    lo |= h[:n] & 0xF0
    return lo


def _cycle_tables(buf: np.ndarray, n: int):
    """For every byte b < n + _REACH: the cycle's flag byte and the advances (uint8) of 2, 4, 8 cycles."""
    m = n + _REACH
    flags = np.empty(m, np.uint8)
    adv2 = np.empty(m, np.uint8)
    adv4 = np.empty(m, np.uint8)
    adv8 = np.empty(m, np.uint8)
    ar = np.arange(_CHUNK + _AHEAD, dtype=np.int64)
    for lo in range(0, m, _CHUNK):
        hi = min(lo + _CHUNK, m)
        ln = hi - lo
        ext = ln + _AHEAD
        c = _cycle_flags(buf[lo : lo + ext + 32], ext)
        flags[lo:hi] = c[:ln]
        a1 = 17 - np.bitwise_count(c)  # 9..17
        k = ext - 17
        a2 = a1[:k] + a1[ar[:k] + a1[:k]]  # 18..34
        k -= 34
        a4 = a2[:k] + a2[ar[:k] + a2[:k]]  # 36..68
        k -= 68
        a8 = a4[:k] + a4[ar[:k] + a4[:k]]  # 72..136
        adv2[lo:hi] = a2[:ln]
        adv4[lo:hi] = a4[:ln]
        adv8[lo:hi] = a8[:ln]
    return flags, adv2, adv4, adv8


def _cycles(buf: np.ndarray, n: int):
    """Flag bytes per byte, the byte offsets (bit 0) of the 8-token cycles of the 8-cycle groups that
    start before ``n``, in order, and where the next group starts (>= n)."""
    flags, adv2, adv4, adv8 = _cycle_tables(buf, n)
    top = memoryview(adv8)  # indexing a memoryview yields Python ints, fast
    starts = []
    b = 0
    while b < n:
        starts.append(b)
        b += top[b]
    s = np.array(starts, dtype=np.int64)
    for adv in (adv4, adv2):
        s = np.stack([s, s + adv[s]], axis=1).ravel()
    s = np.stack([s, s + (17 - np.bitwise_count(flags[s]))], axis=1).ravel()
    return flags, s, b


def _segments(data: bytes, path):
    """Read the tokens before the end marker, :data:`_SEG` stream bytes at a time.

    Yields ``(lits, mt, w, ntok)`` per segment: the literal values in order (uint8), the indices
    (within the segment) of the match tokens and their 17-bit windows (int64; ``P = w >> 4``,
    ``L = w & 15``), and the number of tokens. The last one yielded ends at the end marker.
    Working memory is proportional to the segment, not to the stream.
    """
    n = len(data)
    if n == 0:
        raise _err(path, 0, "is empty: no end marker")
    src = np.frombuffer(data, np.uint8)
    b0 = 0  # stream byte where the next 8-cycle group starts
    while True:
        seg_n = min(_SEG, n - b0)
        # the segment's bytes, then as many real bytes as the tables and reads look ahead, then zeros
        take = src[b0 : b0 + seg_n + _LOOK]
        buf = np.zeros(seg_n + _LOOK + _PAD, np.uint8)
        buf[: len(take)] = take
        flags, cyc, nxt = _cycles(buf, seg_n)
        cyc = cyc[cyc < n - b0]  # past the end of the stream: never reached (the marker comes first)
        fc = flags[cyc]
        lits, mts, ws = [], [], []
        for c0 in range(0, len(cyc), _CYC):
            f = fc[c0 : c0 + _CYC]
            cy = cyc[c0 : c0 + _CYC]
            b = int(cy[0])
            x = _OFFSETS[f]  # byte of token r: b + r + (matches before r)
            x += (cy - b)[:, None]
            seg = buf[b : int(cy[-1]) + 20].astype(np.int32)
            w24 = seg[:-2] << 16
            w24 |= seg[1:-1] << 8
            w24 |= seg[2:]
            tok = w24[x]
            tok >>= _SH32
            is_lit = np.unpackbits(f).view(bool)
            lv = (tok >> 8).astype(np.uint8).ravel()  # every token read as a literal
            ml = np.flatnonzero(~is_lit)
            wm = tok.ravel()[ml].astype(np.int64)
            wm &= 0x1FFFF
            end = (wm >> 4) == 0
            if end.any():
                k = int(np.argmax(end))
                tk = int(ml[k])
                bit = (b0 + b + int(x.ravel()[tk])) * 8 + (tk & 7)
                lits.append(lv[:tk][is_lit[:tk]])
                mts.append(ml[:k] + 8 * c0)
                ws.append(wm[:k])
                # the tokens before a cut marker first: errors come in stream order (an expansion
                # past realLength before the cut is the one reported)
                yield np.concatenate(lits), np.concatenate(mts), np.concatenate(ws), 8 * c0 + tk
                if bit + 13 > 8 * n:
                    raise _err(path, min(bit // 8, n), "ends before its end marker")
                return
            lits.append(lv[is_lit])
            mts.append(ml + 8 * c0)
            ws.append(wm)
        if not lits:  # not reached: the zero padding reads as a marker
            raise _err(path, n, "ends before its end marker")
        yield np.concatenate(lits), np.concatenate(mts), np.concatenate(ws), 8 * len(cyc)
        if b0 + nxt >= n:  # every token up to the end read, no marker: cut (after those tokens' checks)
            raise _err(path, n, "ends before its end marker")
        b0 += nxt


def _parse(data: bytes, path):
    """Every token before the end marker at once: ``(lits, mt, w, ntok)`` as :func:`_segments` gives
    them, for the whole stream (tests and tools; :func:`decode` streams)."""
    lits, mts, ws, n_tok = [], [], [], 0
    for li, mt, w, nt in _segments(bytes(data), path):
        lits.append(li)
        mts.append(mt + n_tok)
        ws.append(w)
        n_tok += nt
    return np.concatenate(lits), np.concatenate(mts), np.concatenate(ws), n_tok


def decode(data: bytes, expected_length: int | None, path=None) -> bytes:
    """Expand ``data`` (a whole stream, end marker included) to exactly ``expected_length`` bytes.

    Raises :class:`FormatError` (field "LZSS stream", ``offset`` = byte offset in the stream)
    when the stream ends before its end marker, would expand past ``expected_length``, or
    stops short of it; errors come in stream order (the first token that passes
    ``expected_length``, else a cut end marker, else a short output). ``expected_length=None``
    accepts any length (at most 8 x the input).

    The pieces of :func:`decode_chunks`, joined: memory is the output twice (the pieces and the
    returned bytes), the input and a working set of a few MB. A caller that writes the output
    somewhere (``madview extract``) takes the pieces instead.
    """
    return b"".join(decode_chunks(data, expected_length, path))


def decode_chunks(data: bytes, expected_length: int | None, path=None) -> Iterator[bytes]:
    """:func:`decode`'s output in pieces, as the stream is read: the tokens of :data:`_SEG` stream
    bytes at a time are expanded (up to 8 x that) after the last 4096 bytes of output, which is all
    a match can reach, so memory is the input and one piece's working set, whatever the output's
    length. Errors are raised where :func:`decode` raises them, after the pieces before; a caller
    that stores the pieces must drop them on an error. Nothing is sized from ``expected_length``
    beyond what the stream can produce (8 bytes per stream byte)."""
    data = bytes(data)
    cap = 8 * len(data) + 8  # a 17-bit token gives at most 17 bytes
    if expected_length is not None:
        cap = min(cap, int(expected_length))
    history = np.zeros(_PRE, np.uint8)  # the last 4096 bytes of output; zeros: ring slots never written
    pos = 0  # output bytes so far
    n_tok = 0  # tokens so far
    for lits, mt, w, ntok in _segments(data, path):
        lm = (w & 0xF) + MIN_MATCH
        mbytes = int(lm.sum())
        total = len(lits) + mbytes
        if pos + total > cap:
            if expected_length is None:  # pragma: no cover - cap is the most a stream can give
                raise _err(path, None, "expands past 8 x its length")
            lengths = np.ones(ntok, np.int64)
            lengths[mt] = lm
            ends = np.cumsum(lengths) + pos
            k = int(np.searchsorted(ends, expected_length, side="right"))
            raise _err(
                path,
                None,
                f"expands past realLength {expected_length} (token {n_tok + k} would end at byte {int(ends[k])})",
            )
        if total:
            out = np.empty(_PRE + total, np.uint8)
            out[:_PRE] = history
            if len(mt) == 0:
                out[_PRE:] = lits
            elif mbytes * _SPARSE < total:
                _sparse_into(out, _PRE, pos, lits, mt, w, lm, total)
            else:
                _dense_into(out, _PRE, pos, lits, mt, w, lm, total, ntok)
            history = out[-_PRE:].copy()
            yield out[_PRE:].tobytes()
            del out
        pos += total
        n_tok += ntok
    if expected_length is not None and pos != expected_length:
        raise _err(path, None, f"ends after {pos} bytes, realLength is {expected_length}")


def _distances(o, w):
    """Copy distance (1..4096) of matches starting at output offsets ``o``."""
    # output j sits at ring slot (j + 1) % 4096 and a match at output o (cur = o + 1) reads slot P first
    return ((o - (w >> 4)) & 0xFFF) + 1


def _expand_dense(lits, mt, w, lm, total, ntok) -> bytes:
    """The dense resolver on a whole parsed stream (tests)."""
    out = np.zeros(_PRE + total, np.uint8)
    _dense_into(out, _PRE, 0, lits, mt, w, lm, total, ntok)
    return out[_PRE:].tobytes()


def _expand_sparse(lits, mt, w, lm, total) -> bytes:
    """The sparse resolver on a whole parsed stream (tests)."""
    out = np.zeros(_PRE + total, np.uint8)
    _sparse_into(out, _PRE, 0, lits, mt, w, lm, total)
    return out[_PRE:].tobytes()


def _dense_into(out, base, pos, lits, mt, w, lm, total, ntok) -> None:
    """Resolve every output byte of a segment (``total`` bytes from output ``pos``, stored from
    ``out[base]``), 16 KiB at a time (most bytes are match bytes). The 4096 bytes before are final."""
    lengths = np.ones(ntok, np.int64)
    lengths[mt] = lm
    starts = np.cumsum(lengths)
    starts -= lengths
    is_lit = np.ones(ntok, bool)
    is_lit[mt] = False
    out[base + starts[is_lit]] = lits
    dall = np.zeros(ntok, np.uint16)  # 0 for literals; d <= 4096 fits 16 bits
    dall[mt] = _distances(starts[mt] + pos, w)
    dist = np.repeat(dall, lengths)
    ar = np.arange(_BLOCK, dtype=np.int64)
    for lo in range(0, total, _BLOCK):
        hi = min(lo + _BLOCK, total)
        a = ar[: hi - lo]
        q = a - dist[lo:hi]  # block-local index of the byte copied; < 0: an earlier block, already resolved
        v = out[q + (base + lo)]  # resolved values (and the literals themselves)
        q = np.where(q >= 0, q, a)  # finished elements point at themselves
        q2 = np.empty_like(q)
        for _ in range(_UNCHECKED):  # pointer doubling inside the block (it stays in cache)
            np.take(q, q, out=q2, mode="wrap")  # indices are in range: "wrap" skips the checked copy
            q, q2 = q2, q
        while True:
            np.take(q, q, out=q2, mode="wrap")
            if np.array_equal(q2, q):
                break
            q, q2 = q2, q
        out[base + lo : base + hi] = v[q]


def _sparse_into(out, base, pos, lits, mt, w, lm, total) -> None:
    """Resolve only the match bytes of a segment (a minority: nearly incompressible data), in runs of
    _BLOCK; the segment is stored from ``out[base]`` and the 4096 bytes before are final."""
    o = mt.copy()  # one byte for every token before, plus L - 1 more for every match before
    o[1:] += np.cumsum(lm[:-1] - 1)
    d = _distances(o + pos, w)
    mb = int(lm.sum())
    ar = np.arange(mb, dtype=np.int64)
    j = np.repeat(mt - np.arange(len(mt)), lm) + ar  # literals before the match + match bytes before
    rd = np.repeat(d, lm)
    src = j - rd  # segment-local; < 0: an earlier segment (or an unwritten slot), final
    if (d < lm).any():  # overlapping copies: byte k of a match copies byte k mod d of its period
        k = j - np.repeat(o, lm)
        wh = np.flatnonzero(k >= rd)
        rw = rd[wh]
        src[wh] -= rw * (k[wh] // rw)
    index = np.full(total, -1, np.int64)  # segment output position -> match byte, -1 for literals
    index[j] = ar
    seg_out = out[base : base + total]
    seg_out[index < 0] = lits
    srci = np.where(src >= 0, index[np.maximum(src, 0)], -1)  # the match byte copied, or < 0: final
    for a in range(0, mb, _BLOCK):
        b = min(a + _BLOCK, mb)
        v = out[base + src[a:b]]  # final unless the source is a match byte of this run
        loc = srci[a:b] - a
        inside = loc >= 0
        if inside.any():
            q = np.where(inside, loc, ar[: b - a])
            while True:
                q2 = q[q]
                if np.array_equal(q2, q):
                    break
                q = q2
            v = v[q]
        out[base + j[a:b]] = v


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
