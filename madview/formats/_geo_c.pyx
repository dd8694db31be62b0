# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The compiled GEO record scanner: :func:`madview.formats.geo.read` for a sound file, in one pass.

:func:`scan` reads a .geo / .peo the way ``geo._read`` (the pure-Python reference) does and builds
the very same :class:`GeoFile` (same objects and materials, same field values and order, the same
lazy list views, the same shared lists for instances). It does no reporting of its own: whenever
the reference would raise an error or record a finding (a count, offset, link or string it cannot
trust, a non-finite matrix, an index out of range, a NaN vertex, a hierarchy that loops, disagrees
or loses objects), and for the rare sound values it does not rebuild itself (a non-finite
``kAlpha``), it returns None and the caller runs the reference, which says why. So errors and
findings only ever come from one place.

Layouts (FORMATS.md, little-endian): header 68 bytes, object records of 112 bytes (the matrix at
+48), materials of 32 bytes, polygons of 40 bytes, vertices and normals of 16 bytes.
"""

from cpython.mem cimport PyMem_Free, PyMem_Malloc
from cpython.unicode cimport PyUnicode_DecodeLatin1
from libc.math cimport isfinite
from libc.stdint cimport int32_t, int64_t, uint16_t, uint32_t, uint64_t
from libc.stdlib cimport qsort
from libc.string cimport memchr, memcpy

DEF HEADER = 68
DEF OBJECT = 112
DEF MATERIAL = 32
DEF VERTEX = 16
DEF POLYGON = 40

cdef object _GeoFile = None
cdef object _GeoObject = None
cdef object _GeoMaterial = None
cdef object _empty = None
cdef object _f4 = None
cdef object _new = object.__new__
cdef bint _little = False  # the host's byte order is the files' (set by bind)


def bind(geofile, geoobject, geomaterial, empty, f4):
    """Hand the kernel the classes it builds and numpy's ``empty`` / float32 dtype (geo._select
    does, once)."""
    global _GeoFile, _GeoObject, _GeoMaterial, _empty, _f4, _little
    cdef uint32_t one = 1
    _GeoFile, _GeoObject, _GeoMaterial, _empty, _f4 = geofile, geoobject, geomaterial, empty, f4
    _little = (<unsigned char*>&one)[0] == 1


cdef inline uint32_t _u32(const unsigned char* p) noexcept nogil:
    cdef uint32_t v
    memcpy(&v, p, 4)
    return v


cdef inline int32_t _i32(const unsigned char* p) noexcept nogil:
    cdef int32_t v
    memcpy(&v, p, 4)
    return v


cdef inline uint16_t _u16(const unsigned char* p) noexcept nogil:
    cdef uint16_t v
    memcpy(&v, p, 2)
    return v


cdef inline float _f32(const unsigned char* p) noexcept nogil:
    cdef float v
    memcpy(&v, p, 4)
    return v


cdef object _string(const unsigned char* buf, Py_ssize_t size, uint64_t off):
    """The NUL-terminated latin-1 string at ``off`` (which must lie in [HEADER, size)), or None."""
    if off < HEADER or off >= <uint64_t>size:
        return None
    cdef const void* q = memchr(buf + off, 0, <size_t>(size - <Py_ssize_t>off))
    if q == NULL:
        return None
    return PyUnicode_DecodeLatin1(<const char*>(buf + off), <const unsigned char*>q - (buf + off), NULL)


cdef struct Key:
    int64_t k[7]
    Py_ssize_t i


cdef int _cmp_key(const void* a, const void* b) noexcept nogil:
    cdef const Key* x = <const Key*>a
    cdef const Key* y = <const Key*>b
    cdef int j
    for j in range(7):
        if x.k[j] != y.k[j]:
            return -1 if x.k[j] < y.k[j] else 1
    return -1 if x.i < y.i else (1 if x.i > y.i else 0)


cdef inline int64_t _link(uint32_t value, Py_ssize_t n) noexcept nogil:
    """The object index of a hierarchy link: -1 for 0 (none), -2 for anything that is not the
    offset of an object record."""
    if value == 0:
        return -1
    if value < HEADER or (value - HEADER) % OBJECT:
        return -2
    cdef int64_t j = (value - HEADER) // OBJECT
    return j if j < n else -2


cdef bint _lists_sound(const unsigned char* buf, int64_t nv, int64_t nn, int64_t npoly, uint32_t pv,
                       uint32_t pp, int64_t n_mat) noexcept nogil:
    """Every index of one object's lists in range and every vertex position finite (what the
    reference's findings look for)."""
    cdef const unsigned char* p = buf + pp
    cdef const unsigned char* end
    cdef int32_t fn, vn
    if npoly:
        end = p + POLYGON * npoly
        while p < end:
            fn = _i32(p)
            if fn < -1 or fn >= nn:
                return False
            if _u16(p + 4) >= nv or _u16(p + 6) >= nv or _u16(p + 8) >= nv or _u16(p + 10) >= n_mat:
                return False
            p += POLYGON
    if nv:
        p = buf + pv
        end = p + VERTEX * nv
        while p < end:
            vn = _i32(p + 12)
            if vn < -1 or vn >= nn:
                return False
            if not (isfinite(_f32(p)) and isfinite(_f32(p + 4)) and isfinite(_f32(p + 8))):
                return False
            p += VERTEX
    return True


cdef bint _tree_sound(Py_ssize_t n, int64_t* parent, int64_t* child, int64_t* sibling,
                      int64_t* work) noexcept nogil:
    """The hierarchy the reference accepts without a word: every object the daughter or sister of
    at most one other (never itself), object 0 the only root, every object reached from it, and
    each pMother the tree's parent. ``work``: 4n + 4 scratch."""
    cdef int64_t* reached = work
    cdef int64_t* tree_parent = work + n
    cdef int64_t* stack = work + 2 * n  # (object, parent) pairs: room for n + 2
    cdef Py_ssize_t i, top, seen = 0
    cdef int64_t j, par
    for i in range(n):
        reached[i] = -1
    for i in range(n):
        j = child[i]
        if j >= 0:
            if j == i or reached[j] >= 0:
                return False
            reached[j] = i
        j = sibling[i]
        if j >= 0:
            if j == i or reached[j] >= 0:
                return False
            reached[j] = i
    if reached[0] >= 0:
        return False
    for i in range(1, n):
        if reached[i] < 0:
            return False  # another root: the walk from object 0 never draws it
    # one incoming link each and one root: a walk from object 0 meets every object once at most
    stack[0] = 0
    stack[1] = -1
    top = 1
    while top:
        top -= 1
        i = stack[2 * top]
        par = stack[2 * top + 1]
        seen += 1
        if seen > n:  # cannot happen (see above); never loop on a bug
            return False
        tree_parent[i] = par
        if top + 2 > n + 2:  # cannot happen either: each object is pushed once at most
            return False
        if sibling[i] >= 0:
            stack[2 * top] = sibling[i]
            stack[2 * top + 1] = par
            top += 1
        if child[i] >= 0:
            stack[2 * top] = child[i]
            stack[2 * top + 1] = i
            top += 1
    if seen != n:
        return False  # the rest lies on a cycle
    for i in range(n):
        if parent[i] != tree_parent[i]:
            return False
    return True


cdef inline bint _same_lists(const Key* a, const Key* b) noexcept nogil:
    cdef int j
    for j in range(7):
        if a.k[j] != b.k[j]:
            return False
    return True


cdef object _file(list objects, list materials, bint peo, uint32_t version, mesh_name, uint32_t n_public,
                  uint32_t n_local, uint32_t obsolete, uint32_t local_size, bytes data, path):
    g = _new(_GeoFile)
    g.objects = objects
    g.materials = materials
    g.identifier = "RMF99ba" if peo else "RMF97ba"
    g.version = version
    g.name = mesh_name
    g.n_public_materials = n_public
    g.n_local_materials = n_local
    g.obsolete_size = obsolete
    g.local_size = local_size
    g.reserved = data[44:68]
    g.path = path
    g.findings = []
    return g


def scan(bytes data not None, path):
    """The GeoFile ``geo._read(data, path)`` returns, or None where the reference must decide
    (it raises, or records findings). Never raises for any bytes (the caller still guards)."""
    if _GeoFile is None or not _little:
        return None
    cdef const unsigned char* buf = data
    cdef Py_ssize_t size = len(data)
    if size < HEADER:
        return None
    cdef bint peo
    if data[:8] == b"RMF97ba\0":
        peo = False
    elif data[:8] == b"RMF99ba\0":
        peo = True
    else:
        return None
    cdef uint32_t version = _u32(buf + 8)
    if version != 0x402:
        return None
    cdef uint32_t p_name = _u32(buf + 12)
    cdef uint32_t obsolete = _u32(buf + 16)
    cdef uint32_t local_size = _u32(buf + 20)
    cdef uint32_t n_public = _u32(buf + 24)
    cdef uint32_t n_local = _u32(buf + 28)
    cdef uint32_t o_local = _u32(buf + 36)
    cdef uint64_t n_objects64 = _u32(buf + 40)
    if HEADER + OBJECT * n_objects64 > <uint64_t>size:
        return None
    cdef Py_ssize_t n = <Py_ssize_t>n_objects64
    mesh_name = None
    if p_name:
        mesh_name = _string(buf, size, p_name)
        if mesh_name is None:
            return None

    # ---- materials
    cdef int64_t n_mat = <int64_t>n_public + <int64_t>n_local
    if n_mat * MATERIAL > size:
        return None
    if n_mat and (o_local < HEADER or <int64_t>o_local + n_mat * MATERIAL > size):
        return None
    cdef list materials = []
    cdef const unsigned char* q
    cdef float k_alpha
    cdef uint32_t ptr
    cdef Py_ssize_t k
    for k in range(n_mat):
        q = buf + o_local + MATERIAL * k
        k_alpha = _f32(q + 16)
        if not isfinite(k_alpha):
            return None  # struct's float conversion of NaN payloads: leave it to the reference
        m = _new(_GeoMaterial)
        ptr = _u32(q)
        if ptr == 0:
            m.name = None
        else:
            s = _string(buf, size, ptr)
            if s is None:
                return None
            m.name = s
        m.ambient = (q[4], q[5], q[6], q[7])
        m.diffuse = (q[8], q[9], q[10], q[11])
        m.specular = (q[12], q[13], q[14], q[15])
        m.k_alpha = <double>k_alpha
        ptr = _u32(q + 20)
        if ptr == 0:
            m.texture = None
        else:
            s = _string(buf, size, ptr)
            if s is None:
                return None
            m.texture = s
        m.flags = _u16(q + 24)
        m.n_full_ambient = q[26]
        m.textures_registered = q[27]
        m.texture_name_save = _u32(q + 28)
        materials.append(m)

    cdef list objects = []
    if n == 0:
        return _file(objects, materials, peo, version, mesh_name, n_public, n_local, obsolete, local_size,
                     data, path)

    # ---- object records: everything checked first, in C arrays (no Python object yet)
    cdef int64_t* mem = <int64_t*>PyMem_Malloc(sizeof(int64_t) * (8 * n + 8) + sizeof(Key) * n)
    if mem == NULL:
        return None
    cdef int64_t* parent = mem
    cdef int64_t* child = mem + n
    cdef int64_t* sibling = mem + 2 * n
    cdef int64_t* shares = mem + 3 * n
    cdef int64_t* work = mem + 4 * n  # 4n + 4 for the tree walk
    cdef Key* keys = <Key*>(mem + 8 * n + 8)
    cdef Py_ssize_t i, n_keys = 0, g
    cdef const unsigned char* rec
    cdef int64_t nv, nfn, nvn, nn, npoly, biggest
    cdef uint32_t pv, pn, pp
    cdef int r, c
    cdef float f
    cdef float[:, :, ::1] lm
    try:
        local = _empty((n, 4, 4), _f4)
        lm = local
        for i in range(n):
            rec = buf + HEADER + OBJECT * i
            if _u32(rec) == 0:
                return None
            nv = _i32(rec + 8)
            nfn = _i32(rec + 12)
            nvn = _i32(rec + 16)
            npoly = _i32(rec + 20)
            nn = nfn + nvn
            biggest = nv if nv > nn else nn
            if nv < 0 or nfn < 0 or nvn < 0 or npoly < 0 or biggest * VERTEX > size or npoly * POLYGON > size:
                return None
            pv = _u32(rec + 24)
            pn = _u32(rec + 28)
            pp = _u32(rec + 32)
            if nv and (pv < HEADER or pv + nv * VERTEX > size):
                return None
            if nn and (pn < HEADER or pn + nn * VERTEX > size):
                return None
            if npoly and (pp < HEADER or pp + npoly * POLYGON > size):
                return None
            parent[i] = _link(_u32(rec + 36), n)
            child[i] = _link(_u32(rec + 40), n)
            sibling[i] = _link(_u32(rec + 44), n)
            if parent[i] == -2 or child[i] == -2 or sibling[i] == -2:
                return None
            shares[i] = -1
            if nv or nn or npoly:
                keys[n_keys].k[0] = nv
                keys[n_keys].k[1] = nfn
                keys[n_keys].k[2] = nvn
                keys[n_keys].k[3] = npoly
                keys[n_keys].k[4] = pv if nv else 0
                keys[n_keys].k[5] = pn if nn else 0
                keys[n_keys].k[6] = pp if npoly else 0
                keys[n_keys].i = i
                n_keys += 1
            # the matrix: M[r, c] is the file's float 4c + r
            for c in range(4):
                for r in range(4):
                    f = _f32(rec + 48 + 16 * c + 4 * r)
                    if not isfinite(f):
                        return None
                    lm[i, r, c] = f
        # instances: each object with the lists (counts and offsets) of an earlier one shares them
        if n_keys > 1:
            qsort(keys, n_keys, sizeof(Key), _cmp_key)
            g = 0
            for i in range(1, n_keys):
                if _same_lists(&keys[i], &keys[g]):
                    shares[keys[i].i] = keys[g].i
                else:
                    g = i
        # the lists' indices and positions, and the hierarchy: any trouble is the reference's to report
        for i in range(n):
            if shares[i] >= 0:
                continue
            rec = buf + HEADER + OBJECT * i
            nv = _i32(rec + 8)
            if not _lists_sound(buf, nv, <int64_t>_i32(rec + 12) + _i32(rec + 16), _i32(rec + 20),
                                _u32(rec + 24), _u32(rec + 32), n_mat):
                return None
        if not _tree_sound(n, parent, child, sibling, work):
            return None

        # ---- the objects, as the reference builds them
        all_lists = [None] * n
        for i in range(n):
            rec = buf + HEADER + OBJECT * i
            name = _string(buf, size, _u32(rec))
            if name is None:
                return None
            nv = _i32(rec + 8)
            nfn = _i32(rec + 12)
            nn = nfn + _i32(rec + 16)
            npoly = _i32(rec + 20)
            if shares[i] >= 0:
                lists = all_lists[shares[i]]
            else:
                lists = [data, nv, _u32(rec + 24), nn, _u32(rec + 28), npoly, _u32(rec + 32), None, None, None]
                all_lists[i] = lists
            o = _new(_GeoObject)
            o.name = name
            o._lists = lists
            o.n_face_normals = nfn
            o.local_matrix = local[i]
            o.parent = parent[i]
            o.child = child[i]
            o.sibling = sibling[i]
            o.flags = rec[4]
            o.i_object = rec[5]
            o.name_crc = _u16(rec + 6)
            o.shares = shares[i]
            objects.append(o)
    finally:
        PyMem_Free(mem)
    return _file(objects, materials, peo, version, mesh_name, n_public, n_local, obsolete, local_size, data,
                 path)
