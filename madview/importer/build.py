"""``madview import``: a glTF scene becomes a ship in the game's layout.

Written under the output folder (the data root, the folder that holds the race folder)::

    R1/SHIP.shp   LODFile, BindAnimations and the Mad*Anims groups
    R1/SHIP.lod   one Mesh level
    R1/SHIP.mad   one animation per glTF animation on one timeline (when there are animations)
    R1/SHIP/Rl0/LOD0/SHIP.geo   hierarchy, rest matrices, normals, UVs, materials
    R1/SHIP/Rl0/LOD0/TEXTURE.lif   one per glTF image a material uses

Choices (docs/authoring.md says them to users):

* **Frames.** A scene that madview exported (one root node turned 90 degrees about z, no mesh)
  is already in the game's frame below that root: the root is dropped. Any other scene is in
  glTF's frame (+Y up, +Z forward); every node matrix is conjugated and every vertex turned by
  the one rotation glTF -> game (x up, y right, z forward), so names, hierarchy and numbers stay.
* **Timeline.** Clips in the glTF's order, the first at frame 0, each next one starting one frame
  after the previous ends (Relic's one stationary frame); a clip lasts round(duration x fps) frames.
* **Rest = open.** Gun/Dock/Special objects moved by the kind's first open clip take its end pose
  as their rest matrix (the door: its open clip's start), as Relic's ships do; a difference to
  the glTF's rest is reported.
* **Team colours.** A material whose name holds ``[base]``, ``[stripe]`` or ``[base stripe]``
  (the tag is dropped from the name) takes that team colour; its mask is an image named
  ``<texture>_base`` / ``<texture>_stripe`` (in the glTF, or a PNG beside it; red channel =
  influence), else the whole texture. GEO flags in a material's ``extras.homeworld`` (madview's
  own export) are kept, their team bits only with a tag or mask.
* **Kinds.** Clip names ``<Part>_<Open|Close>[_Damaged]`` (Part: Gun/Guns -> MadGunAnims,
  Wings/Wing/Dock -> MadDockAnims, Door/Doors/Hangar -> MadMothershipDockingAnims, anything else
  -> MadSpecialCaseAnims); ``--kinds FILE`` maps others (lines ``CLIP KIND ROLE``).
"""

from __future__ import annotations

import json
import math
import re
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import FormatError, MadviewError, UsageError
from madview.formats.shp import KIND_KEYS
from madview.importer import gltfread
from madview.importer.fit import (
    ClipSpan,
    Fitter,
    TrackFit,
    TrackTarget,
    matrices_to_channels,
    rotation_error_deg,
)

#: glTF frame -> game frame (the inverse of export.gltf.GAME_TO_GLTF: game x = glTF y, game y = -glTF x)
GLTF_TO_GAME = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
ROOT_ROTATION = np.array([0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)])

ROLES = ("open", "close", "damaged-open", "damaged-close")
_PART_KIND = {
    "gun": "gun",
    "guns": "gun",
    "wings": "dock",
    "wing": "dock",
    "dock": "dock",
    "door": "door",
    "doors": "door",
    "hangar": "door",
    "hangardoor": "door",
}
DEFAULT_TOLERANCE = (0.01, 0.1)  # units, degrees
MAX_VERTICES = 65535


@dataclass
class ImportResult:
    ship: str
    race: str
    out_dir: Path
    files: list[Path]
    clips: list[ClipSpan]
    fits: list[TrackFit]
    kinds: dict[str, list[list[str]]]
    objects: int
    triangles: int
    textures: int
    tolerance: tuple[float, float]
    warnings: list[str] = field(default_factory=list)

    @property
    def shp(self) -> Path:
        return self.out_dir / self.race / f"{self.ship}.shp"

    def to_dict(self) -> dict:
        return {
            "ship": self.ship,
            "race": self.race,
            "shp": str(self.shp),
            "files": [str(p) for p in self.files],
            "objects": self.objects,
            "triangles": self.triangles,
            "textures": self.textures,
            "tolerance": {"units": self.tolerance[0], "degrees": self.tolerance[1]},
            "animations": [
                {"name": c.name, "start_frame": c.start, "end_frame": c.end, "loop": bool(c.flags & 1)}
                for c in self.clips
            ],
            "kinds": {KIND_KEYS[k]: g for k, g in self.kinds.items()},
            "tracks": [f.to_dict() for f in self.fits],
            "keys_in": sum(f.keys_in for f in self.fits),
            "keys_out": sum(len(f.frames) for f in self.fits),
            "sampled": sum(f.sampled for f in self.fits),
            "worst_units": max((f.worst_units for f in self.fits), default=0.0),
            "worst_degrees": max((f.worst_degrees for f in self.fits), default=0.0),
            "warnings": list(self.warnings),
        }


def parse_kinds(path) -> dict[str, tuple[str, str]]:
    """``--kinds FILE``: lines ``CLIP KIND ROLE`` (``#``/``;`` comments), KIND gun/dock/special/door
    (or the .shp key), ROLE open/close/damaged-open/damaged-close; ``CLIP none`` leaves a clip out.
    A file starting with ``{`` is JSON: ``{"CLIP": "KIND ROLE"}`` (or ``["KIND", "ROLE"]``, ``"none"``)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise MadviewError(f"{p}: cannot read the --kinds file ({e})") from None
    out: dict[str, tuple[str, str]] = {}
    by_key = {v.lower(): k for k, v in KIND_KEYS.items()}
    lines = text.splitlines()
    if text.lstrip().startswith("{"):  # JSON: {"CLIP": "KIND ROLE" | ["KIND", "ROLE"] | "none"}
        try:
            doc = json.loads(text)
        except ValueError as e:
            raise MadviewError(f"{p}: not valid JSON ({e})") from None
        lines = []
        for clip, v in doc.items():
            v = " ".join(str(x) for x in v) if isinstance(v, list) else str(v)
            lines.append(f"{clip} {v}")
    for ln, raw in enumerate(lines, 1):
        line = re.split(r"[#;]", raw, maxsplit=1)[0].strip()
        if not line:
            continue
        tok = line.replace(",", " ").replace("=", " ").split()
        if len(tok) == 2 and tok[1].lower() == "none":
            out[tok[0].lower()] = ("none", "")
            continue
        if len(tok) != 3:
            raise MadviewError(f"{p}: line {ln}: expected 'CLIP KIND ROLE', got {raw.strip()!r}")
        kind = tok[1].lower()
        kind = by_key.get(kind, "dock" if kind == "wings" else kind)
        role = tok[2].lower().replace("_", "-")
        if kind not in KIND_KEYS:
            raise MadviewError(f"{p}: line {ln}: kind {tok[1]!r}: expected gun, dock, special or door")
        if role not in ROLES or (kind == "door" and role.startswith("damaged")):
            raise MadviewError(
                f"{p}: line {ln}: role {tok[2]!r}: expected "
                f"{'open or close' if kind == 'door' else 'open, close, damaged-open or damaged-close'}"
            )
        out[tok[0].lower()] = (kind, role)
    return out


def kind_of(clip: str) -> tuple[str, str] | None:
    """(kind, role) from a clip name like ``Wings_Open`` or ``Gun_Close_Damaged``; None if it says neither."""
    words = [w.lower() for w in re.split(r"[_\s.-]+", clip) if w]
    if "open" in words:
        role = "open"
    elif "close" in words or "closed" in words:
        role = "close"
    else:
        return None
    damaged = "damaged" in words or "damage" in words
    kind = _PART_KIND.get(words[0], "special") if words else "special"
    if kind == "door":
        if damaged:
            return None
        return kind, role
    return kind, ("damaged-" + role if damaged else role)


# ---------------------------------------------------------------------------- helpers


def _unique(names: list[str], fold=str.lower) -> list[str]:
    seen: set[str] = set()
    out = []
    for n in names:
        cand, k = n, 2
        while fold(cand) in seen:
            cand = f"{n}_{k}"
            k += 1
        seen.add(fold(cand))
        out.append(cand)
    return out


def _latin1(name: str, fallback: str) -> str:
    s = "".join(c if ord(c) < 256 and c.isprintable() else "_" for c in (name or ""))
    return s.strip() or fallback


def _is_madview_root(scene: gltfread.GltfScene) -> bool:
    if len(scene.roots) != 1:
        return False
    r = scene.nodes[scene.roots[0]]
    return (
        r.mesh is None
        and abs(abs(float(np.dot(r.rotation, ROOT_ROTATION))) - 1) < 1e-5
        and np.allclose(r.translation, 0, atol=1e-6)
        and np.allclose(r.scale, 1, atol=1e-6)
        and bool(r.children)
    )


def _pow2(n: int) -> int:
    return 1 << max(0, round(math.log2(max(1, n))))


_TAG = re.compile(r"\s*\[([A-Za-z ]+)\]\s*")


# ---------------------------------------------------------------------------- main


def import_scene(
    src,
    out_dir,
    *,
    name: str | None = None,
    race: str = "R1",
    fps: float = 30.0,
    tolerance: tuple[float, float] = DEFAULT_TOLERANCE,
    kinds=None,
    force: bool = False,
    progress=None,
) -> ImportResult:
    """Import ``src`` (.glb/.gltf) into ``out_dir``; see the module docstring. Refuses to overwrite
    any file unless ``force``; writes nothing when anything fails."""
    from madview.anim.pose import local_matrices
    from madview.formats import geo as geo_fmt
    from madview.formats import lif as lif_fmt
    from madview.formats import mad as mad_fmt

    fps = float(fps)
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise UsageError(f"--fps {fps:g}: expected a rate above 0 and at most 1000")
    tol_u, tol_d = tolerance
    race = race.strip("\\/") or "R1"
    if not re.fullmatch(r"[A-Za-z0-9_]+", race):
        raise UsageError(f"--race {race!r}: expected a folder name like R1 (letters, digits, _)")
    kind_map = parse_kinds(kinds) if kinds else {}
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"-o {str(out_dir)!r}: not a folder")

    scene = gltfread.load(src)
    warnings = list(scene.warnings)
    say = warnings.append
    madview_frame = _is_madview_root(scene)
    C = np.eye(3) if madview_frame else GLTF_TO_GAME
    C4 = np.eye(4)
    C4[:3, :3] = C
    top = list(scene.nodes[scene.roots[0]].children) if madview_frame else list(scene.roots)
    if name is None:
        name = _homeworld(scene.extras).get("ship") or (
            scene.nodes[scene.roots[0]].name if madview_frame else Path(src).stem
        )
    ship = gltfread.safe_name(str(name), "Ship")
    if ship != name:
        say(f"ship name {name!r} written as {ship!r} (game file names: letters, digits, _)")

    # ---- objects in preorder
    order: list[int] = []
    obj_parent: list[int] = []

    # an explicit stack, not recursion: a 20,000-deep chain imports like any other hierarchy
    seen: set[int] = set()
    todo = [(r, -1) for r in reversed(top)]
    while todo:
        n, par = todo.pop()
        if n in seen:  # one parent per node (gltfread checks): a root that is also a child, or listed twice
            say(f"node {n} {scene.nodes[n].name!r} is reached twice from the scene's roots: imported once")
            continue
        seen.add(n)
        me = len(order)
        order.append(n)
        obj_parent.append(par)
        todo.extend((c, me) for c in reversed(scene.nodes[n].children))
    if not order:
        raise MadviewError(f"{src}: the scene has no nodes to import")
    if len(order) > 65535:
        raise MadviewError(f"{src}: {len(order)} nodes; a .geo holds far fewer objects")
    raw = [_latin1(scene.nodes[n].name, f"Object{i}") for i, n in enumerate(order)]
    # Blender's duplicate suffix (a root empty and its mesh both named after the ship): 'Kestrel.001'
    # becomes 'Kestrel' when no other object has that name
    taken = set(raw)
    for i, nm in enumerate(raw):
        dup = re.fullmatch(r"(.+)\.\d{3}", nm)
        if dup and dup.group(1) not in taken:
            taken.add(dup.group(1))
            raw[i] = dup.group(1)
    names = _unique(raw, fold=str)
    for i, n in enumerate(order):
        if names[i] != scene.nodes[n].name:
            say(f"node {scene.nodes[n].name!r} is named {names[i]!r} (names must be unique latin-1 text)")
    obj_of_node = {n: i for i, n in enumerate(order)}
    rest = np.stack([C4 @ scene.nodes[n].matrix @ C4.T for n in order])

    # ---- materials and textures
    used_mats: dict[int | None, int] = {}
    for n in order:
        nd = scene.nodes[n]
        if nd.mesh is not None and 0 <= nd.mesh < len(scene.meshes):
            for pr in scene.meshes[nd.mesh]:
                if pr.triangles.size:
                    used_mats.setdefault(_material(scene, pr), len(used_mats))
    geo_mats, lifs, tex_names = _materials(scene, used_mats, src, say)

    # ---- meshes
    # each glTF mesh is let go once the last node that uses it is built (nothing after this reads
    # the scene's meshes): the glTF's arrays and the .geo objects made of them are not all held at once
    uses = Counter(scene.nodes[n].mesh for n in order)
    objects = []
    n_tris = 0
    for i, n in enumerate(order):
        nd = scene.nodes[n]
        pos_l, nrm_l, uv_l, tri_l, mat_l = [], [], [], [], []
        base = 0
        if nd.mesh is not None and 0 <= nd.mesh < len(scene.meshes):
            prims = scene.meshes[nd.mesh]
            uses[nd.mesh] -= 1
            if not uses[nd.mesh]:
                scene.meshes[nd.mesh] = []
            for pr in prims:
                if not pr.triangles.size:
                    continue
                p = pr.positions @ C.T
                nv = p.shape[0]
                nr = pr.normals @ C.T if pr.normals is not None else _vertex_normals(p, pr.triangles)
                uv = pr.uv if pr.uv is not None else np.zeros((nv, 2))
                pos_l.append(p)
                nrm_l.append(nr)
                uv_l.append(uv)
                tri_l.append(pr.triangles + base)
                mat_l.append(np.full(pr.triangles.shape[0], used_mats[_material(scene, pr)], np.int64))
                base += nv
        objects.append(_geo_object(names[i], pos_l, nrm_l, uv_l, tri_l, mat_l, rest[i], src))
        n_tris += int(objects[-1].polygons.shape[0])
    _link(objects, obj_parent)

    # ---- animations -> clips on one timeline
    clips: list[ClipSpan] = []
    clip_anim = []
    at = 0
    raw_names = []
    for a in scene.animations:
        if not any(c.node in obj_of_node for c in a.channels):
            say(f"animation {a.name!r} moves no imported node: left out")
            continue
        raw_names.append(a)
    clip_names = _unique([gltfread.safe_name(a.name, f"Anim{i}") for i, a in enumerate(raw_names)])
    if len(raw_names) > 32:
        raise MadviewError(f"{src}: {len(raw_names)} animations; a .mad holds at most 32")
    for a, cname in zip(raw_names, clip_names):
        if cname != a.name:
            say(f"animation {a.name!r} is named {cname!r} (.shp lists split names at spaces and commas)")
        dur = max(0.0, a.t1 - a.t0)
        _check_timeline(a, dur, fps, src)
        nf = max(1, int(round(dur * fps)))
        if abs(dur * fps - round(dur * fps)) > 1e-3 and dur > 0:
            say(
                f"animation {cname!r}: {dur:g} s is not a whole number of frames at {fps:g} fps; "
                f"it lasts {nf} frames (its end is sampled at the last frame)"
            )
        flags = 1 if _homeworld(a.extras).get("loop") else 0
        clips.append(ClipSpan(cname, at, at + nf, flags))
        clip_anim.append(a)
        at += nf + 1

    # ---- targets: per animated object, its samples in every clip it takes part in
    targets = _track_targets(scene, clips, clip_anim, obj_of_node, names, C4, fps, say)
    fits: list[TrackFit] = []
    if targets:
        fits = Fitter(clips, targets, fps, tol_u, tol_d).fit()
        for f in fits:
            if not f.within:
                say(
                    f"track {f.name!r}: worst error {f.worst_units:.4g} units / {f.worst_degrees:.4g} degrees "
                    f"exceeds --tolerance {tol_u:g},{tol_d:g} even with a key on every frame"
                )

    # the glTF (its nodes, animations and the samples taken from them) is let go before the files
    # are written, the step that needs the most memory of its own
    del scene, clip_anim, raw_names

    # ---- kinds -> .shp groups
    groups: dict[str, dict[str, list[str]]] = {}
    for c in clips:
        km = kind_map.get(c.name.lower())
        if km is None:
            km = kind_of(c.name)
        if km is None or km[0] == "none":
            if km is None:
                say(
                    f"animation {c.name!r}: no kind in its name (like Wings_Open, Gun_Close_Damaged); "
                    "not listed in the .shp (map it with --kinds)"
                )
            continue
        groups.setdefault(km[0], {r: [] for r in ROLES})[km[1]].append(c.name)
    shp_groups: dict[str, list[list[str]]] = {}
    for kind, g in groups.items():
        roles = ROLES[:2] if kind == "door" else ROLES
        lists = [list(g[r]) for r in roles]
        if kind == "dock":
            for i_open, i_close in ((0, 1), (2, 3)):
                la, lb = lists[i_open], lists[i_close]
                if la and lb and len(la) != len(lb):
                    short, long_ = (la, lb) if len(la) < len(lb) else (lb, la)
                    while len(short) < len(long_):
                        short.append(short[-1])
                    say(
                        "MadDockAnims: the open and close groups are padded to the same count (the game swaps "
                        "the two counts)"
                    )
        shp_groups[kind] = lists

    # ---- rest = open
    fit_of = {f.name: f for f in fits}
    mad = None
    if clips:
        mad = mad_fmt.build(
            [(c.name, c.start, c.end, c.flags) for c in clips],
            [
                {
                    "name": f.name,
                    "frames": f.frames,
                    "values": f.values,
                    "tcb": f.tcb,
                    "animation_bits": f.bits,
                }
                for f in fits
            ],
            fps=fps,
        )
        done: set[str] = set()
        for kind, lists in shp_groups.items():
            if not lists[0]:
                continue
            ci = next(i for i, c in enumerate(clips) if c.name == lists[0][0])
            c = clips[ci]
            frame = c.start if kind == "door" else c.end
            for f in fits:
                if not (f.bits >> ci) & 1 or f.name in done:
                    continue
                k = int(np.flatnonzero(f.frames == frame)[0])
                m = local_matrices(f.values[k]).astype(np.float64)
                o = names.index(f.name)
                old = rest[o]
                du = float(np.linalg.norm(m[:3, 3] - old[:3, 3]))
                r_old = old[:3, :3] / np.maximum(np.linalg.norm(old[:3, :3], axis=0), 1e-30)
                dd = float(rotation_error_deg(m[:3, :3], r_old))
                if du > max(tol_u, 1e-4) or dd > max(tol_d, 1e-3):
                    say(
                        f"object {f.name!r}: rest matrix taken from the {'start' if kind == 'door' else 'end'} "
                        f"of {c.name!r} (the game's rest pose is the open pose); the glTF rest differed by "
                        f"{du:.4g} units / {dd:.4g} degrees"
                    )
                objects[o].local_matrix = m.astype(np.float32)
                done.add(f.name)
        del fit_of

    # ---- files
    geo = geo_fmt.GeoFile(objects, geo_mats, name=ship)
    lod0 = f"{ship}/Rl0/LOD0"
    files: dict[str, bytes] = {
        f"{race}/{ship}.shp": _shp_text(ship, shp_groups, bool(clips)),
        f"{race}/{ship}.lod": _lod_text(ship),
        f"{race}/{lod0}/{ship}.geo": geo_fmt.write(geo),
    }
    if mad is not None:
        files[f"{race}/{ship}.mad"] = mad_fmt.write(mad)
    for tname, lif in lifs.items():
        files[f"{race}/{lod0}/{tname.upper()}.lif"] = lif_fmt.write(lif)
    paths = _write(out_dir, files, force)
    return ImportResult(
        ship,
        race,
        out_dir,
        paths,
        clips,
        fits,
        shp_groups,
        len(objects),
        n_tris,
        len(lifs),
        (tol_u, tol_d),
        warnings,
    )


def _track_targets(
    scene: gltfread.GltfScene,
    clips: list[ClipSpan],
    clip_anim: list[gltfread.GAnimation],
    obj_of_node: dict[int, int],
    names: list[str],
    C4: np.ndarray,
    fps: float,
    say,
) -> list[TrackTarget]:
    """Per animated object, its local matrices sampled at every frame of each clip it takes part
    in (``C4``: glTF frame -> game frame), as the fitter's targets."""
    animated_nodes = sorted(
        {c.node for a in clip_anim for c in a.channels if c.node in obj_of_node}, key=lambda n: obj_of_node[n]
    )
    if not animated_nodes:
        return []
    targets: list[TrackTarget] = []
    seqs = []
    for n in animated_nodes:
        parts = []
        for ci, (c, a) in enumerate(zip(clips, clip_anim)):
            if not any(ch.node == n for ch in a.channels):
                continue
            k = np.arange(c.end - c.start + 1)
            t = a.t0 + np.minimum(k / fps, a.t1 - a.t0)
            local = C4 @ gltfread.sample_local(scene, a, n, t) @ C4.T
            parts.append((ci, c.start + k, local, t, a))
        seqs.append(parts)
    longest = max(sum(p[2].shape[0] for p in parts) for parts in seqs)
    stack = np.zeros((longest, len(seqs), 4, 4))
    for j, parts in enumerate(seqs):
        m = np.concatenate([p[2] for p in parts])
        stack[: m.shape[0], j] = m
        stack[m.shape[0] :, j] = m[-1]
    chans = matrices_to_channels(stack)
    for j, (n, parts) in enumerate(zip(animated_nodes, seqs)):
        o = obj_of_node[n]
        tg = TrackTarget(names[o], [], [], [], [], [])
        at0 = 0
        scale_bad = 0.0
        for ci, frames, local, _t, a in parts:
            cnt = frames.shape[0]
            tg.clips.append(ci)
            tg.frames.append(frames)
            tg.channels.append(chans[at0 : at0 + cnt, j])
            sc = np.linalg.norm(local[:, :3, :3], axis=1)
            scale_bad = max(scale_bad, float(np.abs(sc - 1).max()))
            u, _, vt = np.linalg.svd(local[:, :3, :3])
            tg.rot.append(u @ vt)
            tg.trans.append(local[:, :3, 3])
            kt = set()
            for ch in a.channels:
                if ch.node == n:
                    kt |= set(np.round(ch.times, 6).tolist())
            tg.keys_in += len(kt)
            kf = np.clip(np.round((np.array(sorted(kt)) - a.t0) * fps).astype(np.int64), 0, cnt - 1)
            if len(kf) * 3 <= cnt:  # sparse source keys (not a baked, every-frame export)
                tg.hints |= {int(frames[0] + f) for f in kf}
            at0 += cnt
        if scale_bad > 1e-4:
            say(
                f"object {names[o]!r}: scaled by up to {1 + scale_bad:g} while animated; the game's "
                "animated matrices have no scale, so the scale is dropped"
            )
        targets.append(tg)
    return targets


def _check_timeline(a: gltfread.GAnimation, dur: float, fps: float, src) -> None:
    """A clip's key times must not ask for more frames than a render may show
    (:data:`madview.limits.MAX_FRAMES`), nor its frames x the nodes it moves for more samples than
    an export may hold (:data:`madview.limits.MAX_SAMPLES`): every frame of it is sampled and fitted."""
    from madview import limits

    frames = dur * fps  # float: 1e30 x 30 is a count, not an overflow
    moved = len({c.node for c in a.channels})
    what = f"{src}: animations[{a.index}] {a.name!r}: key times {a.t0:g}..{a.t1:g} s at {fps:g} fps"
    if frames > limits.MAX_FRAMES:
        raise MadviewError(
            f"{what} give {frames:.6g} frames; import takes at most {limits.MAX_FRAMES:,} a clip "
            "(fix the key times, or a lower --fps)"
        )
    if (frames + 1) * moved > limits.MAX_SAMPLES:
        raise MadviewError(
            f"{what} give {frames:.6g} frames for {moved} nodes; import samples at most "
            f"{limits.MAX_SAMPLES:,} frames x nodes a clip (fix the key times, or a lower --fps)"
        )


def _homeworld(extras: dict) -> dict:
    """``extras.homeworld`` (what madview's own export stores), or an empty dict."""
    hw = extras.get("homeworld")
    return hw if isinstance(hw, dict) else {}


def _material(scene: gltfread.GltfScene, pr: gltfread.GPrimitive) -> int | None:
    """The primitive's material index, or None (none, or one the scene lacks: the default)."""
    m = pr.material
    return m if m is not None and 0 <= m < len(scene.materials) else None


def _rgba(value: object, default) -> tuple[int, int, int, int]:
    """An RGB list from ``extras.homeworld`` (madview's export keeps the GEO colours), else
    ``default``, as an opaque 0..255 colour."""
    c = value if isinstance(value, list) and len(value) >= 3 else list(default)
    return int(c[0]), int(c[1]), int(c[2]), 255


def _vertex_normals(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    fn = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    vn = np.zeros_like(p)
    for k in range(3):
        np.add.at(vn, tri[:, k], fn)
    ln = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.where(ln > 1e-30, vn / np.maximum(ln, 1e-30), np.array([1.0, 0.0, 0.0]))


def _geo_object(name, pos_l, nrm_l, uv_l, tri_l, mat_l, rest, src):
    from madview.formats import geo as geo_fmt

    if pos_l:
        pos = np.concatenate(pos_l)
        nrm = np.concatenate(nrm_l)
        uv = np.concatenate(uv_l)
        tri = np.concatenate(tri_l)
        mat = np.concatenate(mat_l)
    else:
        pos = np.zeros((0, 3))
        nrm = np.zeros((0, 3))
        uv = np.zeros((0, 2))
        tri = np.zeros((0, 3), np.int64)
        mat = np.zeros(0, np.int64)
    # GEO vertices carry a position and a normal (UVs live on the polygons): merge equal pairs
    if pos.shape[0]:
        key = np.ascontiguousarray(np.concatenate([pos, nrm], 1).astype(np.float32))
        _, first, inv = np.unique(
            key.view([("", np.float32)] * 6).reshape(-1), return_index=True, return_inverse=True
        )
        o = np.argsort(first)
        rank = np.empty_like(o)
        rank[o] = np.arange(o.size)
        keep = first[o]
        uv_c = uv[tri]  # (m, 3, 2) before remapping
        tri = rank[inv.reshape(-1)][tri]
        pos, nrm = pos[keep], nrm[keep]
    else:
        uv_c = np.zeros((0, 3, 2))
    if pos.shape[0] > MAX_VERTICES:
        raise MadviewError(
            f"{src}: node {name!r} has {pos.shape[0]} distinct vertices; a .geo object holds at "
            f"most {MAX_VERTICES} (split the mesh)"
        )
    nln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(nln > 1e-30, nrm / np.maximum(nln, 1e-30), np.array([1.0, 0.0, 0.0]))
    fn = (
        np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]])
        if tri.size
        else np.zeros((0, 3))
    )
    fl = np.linalg.norm(fn, axis=1, keepdims=True)
    avg = nrm[tri].sum(1) if tri.size else np.zeros((0, 3))
    fn = np.where(
        fl > 1e-30,
        fn / np.maximum(fl, 1e-30),
        avg / np.maximum(np.linalg.norm(avg, axis=1, keepdims=True), 1e-30),
    )
    nf = fn.shape[0]
    verts = np.zeros(pos.shape[0], geo_fmt.VERTEX_DTYPE)
    verts["pos"] = pos
    verts["normal"] = nf + np.arange(pos.shape[0])
    norms = np.zeros(nf + pos.shape[0], geo_fmt.NORMAL_DTYPE)
    norms["n"][:nf] = fn
    norms["n"][nf:] = nrm
    polys = np.zeros(tri.shape[0], geo_fmt.POLYGON_DTYPE)
    polys["face_normal"] = np.arange(nf)
    polys["v"] = tri
    polys["material"] = mat
    polys["uv"] = uv_c
    return geo_fmt.GeoObject(
        name=name,
        vertices=verts,
        normals=norms,
        n_face_normals=nf,
        polygons=polys,
        local_matrix=rest.astype(np.float32),
    )


def _link(objects, parent):
    kids: dict[int, list[int]] = {}
    roots: list[int] = []
    for i, p in enumerate(parent):
        (kids.setdefault(p, []) if p >= 0 else roots).append(i)
    for i, o in enumerate(objects):
        o.parent = parent[i]
        o.i_object = i % 256
        ch = kids.get(i, [])
        o.child = ch[0] if ch else -1
        sib = kids.get(parent[i], []) if parent[i] >= 0 else roots
        k = sib.index(i)
        o.sibling = sib[k + 1] if k + 1 < len(sib) else -1


def _materials(scene, used_mats, src, say):
    """GeoMaterials (in ``used_mats`` order) and LifFiles by texture name."""
    from madview.formats import geo as geo_fmt
    from madview.formats import lif as lif_fmt

    mats = []
    lifs: dict[str, object] = {}
    tex_of_image: dict[tuple, str] = {}
    img_names = {im.name.lower(): i for i, im in enumerate(scene.images)}
    for m, _k in sorted(used_mats.items(), key=lambda kv: kv[1]):
        if m is None:
            mats.append(
                geo_fmt.GeoMaterial(
                    "Default", (64, 64, 64, 255), (200, 200, 200, 255), (64, 64, 64, 255), 1.0, None, 2
                )
            )
            continue
        gm = scene.materials[m]
        tags = set()
        mname = gm.name
        for t in _TAG.findall(mname):
            tags |= {w.lower() for w in t.split()}
        plain = _TAG.sub(" ", mname).strip()
        mname = _latin1(plain, f"material{m}")
        if plain and mname != plain:
            say(f"material {gm.name!r} is named {mname!r} (the game's names are latin-1 text)")
        hw = _homeworld(gm.extras)
        flags = int(hw.get("flags", 2)) & ~(16 | 32) if isinstance(hw.get("flags", 2), int) else 2
        if gm.double_sided:
            flags |= 8
        if max(gm.emissive) > 0 or gm.emissive_image is not None:
            flags |= 64
        diffuse = tuple(int(round(min(1, max(0, c)) * 255)) for c in gm.base_color[:3])
        tex = None
        img_i = gm.image
        if img_i is not None and scene.images[img_i].rgba is not None:
            im = scene.images[img_i]
            masks = {}
            for team in ("base", "stripe"):
                mask = None
                j = img_names.get(f"{im.name}_{team}".lower())
                if j is not None and scene.images[j].rgba is not None:
                    mask = scene.images[j].rgba
                else:
                    side = f"{im.name}_{team}.png"
                    if (Path(src).parent / side).is_file():
                        # only a regular file inside the scene's folder (gltfread's one rule for side files)
                        try:
                            raw = gltfread.read_beside(
                                Path(src), side, gltfread.MAX_IMAGE_BYTES, "team-colour mask"
                            )
                        except FormatError as e:
                            say(str(e))
                        else:
                            mask = gltfread.decode_image(raw, f"team-colour mask {side!r}", Path(src), say)
                if mask is not None or team in tags or (team == "base" and "team" in tags):
                    masks[team] = mask
            key = (img_i, tuple(sorted((k, id(v)) for k, v in masks.items())))
            tex = tex_of_image.get(key)
            if tex is None:
                tex = gltfread.safe_name(im.name, f"TEX{len(lifs)}")
                base_tex, k2 = tex, 2
                while tex.lower() in {t.lower() for t in lifs}:
                    tex = f"{base_tex}_{k2}"
                    k2 += 1
                lifs[tex] = _lif(im.rgba, masks, tex, say)
                tex_of_image[key] = tex
            if "base" in masks:
                flags |= 16
            if "stripe" in masks:
                flags |= 32
        elif img_i is not None:
            say(f"material {gm.name!r}: its texture could not be read; drawn in its colour")
        else:
            if "base" in tags or "team" in tags or "stripe" in tags:
                say(f"material {gm.name!r}: team-colour tags need a texture (the game colours textures)")
        mats.append(
            geo_fmt.GeoMaterial(
                mname,
                _rgba(hw.get("ambient"), [int(c * 0.3) for c in diffuse]),
                _rgba(hw.get("diffuse"), diffuse),
                _rgba(hw.get("specular"), (64, 64, 64)),
                1.0,
                tex,
                flags,
            )
        )
    _ = lif_fmt
    return mats, lifs, list(lifs)


def _lif(rgba: np.ndarray, masks: dict, name: str, say):
    from PIL import Image

    from madview.formats import lif as lif_fmt

    h, w = rgba.shape[:2]
    W, H = min(_pow2(w), 4096), min(_pow2(h), 4096)
    if (W, H) != (w, h):
        say(f"texture {name!r}: {w}x{h} resized to {W}x{H} (the game's textures are powers of two)")
        rgba = np.asarray(Image.fromarray(rgba, "RGBA").resize((W, H), Image.Resampling.LANCZOS), np.uint8)
    flags = lif_fmt.FLAG_ALPHA
    team = {}
    for k, (team_name, flag) in enumerate((("base", lif_fmt.FLAG_TEAM0), ("stripe", lif_fmt.FLAG_TEAM1))):
        if team_name not in masks:
            continue
        m = masks[team_name]
        if m is None:
            arr = np.full((H, W), 255, np.uint8)
        else:
            arr = np.asarray(
                Image.fromarray(np.ascontiguousarray(m[..., 0]), "L").resize(
                    (W, H), Image.Resampling.BILINEAR
                ),
                np.uint8,
            )
        team[k] = arr
        flags |= flag
    data = np.ascontiguousarray(rgba, np.uint8)
    return lif_fmt.LifFile(
        width=W,
        height=H,
        flags=flags,
        data=data,
        palette=None,
        team0=team.get(0),
        team1=team.get(1),
        palette_crc=0,
        image_crc=zlib.crc32(data.tobytes()),
    )


def _text(lines) -> bytes:
    return ("\r\n".join(lines) + "\r\n").encode("ascii", "replace")


def _shp_text(ship: str, groups: dict[str, list[list[str]]], animated: bool) -> bytes:
    lines = [
        f"; {ship}.shp - written by madview import: the keys for the mesh and its animations.",
        "; Add the ship's other stats (maxhealth, mass, ...) from a ship of its class.",
        "",
        f"LODFile {ship}.lod",
    ]
    if animated:
        lines += ["", "BindAnimations TRUE"]
        for kind in ("gun", "dock", "special", "door"):
            if kind not in groups:
                continue
            g = groups[kind]
            lines.append(
                f"{KIND_KEYS[kind]} " + ", ".join(", ".join([str(len(x)), *x]) if x else "0" for x in g)
            )
        if any(k in groups and any(groups[k][2:]) for k in ("gun", "special")):
            lines.append("madGunOpenDamagedHealthThreshold 0.5")
        if "dock" in groups and any(groups["dock"][2:]):
            lines.append("madWingOpenDamagedHealthThreshold 0.5")
    return _text(lines)


def _lod_text(ship: str) -> bytes:
    return _text(
        [
            f"; {ship}.lod - written by madview import",
            "",
            "type0 Mesh",
            f"pMeshFile0 {ship}\\Rl0\\LOD0\\{ship}.geo",
            "mOn0 0",
            "mOff0 100000",
            "bOn0 0",
            "bOff0 105000",
            "",
            "pointColor 200,200,200",
            "baseScalar 1.0",
            "stripeScalar 1.0",
        ]
    )


def _write(out_dir: Path, files: dict[str, bytes], force: bool) -> list[Path]:
    """Write ``files`` (names relative to ``out_dir``), making the folders they need: every name is
    checked first (:func:`madview.safefile.refuse_taken`), and every folder (no level may lead
    outside ``out_dir``: :func:`madview.safefile.folder_problem`), so a refusal makes no folder."""
    from madview.safefile import folder_problem, make_folders, refuse_taken, write_files

    paths = {out_dir / rel: data for rel, data in files.items()}
    folders = list(dict.fromkeys(p.parent for p in paths))
    for f in folders:
        why = folder_problem(out_dir, f)
        if why:
            raise MadviewError(f"-o {out_dir}: {why}")
    refuse_taken(paths, force)
    try:
        for f in folders:
            why = make_folders(out_dir, f)
            if why:  # appeared while madview ran
                raise MadviewError(f"-o {out_dir}: {why}")
        return write_files(paths, force)
    except OSError as e:
        raise MadviewError(f"cannot write under {out_dir}: {e}") from None
