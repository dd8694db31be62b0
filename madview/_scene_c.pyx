# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled per-object kernel of :meth:`madview.model.SceneData.from_geo`, used when it is built.

One object's triangles in, its indexed draw meshes out, with exactly the numpy path's results
(``madview.model._object_numpy``): the same skipped triangles (out-of-range indices, then NaN/inf
vertices, then zero area, with the same float64 operations in the same order: this file is built
with ``-ffp-contract=off`` so no product is fused), the same normal of every corner, and the same
unique vertices in the same order (material by material; inside a material, in the table case,
the (material, vertex) groups whose corners agree in vertex order, then the corners of groups that
disagree sorted by (vertex, normal id, UV bits); in the sort case, every corner so sorted).

Inputs are read in place through the buffer protocol (strided views of the GEO's structured
arrays, any native integer type for indices, float32 positions and UVs, float32/float64 normals):
no conversion copies. Every index is range-checked before it is used; the caller checks shapes
and sizes (``madview.model._object_kernel``) and uses the numpy path for anything else.
"""

from cpython.buffer cimport PyBUF_RECORDS_RO, PyBuffer_Release, PyObject_GetBuffer
from cpython.pythread cimport (
    WAIT_LOCK,
    PyThread_acquire_lock,
    PyThread_allocate_lock,
    PyThread_release_lock,
    PyThread_type_lock,
)
from libc.stdlib cimport free, malloc


cdef extern from *:
    """
    #include <stdlib.h>
    #if defined(__linux__)
    #include <sys/mman.h>
    #endif
    /* a block aligned to 2 MiB with transparent huge pages asked for (Linux); plain malloc elsewhere */
    static void *madview_huge_alloc(size_t size) {
    #if defined(__linux__) && defined(MADV_HUGEPAGE)
        void *p = NULL;
        if (posix_memalign(&p, (size_t)1 << 21, size) != 0) return NULL;
        madvise(p, size, MADV_HUGEPAGE);  /* a hint: ignored where not supported */
        return p;
    #else
        return malloc(size);
    #endif
    }
    """
    void *madview_huge_alloc(size_t size) nogil
from libc.math cimport fabs, isfinite, sqrt
from libc.stdint cimport int32_t, int64_t, uint8_t, uint16_t, uint32_t, uint64_t
from libc.string cimport memcpy, memset

import numpy as np

cdef enum:
    K_NONE = 0
    K_I1 = 1
    K_U1 = 2
    K_I2 = 3
    K_U2 = 4
    K_I4 = 5
    K_U4 = 6
    K_I8 = 7
    K_U8 = 8
    K_F4 = 9
    K_F8 = 10


cdef struct Arr:
    const char *p
    Py_ssize_t n0
    Py_ssize_t s0
    Py_ssize_t s1
    Py_ssize_t s2
    int kind


cdef int _kind(const char *fmt, Py_ssize_t itemsize) noexcept:
    cdef char c = 0
    cdef Py_ssize_t i = 0
    if fmt == NULL:
        return K_U1 if itemsize == 1 else K_NONE
    while fmt[i] == b'<' or fmt[i] == b'=' or fmt[i] == b'@':
        i += 1
    c = fmt[i]
    if c == 0 or fmt[i + 1] != 0:
        return K_NONE
    if c == b'f' and itemsize == 4:
        return K_F4
    if c == b'd' and itemsize == 8:
        return K_F8
    if c == b'b' or c == b'h' or c == b'i' or c == b'l' or c == b'q':
        if itemsize == 1:
            return K_I1
        if itemsize == 2:
            return K_I2
        if itemsize == 4:
            return K_I4
        if itemsize == 8:
            return K_I8
    if c == b'B' or c == b'H' or c == b'I' or c == b'L' or c == b'Q':
        if itemsize == 1:
            return K_U1
        if itemsize == 2:
            return K_U2
        if itemsize == 4:
            return K_U4
        if itemsize == 8:
            return K_U8
    return K_NONE


cdef int _open(object obj, Py_buffer *b, Arr *a, int ndim, Py_ssize_t d1, Py_ssize_t d2, bint floats) except -1:
    """A view of ``obj`` (ndim dimensions; shape (n0, d1, d2) checked); 0 when usable, 1 if not."""
    PyObject_GetBuffer(obj, b, PyBUF_RECORDS_RO)
    a.p = <const char *>b.buf
    a.kind = _kind(b.format, b.itemsize)
    if b.ndim != ndim or a.kind == K_NONE or (a.kind >= K_F4) != floats:
        return 1
    a.n0 = b.shape[0]
    a.s0 = b.strides[0]
    a.s1 = 0
    a.s2 = 0
    if ndim >= 2:
        if b.shape[1] != d1:
            return 1
        a.s1 = b.strides[1]
    if ndim >= 3:
        if b.shape[2] != d2:
            return 1
        a.s2 = b.strides[2]
    return 0


cdef inline int64_t _geti(const Arr *a, Py_ssize_t i, Py_ssize_t j) noexcept nogil:
    cdef const char *q = a.p + i * a.s0 + j * a.s1
    cdef int k = a.kind
    if k == K_U2:
        return (<const uint16_t *>q)[0]
    if k == K_I4:
        return (<const int32_t *>q)[0]
    if k == K_I8:
        return (<const int64_t *>q)[0]
    if k == K_U4:
        return (<const uint32_t *>q)[0]
    if k == K_I2:
        return (<const short *>q)[0]
    if k == K_U1:
        return (<const uint8_t *>q)[0]
    if k == K_I1:
        return (<const signed char *>q)[0]
    return <int64_t>(<const uint64_t *>q)[0]  # K_U8: wraps like numpy's astype(int64)


cdef inline double _getf(const Arr *a, Py_ssize_t i, Py_ssize_t j, Py_ssize_t l) noexcept nogil:
    cdef const char *q = a.p + i * a.s0 + j * a.s1 + l * a.s2
    if a.kind == K_F4:
        return (<const float *>q)[0]
    return (<const double *>q)[0]


cdef inline float _getf32(const Arr *a, Py_ssize_t i, Py_ssize_t j, Py_ssize_t l) noexcept nogil:
    return (<const float *>(a.p + i * a.s0 + j * a.s1 + l * a.s2))[0]


cdef inline double _cross(const Arr *pos, int64_t a, int64_t b, int64_t c,
                          double *cx, double *cy, double *cz) noexcept nogil:
    """Twice the triangle's area and its cross product, as the numpy path computes them (float64)."""
    cdef double p0x = _getf32(pos, a, 0, 0), p0y = _getf32(pos, a, 1, 0), p0z = _getf32(pos, a, 2, 0)
    cdef double e1x = _getf32(pos, b, 0, 0) - p0x
    cdef double e1y = _getf32(pos, b, 1, 0) - p0y
    cdef double e1z = _getf32(pos, b, 2, 0) - p0z
    cdef double e2x = _getf32(pos, c, 0, 0) - p0x
    cdef double e2y = _getf32(pos, c, 1, 0) - p0y
    cdef double e2z = _getf32(pos, c, 2, 0) - p0z
    cdef double x = e1y * e2z - e1z * e2y
    cdef double y = e1z * e2x - e1x * e2z
    cdef double z = e1x * e2y - e1y * e2x
    cx[0] = x
    cy[0] = y
    cz[0] = z
    return sqrt(x * x + y * y + z * z)


cdef struct Work:
    # per corner, in material-sorted triangle order
    int32_t *cv  # vertex
    int32_t *cc  # normal id
    uint64_t *cu  # UV bits
    int32_t *tm  # material, per triangle (corner e: tm[e // 3])


cdef inline bint _less(const Work *w, int32_t a, int32_t b) noexcept nogil:
    """(normal id, UV bits) order of two corners of one (material, vertex) group."""
    if w.cc[a] != w.cc[b]:
        return w.cc[a] < w.cc[b]
    return w.cu[a] < w.cu[b]


cdef void _sort_run(const Work *w, int32_t *run, Py_ssize_t n, int32_t *tmp) noexcept nogil:
    """Sort corners by (normal id, UV bits): insertion sort when short, else bottom-up merge sort."""
    cdef Py_ssize_t i, j, width, lo, mid, hi, a, b, o
    cdef int32_t x
    cdef int32_t *src
    cdef int32_t *dst
    cdef int32_t *sw
    if n <= 24:
        for i in range(1, n):
            x = run[i]
            j = i
            while j > 0 and _less(w, x, run[j - 1]):
                run[j] = run[j - 1]
                j -= 1
            run[j] = x
        return
    src = run
    dst = tmp
    width = 1
    while width < n:
        lo = 0
        while lo < n:
            mid = lo + width if lo + width < n else n
            hi = lo + 2 * width if lo + 2 * width < n else n
            a = lo
            b = mid
            o = lo
            while a < mid and b < hi:
                if _less(w, src[b], src[a]):
                    dst[o] = src[b]
                    b += 1
                else:
                    dst[o] = src[a]
                    a += 1
                o += 1
            while a < mid:
                dst[o] = src[a]
                a += 1
                o += 1
            while b < hi:
                dst[o] = src[b]
                b += 1
                o += 1
            lo = hi
        sw = src
        src = dst
        dst = sw
        width *= 2
    if src != run:
        memcpy(run, src, n * sizeof(int32_t))


cdef int _sort_unique(const Work *w, int32_t *lst, Py_ssize_t n, Py_ssize_t nv, Py_ssize_t n_mat,
                      int32_t *tmp, Py_ssize_t *n_unique) noexcept nogil:
    """Sort corners (given in material order) by (material, vertex, normal id, UV bits); count the
    distinct ones. Returns -1 when out of memory."""
    cdef Py_ssize_t i, j, s, e, u
    cdef int64_t *cnt = <int64_t *>malloc((nv + 1) * sizeof(int64_t))
    cdef int64_t *mcnt = <int64_t *>malloc((n_mat + 1) * sizeof(int64_t))
    cdef int32_t c, p
    if cnt == NULL or mcnt == NULL:
        free(cnt)
        free(mcnt)
        return -1
    # LSD: stable by vertex into tmp, then stable by material back into lst
    memset(cnt, 0, (nv + 1) * sizeof(int64_t))
    for i in range(n):
        cnt[w.cv[lst[i]] + 1] += 1
    for i in range(nv):
        cnt[i + 1] += cnt[i]
    for i in range(n):
        c = lst[i]
        tmp[cnt[w.cv[c]]] = c
        cnt[w.cv[c]] += 1
    memset(mcnt, 0, (n_mat + 1) * sizeof(int64_t))
    for i in range(n):
        mcnt[w.tm[tmp[i] // 3] + 1] += 1
    for i in range(n_mat):
        mcnt[i + 1] += mcnt[i]
    for i in range(n):
        c = tmp[i]
        lst[mcnt[w.tm[c // 3]]] = c
        mcnt[w.tm[c // 3]] += 1
    free(cnt)
    free(mcnt)
    # each (material, vertex) run by (normal id, UV bits); count distinct corners
    u = 0
    s = 0
    while s < n:
        e = s + 1
        while e < n and w.cv[lst[e]] == w.cv[lst[s]] and w.tm[lst[e] // 3] == w.tm[lst[s] // 3]:
            e += 1
        if e - s > 1:
            _sort_run(w, lst + s, e - s, tmp)
        u += 1
        for j in range(s + 1, e):
            c = lst[j]
            p = lst[j - 1]
            if w.cc[c] != w.cc[p] or w.cu[c] != w.cu[p]:
                u += 1
        s = e
    n_unique[0] = u
    return 0


cdef inline void _emit(const Work *w, int32_t c, Py_ssize_t vid, const Arr *pos, const Arr *vidx,
                       const int32_t *kept, const Arr *nrm, Py_ssize_t nn,
                       float *vpos, float *vnrm, float *vuv) noexcept nogil:
    """Write vertex ``vid`` from corner ``c``: position, normal (a usable table entry made unit, or
    the triangle's geometric one), UV."""
    cdef int64_t v = w.cv[c]
    cdef int64_t cid = w.cc[c]
    cdef int64_t i
    cdef double cx, cy, cz, a2
    vpos[3 * vid] = _getf32(pos, v, 0, 0)
    vpos[3 * vid + 1] = _getf32(pos, v, 1, 0)
    vpos[3 * vid + 2] = _getf32(pos, v, 2, 0)
    if cid < nn:  # as the numpy path: the float64 entry over its float64 length, then to float32
        cx = _getf(nrm, cid, 0, 0)
        cy = _getf(nrm, cid, 1, 0)
        cz = _getf(nrm, cid, 2, 0)
        a2 = sqrt(cx * cx + cy * cy + cz * cz)
    else:  # the kept triangle's geometric normal, recomputed as the validation computed it
        i = kept[cid - nn]
        a2 = _cross(pos, _geti(vidx, i, 0), _geti(vidx, i, 1), _geti(vidx, i, 2), &cx, &cy, &cz)
    vnrm[3 * vid] = <float>(cx / a2)
    vnrm[3 * vid + 1] = <float>(cy / a2)
    vnrm[3 * vid + 2] = <float>(cz / a2)
    memcpy(&vuv[2 * vid], &w.cu[c], 8)


cdef inline bint _usable(const Arr *nrm, uint8_t *nok, int64_t e) noexcept nogil:
    """Normal table entry ``e`` (in range) is finite and not zero (its float64 length, as the numpy
    path computes it). Worked out once per entry (``nok[e]`` 0: not yet, 1: usable, 2: not)."""
    cdef double x, y, z, nlen
    if nok[e] == 0:
        x = _getf(nrm, e, 0, 0)
        y = _getf(nrm, e, 1, 0)
        z = _getf(nrm, e, 2, 0)
        nlen = sqrt(x * x + y * y + z * z)
        nok[e] = 1 if isfinite(nlen) and nlen > 1e-12 else 2
    return nok[e] == 1


cdef int _permute32(int32_t *arr, const int32_t *order, Py_ssize_t k) noexcept nogil:
    """Corners of triangle order[j] to triangle j (three per triangle); -1 when out of memory."""
    cdef int32_t *old = <int32_t *>malloc(3 * k * sizeof(int32_t))
    cdef Py_ssize_t j
    if old == NULL:
        return -1
    memcpy(old, arr, 3 * k * sizeof(int32_t))
    for j in range(k):
        memcpy(&arr[3 * j], &old[3 * order[j]], 3 * sizeof(int32_t))
    free(old)
    return 0


cdef int _permute64(uint64_t *arr, const int32_t *order, Py_ssize_t k) noexcept nogil:
    cdef uint64_t *old = <uint64_t *>malloc(3 * k * sizeof(uint64_t))
    cdef Py_ssize_t j
    if old == NULL:
        return -1
    memcpy(old, arr, 3 * k * sizeof(uint64_t))
    for j in range(k):
        memcpy(&arr[3 * j], &old[3 * order[j]], 3 * sizeof(uint64_t))
    free(old)
    return 0


# scratch buffers kept from one object to the next (the kernel runs once per object; fresh large
# blocks would be mapped and zeroed by the OS every time): grown on demand, freed by release().
# SCRATCH_SETS sets, one per thread that runs the kernel at the same time (``scratch=``); each set
# has a lock, held while a call uses it (the heavy part runs without the GIL)
DEF N_SETS = 2
SCRATCH_SETS = N_SETS
cdef void *_buf[N_SETS][11]  # (slot 8: the table when it is not in the block)
cdef size_t _cap[N_SETS][11]
cdef PyThread_type_lock _lock[N_SETS]
cdef int _li
for _li in range(N_SETS):
    _lock[_li] = PyThread_allocate_lock()
    if _lock[_li] == NULL:
        raise MemoryError()


cdef enum:
    _HUGE = 1 << 21  # a transparent huge page: large buffers are aligned to it and asked to use them


cdef void *_grab(int set_, int slot, size_t nbytes) noexcept nogil:
    """Scratch buffer ``slot`` of at least ``nbytes`` (contents undefined), or NULL. Large ones
    are made of huge pages where the system allows it (one fault per 2 MiB instead of 512, as
    numpy does for its own large arrays): first touches of fresh memory were a quarter of the time."""
    cdef void *p = NULL
    cdef size_t size
    if _cap[set_][slot] < nbytes:
        free(_buf[set_][slot])
        _buf[set_][slot] = NULL
        _cap[set_][slot] = 0
        if nbytes >= _HUGE:
            size = (nbytes + _HUGE - 1) // _HUGE * _HUGE
            p = madview_huge_alloc(size)
            if p == NULL:
                return NULL
        else:
            size = nbytes
            p = malloc(size)
            if p == NULL:
                return NULL
        _buf[set_][slot] = p
        _cap[set_][slot] = size
    return _buf[set_][slot]


# most of an object's scratch is one block, carved up (one huge page holds several small buffers)
cdef char *_block[N_SETS]
cdef size_t _block_cap[N_SETS]
for _li in range(N_SETS):
    _block[_li] = NULL
    _block_cap[_li] = 0


cdef char *_reserve(int set_, size_t nbytes) noexcept nogil:
    """The scratch block of set ``set_``, at least ``nbytes`` (contents undefined), or NULL."""
    cdef void *p = NULL
    cdef size_t size
    if _block_cap[set_] < nbytes:
        free(_block[set_])
        _block[set_] = NULL
        _block_cap[set_] = 0
        if nbytes >= _HUGE // 4:
            size = (nbytes + _HUGE - 1) // _HUGE * _HUGE
            p = madview_huge_alloc(size)
        else:
            size = nbytes
            p = malloc(size)
        if p == NULL:
            return NULL
        _block[set_] = <char *>p
        _block_cap[set_] = size
    return _block[set_]


cdef inline size_t _al(size_t n) noexcept nogil:
    return (n + 63) & ~(<size_t>63)


def release():
    """Free the scratch buffers (``SceneData.from_geo`` calls it after its last object); a set in
    use by another thread is freed when that call is done with it."""
    cdef int i, j
    for j in range(N_SETS):
        with nogil:
            PyThread_acquire_lock(_lock[j], WAIT_LOCK)
        for i in range(11):
            free(_buf[j][i])
            _buf[j][i] = NULL
            _cap[j][i] = 0
        free(_block[j])
        _block[j] = NULL
        _block_cap[j] = 0
        PyThread_release_lock(_lock[j])


def object_meshes(pos, vnorm, nrm, vidx, pmat, fidx, uv, smooth, Py_ssize_t n_mat, out=None,
                  int scratch=0):
    """One object's draw data, as ``madview.model._object_numpy`` builds it.

    ``pos`` float32 (nv, 3); ``vnorm`` ints (nv',) (used when nv' == nv); ``nrm`` float32/64 (nn, 3);
    ``vidx`` ints (P, 3); ``pmat``, ``fidx`` ints (P,); ``uv`` float32 (P, 3, 2); ``smooth`` uint8
    (n_mat + 1,) (the last: the fallback grey). Returns None when an input is not of that form (the
    caller then uses the numpy path), else ``(bad_index, nonfinite, zero_area, bad_material, runs,
    vertices, normals, uvs, indices)``: counts, ``runs`` = [(material, t0, t1, v0, v1)] and the
    arrays (None when no triangle is kept), ``indices`` (k, 3) uint32 relative to each run's v0.
    ``out``: (vertices, normals, uvs, indices) to write into instead (C-contiguous float32 (>= U, 3),
    (>= U, 3), (>= U, 2), uint32 (>= k, 3)); the arrays in the result are then the counts U and k.
    ``scratch``: which of the ``SCRATCH_SETS`` scratch sets to use (threads that run objects at the
    same time use different ones; a set is locked while a call uses it). The work on the arrays
    runs without the GIL.
    """
    cdef Py_buffer bpos, bvn, bnrm, bvidx, bpmat, bfidx, buv, bsm
    cdef Arr apos, avn, anrm, avidx, apmat, afidx, auv, asm
    cdef int bad = 0
    cdef int opened = 0
    cdef Py_ssize_t nv, nn, P, k, n, i, j, r, m, t, e, d, S, nvv, n_here, nmix, U, u_mix, ptr, vid
    cdef int64_t a, b, c, v, f, ci, face, cid, mm
    cdef Py_ssize_t nbad = 0, nnonfin = 0, nzero = 0, nbadmat = 0, n_bad_groups = 0
    cdef double scale, thr, cx, cy, cz, a2, x, y, z, nlen, dd
    cdef bint any_fin, has_vn, sm, table, in_order, spec, tm_owned = False, locked = False
    cdef int32_t q
    cdef float fu, fv
    cdef float fuv[2]
    cdef uint8_t *vfin = NULL
    cdef uint8_t *nok = NULL
    cdef int32_t *kept = NULL
    cdef int32_t *mat_of = NULL
    cdef int32_t *sorted_t = NULL
    cdef int64_t *mrank = NULL
    cdef Py_ssize_t n_rows, o
    cdef char *base
    cdef int64_t *tstart = NULL
    cdef int64_t *vstart = NULL
    cdef int64_t *good_m = NULL
    cdef int32_t *rep = NULL
    cdef int32_t *lst = NULL
    cdef int32_t *tmp = NULL
    cdef Work w
    cdef float[:, ::1] ovpos, ovnrm, ovuv
    cdef uint32_t[:, ::1] oidx
    cdef uint32_t *idx
    w.cv = NULL
    w.cc = NULL
    w.cu = NULL
    w.tm = NULL
    try:
        bad |= _open(pos, &bpos, &apos, 2, 3, 0, True)
        opened = 1
        bad |= _open(vnorm, &bvn, &avn, 1, 0, 0, False)
        opened = 2
        bad |= _open(nrm, &bnrm, &anrm, 2, 3, 0, True)
        opened = 3
        bad |= _open(vidx, &bvidx, &avidx, 2, 3, 0, False)
        opened = 4
        bad |= _open(pmat, &bpmat, &apmat, 1, 0, 0, False)
        opened = 5
        bad |= _open(fidx, &bfidx, &afidx, 1, 0, 0, False)
        opened = 6
        bad |= _open(uv, &buv, &auv, 3, 3, 2, True)
        opened = 7
        bad |= _open(smooth, &bsm, &asm, 1, 0, 0, False)
        opened = 8
        nv = apos.n0
        P = avidx.n0
        nn = anrm.n0
        if (bad or apos.kind != K_F4 or auv.kind != K_F4 or asm.kind != K_U1 or asm.n0 != n_mat + 1
                or apmat.n0 != P or afidx.n0 != P or auv.n0 != P or n_mat < 0
                or P >= (1 << 28) or nv >= (1 << 30) or nn >= (1 << 30)):
            return None
        has_vn = avn.n0 == nv

        # the rows of the (material, vertex) table: the materials the object's triangles name, in
        # material order (out-of-range ones: the fallback grey, n_mat)
        nvv = nv if nv > 0 else 1
        mrank = <int64_t *>malloc((n_mat + 1) * sizeof(int64_t))
        if mrank == NULL:
            raise MemoryError()
        for m in range(n_mat + 1):
            mrank[m] = -1
        for i in range(P):
            mm = _geti(&apmat, i, 0)
            mrank[mm if 0 <= mm < n_mat else n_mat] = -2
        n_rows = 0
        for m in range(n_mat + 1):
            if mrank[m] == -2:
                mrank[m] = n_rows
                n_rows += 1
        spec = n_rows * nvv <= 12 * P + 65536
        if not 0 <= scratch < N_SETS:
            raise ValueError(f"scratch {scratch}: expected 0..{N_SETS - 1}")
        with nogil:
            PyThread_acquire_lock(_lock[scratch], WAIT_LOCK)
        locked = True

        with nogil:
            # the scratch, one block: per triangle, per corner, per vertex, per normal, the table
            base = _reserve(scratch, 2 * _al((P + 1) * 4) + 2 * _al((3 * P + 1) * 4) + _al((3 * P + 1) * 8)
                            + _al(nv + 1) + _al(nn + 1) + (_al(n_rows * nvv * 4) if spec else 0)
                            + 2 * _al((3 * P + 1) * 4))
            if base == NULL:
                raise MemoryError()
            o = 0
            kept = <int32_t *>(base + o)
            o += _al((P + 1) * 4)
            mat_of = <int32_t *>(base + o)
            o += _al((P + 1) * 4)
            w.cv = <int32_t *>(base + o)
            o += _al((3 * P + 1) * 4)
            w.cc = <int32_t *>(base + o)
            o += _al((3 * P + 1) * 4)
            w.cu = <uint64_t *>(base + o)
            o += _al((3 * P + 1) * 8)
            vfin = <uint8_t *>(base + o)
            o += _al(nv + 1)
            nok = <uint8_t *>(base + o)
            o += _al(nn + 1)
            if spec:
                rep = <int32_t *>(base + o)
                o += _al(n_rows * nvv * 4)
            lst = <int32_t *>(base + o)
            o += _al((3 * P + 1) * 4)
            tmp = <int32_t *>(base + o)

            # ---- the normal table: which entries are usable (nok: 1 = usable, 2 = not), in one
            # sequential pass (faster than on first use, in corner order); the unit normals of those
            # used are made when their vertices are written
            memset(nok, 0, nn + 1)
            for e in range(nn):
                _usable(&anrm, nok, e)

            # ---- the vertices: which are finite, and the scale of the zero-area test
            tstart = <int64_t *>malloc((n_mat + 2) * sizeof(int64_t))
            vstart = <int64_t *>malloc((n_mat + 2) * sizeof(int64_t))
            good_m = <int64_t *>malloc((n_mat + 1) * sizeof(int64_t))
            if tstart == NULL or vstart == NULL or good_m == NULL:
                raise MemoryError()
            scale = 0.0
            any_fin = False
            for i in range(nv):
                x = _getf32(&apos, i, 0, 0)
                y = _getf32(&apos, i, 1, 0)
                z = _getf32(&apos, i, 2, 0)
                if isfinite(x) and isfinite(y) and isfinite(z):
                    vfin[i] = 1
                    any_fin = True
                    if fabs(x) > scale:
                        scale = fabs(x)
                    if fabs(y) > scale:
                        scale = fabs(y)
                    if fabs(z) > scale:
                        scale = fabs(z)
                else:
                    vfin[i] = 0
            if not any_fin:
                scale = 1.0
            if not (scale > 0):
                scale = 1.0
            thr = 1e-12 * scale * scale

            # ---- one pass over the triangles: out-of-range indices, then NaN/inf vertices, then zero
            # area; a kept triangle's material (out of range: the fallback grey, n_mat) and its corners:
            # vertex, normal id (a table entry, or nn + the kept triangle's index), UV bits
            memset(tstart, 0, (n_mat + 2) * sizeof(int64_t))
            memset(good_m, 0, (n_mat + 1) * sizeof(int64_t))
            k = 0
            n_here = 0
            in_order = True
            # the (material, vertex) table of the distinct corners (see below) is filled in this pass too
            # when the triangles come in material order and the table is not too big
            if spec:
                memset(rep, 0xFF, n_rows * nvv * sizeof(int32_t))  # -1: no corner yet
            for i in range(P):
                a = _geti(&avidx, i, 0)
                b = _geti(&avidx, i, 1)
                c = _geti(&avidx, i, 2)
                if a < 0 or a >= nv or b < 0 or b >= nv or c < 0 or c >= nv:
                    nbad += 1
                    continue
                if not (vfin[a] and vfin[b] and vfin[c]):
                    nnonfin += 1
                    continue
                a2 = _cross(&apos, a, b, c, &cx, &cy, &cz)
                if not (a2 > thr):
                    nzero += 1
                    continue
                t = k
                kept[t] = <int32_t>i
                k += 1
                m = _geti(&apmat, i, 0)
                if m < 0 or m >= n_mat:
                    m = n_mat
                    nbadmat += 1
                mat_of[t] = <int32_t>m
                tstart[m + 1] += 1
                if m + 1 < n_here:
                    in_order = False
                elif m + 1 > n_here:
                    n_here = m + 1
                face = -1  # the flat normal id, read when a corner needs it
                sm = (<const uint8_t *>(asm.p + m * asm.s0))[0] != 0 and nn > 0 and has_vn
                for r in range(3):
                    v = a if r == 0 else (b if r == 1 else c)
                    cid = -1
                    if sm:
                        ci = _geti(&avn, v, 0)
                        if 0 <= ci < nn and _usable(&anrm, nok, ci):
                            cid = ci
                    if cid < 0:
                        if face < 0:
                            f = _geti(&afidx, i, 0)
                            face = f if (0 <= f < nn and _usable(&anrm, nok, f)) else nn + t
                        cid = face
                    fu = _getf32(&auv, i, r, 0)
                    fv = _getf32(&auv, i, r, 1)
                    fuv[0] = fu if isfinite(fu) else 0.0
                    fuv[1] = fv if isfinite(fv) else 0.0
                    e = 3 * t + r
                    w.cv[e] = <int32_t>v
                    w.cc[e] = <int32_t>cid
                    memcpy(&w.cu[e], fuv, 8)
                    if spec and in_order:
                        d = mrank[m] * nvv + v
                        q = rep[d]
                        if q == -1:
                            rep[d] = <int32_t>e
                            good_m[m] += 1
                        elif q >= 0 and (w.cc[q] != cid or w.cu[q] != w.cu[e]):
                            rep[d] = -2
                            good_m[m] -= 1
                            n_bad_groups += 1
        if k == 0:
            return (nbad, nnonfin, nzero, 0, [], None, None, None, None)
        with nogil:
            for m in range(n_mat + 1):
                tstart[m + 1] += tstart[m]
            n = 3 * k
            if in_order:  # materials already in order (the usual case): the corners stay where they are
                w.tm = mat_of
            else:  # stable by material: move the corners
                sorted_t = <int32_t *>malloc(k * sizeof(int32_t))
                w.tm = <int32_t *>malloc(k * sizeof(int32_t))
                tm_owned = True
                if sorted_t == NULL or w.tm == NULL:
                    raise MemoryError()
                memcpy(vstart, tstart, (n_mat + 2) * sizeof(int64_t))  # (a cursor per material)
                for t in range(k):
                    sorted_t[vstart[mat_of[t]]] = <int32_t>t
                    vstart[mat_of[t]] += 1
                for j in range(k):
                    w.tm[j] = mat_of[sorted_t[j]]
                if (_permute32(w.cv, sorted_t, k) < 0 or _permute32(w.cc, sorted_t, k) < 0
                        or _permute64(w.cu, sorted_t, k) < 0):
                    raise MemoryError()

            # ---- distinct corners: a table over (material, vertex) takes every group whose corners
            # agree (filled above when it could be); the corners of the other groups are sorted
            S = n_here * nvv
            table = S <= 4 * n + 65536
            nmix = 0
            if table:
                if not (spec and in_order):  # rows for the kept triangles' materials only (< n_here)
                    for m in range(n_mat + 1):
                        mrank[m] = -1
                    for j in range(k):
                        mrank[w.tm[j]] = -2
                    n_rows = 0
                    for m in range(n_mat + 1):
                        if mrank[m] == -2:
                            mrank[m] = n_rows
                            n_rows += 1
                    rep = <int32_t *>_grab(scratch, 8, n_rows * nvv * sizeof(int32_t))
                    if rep == NULL:
                        raise MemoryError()
                    memset(rep, 0xFF, n_rows * nvv * sizeof(int32_t))  # -1: no corner yet
                    memset(good_m, 0, (n_mat + 1) * sizeof(int64_t))
                    n_bad_groups = 0
                    for j in range(k):
                        m = w.tm[j]
                        for e in range(3 * j, 3 * j + 3):
                            d = mrank[m] * nvv + w.cv[e]
                            q = rep[d]
                            if q == -1:
                                rep[d] = <int32_t>e
                                good_m[m] += 1
                            elif q >= 0 and (w.cc[q] != w.cc[e] or w.cu[q] != w.cu[e]):
                                rep[d] = -2
                                good_m[m] -= 1
                                n_bad_groups += 1
                if n_bad_groups:  # the corners of the groups that disagree, in corner order
                    for j in range(k):
                        d = mrank[w.tm[j]] * nvv
                        for e in range(3 * j, 3 * j + 3):
                            if rep[d + w.cv[e]] == -2:
                                lst[nmix] = <int32_t>e
                                nmix += 1
            else:
                for e in range(n):
                    lst[e] = <int32_t>e
                nmix = n
            u_mix = 0
            if nmix:
                if _sort_unique(&w, lst, nmix, nvv, n_mat + 1, tmp, &u_mix) < 0:
                    raise MemoryError()
            U = u_mix
            for m in range(n_mat + 1):
                U += good_m[m]

        if out is not None:
            vpos_arr, vnrm_arr, vuv_arr, idx_arr = out
            if not (vpos_arr.shape[0] >= U and vnrm_arr.shape[0] >= U and vuv_arr.shape[0] >= U
                    and idx_arr.shape[0] >= k):
                return None
        else:  # (returned as made: no memoryview objects kept alive)
            vpos_arr = np.empty((U, 3), np.float32)
            vnrm_arr = np.empty((U, 3), np.float32)
            vuv_arr = np.empty((U, 2), np.float32)
            idx_arr = np.empty((k, 3), np.uint32)
        ovpos = vpos_arr
        ovnrm = vnrm_arr
        ovuv = vuv_arr
        oidx = idx_arr
        idx = &oidx[0, 0]
        with nogil:
            # ---- number the vertices material by material and write them out
            vid = 0
            ptr = 0
            for m in range(n_here):
                vstart[m] = vid
                if table and mrank[m] >= 0:
                    for v in range(nvv):
                        d = mrank[m] * nvv + v
                        if rep[d] >= 0:
                            _emit(&w, rep[d], vid, &apos, &avidx, kept, &anrm, nn,
                                  &ovpos[0, 0], &ovnrm[0, 0], &ovuv[0, 0])
                            rep[d] = <int32_t>vid
                            vid += 1
                while ptr < nmix and w.tm[lst[ptr] // 3] == m:
                    e = lst[ptr]
                    if ptr == 0 or w.tm[lst[ptr - 1] // 3] != m or w.cv[lst[ptr - 1]] != w.cv[e] or \
                            w.cc[lst[ptr - 1]] != w.cc[e] or w.cu[lst[ptr - 1]] != w.cu[e]:
                        _emit(&w, <int32_t>e, vid, &apos, &avidx, kept, &anrm, nn,
                              &ovpos[0, 0], &ovnrm[0, 0], &ovuv[0, 0])
                        vid += 1
                    idx[e] = <uint32_t>(vid - 1 - vstart[m])
                    ptr += 1
            if table:
                for j in range(k):
                    m = w.tm[j]
                    d = mrank[m] * nvv
                    r = vstart[m]
                    for e in range(3 * j, 3 * j + 3):
                        if rep[d + w.cv[e]] >= 0:
                            idx[e] = <uint32_t>(rep[d + w.cv[e]] - r)
            vstart[n_here] = vid
        runs = []
        for m in range(n_here):
            if tstart[m + 1] > tstart[m]:
                e = m + 1
                runs.append((m, tstart[m], tstart[m + 1], vstart[m], vstart[e] if e < n_here else vid))
        if out is not None:
            return (nbad, nnonfin, nzero, nbadmat, runs, U, k, None, None)
        return (nbad, nnonfin, nzero, nbadmat, runs, vpos_arr, vnrm_arr, vuv_arr, idx_arr)
    finally:
        if locked:
            PyThread_release_lock(_lock[scratch])
        if opened >= 1:
            PyBuffer_Release(&bpos)
        if opened >= 2:
            PyBuffer_Release(&bvn)
        if opened >= 3:
            PyBuffer_Release(&bnrm)
        if opened >= 4:
            PyBuffer_Release(&bvidx)
        if opened >= 5:
            PyBuffer_Release(&bpmat)
        if opened >= 6:
            PyBuffer_Release(&bfidx)
        if opened >= 7:
            PyBuffer_Release(&buv)
        if opened >= 8:
            PyBuffer_Release(&bsm)
        free(sorted_t)
        free(mrank)
        free(tstart)
        free(vstart)
        free(good_m)
        if tm_owned:
            free(w.tm)
