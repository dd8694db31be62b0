"""What the fuzz campaign (``make fuzz``) and the corpus replay (``make test``) run on one input.

An input is one byte that picks the target, then the payload. The groups, one per fuzzing process:

- ``readers``: every reader on the payload (``.mad``, ``.geo``, ``.lif``, ``.lod``, ``.shp``, the
  script tokenizer, ``.big`` with its entries read, LZSS), then ``info``'s summary of what was read,
  written as text and as strict JSON (no NaN tokens);
- ``ship``: the demo Kestrel with one of its files replaced by the payload, loaded, posed over every
  animation, rendered at 64x64 and exported to .glb;
- ``gltf``: ``madview import`` of a glTF scene made from the payload (:func:`_gltf`): the JSON
  and its binary buffer as a .glb, the payload as a .glb byte for byte, the JSON as a .gltf
  with its buffer in a side file, or one of the seeds' scenes with a few of its JSON values
  replaced by hostile ones (wrong types, out-of-range numbers, other fields' values);
- ``mesh``: a small ship (tests/check/shipfactory.py) whose LOD-0 .geo is the payload: checked (a
  CHECK_INTERNAL finding is a failure), loaded, posed, built into draw data and rendered at 16x16
  through ``render_frames`` (issue 28: a mesh cut down to nothing broke the last two).

Only :class:`madview.errors.MadviewError` (its ``FormatError``, ``UsageError``...) may come out; any
other exception is a failure. :func:`signature` names a failure by its type and the innermost madview
frame, so one bug is saved once.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
import traceback
from pathlib import Path

from madview.errors import MadviewError

ROOT = Path(__file__).resolve().parents[2]
SHIPS = ROOT / "assets" / "ships"
CORPUS = Path(__file__).resolve().parent / "corpus"  # inputs that cover new code, minimised
CRASHES = Path(__file__).resolve().parent / "crashes"  # one minimal repro per failure found


def _info_out(d: dict) -> None:
    from madview import info

    d = info._strict(d)  # what info.info() hands to the command
    info.format_text(d)
    json.dumps(d, allow_nan=False)


def _mad(p: bytes) -> None:
    from madview import info
    from madview.formats import mad

    _info_out(info.mad_info(mad.read(p)))


def _geo(p: bytes) -> None:
    from madview.formats import geo

    geo.read(p)


def _lif(p: bytes) -> None:
    from madview import info
    from madview.formats import lif

    _info_out(info.lif_info(lif.read(p)))


def _lod(p: bytes) -> None:
    from madview import info
    from madview.formats import lod

    _info_out(info.lod_info(lod.read(p)))


def _shp(p: bytes) -> None:
    from madview import info
    from madview.formats import shp

    _info_out(info.shp_info(shp.read(p)))


def _script(p: bytes) -> None:
    from madview.formats import script

    sf = script.tokenize_bytes(p)
    for f in sf.findings:
        str(f)


def _big(p: bytes) -> None:
    from madview.formats.big import BigArchive

    a = BigArchive.from_bytes(p)
    a.findings  # noqa: B018 - the property does the work
    for e in list(a)[:16]:
        a.read(e)


def _lzss(p: bytes) -> None:
    from madview.formats import lzss

    if len(p) < 3:
        return
    expected = int.from_bytes(p[:3], "little")  # the first 3 bytes: realLength (up to 16 MiB)
    for exp in (expected, None):
        lzss.decode(p[3:], exp)


READERS = [
    ("mad", _mad),
    ("geo", _geo),
    ("lif", _lif),
    ("lod", _lod),
    ("shp", _shp),
    ("script", _script),
    ("big", _big),
    ("lzss", _lzss),
]

#: the Kestrel's files the ship target can replace (relative to assets/ships)
SHIP_FILES = [
    "R1/Kestrel.shp",
    "R1/Kestrel.lod",
    "R1/Kestrel.mad",
    "R1/Kestrel/Rl0/LOD0/Kestrel.geo",
    "R1/Kestrel/Rl0/LOD0/HULL.lif",
]


class _ShipBench:
    """A private copy of the demo fleet's R1 folder and one GL context, made once per process."""

    _inst = None

    def __init__(self):
        from madview.render.headless import Headless

        self.dir = Path(tempfile.mkdtemp(prefix="madview-fuzz-"))
        shutil.copytree(SHIPS / "R1", self.dir / "R1")
        self.originals = {rel: (SHIPS / rel).read_bytes() for rel in SHIP_FILES}
        self.headless = Headless(backend="egl", samples=0)

    @classmethod
    def get(cls) -> _ShipBench:
        if cls._inst is None:
            cls._inst = cls()
        return cls._inst

    def run(self, which: int, payload: bytes) -> None:
        from madview.export import export_ship
        from madview.scenario import Scenario, clip_duration, frames
        from madview.ship import load_ship

        rel = SHIP_FILES[which % len(SHIP_FILES)]
        target = self.dir / rel
        target.write_bytes(payload)
        try:
            ship = load_ship(str(self.dir / "R1" / "Kestrel.shp"))
            names = [a.name for a in ship.mad.animations][:4] if ship.mad is not None else []
            for name in names:
                sc = Scenario(anim=name)
                d = clip_duration(ship, sc)
                frames(ship, sc, [0.0, d / 2, d])
            sc = Scenario(anim=names[0]) if names else Scenario()
            self.headless.images(ship, sc, [0.0], size=(64, 64))
            out = self.dir / "out.glb"
            export_ship(ship, out, force=True)
        finally:
            target.write_bytes(self.originals[rel])


def _ship(p: bytes) -> None:
    if not p:
        return
    _ShipBench.get().run(p[0], p[1:])


#: a glTF payload: the JSON text, this separator, then the binary buffer (the JSON holds no NUL)
GLTF_SEP = b"\0"


class _GltfBench:
    """A private folder to import into, made once per process."""

    _inst = None

    def __init__(self):
        self.dir = Path(tempfile.mkdtemp(prefix="madview-fuzz-gltf-"))
        self.docs: list[tuple[dict, bytes]] | None = None  # the JSON + BIN seeds, parsed

    def edited(self, payload: bytes) -> bytes:
        """JSON edits on a seed scene: byte 0 picks the seed, then each 3 bytes one edit (2 bytes
        pick a JSON path, 1 byte a value: :data:`HOSTILE`, another path's value, or deletion)."""
        import copy

        if self.docs is None:
            self.docs = []
            for s in gltf_seeds():
                if s[1] == 0:
                    js, _, blob = s[2:].partition(GLTF_SEP)
                    self.docs.append((json.loads(js), blob))
        if not payload:
            return b""
        doc0, blob = self.docs[payload[0] % len(self.docs)]
        doc = copy.deepcopy(doc0)
        ops = payload[1:]
        for j in range(0, min(len(ops) - 2, 3 * 8), 3):
            paths = list(_json_paths(doc))
            if not paths:
                break
            where = paths[int.from_bytes(ops[j : j + 2], "little") % len(paths)]
            v = ops[j + 2]
            parent, key = where
            if v < len(HOSTILE):
                parent[key] = copy.deepcopy(HOSTILE[v])
            elif v < 240:
                other_parent, other_key = paths[(v * 7919 + j) % len(paths)]
                parent[key] = copy.deepcopy(other_parent[other_key])
            elif isinstance(parent, dict):
                del parent[key]
        return glb_bytes(json.dumps(doc).encode(), blob)

    @classmethod
    def get(cls) -> _GltfBench:
        if cls._inst is None:
            cls._inst = cls()
        return cls._inst

    def run(self, mode: int, payload: bytes) -> None:
        from madview.importer.build import import_scene

        js, _, blob = payload.partition(GLTF_SEP)
        scene = self.dir / "scene"
        shutil.rmtree(scene, ignore_errors=True)
        scene.mkdir()
        if mode % 4 == 0:  # JSON + BIN, the chunks framed right: the mutations reach the JSON's fields
            src = scene / "s.glb"
            src.write_bytes(glb_bytes(js, blob))
        elif mode % 4 == 3:  # a seed's JSON with hostile values put in
            src = scene / "s.glb"
            src.write_bytes(self.edited(payload))
        elif mode % 4 == 1:  # the payload as a .glb: the chunk framing itself
            src = scene / "s.glb"
            src.write_bytes(payload)
        else:  # a .gltf whose buffers name side files (seeds: 'buffer.bin')
            src = scene / "s.gltf"
            src.write_bytes(js)
            (scene / "buffer.bin").write_bytes(blob)
        import_scene(src, self.dir / "out", force=True)


#: values the JSON edits put in: wrong types, edges of the ranges, glTF words in the wrong place
HOSTILE: list = [
    0, 1, -1, 2, 3, 4, 16, 255, 256, 65535, 65536, 2**31, 2**32, 2**64, 2**100,
    0.5, 1.0, -0.0, 1e12, 1e308, -1e308, float("inf"), float("-inf"), float("nan"),
    "", "x", "\0", "a\0b", "../x.bin", "/dev/zero", "data:,", "data:;base64,AAAA", "C:x", "%2e%2e/x",
    "SCALAR", "VEC2", "VEC3", "VEC4", "MAT4", "LINEAR", "STEP", "CUBICSPLINE", "rotation",
    "translation", "scale", "weights", "BLEND", 5120, 5121, 5123, 5125, 5126, 34962,
    [], [0], [0, 0, 0], [0, 0, 0, 1], [0.0] * 16, [0.0] * 1000, [[0]], ["x"], [None], [2**31],
    {}, {"homeworld": {}}, {"homeworld": {"flags": 2**40, "ambient": [300, 0, 0]}}, None, True, False,
]  # fmt: skip


def _json_paths(doc):
    """(container, key) of every value in ``doc`` below the top level, depth first."""
    todo = [doc]
    while todo:
        obj = todo.pop()
        items = obj.items() if isinstance(obj, dict) else enumerate(obj)
        for k, v in items:
            yield obj, k
            if isinstance(v, dict | list):
                todo.append(v)


def glb_bytes(js: bytes, blob: bytes) -> bytes:
    """A .glb of JSON text ``js`` and BIN chunk ``blob`` (each padded to 4 bytes)."""
    import struct

    js = js + b" " * (-len(js) % 4)
    blob = blob + b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    if blob:
        body += struct.pack("<II", len(blob), 0x004E4942) + blob
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def _gltf(p: bytes) -> None:
    if not p:
        return
    _GltfBench.get().run(p[0], p[1:])


def gltf_seeds() -> list[bytes]:
    """Small valid scenes made by madview's exporter (the demo Kestrel at LOD 1 and the Lantern,
    one clip at 5 keys a second; the Kestrel also posed, with no animation), their images (and in
    two, their meshes) dropped, as JSON + separator + BIN; the Kestrel with its images as a .glb,
    and as a .gltf with a side buffer."""
    import struct

    from madview.export import export_ship
    from madview.ship import load_ship

    def exported(name: str, lod: int, **kw) -> tuple[bytes, dict, bytes]:
        glb = tmp / "seed.glb"
        ship = load_ship(str(SHIPS / "R1" / f"{name}.shp"), lod=lod)
        if "pose" not in kw:
            kw["anims"] = [ship.mad.animations[0].name]
        export_ship(ship, glb, force=True, fps=5.0, **kw)
        raw = glb.read_bytes()
        n = struct.unpack_from("<I", raw, 12)[0]
        return raw, json.loads(raw[20 : 20 + n]), raw[28 + n :]

    def framed(mode: int, doc: dict, blob: bytes) -> bytes:
        return bytes([0, mode]) + json.dumps(doc, separators=(",", ":")).encode() + GLTF_SEP + blob

    out: list[bytes] = []
    tmp = Path(tempfile.mkdtemp(prefix="madview-fuzz-seeds-"))
    try:
        raw, doc, blob = exported("Kestrel", 1)
        out.append(bytes([0, 1]) + raw)
        out.append(framed(0, *_small(json.loads(json.dumps(doc)), blob, meshes=False)))
        doc, blob = _small(doc, blob)
        out.append(framed(0, doc, blob))
        doc["buffers"][0]["uri"] = "buffer.bin"
        out.append(framed(2, doc, blob))
        _, doc, blob = exported("Lantern", 0)
        out.append(framed(0, *_small(doc, blob, meshes=False)))
        _, doc, blob = exported("Kestrel", 1, pose=(None, 0.0))
        out.append(framed(0, *_small(doc, blob)))
        out += [bytes([0, 3, k]) for k in range(4)]  # the JSON edits' seeds: each scene as it is
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _small(doc: dict, blob: bytes, meshes: bool = True) -> tuple[dict, bytes]:
    """The scene without its images (and without its meshes unless ``meshes``), its accessors,
    views and buffer cut down to what is left: a small seed."""
    for m in doc.get("materials", []):
        m.pop("emissiveTexture", None)
        m.get("pbrMetallicRoughness", {}).pop("baseColorTexture", None)
    for k in ("images", "textures", "samplers"):
        doc.pop(k, None)
    if not meshes:
        doc.pop("meshes", None)
        doc.pop("materials", None)
        for nd in doc["nodes"]:
            nd.pop("mesh", None)
    refs = []  # (object, key) of every accessor reference
    for mesh in doc.get("meshes", []):
        for pr in mesh["primitives"]:
            refs += [(pr["attributes"], k) for k in pr["attributes"]]
            refs += [(pr, "indices")] if "indices" in pr else []
    for a in doc.get("animations", []):
        for sm in a["samplers"]:
            refs += [(sm, "input"), (sm, "output")]
    acc_map: dict[int, int] = {}
    accessors = []
    for obj, k in refs:
        if obj[k] not in acc_map:
            acc_map[obj[k]] = len(accessors)
            accessors.append(dict(doc["accessors"][obj[k]]))
        obj[k] = acc_map[obj[k]]
    new_blob = bytearray()
    views = []
    view_map: dict[int, int] = {}
    for a in accessors:
        v = a["bufferView"]
        if v not in view_map:
            bv = dict(doc["bufferViews"][v])
            off = bv.get("byteOffset", 0)
            new_blob += b"\0" * (-len(new_blob) % 4)
            bv["byteOffset"] = len(new_blob)
            new_blob += blob[off : off + bv["byteLength"]]
            view_map[v] = len(views)
            views.append(bv)
        a["bufferView"] = view_map[v]
    doc["accessors"], doc["bufferViews"] = accessors, views
    doc["buffers"] = [{"byteLength": len(new_blob)}]
    return doc, bytes(new_blob)


class _MeshBench:
    """A small ship (.shp, .lod, .mad and a one-texture .geo, the check tests' own factory) in a
    private folder, and one GL context, made once per process: the ``mesh`` target writes the
    payload as its LOD-0 .geo."""

    _inst = None

    def __init__(self):
        from madview.render.headless import Headless
        from tests.check.shipfactory import ShipFactory

        self.dir = Path(tempfile.mkdtemp(prefix="madview-fuzz-mesh-"))
        f = ShipFactory()
        self.shp = f.write(self.dir)
        self.geo = f.paths(self.dir)["geo"]
        self.original = self.geo.read_bytes()
        self.headless = Headless(backend="egl", samples=0)

    @classmethod
    def get(cls) -> _MeshBench:
        if cls._inst is None:
            cls._inst = cls()
        return cls._inst

    def run(self, payload: bytes) -> None:
        """Load (strict, then tolerant as check does), check, pose every clip at three times, build
        the draw data and render one 16x16 frame through ``render_frames``, the CLI's path."""
        import numpy as np

        from madview.model import SceneData
        from madview.qa.check import check_ship
        from madview.render.capture import render_frames
        from madview.scenario import Scenario, clip_duration, frames
        from madview.ship import load_ship

        self.geo.write_bytes(payload)
        try:
            for f in check_ship(str(self.shp)):
                if f.code == "CHECK_INTERNAL":  # check never raises: its safety net is the failure
                    raise AssertionError(f"CHECK_INTERNAL: {f.message}")
            ship = load_ship(str(self.shp))
            names = [a.name for a in ship.mad.animations][:4] if ship.mad is not None else []
            poses = []
            for name in names or [None]:
                sc = Scenario(anim=name)
                d = clip_duration(ship, sc) if name else 0.0
                poses += [fr.pose.world for fr in frames(ship, sc, [0.0, d / 2, d])]
            scene = SceneData.from_ship(ship)
            out = self.dir / "frame.png"
            render_frames(
                scene,
                np.asarray(poses[-1:]),
                out,
                size=(16, 16),
                backend=self.headless.ctx,
                samples=0,
                force=True,
            )
        finally:
            self.geo.write_bytes(self.original)


def _mesh(p: bytes) -> None:
    _MeshBench.get().run(p)


GROUPS = {"readers": READERS, "ship": [("ship", _ship)], "gltf": [("gltf", _gltf)], "mesh": [("mesh", _mesh)]}


def run_one(group: str, data: bytes) -> None:
    """Run one input; MadviewError is an expected outcome, anything else propagates."""
    if not data:
        return
    targets = GROUPS[group]
    _name, fn = targets[data[0] % len(targets)]
    try:
        fn(bytes(data[1:]))
    except MadviewError as e:
        str(e)  # formatting the message must not fail either


def signature(exc: BaseException) -> str:
    """``Type@file:line`` of the innermost frame in madview (or the last frame): one name per bug."""
    tb = traceback.extract_tb(exc.__traceback__)
    where = next(
        (f for f in reversed(tb) if f"{os.sep}madview{os.sep}" in f.filename), tb[-1] if tb else None
    )
    loc = f"{Path(where.filename).name}:{where.lineno}" if where else "?"
    return f"{type(exc).__name__}@{loc}"


def seeds(group: str) -> list[bytes]:
    """Seed inputs: the demo fleet's files (and small hand-made ones) tagged for their target."""
    out: list[bytes] = []
    if group == "gltf":
        return gltf_seeds()
    if group == "ship":
        for i, rel in enumerate(SHIP_FILES):
            out.append(bytes([0, i]) + (SHIPS / rel).read_bytes())
        return out
    if group == "mesh":
        return _mesh_seeds()
    ix = {name: bytes([i]) for i, (name, _f) in enumerate(READERS)}
    for f in sorted(SHIPS.rglob("*")):
        ext = f.suffix.lower().lstrip(".")
        if ext in ix and f.is_file() and (ext != "geo" or "LOD1" in f.parts):
            out.append(ix[ext] + f.read_bytes())
        if ext in ("shp", "lod") and f.is_file():
            out.append(ix["script"] + f.read_bytes())
    out = list(dict.fromkeys(out))  # the fleet shares its textures
    from madview.formats import lzss
    from madview.formats.big import write_archive

    small = (SHIPS / "R1" / "Kestrel.mad").read_bytes()
    enc = lzss.encode(small)
    out.append(ix["lzss"] + len(small).to_bytes(3, "little") + enc)
    files = [
        (f"R1\\{n}", (SHIPS / "R1" / n).read_bytes()) for n in ("Kestrel.shp", "Kestrel.lod", "Kestrel.mad")
    ]
    out.append(ix["big"] + write_archive(files))
    out.append(ix["big"] + write_archive(files, compress=False, sort=False))
    return out


def _mesh_seeds() -> list[bytes]:
    """The factory's .geo, the same cut down (no objects, one object, no triangles) and the demo
    fleet's LOD-1 meshes, tagged for the ``mesh`` target."""
    from madview.formats import geo
    from tests.check.shipfactory import ShipFactory

    full = ShipFactory().build_geo()
    bare = [geo.GeoObject(o.name, o.vertices[:0], o.normals[:0], 0, o.polygons[:0], o.local_matrix,
                          o.parent, o.child, o.sibling) for o in full.objects]  # fmt: skip
    cuts = [
        full,
        geo.GeoFile([], full.materials),
        geo.GeoFile([dataclasses.replace(full.objects[0], child=-1)], full.materials),
        geo.GeoFile(bare, full.materials),
    ]
    out = [b"\0" + geo.write(g) for g in cuts]
    out += [b"\0" + f.read_bytes() for f in sorted(SHIPS.glob("R1/*/Rl0/LOD1/*.geo"))]
    return out
