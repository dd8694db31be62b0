# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled LZSS decoding kernel (BIG.md §6), used by :mod:`madview.formats.lzss` when it is built.

A sequential decoder, written once for this project from the spec (the bitstream is described in
``lzss.py``): one pass over the tokens, straight into the output, no ring buffer (a match copies the
byte ``d`` = 1..4096 before it, reading 0 before the start of the output, like the numpy path).

It is exactly as strict as the numpy path and gives the caller what it needs to raise the same
error: every read of the stream is bounds-checked (bits past the end read as 0), every write is
bounds-checked against ``cap`` before it is made, and nothing is allocated but the output, once, at
``cap`` bytes (the caller's checked length).
"""

from cpython.bytes cimport PyBytes_AS_STRING, PyBytes_FromStringAndSize
from libc.stdint cimport uint64_t
from libc.string cimport memcpy, memset

cdef enum:
    _OK = 0
    _TRUNCATED = 1
    _EXPANDS = 2

#: :func:`expand` statuses
OK = _OK
TRUNCATED = _TRUNCATED  # the end marker's 13 bits are not all in the stream
EXPANDS = _EXPANDS  # a token would write past cap


cdef inline uint64_t _be64(const unsigned char *p) noexcept nogil:
    cdef uint64_t v
    memcpy(&v, p, 8)
    return __builtin_bswap64(v)


cdef extern from *:
    """
    #if !defined(__GNUC__) && !defined(__clang__)
    static inline unsigned long long __builtin_bswap64(unsigned long long v) {
        v = ((v & 0x00000000FFFFFFFFull) << 32) | (v >> 32);
        v = ((v & 0x0000FFFF0000FFFFull) << 16) | ((v >> 16) & 0x0000FFFF0000FFFFull);
        return ((v & 0x00FF00FF00FF00FFull) << 8) | ((v >> 8) & 0x00FF00FF00FF00FFull);
    }
    #endif
    """
    uint64_t __builtin_bswap64(uint64_t v) noexcept nogil


def expand(bytes data, Py_ssize_t cap):
    """Decode ``data`` (a whole stream) into at most ``cap`` bytes.

    Returns ``(status, out, pos, tok, at)``: ``out`` the output buffer (``cap`` bytes, of which the
    first ``pos`` are written; only meaningful with :data:`OK`), ``tok`` the tokens read before the
    end marker (:data:`OK`) or the index of the token that would pass ``cap`` (:data:`EXPANDS`, ``at``
    = the byte it would end at), or for :data:`TRUNCATED` ``at`` = the bit where the end marker starts.
    """
    cdef Py_ssize_t n = len(data)
    cdef const unsigned char *src = <const unsigned char *>PyBytes_AS_STRING(data)
    if cap < 0:
        cap = 0
    out_obj = PyBytes_FromStringAndSize(NULL, cap)
    cdef unsigned char *out = <unsigned char *>PyBytes_AS_STRING(out_obj)
    cdef Py_ssize_t ip = 0  # stream bytes taken into the bit buffer (past n: virtual zero bytes)
    cdef Py_ssize_t o = 0  # output bytes written
    cdef Py_ssize_t ntok = 0
    cdef Py_ssize_t fast_end = n - 8  # the bit buffer loads 8 real bytes at once while ip <= this
    cdef uint64_t acc = 0  # the next bit is bit 63; bits past nbits are 0 or already the right ones
    cdef int nbits = 0
    cdef unsigned int top, p, ln
    cdef Py_ssize_t s, k, d, bit
    cdef int status = _OK
    cdef Py_ssize_t at = 0
    with nogil:
        while True:
            # refill to >= 56 bits: 8 bytes at once inside the stream, byte by byte (zeros past it) at the end
            if ip <= fast_end:
                acc |= _be64(src + ip) >> nbits
                ip += (63 - nbits) >> 3
                nbits |= 56
            else:
                while nbits <= 56:
                    if ip < n:
                        acc |= (<uint64_t>src[ip]) << (56 - nbits)
                    ip += 1
                    nbits += 8
            top = <unsigned int>(acc >> 47)  # the next 17 bits
            if top & 0x10000:  # a literal
                if o >= cap:
                    status = _EXPANDS
                    at = o + 1
                    break
                out[o] = <unsigned char>(top >> 8)
                o += 1
                acc <<= 9
                nbits -= 9
                ntok += 1
                continue
            p = (top >> 4) & 0xFFF
            if p == 0:  # the end marker: all of its 13 bits must be in the stream
                bit = 8 * ip - nbits
                if bit + 13 > 8 * n:
                    status = _TRUNCATED
                    at = bit
                break
            ln = (top & 0xF) + 2
            if o + ln > cap:
                status = _EXPANDS
                at = o + ln
                break
            d = ((o - p) & 0xFFF) + 1
            s = o - d
            if s >= 0 and d >= 8 and o + 24 <= cap:
                # 8 bytes at a time: each chunk reads bytes already final (d >= 8); up to 7 bytes past
                # the match are written, inside cap, and overwritten by the tokens that follow
                memcpy(out + o, out + s, 8)
                memcpy(out + o + 8, out + s + 8, 8)
                if ln > 16:
                    memcpy(out + o + 16, out + s + 16, 8)
            elif s >= 0 and d == 1:  # a run of one byte
                memset(out + o, out[s], ln)
            elif s >= 0:
                for k in range(ln):
                    out[o + k] = out[s + k]
            else:  # before the start of the output: ring slots never written read as 0
                for k in range(ln):
                    out[o + k] = out[s + k] if s + k >= 0 else 0
            o += ln
            acc <<= 17
            nbits -= 17
            ntok += 1
    return status, out_obj, o, ntok, at
