"""Plain ``struct`` writers for Homeworld ship files, made from the spec pages only.

Nothing here imports madview: these stand in for writers made independently by other people,
so they lay files out in the many ways FORMATS.md and BIG.md allow (sections in any order,
offsets pointing anywhere valid, shared strings and lists, ...) instead of madview's canonical
layout.

Every writer builds its file in a :class:`Layout`: pieces are appended in the order the caller
asks for and their offsets are patched into the records afterwards.
"""

from __future__ import annotations

import struct
import zlib

MAD_IDENT = b"Mellonn\0"
MAD_VERSION = b"\xc3\xf5\x68\x3f"  # 0.91f
GEO_IDENTS = {"geo": b"RMF97ba\0", "peo": b"RMF99ba\0"}
LIF_IDENT = b"Willy 7\0"


def crc16(name: str) -> int:
    return zlib.crc32(name.encode("latin-1")) & 0xFFFF


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Layout:
    """A file built piece by piece: ``put`` appends and returns the offset."""

    def __init__(self, head: int):
        self.buf = bytearray(head)

    def put(self, data: bytes, align: int = 1) -> int:
        while len(self.buf) % align:
            self.buf.append(0xEE)  # junk padding a writer may leave
        at = len(self.buf)
        self.buf += data
        return at

    def __len__(self) -> int:
        return len(self.buf)


# --------------------------------------------------------------------------- MAD


def mad_track(name, bits, real_times, real_values, real_tcb=None, end_pad=None, pad_values=None):
    """A track dict with the two padding keys added as FORMATS.md says (or ``pad_values`` for
    odd padding keys: ``(first, last)`` rows of 6 floats)."""
    real_times = [f32(t) for t in real_times]
    vals = [list(map(float, v)) for v in real_values]
    tcb = [list(map(float, t)) for t in (real_tcb or [(0.0, 0.0, 0.0)] * len(vals))]
    end = f32((end_pad if end_pad is not None else real_times[-1]) + 1.0)
    first, last = (vals[0], vals[-1]) if pad_values is None else pad_values
    return {
        "name": name,
        "bits": bits,
        "times": [-1.0, *real_times, end],
        "tcb": [tcb[0], *tcb, tcb[-1]],
        "values": [list(first), *vals, list(last)],
    }


def write_mad(
    animations,
    tracks,
    *,
    fps: float = 30.0,
    order: list | None = None,
    strings: list[str] | None = None,
    string_block_offset: int | None = None,
    name_crcs: list[int] | None = None,
    pads: list[bytes] | None = None,
    length: float | None = None,
    gap: bytes = b"",
    n_objects: int | None = None,
) -> bytes:
    """A .MAD. ``animations``: ``(name, start, end, flags)``; ``tracks``: dicts from
    :func:`mad_track`.

    ``order``: the pieces after the animation table, in file order: ``"tracks"`` (the track
    array), ``("times", i)``, ``("tcb", i)``, ``("chan", i, c)`` (c = 0..5 for x y z h p b) and
    ``("gap",)`` (the ``gap`` bytes). Pieces not named are appended after the named ones in the
    canonical order. ``strings``: the string block's names in order (each name once, so tracks
    and animations with the same name share one string); default animation names then track
    names, duplicates shared. The string block always ends the file (the game reads the last
    stringBlockLength bytes); ``string_block_offset`` overrides the header field only.
    """
    n_anim = len(animations)
    n_obj = len(tracks)
    lay = Layout(40 + 16 * n_anim)
    canonical = ["tracks"]
    for i in range(n_obj):
        canonical += [("times", i), ("tcb", i)] + [("chan", i, c) for c in range(6)]
    order = list(order or [])
    for p in canonical:
        if p not in order:
            order.append(p)
    offs: dict = {}
    track_array_at = None
    for p in order:
        if p == "tracks":
            track_array_at = lay.put(b"\0" * 48 * n_obj)
        elif p[0] == "gap":
            lay.put(gap)
        elif p[0] == "times":
            offs[p] = lay.put(struct.pack(f"<{len(tracks[p[1]]['times'])}f", *tracks[p[1]]["times"]))
        elif p[0] == "tcb":
            flat = [x for row in tracks[p[1]]["tcb"] for x in row]
            offs[p] = lay.put(struct.pack(f"<{len(flat)}f", *flat))
        elif p[0] == "chan":
            col = [row[p[2]] for row in tracks[p[1]]["values"]]
            offs[p] = lay.put(struct.pack(f"<{len(col)}f", *col))
    if strings is None:
        strings = list(dict.fromkeys([a[0] for a in animations] + [t["name"] for t in tracks]))
    sb = bytearray()
    soff = {}
    for s in strings:
        if s not in soff:
            soff[s] = len(sb)
            sb += s.encode("latin-1") + b"\0"
    sb_at = lay.put(bytes(sb))
    out = lay.buf
    if length is None:
        length = sum(f32(e) - f32(s) for _, s, e, _ in animations)
    struct.pack_into(
        "<8s4siIffiIi",
        out,
        0,
        MAD_IDENT,
        MAD_VERSION,
        len(sb),
        sb_at if string_block_offset is None else string_block_offset,
        length,
        fps,
        n_obj if n_objects is None else n_objects,
        track_array_at if n_obj else 0,
        n_anim,
    )
    for k, (name, start, end, flags) in enumerate(animations):
        struct.pack_into("<IffI", out, 40 + 16 * k, soff[name], start, end, flags)
    for i, t in enumerate(tracks):
        crc = crc16(t["name"]) if name_crcs is None else name_crcs[i]
        pad = b"\0\0" if pads is None else pads[i]
        struct.pack_into(
            "<IH2sIiII6I",
            out,
            track_array_at + 48 * i,
            soff[t["name"]],
            crc,
            pad,
            t["bits"],
            len(t["times"]),
            offs[("times", i)],
            offs[("tcb", i)],
            *(offs[("chan", i, c)] for c in range(6)),
        )
    return bytes(out)


# --------------------------------------------------------------------------- GEO


def geo_object(name, vertices, polygons, *, face_normals=(), vertex_normals=(), matrix=None,
               parent=-1, child=-1, sibling=-1, share=None, flags=0, i_object=0):  # fmt: skip
    """An object dict. ``vertices``: (x, y, z, iVertexNormal); ``polygons``: (iFaceNormal, v0, v1,
    v2, material[, uv6]); ``matrix``: 16 floats column-major (default identity); ``share``: index
    of an object whose lists this one points at."""
    return {
        "name": name,
        "vertices": list(vertices),
        "polygons": list(polygons),
        "fn": list(face_normals),
        "vn": list(vertex_normals),
        "matrix": list(matrix) if matrix is not None else [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1],
        "links": (parent, child, sibling),
        "share": share,
        "flags": flags,
        "i_object": i_object,
    }


def geo_material(name=None, texture=None, flags=0, diffuse=(200, 180, 160, 255)):
    return {"name": name, "texture": texture, "flags": flags, "diffuse": diffuse}


def write_geo(
    objects,
    materials,
    *,
    kind: str = "geo",
    mesh_name: str | None = None,
    order: tuple = ("materials", "polygons", "vertices", "normals", "names"),
    string_order: tuple = ("mesh", "objects", "materials"),
    public: list | None = None,
    n_local: int = 0,
    shared_strings: bool = False,
) -> bytes:
    """A .GEO/.PEO. ``order`` is the file order of the sections after the object records;
    ``string_order`` the order of the name groups inside "names". Materials: ``materials`` is
    the LOCAL list the game indexes (nLocal + nPublic entries at oLocalMaterial); ``public``,
    when given, is written as a separate list at oPublicMaterial (nPublic = len(materials) -
    n_local). ``shared_strings``: equal strings are written once."""
    n_obj = len(objects)
    lay = Layout(68 + 112 * n_obj)
    offs = {i: {} for i in range(n_obj)}
    mat_at = pub_at = 0
    strings_at: dict = {}
    seen: dict[str, int] = {}

    def put_str(s):
        if s is None:
            return 0
        if shared_strings and s in seen:
            return seen[s]
        at = lay.put(s.encode("latin-1") + b"\0")
        seen.setdefault(s, at)
        return at

    def pack_materials(ms, names):
        b = bytearray()
        for m, (pn, pt) in zip(ms, names):
            b += struct.pack("<I4s4s4sfIHBBI", pn, bytes((40, 40, 40, 255)), bytes(m["diffuse"]),
                             bytes((255, 255, 255, 255)), 1.0, pt, m["flags"], 0, 0, 0)  # fmt: skip
        return bytes(b)

    for sec in order:
        if sec == "materials":
            mat_at = lay.put(b"\0" * 32 * len(materials))
            if public is not None:
                pub_at = lay.put(b"\0" * 32 * len(public))
        elif sec in ("polygons", "vertices", "normals"):
            for i, o in enumerate(objects):
                if o["share"] is not None:
                    continue
                if sec == "polygons" and o["polygons"]:
                    b = b"".join(
                        struct.pack(
                            "<i4H6fH2s",
                            p[0],
                            p[1],
                            p[2],
                            p[3],
                            p[4],
                            *(p[5] if len(p) > 5 else (0, 0, 1, 0, 0, 1)),
                            0,
                            b"\0\0",
                        )  # fmt: skip
                        for p in o["polygons"]
                    )
                    offs[i]["p"] = lay.put(b)
                if sec == "vertices" and o["vertices"]:
                    offs[i]["v"] = lay.put(b"".join(struct.pack("<3fi", *v) for v in o["vertices"]))
                if sec == "normals" and (o["fn"] or o["vn"]):
                    offs[i]["n"] = lay.put(b"".join(struct.pack("<3f4x", *n) for n in o["fn"] + o["vn"]))
        elif sec == "names":
            for grp in string_order:
                if grp == "mesh":
                    strings_at["mesh"] = put_str(mesh_name)
                elif grp == "objects":
                    for i, o in enumerate(objects):
                        strings_at[("o", i)] = put_str(o["name"])
                elif grp == "materials":
                    for k, m in enumerate(materials + (public or [])):
                        strings_at[("m", k)] = (put_str(m["name"]), put_str(m["texture"]))
    out = lay.buf
    total = len(out)
    n_mat = len(materials)
    n_public = n_mat - n_local
    struct.pack_into(
        "<8sIIIIIIIII24s", out, 0, GEO_IDENTS[kind], 0x402, strings_at.get("mesh", 0), total, total,
        n_public, n_local, pub_at if public is not None else mat_at, mat_at, n_obj, b"\0" * 24,
    )  # fmt: skip
    out[mat_at : mat_at + 32 * n_mat] = pack_materials(
        materials, [strings_at[("m", k)] for k in range(n_mat)]
    )
    if public is not None:
        out[pub_at : pub_at + 32 * len(public)] = pack_materials(
            public, [strings_at[("m", n_mat + k)] for k in range(len(public))]
        )
    for i, o in enumerate(objects):
        src = o["share"] if o["share"] is not None else i
        so = objects[src]
        links = [0 if j < 0 else 68 + 112 * j for j in o["links"]]
        struct.pack_into(
            "<IBBHiiiiIIIIII16f", out, 68 + 112 * i, strings_at[("o", i)], o["flags"], o["i_object"],
            crc16(o["name"]), len(so["vertices"]), len(so["fn"]), len(so["vn"]), len(so["polygons"]),
            offs[src].get("v", 0), offs[src].get("n", 0), offs[src].get("p", 0), *links, *o["matrix"],
        )  # fmt: skip
    return bytes(out)


# --------------------------------------------------------------------------- LIF


def write_lif(
    width,
    height,
    data: bytes,
    *,
    palette: bytes | None = None,
    team0: bytes | None = None,
    team1: bytes | None = None,
    flags: int = 0,
    order: tuple = ("data", "palette", "team0", "team1"),
    zero_offsets: tuple = (),
) -> bytes:
    """A .LIF with its tables in ``order``; a table that is None gets offset 0. ``zero_offsets``
    forces those offsets to 0 even when the table is written."""
    lay = Layout(48)
    tables = {"data": data, "palette": palette, "team0": team0, "team1": team1}
    offs = dict.fromkeys(tables, 0)
    for k in order:
        if tables[k] is not None:
            offs[k] = lay.put(tables[k])
    for k in zero_offsets:
        offs[k] = 0
    struct.pack_into(
        "<8siiiiII4I", lay.buf, 0, LIF_IDENT, 0x104, flags, width, height, 0, 0,
        offs["data"], offs["palette"], offs["team0"], offs["team1"],
    )  # fmt: skip
    return bytes(lay.buf)


# --------------------------------------------------------------------------- BIG


def big_key(name: str) -> bytes:
    k = name.encode("latin-1").lower().replace(b"/", b"\\")
    k = bytearray(k)
    i = 0
    while i < len(k) - 1:
        if k[i] == 0x5C and k[i + 1] == 0x5C:
            del k[i]
        i += 1
    return bytes(k)


def big_crcs(name: str, sdl: bool = False) -> tuple[int, int]:
    """Shipped CRCs (the last byte of an odd-length key uncovered), or HomeworldSDL's (all of it)."""
    k = big_key(name)
    h = len(k) // 2
    return zlib.crc32(k[:h]), zlib.crc32(k[h:] if sdl else k[h : 2 * h])


def encrypt(plain: bytes) -> bytes:
    out = bytearray()
    prev = 0xD5
    for p in plain:
        out.append(p ^ prev)
        prev = p
    return bytes(out)


def write_big(
    files: list[tuple[str, bytes]],
    *,
    remastered: bool = False,
    sort: bool = True,
    flags: int | None = None,
    blob_order: list[int] | None = None,
    timestamp: int = 1_000_000_000,
    compress: dict | None = None,
    sdl_crcs: bool = False,
) -> bytes:
    """An RBF1.23 archive. ``blob_order``: the order of the blobs in the file (indices into
    ``files``); the TOC is sorted by (CRC1, CRC2) when ``sort``. ``compress``: index ->
    (compressionType, stored bytes) for entries written compressed (default: all stored)."""
    compress = compress or {}
    n = len(files)
    esize = 36 if remastered else 32
    toc_idx = list(range(n))
    if sort:
        toc_idx.sort(key=lambda i: big_crcs(files[i][0], sdl_crcs))
    lay = Layout(15 + esize * n)
    name_at = {}
    for i in blob_order if blob_order is not None else range(n):
        name, data = files[i]
        nb = name.encode("latin-1")
        stored = compress[i][1] if i in compress else data
        name_at[i] = lay.put(encrypt(nb) + b"\0" + stored)
    out = lay.buf
    struct.pack_into("<7sii", out, 0, b"RBF1.23", n, (1 if sort else 0) if flags is None else flags)
    for slot, i in enumerate(toc_idx):
        name, data = files[i]
        c1, c2 = big_crcs(name, sdl_crcs)
        at = 15 + esize * slot
        ctype, stored = compress.get(i, (0, data))
        struct.pack_into("<IIH2sIIII", out, at, c1, c2, len(name), b"\x56\x51", len(stored), len(data),
                         name_at[i], timestamp)  # fmt: skip
        if remastered:
            struct.pack_into("<IB3s", out, at + 28, 0xDEADBEEF, ctype, b"\xc9\xca\xcb")
        else:
            struct.pack_into("<B3s", out, at + 28, ctype, b"\xc9\xca\xcb")
    return bytes(out)


class _Bits:
    def __init__(self):
        self.out = bytearray()
        self.acc = 0
        self.n = 0

    def put(self, value: int, nbits: int) -> None:
        for k in range(nbits - 1, -1, -1):
            self.acc = self.acc << 1 | (value >> k & 1)
            self.n += 1
            if self.n == 8:
                self.out.append(self.acc)
                self.acc = self.n = 0

    def done(self) -> bytes:
        if self.n:
            self.out.append(self.acc << (8 - self.n))
            self.acc = self.n = 0
        return bytes(self.out)


def lzss_encode(data: bytes, *, literals_only: bool = False, reach: int = 4000) -> bytes:
    """BIG.md §6: 1 = literal (8 bits); 0 = match (12-bit ring index P = (s+1) mod 4096 of the source
    position s, 4-bit length - 2); 13 zero bits end the stream. Greedy, longest match, overlapping
    matches allowed (a run of one byte repeats from one byte back)."""
    b = _Bits()
    i = 0
    n = len(data)
    while i < n:
        best_len, best_src = 0, 0
        if not literals_only:
            for s in range(max(0, i - reach), i):
                if (s + 1) % 4096 == 0:
                    continue
                k = 0
                while k < 17 and i + k < n and data[s + k] == data[i + k]:
                    k += 1
                if k > best_len:
                    best_len, best_src = k, s
        if best_len >= 2:
            b.put(0, 1)
            b.put((best_src + 1) % 4096, 12)
            b.put(best_len - 2, 4)
            i += best_len
        else:
            b.put(1, 1)
            b.put(data[i], 8)
            i += 1
    b.put(0, 13)
    return b.done()
