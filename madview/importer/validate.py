"""Check a glTF 2.0 document's JSON before anything is read or built from it.

One table (:data:`SCHEMA`) says what every field madview reads must be: its JSON type, its range,
the list an index points into, a vector's length. One more table (:data:`USES`) says which
accessor types and component types each use takes (positions, normals, UVs, indices, key times,
translations, rotations, scales); :func:`validate` then checks the counts that must agree
(a primitive's attributes, a sampler's input and output) and that every accessor and buffer view
lies inside the bytes it names. The first problem is a one-line :class:`FormatError` that names
the JSON path, e.g. ``materials[0].extras.homeworld.specular[0]: 5126 is not 0..255``.

What this does not see, :mod:`madview.importer.gltfread` checks as it decodes: the values inside
the buffers (index values, key times, NaNs) and whether a buffer holds the bytes it declares.
Fields madview does not read (cameras, skins' contents, extensions, unknown ``extras``) are not
checked. glTF's own rules are the reference: the glTF 2.0 specification, sections 3.6 to 3.12 and
its JSON schema.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from madview.errors import FormatError

#: accessor componentType -> bytes per component
COMPONENT_SIZE = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
#: accessor type -> components per element
TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: elements an accessor without a bufferView (all zeros) may hold: the zeros are made in memory
MAX_ZERO_ELEMENTS = 1 << 24
U32 = (1 << 32) - 1


class Invalid(Exception):
    """A problem at a JSON path (internal: :func:`validate` turns it into a FormatError)."""

    def __init__(self, path: str, message: str):
        super().__init__(f"{path}: {message}")
        self.path = path
        self.message = message


def show(v: Any) -> str:
    """A JSON value, short: numbers as written, strings quoted (cut), lists and objects by size."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v) if abs(v) < 10**15 else f"{float(v):.6g}"
    if isinstance(v, float):
        return repr(v)  # the shortest text that reads back: 0.5, 1e+12, inf, nan
    if isinstance(v, str):
        return repr(v if len(v) <= 40 else v[:40] + "...")
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


# ---------------------------------------------------------------------------- field types


class Spec:
    """A field's rule: ``check(value, path, doc)`` raises :class:`Invalid` or returns None."""

    def check(self, v: Any, path: str, doc: dict) -> None:
        raise NotImplementedError


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


@dataclass(frozen=True)
class Int(Spec):
    """A JSON integer in lo..hi (a float, even 1.0, is not one: glTF's indices and counts are integers)."""

    lo: int = 0
    hi: int = U32

    def check(self, v, path, doc):
        if not _is_int(v):
            raise Invalid(path, f"{show(v)} is not an integer")
        if not self.lo <= v <= self.hi:
            raise Invalid(path, f"{show(v)} is not {self.lo}..{self.hi}")


@dataclass(frozen=True)
class Ref(Spec):
    """An index into the document's top-level list ``into`` (nodes, accessors...)."""

    into: str

    def check(self, v, path, doc):
        into = doc.get(self.into)
        n = len(into) if isinstance(into, list) else 0  # the lists' own types: checked first
        if not _is_int(v):
            raise Invalid(path, f"{show(v)} is not an index into {self.into}")
        if not 0 <= v < n:
            raise Invalid(path, f"{show(v)} is not an index into {self.into} (it has {n})")


@dataclass(frozen=True)
class Num(Spec):
    """A finite JSON number in lo..hi."""

    lo: float = -math.inf
    hi: float = math.inf

    def check(self, v, path, doc):
        if not _is_num(v):
            raise Invalid(path, f"{show(v)} is not a number")
        try:
            ok = math.isfinite(v)
        except OverflowError:  # an integer too large for a float
            ok = False
        if not ok:
            raise Invalid(path, f"{show(v)} is not a finite number")
        if not self.lo <= v <= self.hi:
            raise Invalid(path, f"{show(v)} is not {self.lo:g}..{self.hi:g}")


@dataclass(frozen=True)
class Str(Spec):
    """A JSON string without NUL (names become C strings in the game's files)."""

    def check(self, v, path, doc):
        if not isinstance(v, str):
            raise Invalid(path, f"{show(v)} is not a string")
        if "\0" in v:
            raise Invalid(path, f"{show(v)} holds a NUL character")


@dataclass(frozen=True)
class Bool(Spec):
    def check(self, v, path, doc):
        if not isinstance(v, bool):
            raise Invalid(path, f"{show(v)} is not true or false")


@dataclass(frozen=True)
class OneOf(Spec):
    """One of a few JSON values (strings or integers)."""

    values: tuple

    def check(self, v, path, doc):
        if isinstance(v, bool) or v not in self.values or type(v) is float:
            raise Invalid(path, f"{show(v)} is not one of {', '.join(show(x) for x in self.values)}")


@dataclass(frozen=True)
class List(Spec):
    """A JSON array of ``item``; ``sizes``: the lengths allowed (None: any), ``min``: the fewest."""

    item: Spec
    sizes: tuple[int, ...] | None = None
    min: int = 0

    def check(self, v, path, doc):
        if not isinstance(v, list):
            raise Invalid(path, f"{show(v)} is not a list")
        if self.sizes is not None and len(v) not in self.sizes:
            want = " or ".join(str(s) for s in self.sizes)
            raise Invalid(path, f"has {len(v)} elements, expected {want}")
        if len(v) < self.min:
            raise Invalid(path, f"has {len(v)} elements, expected at least {self.min}")
        for i, x in enumerate(v):
            self.item.check(x, f"{path}[{i}]", doc)


@dataclass(frozen=True)
class Obj(Spec):
    """A JSON object; ``fields``: the keys madview reads and their rules (others are not looked at);
    ``each``: a rule for every value (a primitive's attributes); ``loose``: a value that is not an
    object is ignored rather than refused (``extras``, which glTF lets be anything)."""

    fields: dict[str, Spec]
    required: tuple[str, ...] = ()
    each: Spec | None = None
    loose: bool = False

    def check(self, v, path, doc):
        if not isinstance(v, dict):
            if self.loose:
                return
            raise Invalid(path, f"{show(v)} is not an object")
        for k in self.required:
            if v.get(k) is None:
                raise Invalid(path, f"has no {k!r}")
        for k, spec in self.fields.items():
            x = v.get(k)
            if x is not None:
                spec.check(x, f"{path}.{k}", doc)
        if self.each is not None:
            for k, x in v.items():
                self.each.check(x, f"{path}.{k}", doc)


# ---------------------------------------------------------------------------- the table

_COLOUR255 = List(Int(0, 255), sizes=(3, 4))

#: ``extras.homeworld`` keys that import reads (madview's export writes them; other keys are
#: not looked at): a scene's, a material's, an animation's
HOMEWORLD_SCENE = Obj({"ship": Str()}, loose=True)
HOMEWORLD_MATERIAL = Obj(
    {"flags": Int(0, 0xFFFF), "ambient": _COLOUR255, "diffuse": _COLOUR255, "specular": _COLOUR255},
    loose=True,
)
HOMEWORLD_ANIMATION = Obj({"loop": Bool()}, loose=True)


def _extras(homeworld: Obj) -> Obj:
    return Obj({"homeworld": homeworld}, loose=True)


_ASSET = Obj({"version": Str(), "minVersion": Str(), "generator": Str()}, required=("version",))
_TEXINFO = Obj({"index": Ref("textures"), "texCoord": Int(0, 255)}, required=("index",))

SCHEMA = Obj(
    {
        "asset": _ASSET,
        "scene": Ref("scenes"),
        "scenes": List(Obj({"name": Str(), "nodes": List(Ref("nodes"))})),
        "nodes": List(
            Obj(
                {
                    "name": Str(),
                    "children": List(Ref("nodes")),
                    "mesh": Ref("meshes"),
                    "skin": Ref("skins"),
                    "matrix": List(Num(), sizes=(16,)),
                    "translation": List(Num(), sizes=(3,)),
                    # a unit quaternion's components (rounding above 1 allowed: it is normalized)
                    "rotation": List(Num(-1.0 - 1e-6, 1.0 + 1e-6), sizes=(4,)),
                    "scale": List(Num(), sizes=(3,)),
                    "extras": Obj({}, loose=True),
                }
            )
        ),
        "meshes": List(
            Obj(
                {
                    "name": Str(),
                    "primitives": List(
                        Obj(
                            {
                                "attributes": Obj({}, each=Ref("accessors")),
                                "indices": Ref("accessors"),
                                "material": Ref("materials"),
                                "mode": Int(0, 6),
                            },
                            required=("attributes",),
                        ),
                        min=1,
                    ),
                },
                required=("primitives",),
            )
        ),
        "materials": List(
            Obj(
                {
                    "name": Str(),
                    "pbrMetallicRoughness": Obj(
                        {
                            "baseColorFactor": List(Num(0.0, 1.0), sizes=(4,)),
                            "baseColorTexture": _TEXINFO,
                        }
                    ),
                    "emissiveFactor": List(Num(0.0, 1.0), sizes=(3,)),
                    "emissiveTexture": _TEXINFO,
                    "alphaMode": OneOf(("OPAQUE", "MASK", "BLEND")),
                    "doubleSided": Bool(),
                    "extras": _extras(HOMEWORLD_MATERIAL),
                }
            )
        ),
        "textures": List(Obj({"source": Ref("images"), "sampler": Ref("samplers")})),
        "images": List(
            Obj({"name": Str(), "uri": Str(), "mimeType": Str(), "bufferView": Ref("bufferViews")})
        ),
        "samplers": List(Obj({})),
        "skins": List(Obj({})),
        "accessors": List(
            Obj(
                {
                    "bufferView": Ref("bufferViews"),
                    "byteOffset": Int(0, U32),
                    "componentType": OneOf(tuple(COMPONENT_SIZE)),
                    "normalized": Bool(),
                    "count": Int(1, U32),
                    "type": OneOf(tuple(TYPE_WIDTH)),
                    "name": Str(),
                },
                required=("componentType", "count", "type"),
            )
        ),
        "bufferViews": List(
            Obj(
                {
                    "buffer": Ref("buffers"),
                    "byteOffset": Int(0, U32),
                    "byteLength": Int(1, U32),
                    "byteStride": Int(4, 252),
                    "target": OneOf((34962, 34963)),
                },
                required=("buffer", "byteLength"),
            )
        ),
        "buffers": List(Obj({"uri": Str(), "byteLength": Int(1, U32)}, required=("byteLength",))),
        "animations": List(
            Obj(
                {
                    "name": Str(),
                    "channels": List(
                        Obj(
                            {
                                "sampler": Int(0, U32),
                                "target": Obj(
                                    {
                                        "node": Ref("nodes"),
                                        "path": OneOf(("translation", "rotation", "scale", "weights")),
                                    },
                                    required=("path",),
                                ),
                            },
                            required=("sampler", "target"),
                        )
                    ),
                    "samplers": List(
                        Obj(
                            {
                                "input": Ref("accessors"),
                                "output": Ref("accessors"),
                                "interpolation": OneOf(("LINEAR", "STEP", "CUBICSPLINE")),
                            },
                            required=("input", "output"),
                        )
                    ),
                    "extras": _extras(HOMEWORLD_ANIMATION),
                },
                required=("channels", "samplers"),
            )
        ),
        "extras": _extras(HOMEWORLD_SCENE),
    },
    required=("asset",),
)

#: what each use of an accessor takes: (its types, its component types as (componentType,
#: normalized) pairs; None: either)
_FLOAT = ((5126, False),)
_NORM8_16 = ((5121, True), (5123, True))
USES: dict[str, tuple[tuple[str, ...], tuple[tuple[int, bool | None], ...]]] = {
    "POSITION": (("VEC3",), _FLOAT),
    "NORMAL": (("VEC3",), _FLOAT),
    "TEXCOORD_0": (("VEC2",), _FLOAT + _NORM8_16),
    "indices": (("SCALAR",), ((5121, False), (5123, False), (5125, False))),
    "input": (("SCALAR",), _FLOAT),
    "translation": (("VEC3",), _FLOAT),
    "scale": (("VEC3",), _FLOAT),
    "rotation": (("VEC4",), _FLOAT + ((5120, True), (5121, True), (5122, True), (5123, True))),
}


# ---------------------------------------------------------------------------- the checks

_ATTRIBUTES = ("POSITION", "NORMAL", "TEXCOORD_0")  # the primitive attributes madview reads


def _check_use(doc: dict, i: int, use: str, path: str, by: str = "") -> None:
    """Accessor ``i``, named at ``path``, against :data:`USES` [``use``] (``by``: who uses it)."""
    a = doc["accessors"][i]
    types, comps = USES[use]
    user = f"{use} ({by})" if by else use
    if a["type"] not in types:
        raise Invalid(path, f"accessors[{i}] is {a['type']}; {user} takes {' or '.join(types)}")
    pair = (a["componentType"], bool(a.get("normalized") or False))
    if pair not in comps:
        names = ", ".join(f"{c}{' normalized' if n else ''}" for c, n in comps)
        got = f"{pair[0]}{' normalized' if pair[1] else ''}"
        raise Invalid(path, f"accessors[{i}] has componentType {got}; {user} takes {names}")


def _count(doc: dict, i: int) -> int:
    return int(doc["accessors"][i]["count"])


def _uses(doc: dict) -> None:
    """Every accessor against its uses (:data:`USES`), and the counts that must agree: a
    primitive's attributes, a sampler's input and output."""
    for mi, mesh in enumerate(doc.get("meshes") or []):
        for pi, pr in enumerate(mesh["primitives"]):
            base = f"meshes[{mi}].primitives[{pi}]"
            named = [(k, pr["attributes"][k]) for k in _ATTRIBUTES if pr["attributes"].get(k) is not None]
            for k, i in named:
                _check_use(doc, i, k, f"{base}.attributes.{k}")
            if pr.get("indices") is not None:
                _check_use(doc, pr["indices"], "indices", f"{base}.indices")
            for k, i in named[1:]:
                k0, i0 = named[0]
                if _count(doc, i) != _count(doc, i0):
                    raise Invalid(
                        f"{base}.attributes.{k}",
                        f"accessors[{i}] has {_count(doc, i)} elements, but {k0} has {_count(doc, i0)}",
                    )
    for ai, anim in enumerate(doc.get("animations") or []):
        samplers = anim["samplers"]
        for ci, ch in enumerate(anim["channels"]):
            cpath = f"animations[{ai}].channels[{ci}]"
            si = ch["sampler"]
            if si >= len(samplers):
                raise Invalid(
                    f"{cpath}.sampler",
                    f"{si} is not an index into animations[{ai}].samplers (it has {len(samplers)})",
                )
            path = ch["target"]["path"]
            if path == "weights":  # not read (morph targets)
                continue
            s = samplers[si]
            spath = f"animations[{ai}].samplers[{si}]"
            _check_use(doc, s["input"], "input", f"{spath}.input")
            _check_use(doc, s["output"], path, f"{spath}.output", by=cpath)
            per = 3 if s.get("interpolation") == "CUBICSPLINE" else 1
            n_in, n_out = _count(doc, s["input"]), _count(doc, s["output"])
            if n_out != per * n_in:
                what = "3 (CUBICSPLINE: in-tangent, value, out-tangent)" if per == 3 else "1"
                raise Invalid(
                    f"{spath}.output",
                    f"accessors[{s['output']}] has {n_out} elements for {n_in} key times; "
                    f"expected {what} per key",
                )


def _bytes(doc: dict, glb_bin: bytes | None) -> None:
    """Buffers, views and accessors lie inside the bytes they name (as declared: the buffers'
    own bytes are read, and checked against byteLength, when they are decoded)."""
    buffers = doc.get("buffers") or []
    for bi, b in enumerate(buffers):
        if b.get("uri") is None:
            if glb_bin is None:
                raise Invalid(f"buffers[{bi}]", "has no uri, and the file is not a .glb with a BIN chunk")
            if b["byteLength"] > len(glb_bin):
                raise Invalid(
                    f"buffers[{bi}].byteLength",
                    f"{b['byteLength']} is more than the .glb's BIN chunk holds ({len(glb_bin)} bytes)",
                )
    views = doc.get("bufferViews") or []
    for vi, v in enumerate(views):
        end = (v.get("byteOffset") or 0) + v["byteLength"]
        have = buffers[v["buffer"]]["byteLength"]
        if end > have:
            raise Invalid(
                f"bufferViews[{vi}]",
                f"ends at byte {end}, past the end of buffers[{v['buffer']}] ({have} bytes)",
            )
    for ai, a in enumerate(doc.get("accessors") or []):
        if a.get("sparse") is not None:
            raise Invalid(f"accessors[{ai}].sparse", "sparse accessors are not supported")
        width = TYPE_WIDTH[a["type"]]
        elem = COMPONENT_SIZE[a["componentType"]] * width
        n = a["count"]
        if a.get("bufferView") is None:
            if n * width > MAX_ZERO_ELEMENTS:
                raise Invalid(
                    f"accessors[{ai}].count",
                    f"{n} {a['type']} elements without a bufferView: more than {MAX_ZERO_ELEMENTS:,} zeros",
                )
            continue
        v = views[a["bufferView"]]
        stride = v.get("byteStride") or elem
        if stride < elem:
            raise Invalid(
                f"bufferViews[{a['bufferView']}].byteStride",
                f"{stride} is less than accessors[{ai}]'s element size ({elem} bytes)",
            )
        end = (a.get("byteOffset") or 0) + stride * (n - 1) + elem
        if end > v["byteLength"]:
            raise Invalid(
                f"accessors[{ai}]",
                f"{n} elements of {elem} bytes (stride {stride}) end at byte {end}, past the end of "
                f"bufferViews[{a['bufferView']}] ({v['byteLength']} bytes)",
            )


def _graph(doc: dict) -> None:
    """Every node has at most one parent and is not its own child."""
    parent: dict[int, int] = {}
    for i, nd in enumerate(doc.get("nodes") or []):
        for k, c in enumerate(nd.get("children") or []):
            if c == i:
                raise Invalid(f"nodes[{i}].children[{k}]", f"{c} is the node itself")
            if c in parent:
                raise Invalid(f"nodes[{i}].children[{k}]", f"{c} is already a child of nodes[{parent[c]}]")
            parent[c] = i


def validate(doc: Any, path: Path | str, glb_bin: bytes | None = None) -> None:
    """Check ``doc`` (the parsed JSON of ``path``; ``glb_bin``: a .glb's BIN chunk) against the
    table and the uses; the first problem is a :class:`FormatError` naming its JSON path."""
    try:
        if not isinstance(doc, dict):
            raise Invalid("", f"{show(doc)} is not an object: not a glTF 2.0 file")
        if doc.get("asset") is None:
            raise Invalid("", "has no 'asset': not a glTF 2.0 file")
        _ASSET.check(doc["asset"], "asset", doc)
        ver = doc["asset"]["version"]
        if ver.split(".")[0] != "2":  # glTF 1.0 is another format: say so before its fields do
            raise Invalid("asset.version", f"{show(ver)}: expected 2.0 (only glTF 2.0 is read)")
        for k, spec in SCHEMA.fields.items():  # the lists indices point into, before any index
            if isinstance(spec, List) and doc.get(k) is not None and not isinstance(doc[k], list):
                raise Invalid(k, f"{show(doc[k])} is not a list")
        SCHEMA.check(doc, "", doc)
        _uses(doc)
        _bytes(doc, glb_bin)
        _graph(doc)
    except Invalid as e:
        where = e.path.lstrip(".") or "the document"
        raise FormatError(str(path), None, f"{where}:", e.message) from None
