"""Huge pages for the C heap of a one-shot render (Linux with glibc only).

Most of what a first PNG of a big ship waits for is memory being faulted in for the first time:
Mesa's buffer storage for the vertices and indices, llvmpipe's bins while it sets up every
triangle, numpy's mid-sized arrays. The C heap grows in 4 KiB pages, one page fault each, and the
vertex fetch then walks those pages with a TLB miss every few vertices. With the kernel's
transparent huge pages in ``madvise`` mode (the usual default) nothing of that gets 2 MiB pages,
because nobody asks.

:func:`enable` asks, the way glibc's own ``glibc.malloc.hugetlb=1`` tunable would (which only
works when set in the environment before the process starts):

* blocks below 32 MiB come from the heap (``M_MMAP_THRESHOLD``), not from a fresh ``mmap`` each;
* the heap grows once by a reserve of address space (``M_TOP_PAD``; nothing of it is resident
  until it is written) and is never trimmed back (``M_TRIM_THRESHOLD``), so what is freed is
  reused without faulting again;
* that reserve is marked ``MADV_HUGEPAGE``;
* every thread allocates from it (``M_ARENA_MAX`` 1): a thread's own arena is fresh memory,
  and what a thread frees there goes back to the system instead of to the next allocation
  (the mesh file :mod:`madview.prefetch` reads on a thread is 72 MB on the 1M-triangle ship;
  the GL buffers and llvmpipe's bins reuse that memory once the scene is built).

Measured on the 2-core llvmpipe machine, process start to exit (``madview render --samples 0``,
one process per run, interleaved with ``MADVIEW_HUGEPAGES=0``, medians of 8, 8 and 6): Kestrel
271 ms either way, 200k triangles 359 -> 320 ms, 1M triangles 625 -> 512 ms; peak memory 4 to
11 MB higher (2 MiB granularity).

It changes the allocator of the whole process, so only a command that exits when done calls it
(``madview render``), before it reads anything. Anything unexpected (not Linux or not
glibc, huge pages off, a call failing) leaves the allocator as it is. ``MADVIEW_HUGEPAGES=0``
turns it off.
"""

from __future__ import annotations

import os
import sys

ENV = "MADVIEW_HUGEPAGES"
RESERVE = 512 << 20  #: address space the heap grows by once (resident only where written)
MMAP_THRESHOLD = 32 << 20  #: glibc's largest: blocks below it come from the heap
_HUGE = 2 << 20
_PROBE = 8 << 20  # below MMAP_THRESHOLD, so the probe blocks come from the heap too
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD, _M_ARENA_MAX = -1, -2, -3, -8
_M_TOP_PAD_DEFAULT = 128 << 10
_MADV_HUGEPAGE = 14
_THP_MODE = "/sys/kernel/mm/transparent_hugepage/enabled"

_status: str | None = None  # what the first call did (later calls do nothing)


def thp_mode(path: str = _THP_MODE) -> str | None:
    """The kernel's transparent-huge-page mode (``always``, ``madvise`` or ``never``), or None."""
    try:
        with open(path) as f:
            text = f.read()
    except OSError:
        return None
    start, end = text.find("["), text.find("]")
    return text[start + 1 : end] if 0 <= start < end else None


def enable() -> str:
    """Give the C heap huge pages (see the module's docstring); returns what happened, one of
    ``"on"``, ``"off"`` ($MADVIEW_HUGEPAGES=0), ``"unsupported"`` (not Linux/glibc, huge
    pages are off, or other threads run), ``"failed"`` (a call failed: the allocator is left as it was). Call it once,
    before the process starts threads; later calls return the first one's result."""
    global _status
    if _status is None:
        _status = _enable()
    return _status


def _enable() -> str:
    if os.environ.get(ENV, "").strip().lower() in ("0", "off", "no", "false"):
        return "off"
    import threading

    if threading.active_count() != 1:  # another thread may be in the allocator: leave it be
        return "unsupported"
    if not sys.platform.startswith("linux"):
        return "unsupported"
    try:
        if not os.confstr("CS_GNU_LIBC_VERSION"):
            return "unsupported"
    except (ValueError, OSError):
        return "unsupported"
    if thp_mode() not in ("always", "madvise"):
        return "unsupported"
    try:
        import ctypes
    except ImportError:
        return "unsupported"
    try:
        libc = ctypes.CDLL(None)
        mallopt, malloc, free, sbrk, madvise = libc.mallopt, libc.malloc, libc.free, libc.sbrk, libc.madvise
    except (OSError, AttributeError):
        return "unsupported"
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    malloc.argtypes, malloc.restype = [ctypes.c_size_t], ctypes.c_void_p
    free.argtypes, free.restype = [ctypes.c_void_p], None
    sbrk.argtypes, sbrk.restype = [ctypes.c_ssize_t], ctypes.c_void_p
    madvise.argtypes, madvise.restype = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int], ctypes.c_int

    # blocks below 32 MiB from the heap (the probes below too), never trimmed, one reserve
    if not (
        mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)
        and mallopt(_M_TRIM_THRESHOLD, 1 << 30)
        and mallopt(_M_TOP_PAD, RESERVE)
    ):
        _undo(mallopt)
        return "failed"
    start = sbrk(0)
    blocks = []
    try:  # allocate from the heap until it grows (by the block and the reserve), then free it all
        for _ in range(32):
            p = malloc(_PROBE)
            if not p:
                break
            blocks.append(p)
            if sbrk(0) != start:
                break
        end = sbrk(0)
    finally:
        for p in blocks:
            free(p)
        mallopt(_M_TOP_PAD, _M_TOP_PAD_DEFAULT)  # later growth as usual
    if not start or not end or end - start < RESERVE // 2:  # the heap did not grow by brk
        _undo(mallopt)
        return "failed"
    first = (start + _HUGE - 1) // _HUGE * _HUGE
    if madvise(first, end - first, _MADV_HUGEPAGE) != 0:
        _undo(mallopt)
        return "failed"
    # every thread allocates from this heap (a thread's own arena is fresh memory again, and
    # what it frees there goes back to the system, not to the next allocation here: a mesh
    # file read ahead on a thread, madview.prefetch, would leave its 72 MB to no one)
    mallopt(_M_ARENA_MAX, 1)
    return "on"


def _undo(mallopt) -> None:
    """glibc's defaults back (the mmap threshold at its starting value; it no longer adapts)."""
    mallopt(_M_MMAP_THRESHOLD, 128 << 10)
    mallopt(_M_TRIM_THRESHOLD, 128 << 10)
    mallopt(_M_TOP_PAD, _M_TOP_PAD_DEFAULT)
