"""A minimal valid ship for the ``madview check`` tests, with knobs to break each rule.

``ShipFactory().write(folder)`` writes, with the project's own writers::

    folder/R1/Moth.shp                        LODFile, BindAnimations, MadDockAnims (4 groups)
    folder/R1/Moth.lod                        type0 Mesh, pMeshFile0
    folder/R1/Moth.mad                        Wings_Close (frames 0..15), Wings_Open (16..31)
    folder/R1/Moth/Rl0/LOD0/Moth.geo          Body > Wing_L, Wing_R (one triangle each)
    folder/R1/Moth/Rl0/LOD0/HULL.lif          a 2 x 2 paletted texture named by the material

and returns the .shp path. As written, ``madview check`` finds nothing in it: every track
has keys at both ends of both clips, one stationary frame separates the windows, the rest pose
is the open pose (Wings_Open ends on it, Wings_Close starts on it) and every object has a track.

Knobs (change them before :meth:`ShipFactory.write`):

- ``shp_lines`` / ``lod_lines``: the text files' lines (``set_shp`` replaces or adds one key);
  ``shp_bytes`` / ``lod_bytes`` replace a file's bytes entirely.
- ``clips`` (name, first frame, last frame), ``fps``, ``keys`` (object -> list of
  (frame, channel values) of its real keys), ``bits`` (object -> animationBits, default: every
  clip): the .mad is built from them by :meth:`build_mad`. ``mad`` (a ``MadFile``) replaces that;
  ``mad_edits`` (functions of the ``MadFile``) change it before it is written; ``mad_bytes``
  replaces the file's bytes.
- ``geo`` / ``geo_bytes``, ``lif_bytes``: the same for the mesh and the texture.
  ``level_geos`` (level -> ``GeoFile``) adds the meshes of further levels at
  ``Moth/Rl0/LOD<n>/Moth.geo`` (with the texture); ``lod_lines`` must name them.
  ``material_texture`` is the texture name the material gives.
- ``patches[role]``: functions of the file's ``bytearray`` applied in turn, after everything
  else (one may return new bytes instead of changing them in place, e.g. to truncate).
- ``omit``: roles not written at all ("shp", "lod", "mad", "geo", "lif").
- ``archive``: when set (a dict), :meth:`write` also packs the files into ``folder/Moth.big``
  and returns ``"folder/Moth.big:R1\\Moth.shp"`` (a str). Its keys: ``extra`` (stored name ->
  bytes, added after the ship's files), ``sort`` (default True), ``crc_variant`` (default
  ``"shipped"``), ``compress`` (default True: every entry LZSS), and ``toc`` / ``raw``: functions
  of the TOC (a numpy record array in the archive's dtype, changed in place) and of the
  archive's ``bytearray``, applied in that order.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from madview.formats import big as big_fmt
from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt
from madview.formats import mad as mad_fmt

NAME = "Moth"
FPS = 30.0
ROLES = ("shp", "lod", "mad", "geo", "lif")
CLIPS = [("Wings_Close", 0, 15), ("Wings_Open", 16, 31)]  # 0.5 s each: the 16 Hz clock shows both ends

#: rest pose in channel space (x, y, z, h, p, b): translation is (y, z, -x)
REST = {
    "Body": np.zeros(6, np.float32),
    "Wing_L": np.array([0, 0, -4, 0, 0, 0], np.float32),
    "Wing_R": np.array([0, 0, 4, 0, 0, 0], np.float32),
}
FOLDED = {
    "Body": REST["Body"],
    "Wing_L": REST["Wing_L"] + np.array([0, 0, 0, 0, 0, 1.2], np.float32),
    "Wing_R": REST["Wing_R"] + np.array([0, 0, 0, 0, 0, -1.2], np.float32),
}


def translation(t) -> np.ndarray:
    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = t
    return m


def triangle_object(name: str, matrix, parent=-1, child=-1, sibling=-1, material=0) -> geo_fmt.GeoObject:
    """One triangle: 3 vertices, 1 face normal, 3 vertex normals."""
    verts = np.zeros(3, geo_fmt.VERTEX_DTYPE)
    verts["pos"] = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    verts["normal"] = [1, 2, 3]
    normals = np.zeros(4, geo_fmt.NORMAL_DTYPE)
    normals["n"] = (0, 0, 1)
    polys = np.zeros(1, geo_fmt.POLYGON_DTYPE)
    polys["face_normal"] = 0
    polys["v"] = (0, 1, 2)
    polys["material"] = material
    return geo_fmt.GeoObject(
        name, verts, normals, 1, polys, matrix, parent=parent, child=child, sibling=sibling
    )


def default_keys(clips=CLIPS) -> dict[str, list[tuple[int, np.ndarray]]]:
    """Each clip: three keys (start, middle, end); close goes rest -> folded, open folded -> rest."""
    keys: dict[str, list[tuple[int, np.ndarray]]] = {}
    for obj in REST:
        k = []
        for clip, f0, f1 in clips:
            a, b = (REST, FOLDED) if "close" in clip.lower() else (FOLDED, REST)
            k += [(f0, a[obj]), ((f0 + f1) // 2, (a[obj] + b[obj]) / 2), (f1, b[obj])]
        keys[obj] = sorted(k, key=lambda fk: fk[0])  # the table need not be in time order
    return keys


class ShipFactory:
    def __init__(self, name: str = NAME):
        self.name = name
        self.shp_lines = [
            f"; {name}.shp - madview check tests",
            f"[{name}]",
            "maxhealth 100",
            f"LODFile {name}.lod",
            "BindAnimations TRUE",
            "MadDockAnims 1, Wings_Open, 1, Wings_Close, 0, 0",
        ]
        self.lod_lines = ["type0 Mesh", f"pMeshFile0 {name}\\Rl0\\LOD0\\{name}.geo"]
        self.shp_bytes: bytes | None = None
        self.lod_bytes: bytes | None = None
        self.fps = FPS
        self.clips = list(CLIPS)
        self.keys = default_keys()
        self.bits: dict[str, int] = {}
        self.tcb: dict[str, np.ndarray] = {}
        self.mad: mad_fmt.MadFile | None = None
        self.mad_edits: list[Callable] = []
        self.mad_bytes: bytes | None = None
        self.material_texture: str | None = "hull"
        self.geo: geo_fmt.GeoFile | None = None
        self.geo_bytes: bytes | None = None
        self.lif_bytes: bytes | None = None
        self.patches: dict[str, list[Callable]] = {r: [] for r in ROLES}
        self.omit: set[str] = set()
        self.archive: dict | None = None
        self.level_geos: dict[int, geo_fmt.GeoFile] = {}

    # -- text knobs ------------------------------------------------------------------------
    def set_shp(self, key: str, value: str | None) -> ShipFactory:
        """Replace the line of ``key`` (exact key) with ``key value``; add it when absent; None removes it."""
        out, done = [], False
        for line in self.shp_lines:
            if line.split(" ", 1)[0] == key:
                if value is not None and not done:
                    out.append(f"{key} {value}")
                done = True
                continue
            out.append(line)
        if not done and value is not None:
            out.append(f"{key} {value}")
        self.shp_lines = out
        return self

    # -- builders --------------------------------------------------------------------------
    def build_mad(self) -> mad_fmt.MadFile:
        tracks = []
        for obj, keys in self.keys.items():
            t = {
                "name": obj,
                "frames": np.array([f for f, _ in keys], np.int64),
                "values": np.array([v for _, v in keys], np.float32),
                "animation_bits": self.bits.get(obj, (1 << len(self.clips)) - 1),
            }
            if obj in self.tcb:
                t["tcb"] = self.tcb[obj]
            tracks.append(t)
        return mad_fmt.build(list(self.clips), tracks, fps=self.fps)

    def build_geo(self) -> geo_fmt.GeoFile:
        mats = [
            geo_fmt.GeoMaterial(
                "hull",
                (60, 60, 70, 255),
                (170, 175, 190, 255),
                (255, 255, 255, 255),
                1.0,
                self.material_texture,
                2,
            )
        ]
        objs = [
            triangle_object("Body", np.eye(4, dtype=np.float32), child=1),
            triangle_object("Wing_L", translation((0, -4, 0)), parent=0, sibling=2),
            triangle_object("Wing_R", translation((0, 4, 0)), parent=0),
        ]
        return geo_fmt.GeoFile(objs, mats, name=self.name)

    @staticmethod
    def build_lif() -> lif_fmt.LifFile:
        palette = np.zeros((256, 4), np.uint8)
        palette[:, 3] = 255
        palette[1] = (200, 40, 40, 255)
        return lif_fmt.LifFile(2, 2, 0, np.array([[0, 1], [1, 0]], np.uint8), palette)

    # -- output ----------------------------------------------------------------------------
    def paths(self, folder) -> dict[str, Path]:
        race = Path(folder) / "R1"
        mesh = race / self.name / "Rl0" / "LOD0"
        return {
            "shp": race / f"{self.name}.shp",
            "lod": race / f"{self.name}.lod",
            "mad": race / f"{self.name}.mad",
            "geo": mesh / f"{self.name}.geo",
            "lif": mesh / f"{(self.material_texture or 'HULL').upper()}.lif",
        }

    def mad_data(self) -> bytes:
        if self.mad_bytes is not None:
            data = self.mad_bytes
        else:
            m = self.mad if self.mad is not None else self.build_mad()
            for edit in self.mad_edits:
                edit(m)
            data = mad_fmt.write(m)
        return data

    def geo_data(self) -> bytes:
        return self.geo_bytes if self.geo_bytes is not None else geo_fmt.write(self.geo or self.build_geo())

    def lif_data(self) -> bytes:
        return self.lif_bytes if self.lif_bytes is not None else lif_fmt.write(self.build_lif())

    def write(self, folder) -> Path:
        p = self.paths(folder)
        for f in p.values():
            f.parent.mkdir(parents=True, exist_ok=True)
        shp = (
            self.shp_bytes
            if self.shp_bytes is not None
            else ("\n".join(self.shp_lines) + "\n").encode("latin-1")
        )
        lod = (
            self.lod_bytes
            if self.lod_bytes is not None
            else ("\n".join(self.lod_lines) + "\n").encode("latin-1")
        )
        content = {"shp": lambda: shp, "lod": lambda: lod, "mad": self.mad_data, "geo": self.geo_data}
        if self.material_texture:
            content["lif"] = self.lif_data
        for role, data in content.items():
            if role not in self.omit:
                p[role].write_bytes(_patched(data(), self.patches[role]))
        for n, g in self.level_geos.items():
            d = p["geo"].parent.parent / f"LOD{n}"
            d.mkdir(parents=True, exist_ok=True)
            (d / p["geo"].name).write_bytes(geo_fmt.write(g))
            if self.material_texture:
                (d / p["lif"].name).write_bytes(self.lif_data())
        if self.archive is not None:
            return self.write_archive(folder)
        return p["shp"]

    def write_archive(self, folder) -> str:
        """Pack the written files (and ``archive["extra"]``) into ``folder/<name>.big``."""
        opts = self.archive or {}
        root = Path(folder)
        compress = opts.get("compress", True)
        files = [
            big_fmt.BigFile(str(f.relative_to(root)).replace("/", "\\"), f.read_bytes(), compress)
            for f in sorted((root / "R1").rglob("*"))
            if f.is_file()
        ]
        files += [big_fmt.BigFile(n, d, compress) for n, d in opts.get("extra", {}).items()]
        data = big_fmt.write_archive(
            files, sort=opts.get("sort", True), crc_variant=opts.get("crc_variant", big_fmt.CRC_SHIPPED)
        )
        n = struct_count(data)
        toc = np.frombuffer(data, big_fmt.CLASSIC_DTYPE, n, big_fmt.HEADER_SIZE).copy()
        if "toc" in opts:
            opts["toc"](toc)
        b = bytearray(data[: big_fmt.HEADER_SIZE] + toc.tobytes() + data[big_fmt.HEADER_SIZE + toc.nbytes :])
        if "raw" in opts:
            opts["raw"](b)
        arc = root / f"{self.name}.big"
        arc.write_bytes(bytes(b))
        return f"{arc}:R1\\{self.name}.shp"


def struct_count(archive: bytes) -> int:
    """numFiles of an archive's header."""
    import struct

    return struct.unpack_from("<i", archive, 7)[0]


def toc_index(toc, name: str, variant: str = big_fmt.CRC_SHIPPED) -> int:
    """The TOC record of ``name`` (by its length and name CRCs, as the writer stored them)."""
    key = big_fmt.lookup_key(name)
    c1, c2 = big_fmt.name_crcs(key, variant)
    hit = (toc["name_length"] == len(key)) & (toc["crc1"] == c1) & (toc["crc2"] == c2)
    return int(np.flatnonzero(hit)[0])


def _patched(data: bytes, patches: list[Callable]) -> bytes:
    for patch in patches:
        b = bytearray(data)
        out = patch(b)
        data = bytes(out if isinstance(out, (bytes, bytearray)) else b)
    return data


def put(b: bytearray, offset: int, fmt: str, *values) -> None:
    """``struct.pack_into`` for patch functions."""
    import struct

    struct.pack_into(fmt, b, offset, *values)
