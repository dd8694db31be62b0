"""Readable and JSON summaries of any of the five file kinds (``madview info``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from madview import datasource, formats
from madview.errors import MadviewError
from madview.formats import geo as geo_fmt
from madview.formats import lif as lif_fmt
from madview.formats import lod as lod_fmt
from madview.formats import mad as mad_fmt
from madview.formats import shp as shp_fmt


def _f(x: float) -> float:
    return float(np.float32(x))


def _findings(fs) -> list[dict]:
    return [f.to_dict() for f in fs]


def mad_info(mad: mad_fmt.MadFile) -> dict:
    anims = []
    for i, a in enumerate(mad.animations):
        anims.append(
            {
                "index": i,
                "name": a.name,
                "start": _f(a.start),
                "end": _f(a.end),
                "duration": _f(a.end - a.start),
                "loop": a.loop,
                "tracks": [t.name for t in mad.tracks if t.animation_bits >> i & 1],
            }
        )
    tracks = []
    for i, t in enumerate(mad.tracks):
        tracks.append(
            {
                "index": i,
                "name": t.name,
                "keys": int(len(t.times)),
                "real_keys": max(int(len(t.times)) - 2, 0),
                "animations": [a.name for j, a in enumerate(mad.animations) if t.animation_bits >> j & 1],
            }
        )
    return {
        "kind": "mad",
        "file": mad.path,
        "fps": _f(mad.fps),
        "length": _f(mad.total_length() if mad.length is None else mad.length),  # as write stores it
        "animations": anims,
        "tracks": tracks,
        "findings": _findings(getattr(mad, "findings", [])),
    }


def geo_info(geo: geo_fmt.GeoFile) -> dict:
    order = geo.preorder()
    depth: dict[int, int] = {}
    objs = []
    for gi in order:
        o = geo.objects[gi]
        depth[gi] = depth.get(o.parent, -1) + 1 if o.parent >= 0 else 0
        objs.append(
            {
                "index": gi,
                "name": o.name,
                "parent": geo.objects[o.parent].name if o.parent >= 0 else None,
                "depth": depth[gi],
                "vertices": int(len(o.vertices)),
                "triangles": int(len(o.polygons)),
                "translation": [_f(v) for v in np.asarray(o.local_matrix)[:3, 3]],
            }
        )
    mats = [
        {
            "index": i,
            "name": m.name,
            "texture": m.texture,
            "diffuse": list(m.diffuse),
            "flags": m.flags,
        }
        for i, m in enumerate(geo.materials)
    ]
    return {
        "kind": "geo",
        "file": geo.path,
        "identifier": geo.identifier,
        "name": geo.name,
        "objects": objs,
        "materials": mats,
        "textures": sorted({m.texture for m in geo.materials if m.texture}),
        "triangles": int(sum(len(o.polygons) for o in geo.objects)),
        "findings": _findings(getattr(geo, "findings", [])),
    }


def lif_info(lif: lif_fmt.LifFile) -> dict:
    return {
        "kind": "lif",
        "file": lif.path,
        "width": lif.width,
        "height": lif.height,
        "flags": lif.flags,
        "format": "rgba" if lif.flags & lif_fmt.FLAG_ALPHA else "paletted",
        "team_base": bool(lif.flags & lif_fmt.FLAG_TEAM0),
        "team_stripe": bool(lif.flags & lif_fmt.FLAG_TEAM1),
        "findings": _findings(getattr(lif, "findings", [])),
    }


#: where ``info`` marks a switch value the .lod does not set (PLAYBACK.md §7)
UNSET = "unset: the game uses what the previous .lod left, 0 if none"


def lod_info(lod: lod_fmt.LodFile) -> dict:
    """Each level with its switch values as the file writes them (squared distances over the
    scale; None: not set) and as distances at the game's default scale: ``out`` = √(bOff·s),
    beyond which the next level shows, and ``in`` = √(bOn·s), inside which this level comes back
    (None where the value is unset: that depends on the .lod read before)."""
    from madview import lod as lod_model

    table = lod_model.Table.of(lod)
    s = lod_model.DEFAULT_SCALE
    levels = []
    for lv, tl in zip(lod.levels, table.levels, strict=True):
        levels.append(
            {
                "index": lv.index,
                "type": lv.type,
                "mesh": lv.mesh_file,
                "bOn": lv.b_on,
                "bOff": lv.b_off,
                "mOn": lv.m_on,
                "mOff": lv.m_off,
                "scale": s,
                "in": table.in_distance(tl.index, s) if tl.b_on_set else None,
                "out": table.out_distance(tl.index, s) if tl.b_off_set else None,
                "unset": [k for k, v in (("bOn", lv.b_on), ("bOff", lv.b_off)) if v is None],
            }
        )
    return {
        "kind": "lod",
        "file": lod.path,
        "levels": levels,
        "unset_means": UNSET,
        "base_scalar": lod.base_scalar,
        "stripe_scalar": lod.stripe_scalar,
        "findings": _findings(lod.findings),
    }


def shp_info(shp: shp_fmt.ShpFile) -> dict:
    si = shp.start_info
    return {
        "kind": "shp",
        "file": shp.path,
        "lod_file": shp.lod_file,
        "bind_animations": shp.bind_animations,
        "start_info": None
        if si is None
        else {
            "placed": si.placed,
            "placed_name": si.placed_name,
            "built": si.built,
            "built_name": si.built_name,
        },
        "animations": {
            kind: {
                "key": g.key,
                "line": g.line,
                "groups": g.groups,
                "effective": g.effective,
                # what the game uses, by name (the door has open and close only)
                **dict(zip(("open", "close", "damaged_open", "damaged_close"), g.effective, strict=False)),
            }
            for kind, g in shp.anims.items()
        },
        "gun_threshold": shp.gun_threshold,
        "wing_threshold": shp.wing_threshold,
        "findings": _findings(shp.findings),
    }


#: info's summary of each file kind (a format module's own ``summary(obj)`` wins)
SUMMARIES: dict[str, Callable[..., dict]] = {
    "mad": mad_info,
    "geo": geo_info,
    "lif": lif_info,
    "lod": lod_info,
    "shp": shp_info,
}


def info(arg: str, data=None) -> dict:
    search, rel = datasource.parse_ship_arg(str(arg), list(data or []))
    fmt = formats.format_of(rel)
    summarise = None if fmt is None else getattr(fmt.module(), "summary", None) or SUMMARIES.get(fmt.kind)
    if fmt is None or summarise is None:
        known = " ".join(e for e in formats.extensions() if formats.FORMATS[e].kind in SUMMARIES)
        ext = formats.extension(rel)
        raise MadviewError(f"{arg}: madview info reads {known} (got {ext or 'no extension'!r})")
    res = search.require(rel, "file")
    d = _strict(summarise(fmt.read(res)))
    d["file"] = res.display
    return d


def _strict(x):
    """The summary with every non-finite number (a ``baseScalar`` of 1e99 reads as inf in a C
    float, a ``framesPerSecond`` of NaN) as None, so ``--json`` output is strict JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_strict(v) for v in x]
    return x


#: deeper objects are indented like this depth and labelled with their own (output stays linear)
MAX_INDENT = 16


def _f4(x, width: int = 0) -> str:
    return format("nan", f">{width}") if x is None else format(x, f"{width}.4f")


def _g(x) -> str:
    return "not a finite number" if x is None else format(x, "g")


def _indent(depth: int) -> str:
    if depth <= MAX_INDENT:
        return "  " * depth
    return "  " * MAX_INDENT + f"[depth {depth}] "


def _switches(lv: dict, last: bool) -> str:
    """A level's two switch values beside the distances they give at the default scale."""
    n = lv["index"]

    def one(key: str, dist: str, what: str, then: str = "") -> str:
        name = f"{key}{n}"
        if key in lv["unset"]:
            return f"{name} unset"
        d = lv[dist]
        shown = "not a finite number" if d is None else f"{d:.4g}"
        return f"{name} {_g(lv[key])}: {what} √({name} · {lv['scale']:g}) = {shown}{then}"

    if last:
        off = one("bOff", "out", "the last level; beyond", " the game never steps back in")
        on = f"bOn{n} {'unset' if 'bOn' in lv['unset'] else _g(lv['bOn'])}: not used (no level after it)"
    else:
        off = one("bOff", "out", f"LOD {n + 1} beyond")
        on = one("bOn", "in", f"LOD {n} again inside")
    return f"{off}; {on}"


#: the .shp groups of one kind, as info labels them (the door has the first two only)
GROUP_LABELS = ("open", "close", "damaged open", "damaged close")


def _groups(g: dict) -> str:
    parts = []
    for label, names in zip(GROUP_LABELS, g["effective"]):
        parts.append(f"{label}: {', '.join(names) if names else '-'}")
    return "; ".join(parts)


def format_text(d: dict) -> str:
    out = [f"{d['file']}  ({d['kind']})"]
    k = d["kind"]
    if k == "mad":
        out.append(f"  {len(d['animations'])} animations, {len(d['tracks'])} tracks, {_g(d['fps'])} fps")
        out.append("  animations:")
        for a in d["animations"]:
            out.append(
                f"    [{a['index']}] {a['name']:<24} {_f4(a['start'], 8)} .. {_f4(a['end'], 8)}  "
                f"({_f4(a['duration'])} s){'  loop' if a['loop'] else ''}  tracks: {', '.join(a['tracks']) or '-'}"
            )
        out.append("  tracks:")
        for t in d["tracks"]:
            out.append(
                f"    [{t['index']}] {t['name']:<24} {t['keys']:5d} keys  in: {', '.join(t['animations']) or '-'}"
            )
    elif k == "geo":
        out.append(f"  {d['identifier']}  {len(d['objects'])} objects, {d['triangles']} triangles")
        for o in d["objects"]:
            out.append(
                f"    {_indent(o['depth'])}{o['name']}  ({o['vertices']} verts, {o['triangles']} tris)"
            )
        out.append(f"  {len(d['materials'])} materials:")
        for m in d["materials"]:
            out.append(
                f"    [{m['index']}] {m['name'] or '-'}  texture {m['texture'] or '-'}  flags {m['flags']:#x}"
            )
    elif k == "lif":
        out.append(
            f"  {d['width']}x{d['height']} {d['format']}  team base {'yes' if d['team_base'] else 'no'}, "
            f"stripe {'yes' if d['team_stripe'] else 'no'}"
        )
    elif k == "lod":
        for lv in d["levels"]:
            out.append(f"  level {lv['index']}: {lv['type']}  {lv['mesh'] or ''}".rstrip())
            out.append("    " + _switches(lv, lv is d["levels"][-1]))
        if any(lv["unset"] for lv in d["levels"]):
            out.append(f"  (unset: {UNSET.removeprefix('unset: ')})")
        out.append(f"  baseScalar {_g(d['base_scalar'])}  stripeScalar {_g(d['stripe_scalar'])}")
    elif k == "shp":
        out.append(f"  LODFile {d['lod_file']}  BindAnimations {'yes' if d['bind_animations'] else 'no'}")
        si = d["start_info"]
        if si:
            out.append(
                f"  MadStartInfo placed={int(si['placed'])} {si['placed_name']}  built={int(si['built'])} {si['built_name']}"
            )
        for g in d["animations"].values():
            out.append(f"  {g['key']} (line {g['line']}): {_groups(g)}")
        out.append(f"  gun threshold {_g(d['gun_threshold'])}  wing threshold {_g(d['wing_threshold'])}")
    fs = d.get("findings") or []
    if fs:
        out.append(f"  findings ({len(fs)}):")
        for f in fs:
            loc = f" line {f['line']}" if f.get("line") else ""
            out.append(f"    {f['severity']} {f['code']}{loc}: {f['message']}")
    return "\n".join(out)
