"""Homeworld .GEO / .PEO meshes ("RMF97ba" / "RMF99ba", version 0x402): reader and writer.

Facts from ``shared/spec/FORMATS.md`` (.GEO section); the contract is ``docs/api.md``.

Reading
-------
:func:`read` validates everything it follows and raises :class:`~madview.errors.FormatError`
(file, offset, field, what was expected) for a file it cannot trust: short file, wrong
identifier or version, negative counts or counts too big for the file (checked before any
allocation), lists past the end of the file or overlapping the header, object names missing
(``pName`` 0) or without a NUL, hierarchy links that are not the offset of an object record
(``68 + 112*i``), a hierarchy in which an object is reached twice or that forms a cycle (through
daughter/sister links or through mother links), and a non-finite ``localMatrix``.

Damage the game's renderer survives (it skips degenerate data) becomes a
:class:`~madview.findings.Finding` on :attr:`GeoFile.findings` instead: polygon vertex indices
``>= nVertices``, normal indices out of range, material indices ``>= len(materials)``, non-finite
vertex positions, objects the pre-order walk never reaches, ``pMother`` links that disagree with
the daughter/sister tree.

The vertex, normal and polygon arrays are ``np.frombuffer`` views of the file's bytes: no copy,
and **read-only** (``arr.flags.writeable`` is False). Call ``.copy()`` before modifying one.
Objects whose lists were shared in the file (instanced duplicates) get views of the same bytes.
The range/NaN checks run as a few passes over each whole section when the lists lie back to back
(the exporter's layout), and only the objects those passes flag get the detailed per-object look:
``benchmarks/bench_formats.py`` keeps :func:`read` within 3x of a bare ``read_bytes`` +
``np.frombuffer`` on a 200,000-triangle mesh.

Writing: the canonical layout
-----------------------------
:func:`write` produces the exporter's order::

    header (68) | objects (112 each) | materials (32 each) | all polygon lists | all vertex lists
    | all normal lists | mesh name | object names | per material: name, then texture name

* Lists are written object by object inside each section. An empty list is written with
  offset 0. An object with ``shares = j`` (``j`` < its index, ``objects[j].shares == -1``, identical
  arrays and ``n_face_normals``) writes no lists of its own and points at object ``j``'s.
  :func:`read` sets ``shares`` to the first earlier object with the same three list offsets and
  the same counts (only when at least one list is non-empty), so sharing survives a round trip.
* Strings are NUL-terminated latin-1. Every object name and every material name is written
  once per object/material (no de-duplication); a **texture name** is written only the first
  time it occurs and later materials point at that first copy. The mesh name (header ``pName``;
  ``None`` writes 0) comes first in the string area.
* ``nameCRC`` of every object is recomputed (``zlib.crc32(name) & 0xFFFF``); :func:`read` keeps
  the stored value in :attr:`GeoObject.name_crc`.
* Header counts/sizes: ``n_local_materials`` / ``n_public_materials`` ``None`` write 0 and
  ``len(materials)`` (the exporter's choice); ``oPublicMaterial == oLocalMaterial`` = the material
  table. ``obsolete_size`` / ``local_size`` ``None`` write the file's total size. Values read from a
  file are kept and written back as they were.

Because :func:`read` records everything the writer encodes, ``write(read(b)) == b`` for every
``b`` that :func:`write` made.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from itertools import accumulate

import numpy as np

from madview.errors import FormatError
from madview.findings import ERROR, WARNING, Finding
from madview.formats._binary import BinReader, load_bytes, name_crc, only_format_errors

__all__ = [
    "GEO_IDENT",
    "PEO_IDENT",
    "GEO_VERSION",
    "HEADER_SIZE",
    "OBJECT_SIZE",
    "MATERIAL_SIZE",
    "VERTEX_DTYPE",
    "NORMAL_DTYPE",
    "POLYGON_DTYPE",
    "GeoMaterial",
    "GeoObject",
    "GeoFile",
    "read",
    "write",
    "name_crc",
]

GEO_IDENT = b"RMF97ba\0"
PEO_IDENT = b"RMF99ba\0"
IDENTIFIERS = ("RMF97ba", "RMF99ba")
GEO_VERSION = 0x402
HEADER_SIZE = 68
OBJECT_SIZE = 112
MATERIAL_SIZE = 32

VERTEX_DTYPE = np.dtype([("pos", "<f4", (3,)), ("normal", "<i4")])  # 16 B
NORMAL_DTYPE = np.dtype([("n", "<f4", (3,)), ("pad", "u1", (4,))])  # 16 B
POLYGON_DTYPE = np.dtype(
    [
        ("face_normal", "<i4"),
        ("v", "<u2", (3,)),
        ("material", "<u2"),
        ("uv", "<f4", (3, 2)),
        ("flags", "<u2"),
        ("reserved", "u1", (2,)),
    ]
)  # 40 B
assert VERTEX_DTYPE.itemsize == 16 and NORMAL_DTYPE.itemsize == 16 and POLYGON_DTYPE.itemsize == 40

# header: ident, version, pName, obsolete size, localSize, nPublic, nLocal, oPublic, oLocal, nObjects, reserved
_HEADER = struct.Struct("<8sIIIIIIIII24s")
# object record up to the matrix: pName, flags, iObject, nameCRC, nV, nFN, nVN, nP, pV, pN, pP, mother, daughter, sister
_OBJECT = struct.Struct("<IBBHiiiiIIIIII")
_MATRIX = struct.Struct("<16f")
_OBJECT_REC = struct.Struct("<IBBHiiiiIIIIII64x")  # a whole record, the matrix skipped
# material: pName, ambient, diffuse, specular, kAlpha, texture, flags, nFullAmbient, bTexturesRegistered, textureNameSave
_MATERIAL = struct.Struct("<I4s4s4sfIHBBI")
_MATERIAL_READ = struct.Struct("<I12BfIHBBI")  # the same, the colours as 12 bytes
assert (
    _HEADER.size == HEADER_SIZE
    and _OBJECT.size + _MATRIX.size == OBJECT_SIZE
    and _MATERIAL.size == MATERIAL_SIZE
)

# the polygon fields the reader checks, as two plain integers: face normal, and v0..v2 + material
_POLY_SCAN_DTYPE = np.dtype(
    {"names": ["fn", "vm"], "formats": ["<i4", "<u8"], "offsets": [0, 4], "itemsize": 40}
)
_F4 = np.dtype("<f4")
_STRING_AREA = 1 << 16  # bytes from the mesh name to the end of the file: up to this, split at once
_MATRIX_STRIDES = (OBJECT_SIZE, 4, 16)  # object, row, column: M[r, c] is the file's float 4c + r
_NO_MATRICES = np.zeros((0, 4, 4), np.float32)


#: GEO material flags (FORMATS.md): the one definition; render/, export/ and tools/ import these
MAT_SMOOTH = 2
MAT_ALLOW_FLAT = 4
MAT_TWO_SIDED = 8
MAT_BASE_TEAM = 16
MAT_STRIPE_TEAM = 32
MAT_SELF_ILLUM = 64
#: each flag's meaning in words (glTF extras, info)
MAT_FLAG_NAMES = {
    MAT_SMOOTH: "smoothing",
    MAT_ALLOW_FLAT: "allow flat shading",
    MAT_TWO_SIDED: "two-sided",
    MAT_BASE_TEAM: "base team colour",
    MAT_STRIPE_TEAM: "stripe team colour",
    MAT_SELF_ILLUM: "self-illuminated",
}


def _arrays_equal(a, b) -> bool:
    a = np.asarray(a)
    b = np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@dataclass
class GeoMaterial:
    name: str | None
    ambient: tuple[int, int, int, int]
    diffuse: tuple[int, int, int, int]
    specular: tuple[int, int, int, int]
    k_alpha: float
    texture: str | None
    flags: int
    n_full_ambient: int = 0
    textures_registered: int = 0
    texture_name_save: int = 0

    @property
    def smooth(self) -> bool:
        return bool(self.flags & MAT_SMOOTH)

    @property
    def allow_flat(self) -> bool:
        return bool(self.flags & MAT_ALLOW_FLAT)

    @property
    def two_sided(self) -> bool:
        return bool(self.flags & MAT_TWO_SIDED)

    @property
    def base_team(self) -> bool:
        return bool(self.flags & MAT_BASE_TEAM)

    @property
    def stripe_team(self) -> bool:
        return bool(self.flags & MAT_STRIPE_TEAM)

    @property
    def self_illum(self) -> bool:
        return bool(self.flags & MAT_SELF_ILLUM)


@dataclass(eq=False)
class GeoObject:
    """One polygon object.

    ``normals`` holds the ``n_face_normals`` face normals, then the vertex normals.
    ``local_matrix`` is float32 (4, 4), math convention (``M[:3, 3]`` = translation); the file
    stores it column-major, ``M = f32[16].reshape(4, 4).T``.
    ``parent`` / ``child`` / ``sibling`` are object indices (-1 = none) from pMother / pDaughter /
    pSister. ``shares`` = index of an earlier object whose lists this one reuses (-1 = own lists).

    Equality compares the content (name, arrays byte for byte, matrix, links, flags, i_object),
    not ``name_crc`` (recomputed by the writer) nor ``shares`` (a layout choice).
    """

    name: str
    vertices: np.ndarray
    normals: np.ndarray
    n_face_normals: int
    polygons: np.ndarray
    local_matrix: np.ndarray
    parent: int = -1
    child: int = -1
    sibling: int = -1
    flags: int = 0
    i_object: int = 0
    name_crc: int = 0
    shares: int = -1

    def __post_init__(self):
        # no copies for arrays already of the right dtype (views of a file stay views)
        self.vertices = np.asarray(self.vertices, VERTEX_DTYPE)
        self.normals = np.asarray(self.normals, NORMAL_DTYPE)
        self.polygons = np.asarray(self.polygons, POLYGON_DTYPE)
        self.local_matrix = np.asarray(self.local_matrix, np.float32).reshape(4, 4)

    @property
    def n_vertex_normals(self) -> int:
        return len(self.normals) - self.n_face_normals

    @property
    def face_normals(self) -> np.ndarray:
        return self.normals[: self.n_face_normals]

    @property
    def vertex_normals(self) -> np.ndarray:
        return self.normals[self.n_face_normals :]

    def __eq__(self, other):
        if not isinstance(other, GeoObject):
            return NotImplemented
        return (
            self.name == other.name
            and self.n_face_normals == other.n_face_normals
            and (self.parent, self.child, self.sibling) == (other.parent, other.child, other.sibling)
            and (self.flags, self.i_object) == (other.flags, other.i_object)
            and _arrays_equal(self.local_matrix, other.local_matrix)
            and _arrays_equal(self.vertices, other.vertices)
            and _arrays_equal(self.normals, other.normals)
            and _arrays_equal(self.polygons, other.polygons)
        )

    __hash__ = None  # type: ignore[assignment]  # compared by value, so not hashable


class _ListArray:
    """``GeoObject.vertices`` / ``normals`` / ``polygons`` of an object :func:`read` made without
    building them: the reader stores ``_lists = [file bytes, nV, pV, nN, pN, nP, pP, None, None,
    None]`` (offsets checked) and the ``np.frombuffer`` view is made on first use and kept in the
    last three slots (not on the instance: adding attributes after the fact would cost every
    object a dict of its own). Objects sharing lists in the file share the list, so they get the
    very same arrays, as before. A non-data descriptor: ``__init__`` or an assignment sets a
    plain instance attribute, which wins."""

    __slots__ = ("name", "dtype", "empty", "at", "slot")

    def __init__(self, name: str, dtype, empty, at: int, slot: int):
        self.name, self.dtype, self.empty, self.at, self.slot = name, dtype, empty, at, slot

    def __get__(self, obj, cls=None):
        if obj is None:
            return self
        try:
            lists = obj._lists
        except AttributeError:
            raise AttributeError(f"{type(obj).__name__!r} object has no attribute {self.name!r}") from None
        a = lists[self.slot]
        if a is None:
            count = lists[self.at]
            a = np.frombuffer(lists[0], self.dtype, count, lists[self.at + 1]) if count else self.empty
            lists[self.slot] = a
        return a


@dataclass
class GeoFile:
    """A mesh. ``None`` for the material counts / sizes means "computed by :func:`write`";
    :func:`read` fills in what the file holds. ``path`` and ``findings`` are not compared."""

    objects: list[GeoObject]
    materials: list[GeoMaterial]
    identifier: str = "RMF97ba"
    version: int = GEO_VERSION
    name: str | None = None
    n_public_materials: int | None = None
    n_local_materials: int | None = None
    obsolete_size: int | None = None
    local_size: int | None = None
    reserved: bytes = b"\0" * 24
    path: str | None = field(default=None, compare=False)
    findings: list[Finding] = field(default_factory=list, compare=False)

    def preorder(self) -> list[int]:
        """Draw order: object 0, its daughters (recursively), then its sisters; roots are object 0
        and its sister chain. Raises ValueError for a hand-built hierarchy that loops or links out
        of range (:func:`read` never returns one)."""
        return _preorder(self.objects)


def _preorder(objects: list[GeoObject]) -> list[int]:
    """GeoFile.preorder of these objects."""
    n = len(objects)
    out: list[int] = []
    if n == 0:
        return out
    seen = bytearray(n)
    stack = [0]
    while stack:
        i = stack.pop()
        if not 0 <= i < n:
            raise ValueError(f"object link {i} is out of range 0..{n - 1}")
        if seen[i]:
            raise ValueError(f"object {i} is reached twice: the hierarchy loops")
        seen[i] = 1
        out.append(i)
        o = objects[i]
        if o.sibling >= 0:
            stack.append(o.sibling)
        if o.child >= 0:
            stack.append(o.child)
    return out


# ----------------------------------------------------------------------------- reading


def _fail(r: BinReader, offset: int | None, field_name: str, message: str, code: str) -> FormatError:
    return FormatError(r.path, offset, field_name, message, code=code)


def _string(r: BinReader, offset: int, field_name: str) -> str:
    nul = r.data.find(b"\0", offset) if HEADER_SIZE <= offset < r.size else -1
    if nul >= 0:
        return r.data[offset:nul].decode("latin-1")
    try:  # says why
        return r.cstring(offset, field_name, start=HEADER_SIZE)
    except FormatError as e:
        e.code = "GEO_STRING"
        raise


def _string_at(r: BinReader, offset: int, field_name: str, *args) -> str:
    """:func:`_string` with the field's name formatted (``field_name.format(*args)``) only for an
    error."""
    nul = r.data.find(b"\0", offset) if HEADER_SIZE <= offset < r.size else -1
    if nul >= 0:
        return r.data[offset:nul].decode("latin-1")
    return _string(r, offset, field_name.format(*args))


_EMPTY_V = np.frombuffer(b"", VERTEX_DTYPE)
_EMPTY_N = np.frombuffer(b"", NORMAL_DTYPE)
_EMPTY_P = np.frombuffer(b"", POLYGON_DTYPE)
for _name, _dtype, _empty, _at in (
    ("vertices", VERTEX_DTYPE, _EMPTY_V, 1),
    ("normals", NORMAL_DTYPE, _EMPTY_N, 3),
    ("polygons", POLYGON_DTYPE, _EMPTY_P, 5),
):
    setattr(GeoObject, _name, _ListArray(_name, _dtype, _empty, _at, 7 + _at // 2))
del _name, _dtype, _empty, _at
_LINKS = (("pMother", 36), ("pDaughter", 40), ("pSister", 44))
_LISTS = (
    ("vertex list (pVertexList)", 24, 16),
    ("normal list (pNormalList)", 28, 16),
    ("polygon list (pPolygonList)", 32, 40),
)
_COUNTS = (("nVertices", 8, 16), ("nFaceNormals", 12, 16), ("nVertexNormals", 16, 16), ("nPolygons", 20, 40))


def _bad_count(r: BinReader, at: int, i: int, name: str, size: int, values) -> None:
    """Raise for the first count of object record ``at`` that is negative or cannot fit."""
    nv, nfn, nvn, npoly = values
    for value, (what, off, item) in zip(values, _COUNTS):
        if value < 0:
            raise _fail(
                r, at + off, f"object {i} {name!r} {what}", f"is {value}, expected a count >= 0", "GEO_COUNT"
            )
        if value * item > size:
            raise _fail(
                r,
                at + off,
                f"object {i} {name!r} {what}",
                f"is {value}: {value} x {item} bytes cannot fit in the file ({size} bytes)",
                "GEO_COUNT",
            )
    raise _fail(
        r,
        at + 12,
        f"object {i} {name!r} nFaceNormals + nVertexNormals",
        f"is {nfn + nvn}: {nfn + nvn} x 16 bytes cannot fit in the file ({size} bytes)",
        "GEO_COUNT",
    )


def _bad_list(r: BinReader, at: int, i: int, name: str, k: int, offset: int, count: int) -> None:
    what, off, item = _LISTS[k]
    fld = f"object {i} {name!r} {what}"
    if offset < HEADER_SIZE:
        raise _fail(
            r, at + off, fld, f"offset {offset:#x} overlaps the {HEADER_SIZE}-byte header", "GEO_LIST_OFFSET"
        )
    raise _fail(
        r,
        at + off,
        fld,
        f"offset {offset:#x} + {count} x {item} bytes is past the end of the file ({r.size} bytes)",
        "GEO_LIST_OFFSET",
    )


def _link(r: BinReader, value: int, n_objects: int, at: int, i: int, name: str, k: int) -> int:
    if value == 0:
        return -1
    j, rem = divmod(value - HEADER_SIZE, OBJECT_SIZE)
    if value < HEADER_SIZE or rem or j >= n_objects:
        what, off = _LINKS[k]
        raise FormatError(
            r.path,
            at + off,
            f"object {i} {name!r} {what}",
            f"is {value:#x}, expected 0 or the offset of an object record "
            f"({HEADER_SIZE} + {OBJECT_SIZE}*i, i < {n_objects})",
            code="GEO_BAD_LINK",
        )
    return j


def read(source) -> GeoFile:
    """Read a .geo / .peo from a path, bytes, or a resource with ``read_bytes()`` / ``display``."""
    return _read(*load_bytes(source, "GEO"))


@only_format_errors("GEO", "a GEO mesh")
def _read(data: bytes, path: str | None) -> GeoFile:
    r = BinReader(data, path)
    size = len(data)
    if size < HEADER_SIZE:
        raise _fail(r, 0, "header", f"needs {HEADER_SIZE} bytes, the file has {size}", "GEO_TRUNCATED")
    (
        ident,
        version,
        p_name,
        obsolete,
        local_size,
        n_public,
        n_local,
        o_public,
        o_local,
        n_objects,
        reserved,
    ) = _HEADER.unpack_from(data, 0)
    if ident not in (GEO_IDENT, PEO_IDENT):
        raise _fail(
            r,
            0,
            "identifier",
            f"is {ident!r}, expected {GEO_IDENT!r} (.geo) or {PEO_IDENT!r} (.peo)",
            "GEO_IDENT",
        )
    if version != GEO_VERSION:
        raise _fail(r, 8, "version", f"is {version:#x}, expected {GEO_VERSION:#x}", "GEO_VERSION")
    if HEADER_SIZE + OBJECT_SIZE * n_objects > size:
        raise _fail(
            r,
            40,
            "nPolygonObjects",
            f"is {n_objects}: {n_objects} x {OBJECT_SIZE}-byte records after the header cannot fit "
            f"in the file ({size} bytes)",
            "GEO_OBJ_COUNT",
        )
    # the writers put every string after the mesh name: all of them split once, by offset (any
    # other offset is read on its own)
    names: dict[int, str] = {}
    if HEADER_SIZE <= p_name < size and size - p_name <= _STRING_AREA:
        texts = data[p_name:].decode("latin-1").split("\0")
        texts.pop()  # the last one has no NUL
        names = dict(zip(accumulate([len(t) + 1 for t in texts], initial=p_name), texts))
    mesh_name = (
        None if p_name == 0 else names.get(p_name) or _string_at(r, p_name, "mesh name (header pName)")
    )

    # ---- materials
    n_mat = n_public + n_local
    if n_mat * MATERIAL_SIZE > size:
        raise _fail(
            r,
            24,
            "nPublicMaterials + nLocalMaterials",
            f"is {n_mat}: that many {MATERIAL_SIZE}-byte materials cannot fit in the file ({size} bytes)",
            "GEO_MAT_COUNT",
        )
    materials: list[GeoMaterial] = []
    new = object.__new__
    if n_mat:
        if o_local < HEADER_SIZE:
            raise _fail(
                r,
                36,
                "oLocalMaterial",
                f"is {o_local:#x}: it overlaps the {HEADER_SIZE}-byte header",
                "GEO_MAT_OFFSET",
            )
        if o_local + n_mat * MATERIAL_SIZE > size:
            raise _fail(
                r,
                36,
                f"material list ({n_mat} x {MATERIAL_SIZE} bytes at oLocalMaterial {o_local:#x})",
                f"needs {n_mat * MATERIAL_SIZE} bytes but the file ends after {max(size - o_local, 0)} "
                f"({size} bytes)",
                "GEO_MAT_OFFSET",
            )
        for k, rec in enumerate(_MATERIAL_READ.iter_unpack(data[o_local : o_local + n_mat * MATERIAL_SIZE])):
            mp_name, tex, mflags, n_full, registered, save = rec[0], *rec[14:]
            m = new(GeoMaterial)  # what __init__ sets, without its keyword parsing
            if mp_name == 0:
                m.name = None
            else:
                m.name = names.get(mp_name) or _string_at(r, mp_name, "material {} name", k)
                names[mp_name] = m.name
            m.ambient = rec[1:5]
            m.diffuse = rec[5:9]
            m.specular = rec[9:13]
            m.k_alpha = rec[13]
            if tex == 0:
                m.texture = None
            else:
                m.texture = names.get(tex) or _string_at(
                    r, tex, "material {} texture name (at {:#x})", k, o_local + k * MATERIAL_SIZE + 20
                )
                names[tex] = m.texture
            m.flags = mflags
            m.n_full_ambient = n_full
            m.textures_registered = registered
            m.texture_name_save = save
            materials.append(m)

    # ---- object records
    findings: list[Finding] = []
    # every object's matrix in math convention (the file's column-major floats read transposed),
    # copied into one contiguous (n, 4, 4) array
    local = _NO_MATRICES
    if n_objects:
        local = np.ndarray((n_objects, 4, 4), _F4, data, HEADER_SIZE + 48, _MATRIX_STRIDES).copy()
    # one sum: a NaN or inf anywhere makes it non-finite (a few matrices: in Python floats, which
    # cannot overflow; many: in float32, where a sum past its range only costs the closer look)
    if n_objects and not math.isfinite(
        sum(local.ravel().tolist()) if n_objects <= 4 else np.add.reduce(local, axis=None)
    ):
        rows_bad = np.flatnonzero(~np.isfinite(local.reshape(-1, 16)).all(axis=1))
        if rows_bad.size:
            bad = int(rows_bad[0])
            raise FormatError(
                path,
                HEADER_SIZE + OBJECT_SIZE * bad + 48,
                f"object {bad} localMatrix",
                "holds a non-finite number, expected 16 finite floats",
                code="GEO_BAD_MATRIX",
            )
    objects: list[GeoObject] = []
    first_with: dict[tuple, int] = {}
    own: list[tuple] = []  # objects with their own lists: (index, nv, nn, npoly, pv, pp)
    links: tuple[list[int], list[int], list[int]] = ([], [], [])  # daughter, sister, mother indices
    # a hierarchy link is the offset of an object record: its index by offset
    # (up to 4,096 objects; beyond, _link works each one out)
    record_at = {HEADER_SIZE + OBJECT_SIZE * j: j for j in range(n_objects if n_objects <= 4096 else 0)}
    for i, rec in enumerate(
        _OBJECT_REC.iter_unpack(data[HEADER_SIZE : HEADER_SIZE + OBJECT_SIZE * n_objects])
    ):
        (op_name, oflags, i_object, crc, nv, nfn, nvn, npoly, pv, pn, pp, mother, daughter, sister) = rec
        at = HEADER_SIZE + OBJECT_SIZE * i
        if op_name == 0:
            raise _fail(
                r, at, f"object {i} pName", "is 0, expected the offset of the object's name", "GEO_NO_NAME"
            )
        name = names.get(op_name)
        if name is None:
            nul = data.find(b"\0", op_name) if HEADER_SIZE <= op_name < size else -1
            if nul < 0:
                _string(r, op_name, f"object {i} name")  # raises, saying why
            name = data[op_name:nul].decode("latin-1")
        nn = nfn + nvn
        if (
            nv < 0
            or nfn < 0
            or nvn < 0
            or npoly < 0
            or (nv if nv > nn else nn) * 16 > size
            or npoly * 40 > size
        ):
            _bad_count(r, at, i, name, size, (nv, nfn, nvn, npoly))
        parent = child = sibling = -1
        if mother:
            parent = record_at.get(mother, -1)
            if parent < 0:  # not in the table: _link says why, or finds it (a very long table)
                parent = _link(r, mother, n_objects, at, i, name, 0)
        if daughter:
            child = record_at.get(daughter, -1)
            if child < 0:
                child = _link(r, daughter, n_objects, at, i, name, 1)
        if sister:
            sibling = record_at.get(sister, -1)
            if sibling < 0:
                sibling = _link(r, sister, n_objects, at, i, name, 2)
        shares = -1
        if nv or nn or npoly:
            key = (nv, nfn, nvn, npoly, pv if nv else 0, pn if nn else 0, pp if npoly else 0)
            shares = first_with.setdefault(key, i)
            if shares == i:
                shares = -1
        if shares >= 0:
            lists = objects[shares]._lists  # type: ignore[attr-defined]
        else:
            if nv and (pv < HEADER_SIZE or pv + nv * 16 > size):
                _bad_list(r, at, i, name, 0, pv, nv)
            if nn and (pn < HEADER_SIZE or pn + nn * 16 > size):
                _bad_list(r, at, i, name, 1, pn, nn)
            if npoly and (pp < HEADER_SIZE or pp + npoly * 40 > size):
                _bad_list(r, at, i, name, 2, pp, npoly)
            lists = [data, nv, pv, nn, pn, npoly, pp, None, None, None]
            own.append((i, nv, nn, npoly, pv, pp))
        links[0].append(child)
        links[1].append(sibling)
        links[2].append(parent)
        o = new(GeoObject)  # the arrays already have the right dtypes: skip the coercion
        o.name = name
        o._lists = lists  # type: ignore[attr-defined]  # vertices, normals, polygons: on first use
        o.n_face_normals = nfn
        o.local_matrix = local[i]
        o.parent = parent
        o.child = child
        o.sibling = sibling
        o.flags = oflags
        o.i_object = i_object
        o.name_crc = crc
        o.shares = shares
        objects.append(o)

    for i in _suspects(data, own, len(materials)):
        j, _, _, _, pv, pp = own[i]
        o = objects[j]
        _check_lists(findings, path, o.name, j, o.vertices, o.normals, o.polygons, len(materials), pv, pp)
    _check_hierarchy(objects, path, findings, links)
    if not n_objects:
        findings.append(
            Finding(
                "GEO_NO_OBJECTS",
                WARNING,
                "nPolygonObjects is 0: the mesh has no objects, so nothing is drawn at this level",
                file=path,
                offset=40,
            )
        )
    return GeoFile(
        objects,
        materials,
        "RMF97ba" if ident == GEO_IDENT else "RMF99ba",
        version,
        mesh_name,
        n_public,
        n_local,
        obsolete,
        local_size,
        reserved,
        path,
        findings,
    )


def _section(items: list[tuple[int, int]], itemsize: int):
    """The non-empty lists ``(file offset, count)`` of ``itemsize`` bytes when they lie back to
    back in the file (the exporter's layout): ``(offset of the first, total count, start of each
    in the run, its position in items)``; None when they do not (then each list is checked on its
    own)."""
    if len(items) == 1:  # one list: nothing to line up
        off, count = items[0]
        return (off, count, [0], [0]) if count else None
    # the usual case: in object order already
    starts: list[int] = []
    ks: list[int] = []
    n = 0
    for k, (off, count) in enumerate(items):
        if count:
            if not ks:
                first = off
            elif off != first + itemsize * n:
                break
            starts.append(n)
            ks.append(k)
            n += count
    else:
        return (first, n, starts, ks) if ks else None
    nz = [(off, k, count) for k, (off, count) in enumerate(items) if count]
    nz.sort()
    first = nz[0][0]
    starts = []
    n = 0
    for off, _, count in nz:
        if off != first + itemsize * n:
            return None
        starts.append(n)
        n += count
    return first, n, starts, [t[1] for t in nz]


_LANES_V = np.uint64(0x0000_FFFF_FFFF_FFFF)  # v0, v1, v2 of a polygon's vm word; the material dropped
_ONES3 = np.ones(3, np.float32)


def _suspects(data: bytes, own: list[tuple], n_materials: int) -> list[int]:
    """Positions in ``own`` of the objects that :func:`_check_lists` must look at, from a few
    whole-section passes instead of several small reductions per object. Never misses a bad
    object; may name a good one (then the closer look finds nothing).

    An index that may be -1 ("none") or ``0..n-1`` is checked as ``index + 1`` read unsigned,
    one maximum per object (anything under -1 wraps to 2**31 or more); the per-object limits are
    compared in Python (a few objects). All temporaries live in one scratch buffer: separate
    large temporaries cost more in page faults than the passes themselves. Runs inside the
    reader's ``np.errstate(all="ignore")`` (an overflow in the sums only costs a closer look)."""
    if not own:
        return []
    bad: set[int] = set()
    polys = _section([(t[5], t[3]) for t in own], 40)
    verts = _section([(t[4], t[1]) for t in own], 16)
    if polys is not None and polys[1] <= _SMALL:
        _small_polygons(data, own, n_materials, polys, bad)
        polys = None
    elif polys is None:
        bad.update(k for k, t in enumerate(own) if t[3])
    if verts is not None and verts[1] <= _SMALL:
        _small_vertices(data, own, verts, bad)
        verts = None
    elif verts is None:
        bad.update(k for k, t in enumerate(own) if t[1])
    if polys is None and verts is None:
        return sorted(bad)
    scratch = np.empty(max(polys[1] if polys else 0, verts[1] if verts else 0), np.uint64)
    if polys is not None:
        first, count, starts, ks = polys
        one = len(starts) == 1  # one list: plain maxima, no index array
        at = np.array(starts, np.intp)  # where each list starts (unused when one)
        # two strided copies read the polygon memory; everything else runs on contiguous data
        scan = np.frombuffer(data, _POLY_SCAN_DTYPE, count=count, offset=first)
        fn = scratch.view(np.int32)[:count]
        np.add(scan["fn"], 1, out=fn)
        fn_u = fn.view(np.uint32)
        fn_max = [int(np.maximum.reduce(fn_u))] if one else np.maximum.reduceat(fn_u, at).tolist()
        vm = scratch[:count]
        np.copyto(vm, scan["vm"])  # v0 | v1 << 16 | v2 << 32 | material << 48
        if int(vm.max()) >= n_materials << 48:
            bad.update(ks)
        vm &= _LANES_V
        v16 = vm.view(np.uint16)
        v_max = [int(np.maximum.reduce(v16))] if one else np.maximum.reduceat(v16, at * 4).tolist()
        for k, f, v in zip(ks, fn_max, v_max):
            if f > own[k][2] or v >= own[k][1]:
                bad.add(k)
    if verts is not None:
        first, count, starts, ks = verts
        big = np.frombuffer(data, VERTEX_DTYPE, count=count, offset=first)
        vn = scratch.view(np.int32)[:count]
        np.add(big["normal"], 1, out=vn)
        vn_u = vn.view(np.uint32)
        if len(starts) == 1:
            vn_max = [int(np.maximum.reduce(vn_u))]
        else:
            vn_max = np.maximum.reduceat(vn_u, np.array(starts, np.intp)).tolist()
        for k, m in zip(ks, vn_max):
            if m > own[k][2]:
                bad.add(k)
        # a NaN or inf anywhere makes the sum non-finite (an overflow only costs a closer look)
        rows = scratch.view(np.float32)[:count]
        np.matmul(big["pos"], _ONES3, out=rows)
        if not math.isfinite(np.add.reduce(rows)):
            bad.update(ks)
    return sorted(bad)


_SMALL = 16384  # polygons / vertices in a section: up to this, one reduction over the fields checked
_U2 = np.dtype("<u2")
_U4 = np.dtype("<u4")
_AT0 = np.zeros(1, np.intp)


def _small_polygons(data: bytes, own: list[tuple], n_materials: int, polys, bad: set[int]) -> None:
    """:func:`_suspects` for a small polygon section: the maximum of every 16-bit column per
    object in one reduction. A face normal index whose upper half is not 0 (-1, or past 65,535)
    makes the object a suspect (the closer look decides)."""
    first, count, starts, ks = polys
    at = _AT0 if len(starts) == 1 else np.array(starts, np.intp)
    # the first six 16-bit fields of each polygon: face normal (two halves), v0, v1, v2, material
    rows = np.maximum.reduceat(np.ndarray((count, 6), _U2, data, first, (40, 2)), at, axis=0).tolist()
    for k, (fn_lo, fn_hi, v0, v1, v2, mat) in zip(ks, rows):
        nv = own[k][1]
        if fn_hi or fn_lo >= own[k][2] or v0 >= nv or v1 >= nv or v2 >= nv or mat >= n_materials:
            bad.add(k)


def _small_vertices(data: bytes, own: list[tuple], verts, bad: set[int]) -> None:
    """:func:`_suspects` for a small vertex section: the largest normal index per object in one
    reduction (read unsigned: -1 makes a suspect, as for polygons), and one sum of the positions
    (a NaN or inf anywhere makes it non-finite; so may an overflow: every object then gets the
    closer look)."""
    first, count, starts, ks = verts
    at = _AT0 if len(starts) == 1 else np.array(starts, np.intp)
    # each vertex's normal index, read unsigned (-1 and other negatives: 2**31 or more)
    for k, m in zip(ks, np.maximum.reduceat(np.ndarray((count,), _U4, data, first + 12, (16,)), at).tolist()):
        if m >= own[k][2]:
            bad.add(k)
    # the whole section as floats: a normal index under its object's normal count (else the
    # object is a suspect already), far below 0x7f800000, reads as a finite float
    if not math.isfinite(np.add.reduce(np.frombuffer(data, _F4, 4 * count, first))):
        bad.update(ks)


def _check_lists(findings, path, name, i, verts, norms, polys, n_materials, pv, pp) -> None:
    """Vectorised range checks; each problem becomes one Finding (no errors: the game skips them)."""
    nv, nn = len(verts), len(norms)
    label = f"object {i} {name!r}"
    if len(polys):
        v = polys["v"]
        if int(v.max()) >= nv:
            bad = np.flatnonzero((v >= nv).any(axis=1))
            findings.append(
                Finding(
                    "GEO_VERTEX_INDEX",
                    ERROR,
                    f"{label}: {len(bad)} polygon(s) use vertex indices >= nVertices ({nv}), "
                    f"first polygon {int(bad[0])}; the renderer skips them",
                    file=path,
                    offset=pp + 40 * int(bad[0]),
                    objects=[name],
                )
            )
        m = polys["material"]
        if int(m.max()) >= n_materials:
            bad = np.flatnonzero(m >= n_materials)
            findings.append(
                Finding(
                    "GEO_MATERIAL_INDEX",
                    ERROR,
                    f"{label}: {len(bad)} polygon(s) use material indices >= the {n_materials} material(s), "
                    f"first polygon {int(bad[0])}",
                    file=path,
                    offset=pp + 40 * int(bad[0]),
                    objects=[name],
                )
            )
        fn = polys["face_normal"]
        if int(fn.min()) < -1 or int(fn.max()) >= nn:
            bad = np.flatnonzero((fn < -1) | (fn >= nn))
            findings.append(
                Finding(
                    "GEO_NORMAL_INDEX",
                    WARNING,
                    f"{label}: {len(bad)} polygon(s) have a face normal index outside -1..{nn - 1}, "
                    f"first polygon {int(bad[0])}",
                    file=path,
                    offset=pp + 40 * int(bad[0]),
                    objects=[name],
                )
            )
    if nv:
        vn = verts["normal"]
        if int(vn.min()) < -1 or int(vn.max()) >= nn:
            bad = np.flatnonzero((vn < -1) | (vn >= nn))
            findings.append(
                Finding(
                    "GEO_NORMAL_INDEX",
                    WARNING,
                    f"{label}: {len(bad)} vertex(es) have a vertex normal index outside -1..{nn - 1}, "
                    f"first vertex {int(bad[0])}",
                    file=path,
                    offset=pv + 16 * int(bad[0]) + 12,
                    objects=[name],
                )
            )
        pos = verts["pos"]
        lo, hi = pos.min(), pos.max()
        if not (np.isfinite(lo) and np.isfinite(hi)):
            bad = np.flatnonzero(~np.isfinite(pos).all(axis=1))
            findings.append(
                Finding(
                    "GEO_NONFINITE_VERTEX",
                    WARNING,
                    f"{label}: {len(bad)} vertex(es) have a NaN or infinite position, first vertex {int(bad[0])}",
                    file=path,
                    offset=pv + 16 * int(bad[0]),
                    objects=[name],
                )
            )


def _twice(err, i: int, fname: str, j: int, before: int) -> FormatError:
    """The error for object ``i``'s link ``fname`` to object ``j``: itself, or an object already
    linked from object ``before``."""
    if j == i:
        return err(i, fname, "points at the object itself: the hierarchy forms a cycle")
    return err(
        i,
        fname,
        f"points at object {j}, already linked from object {before}: the hierarchy would visit it twice",
    )


def _check_hierarchy(objects: list[GeoObject], path, findings: list[Finding], links=None) -> None:
    """Errors for links that visit an object twice or loop, findings for mother links that
    disagree with the tree and objects the pre-order walk never reaches. ``links``: the objects'
    (child, sibling, parent) lists when the caller has them."""
    n = len(objects)
    if n == 0:
        return
    if n == 1 and objects[0].parent < 0 and objects[0].child < 0 and objects[0].sibling < 0:
        return  # one object, no links: nothing can loop, disagree or be lost

    def err(i: int, field_name: str, msg: str) -> FormatError:
        return FormatError(
            path,
            HEADER_SIZE + OBJECT_SIZE * i + {"pMother": 36, "pDaughter": 40, "pSister": 44}[field_name],
            f"object {i} {objects[i].name!r} {field_name}",
            msg,
            code="GEO_HIERARCHY",
        )

    if links is None:
        links = ([o.child for o in objects], [o.sibling for o in objects], [o.parent for o in objects])
    child, sibling, parent = links
    # every object is the daughter or sister of at most one object
    reached_from = [-1] * n
    for i in range(n):
        j = child[i]
        if j >= 0:
            if j == i or reached_from[j] >= 0:
                raise _twice(err, i, "pDaughter", j, reached_from[j])
            reached_from[j] = i
        j = sibling[i]
        if j >= 0:
            if j == i or reached_from[j] >= 0:
                raise _twice(err, i, "pSister", j, reached_from[j])
            reached_from[j] = i
    # objects no link points at start chains; whatever they cannot reach lies on a cycle. With one
    # incoming link at most, each object's tree parent does not depend on the walk's order.
    roots = [i for i in range(n) if reached_from[i] < 0]
    tree_parent = [-1] * n
    seen = bytearray(n)
    for root in roots:
        stack = [(root, -1)]
        while stack:
            i, par = stack.pop()
            seen[i] = 1
            tree_parent[i] = par
            if sibling[i] >= 0:
                stack.append((sibling[i], par))
            if child[i] >= 0:
                stack.append((child[i], i))
    if 0 in seen:
        i = seen.index(0)
        fname = "pDaughter" if child[reached_from[i]] == i else "pSister"
        raise err(reached_from[i], fname, f"leads back to object {i}: the hierarchy forms a cycle")
    bad = [i for i in range(n) if parent[i] != tree_parent[i]]
    if bad:
        # mother links must not loop either (world matrices follow them); when they all agree
        # with the tree they cannot
        state = bytearray(n)  # 0 new, 1 on the current chain, 2 done
        for start in range(n):
            chain = []
            i = start
            while i >= 0 and state[i] == 0:
                state[i] = 1
                chain.append(i)
                i = parent[i]
            if i >= 0 and state[i] == 1:
                raise err(i, "pMother", "leads back to the object: the mother links form a cycle")
            for k in chain:
                state[k] = 2
        i = bad[0]
        findings.append(
            Finding(
                "GEO_MOTHER_MISMATCH",
                WARNING,
                f"{len(bad)} object(s) have a pMother that disagrees with the daughter/sister links, first "
                f"object {i} {objects[i].name!r} (pMother -> {objects[i].parent}, linked under {tree_parent[i]})",
                file=path,
                offset=HEADER_SIZE + OBJECT_SIZE * i + 36,
                objects=[objects[k].name for k in bad],
            )
        )
    if roots == [0]:
        return  # the walk from object 0 was the pre-order walk, and it reached every object
    drawn = bytearray(n)
    for i in _preorder(objects):
        drawn[i] = 1
    lost = [i for i in range(n) if not drawn[i]]
    if lost:
        findings.append(
            Finding(
                "GEO_UNREACHABLE_OBJECT",
                WARNING,
                f"{len(lost)} object(s) are not reached from object 0 and its sisters, so the game never "
                f"draws them: {', '.join(repr(objects[i].name) for i in lost[:8])}"
                + (" ..." if len(lost) > 8 else ""),
                file=path,
                offset=HEADER_SIZE + OBJECT_SIZE * lost[0],
                objects=[objects[i].name for i in lost],
            )
        )


# ----------------------------------------------------------------------------- writing


def _cstr(s: str, what: str) -> bytes:
    try:
        b = s.encode("latin-1")
    except UnicodeEncodeError:
        raise ValueError(f"{what} {s!r} cannot be written: not latin-1") from None
    if b"\0" in b:
        raise ValueError(f"{what} {s!r} cannot be written: contains NUL")
    return b + b"\0"


def _link_offset(j: int, n: int, what: str) -> int:
    if j < 0:
        return 0
    if j >= n:
        raise ValueError(f"{what} {j} is out of range (there are {n} objects)")
    return HEADER_SIZE + OBJECT_SIZE * j


def write(geo: GeoFile) -> bytes:
    """Serialise ``geo`` in the canonical layout (see the module docstring). Raises ValueError
    for data no valid file can hold (bad links or sharing, a field out of its integer range, ...)."""
    try:
        return _write(geo)
    except struct.error as e:
        raise ValueError(f"GEO field out of range: {e}") from None


def _write(geo: GeoFile) -> bytes:
    if geo.identifier not in IDENTIFIERS:
        raise ValueError(f"identifier {geo.identifier!r} is not one of {IDENTIFIERS}")
    if len(geo.reserved) != 24:
        raise ValueError("reserved must be 24 bytes")
    objs = geo.objects
    mats = geo.materials
    n_obj, n_mat = len(objs), len(mats)
    n_local = 0 if geo.n_local_materials is None else geo.n_local_materials
    n_public = n_mat - n_local if geo.n_public_materials is None else geo.n_public_materials
    if n_local + n_public != n_mat or n_local < 0 or n_public < 0:
        raise ValueError(
            f"n_local_materials + n_public_materials = {n_local} + {n_public}, "
            f"but there are {n_mat} materials"
        )

    o_mat = HEADER_SIZE + OBJECT_SIZE * n_obj
    cursor = o_mat + MATERIAL_SIZE * n_mat
    arrays: list[np.ndarray] = []
    for i, o in enumerate(objs):
        if o.shares >= 0:
            j = o.shares
            if not (j < i and objs[j].shares < 0):
                raise ValueError(f"object {i} shares {j}: it must name an earlier object with its own lists")
            s = objs[j]
            if not (
                o.n_face_normals == s.n_face_normals
                and _arrays_equal(o.vertices, s.vertices)
                and _arrays_equal(o.normals, s.normals)
                and _arrays_equal(o.polygons, s.polygons)
            ):
                raise ValueError(f"object {i} shares the lists of object {j} but its arrays differ")
        if not 0 <= o.n_face_normals <= len(o.normals):
            raise ValueError(f"object {i}: n_face_normals {o.n_face_normals} not in 0..{len(o.normals)}")
        if len(o.vertices) > 0x7FFFFFFF or len(o.polygons) > 0x7FFFFFFF:
            raise ValueError(f"object {i}: too many vertices/polygons")

    offsets = [[0, 0, 0] for _ in objs]  # vertex, normal, polygon
    for slot, attr, dt in (
        (2, "polygons", POLYGON_DTYPE),
        (0, "vertices", VERTEX_DTYPE),
        (1, "normals", NORMAL_DTYPE),
    ):
        for i, o in enumerate(objs):
            if o.shares >= 0:
                offsets[i][slot] = offsets[o.shares][slot]
                continue
            a = np.ascontiguousarray(getattr(o, attr), dt)
            if len(a):
                offsets[i][slot] = cursor
                cursor += a.nbytes
                arrays.append(a)

    strings: list[bytes] = []

    def put(b: bytes) -> int:
        nonlocal cursor
        at = cursor
        strings.append(b)
        cursor += len(b)
        return at

    p_mesh = 0 if geo.name is None else put(_cstr(geo.name, "mesh name"))
    p_obj = [put(_cstr(o.name, f"object {i} name")) for i, o in enumerate(objs)]
    textures: dict[str, int] = {}
    p_mat: list[tuple[int, int]] = []
    for k, m in enumerate(mats):
        pn = 0 if m.name is None else put(_cstr(m.name, f"material {k} name"))
        if m.texture is None:
            pt = 0
        elif m.texture in textures:
            pt = textures[m.texture]
        else:
            pt = textures[m.texture] = put(_cstr(m.texture, f"material {k} texture"))
        p_mat.append((pn, pt))
    total = cursor

    # one buffer of the file's size, filled in place: the lists and strings are copied into it
    # once (no bytes object per array, no join), so a 20,000-object file costs its own size twice
    out = bytearray(total)
    _HEADER.pack_into(
        out,
        0,
        GEO_IDENT if geo.identifier == "RMF97ba" else PEO_IDENT,
        geo.version,
        p_mesh,
        total if geo.obsolete_size is None else geo.obsolete_size,
        total if geo.local_size is None else geo.local_size,
        n_public,
        n_local,
        o_mat,
        o_mat,
        n_obj,
        bytes(geo.reserved),
    )
    for i, o in enumerate(objs):
        at = HEADER_SIZE + OBJECT_SIZE * i
        pv, pn, pp = offsets[i]
        _OBJECT.pack_into(
            out,
            at,
            p_obj[i],
            o.flags,
            o.i_object,
            name_crc(o.name),
            len(o.vertices),
            o.n_face_normals,
            len(o.normals) - o.n_face_normals,
            len(o.polygons),
            pv,
            pn,
            pp,
            _link_offset(o.parent, n_obj, f"object {i} parent"),
            _link_offset(o.child, n_obj, f"object {i} child"),
            _link_offset(o.sibling, n_obj, f"object {i} sibling"),
        )
        out[at + 48 : at + OBJECT_SIZE] = np.ascontiguousarray(
            np.asarray(o.local_matrix, np.float32).T
        ).tobytes()
    for k, m in enumerate(mats):
        if not (len(m.ambient) == len(m.diffuse) == len(m.specular) == 4):
            raise ValueError(f"material {k}: ambient, diffuse and specular must be 4 bytes (R, G, B, A)")
        _MATERIAL.pack_into(
            out,
            o_mat + MATERIAL_SIZE * k,
            p_mat[k][0],
            bytes(m.ambient),
            bytes(m.diffuse),
            bytes(m.specular),
            m.k_alpha,
            p_mat[k][1],
            m.flags,
            m.n_full_ambient,
            m.textures_registered,
            m.texture_name_save,
        )
    dst = np.frombuffer(out, np.uint8)
    at = o_mat + MATERIAL_SIZE * n_mat
    for a in arrays:
        dst[at : at + a.nbytes] = a.reshape(-1).view(np.uint8)
        at += a.nbytes
    for b in strings:
        out[at : at + len(b)] = b
        at += len(b)
    return bytes(out)
