"""``madview import``: a glTF scene becomes a ship in the game's layout.

Written under the output folder (the data root, the folder that holds the race folder)::

    R1/SHIP.shp   LODFile, BindAnimations, the Mad*Anims groups, thresholds, MadStartInfo
    R1/SHIP.lod   the levels of detail
    R1/SHIP.mad   one animation per glTF animation on one timeline (when there are animations)
    R1/SHIP/Rl0/LODn/SHIP.geo   each mesh level: hierarchy, rest matrices, normals, UVs, materials
    R1/SHIP/Rl0/LODn/TEXTURE.lif   one per glTF image the level's materials use

**The ship record.** A scene madview exported carries what the game's files say in node extras
(:mod:`madview.gltfrecord`): import restores the .shp groups, thresholds and MadStartInfo, the
.lod levels with the switch values the file set, every mesh level, the exact rest matrices and
names, the clips' frames and flags, the fps and each track's keys (where they still play the
glTF's samples within the tolerance). What the record lacks is re-derived, and each such choice
is one line of :attr:`ImportResult.choices`.

Choices for a scene without it (docs/authoring.md says them to users):

* **Frames.** A scene that madview exported (one root node turned 90 degrees about z, no mesh)
  is already in the game's frame below that root: the root is dropped. Any other scene is in
  glTF's frame (+Y up, +Z forward); every node matrix is conjugated and every vertex turned by
  the one rotation glTF -> game (x up, y right, z forward), so names, hierarchy and numbers stay.
* **Timeline.** Clips in the glTF's order, the first at frame 0, each next one starting one frame
  after the previous ends (Relic's one stationary frame); a clip lasts round(duration x fps) frames.
* **Rest = open.** Gun/Dock/Special objects moved by the kind's first open clip take its end pose
  as their rest matrix (the door: its open clip's start), as Relic's ships do.
* **Team colours.** A material whose name holds ``[base]``, ``[stripe]`` or ``[base stripe]``
  (the tag is dropped from the name) takes that team colour; its mask is an image named
  ``<texture>_base`` / ``<texture>_stripe`` (in the glTF, or a PNG beside it; red channel =
  influence), else the whole texture. GEO flags in a material's ``extras.homeworld`` (madview's
  own export) are kept, their team bits only with a tag or mask.
* **Kinds.** Clip names like ``<Part>_<Open|Close>[_Damaged]`` (:func:`kind_of`; Part: Gun/Guns
  -> MadGunAnims, Wings/Wing/Dock -> MadDockAnims, Door/Doors/Hangar -> MadMothershipDockingAnims,
  anything else -> MadSpecialCaseAnims); ``--kinds FILE`` maps others (lines ``CLIP KIND ROLE``).
* **Levels.** One Mesh level.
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

from madview import gltfrecord, limits
from madview.errors import FormatError, MadviewError, UsageError
from madview.formats.shp import KIND_KEYS
from madview.importer import gltfread
from madview.importer.fit import (
    ClipSpan,
    Fitter,
    TrackFit,
    TrackTarget,
    matrices_to_channels,
    recorded_fits,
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
    choices: list[str] = field(default_factory=list)  # what was re-derived, one line each
    levels: list[int] = field(default_factory=list)  # the mesh levels written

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
            "levels": list(self.levels),
            "choices": list(self.choices),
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


_DAMAGE_WORDS = {"damaged", "damage", "dmg"}
_OPEN_WORDS = {"open", "opening", "opened"}
_CLOSE_WORDS = {"close", "closing", "closed"}


def _words(clip: str) -> list[str]:
    """A clip name's words, lower case: split at ``_``, blanks, dots, dashes and CamelCase."""
    out = []
    for part in re.split(r"[_\s.-]+", clip):
        out += [w.lower() for w in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", part)]
    return out


def kind_of(clip: str) -> tuple[str, str] | None:
    """(kind, role) from a clip name like ``Wings_Open``, ``Gun_Close_Damaged``, ``Wings_Open_DMG``,
    ``Damage_Gun_Open`` or ``Dish_Opening``; None if it says neither open nor close."""
    words = _words(clip)
    if _OPEN_WORDS & set(words):
        role = "open"
    elif _CLOSE_WORDS & set(words):
        role = "close"
    else:
        return None
    damaged = bool(_DAMAGE_WORDS & set(words))
    part = next((w for w in words if w not in _DAMAGE_WORDS | _OPEN_WORDS | _CLOSE_WORDS), "")
    kind = _PART_KIND.get(part, "special")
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


def _ship_roots(scene: gltfread.GltfScene) -> list[int]:
    """The scene's roots but the roots of further levels of detail (in the scene itself when a tool
    such as Blender writes every scene's nodes into one)."""
    return [r for r in scene.roots if gltfrecord.level_of_node(scene.nodes[r].extras) is None]


def _is_madview_root(scene: gltfread.GltfScene) -> bool:
    roots = _ship_roots(scene)
    if len(roots) != 1:
        return False
    r = scene.nodes[roots[0]]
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


@dataclass
class _Level:
    """One mesh level built from its glTF subtree: .geo objects, materials and textures."""

    level: int
    order: list[int]  # its glTF nodes, pre-order
    names: list[str]
    objects: list
    materials: list
    lifs: dict
    triangles: int


def _walk(
    scene: gltfread.GltfScene, top: list[int], seen: set[int], say, recorded: bool
) -> tuple[list[int], list[int]]:
    """The nodes below ``top`` in pre-order and each one's parent (an index into that order);
    siblings in their recorded order where the record gives one (Blender sorts them by name)."""

    def ordered(nodes: list[int]) -> list[int]:
        if not recorded:
            return nodes
        at = [gltfrecord.node_index(scene.nodes[n].extras) for n in nodes]
        if any(a is None for a in at):
            return nodes
        return [n for _a, n in sorted(zip(at, nodes))]

    order: list[int] = []
    parent: list[int] = []
    # an explicit stack, not recursion: a 20,000-deep chain imports like any other hierarchy
    todo = [(r, -1) for r in reversed(ordered(top))]
    while todo:
        n, par = todo.pop()
        if n in seen:  # one parent per node (gltfread checks): a root that is also a child, or listed twice
            say(f"node {n} {scene.nodes[n].name!r} is reached twice from the scene's roots: imported once")
            continue
        seen.add(n)
        me = len(order)
        order.append(n)
        parent.append(par)
        todo.extend((c, me) for c in reversed(ordered(scene.nodes[n].children)))
    return order, parent


def _names(scene: gltfread.GltfScene, order: list[int], recorded: bool, say) -> list[str]:
    """Object names: a node's recorded game name where its glTF name is that name or Blender's
    duplicate of it (``Hull.001``), else its glTF name made safe and unique."""
    raw = []
    fixed = []
    for i, n in enumerate(order):
        nm = scene.nodes[n].name
        rname = gltfrecord.read_node(scene.nodes[n].extras)[0] if recorded else None
        ok = rname is not None and (
            nm == rname or re.fullmatch(re.escape(rname) + r"\.\d{3}", nm) is not None
        )
        raw.append(_latin1(rname if ok and rname is not None else nm, f"Object{i}"))
        fixed.append(ok)
    # Blender's duplicate suffix on a name no record gives (a root empty and its mesh both named
    # after the ship): 'Kestrel.001' becomes 'Kestrel' when no other object has that name
    taken = set(raw)
    for i, nm in enumerate(raw):
        dup = None if fixed[i] else re.fullmatch(r"(.+)\.\d{3}", nm)
        if dup and dup.group(1) not in taken:
            taken.add(dup.group(1))
            raw[i] = dup.group(1)
    names = _unique(raw, fold=str)
    for i, n in enumerate(order):
        if names[i] != scene.nodes[n].name and not (fixed[i] and names[i] == raw[i]):
            say(f"node {scene.nodes[n].name!r} is named {names[i]!r} (names must be unique latin-1 text)")
    return names


def _rests(
    scene: gltfread.GltfScene,
    order: list[int],
    names: list[str],
    C4: np.ndarray,
    recorded: bool,
    animated: set[int],
    choose,
) -> tuple[np.ndarray, list[bool]]:
    """Each object's rest matrix, and whether it came from the record. A recorded rest is used for a
    node an animation moves (its glTF transform may be a pose) and for one whose transform agrees
    with it to float32 precision; a still node moved away from its record keeps its glTF transform."""
    if not order:
        return np.zeros((0, 4, 4)), []
    rest = np.stack([C4 @ scene.nodes[n].matrix @ C4.T for n in order])
    used = [False] * len(order)
    if not recorded:
        return rest, used
    for i, n in enumerate(order):
        rrest = gltfrecord.read_node(scene.nodes[n].extras)[1]
        if rrest is None:
            continue
        d = float(np.abs(rest[i] - rrest).max())
        if n in animated or d <= 1e-5 * max(1.0, float(np.abs(rrest).max())):
            rest[i] = rrest
            used[i] = True
        else:
            choose(
                f"object {names[i]!r}: its glTF transform differs from the rest matrix its extras record "
                f"(by up to {d:.4g}); the glTF transform is used"
            )
    return rest, used


def _build_level(
    scene: gltfread.GltfScene,
    level: int,
    order: list[int],
    parent: list[int],
    names: list[str],
    rest: np.ndarray,
    C: np.ndarray,
    uses: Counter,
    src,
    say,
) -> _Level:
    """The .geo objects of one level: meshes turned into the game frame, materials, textures."""
    used_mats: dict[int | None, int] = {}
    for n in order:
        nd = scene.nodes[n]
        if nd.mesh is not None and 0 <= nd.mesh < len(scene.meshes):
            for pr in scene.meshes[nd.mesh]:
                if pr.triangles.size:
                    used_mats.setdefault(_material(scene, pr), len(used_mats))
    geo_mats, lifs, _tex_names = _materials(scene, used_mats, src, say)
    # each glTF mesh is let go once the last node that uses it is built (nothing after this reads
    # the scene's meshes): the glTF's arrays and the .geo objects made of them are not all held at once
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
    _link(objects, parent)
    return _Level(level, order, names, objects, geo_mats, lifs, n_tris)


#: the last timeline frame a recorded clip may sit at: 32 clips of at most MAX_FRAMES each
_MAX_FRAME = 32 * (limits.MAX_FRAMES + 1)


def _timeline(
    anims: list[gltfread.GAnimation],
    names: list[str],
    rec: gltfrecord.ShipRecord | None,
    fps: float,
    say,
    choose,
) -> tuple[list[ClipSpan], list[int], bool]:
    """Each clip's frames on the .mad timeline and its flags, in timeline order, with the index
    of its glTF animation. Where the ship record gives every clip's start and end on whole frames,
    apart, and the glTF's durations still fit them: those (in whatever order a tool wrote the
    animations); else end to end from frame 0 in the glTF's order, one stationary frame between
    (Relic's layout)."""
    from madview.formats import mad as mad_fmt

    by_name = {c.name: c for c in (rec.clips or [])} if rec is not None else {}
    spans: list[tuple[int, int, int]] = []  # (start, end, animation)
    for i, a in enumerate(anims):
        c = by_name.get(a.name)
        if c is None:
            break
        sf, ef = round(c.start * fps), round(c.end * fps)
        exact = mad_fmt.frame_time(sf, fps) == np.float32(c.start) and mad_fmt.frame_time(
            ef, fps
        ) == np.float32(c.end)
        # on whole frames, the glTF's duration still fitting, and inside the span import samples
        # (a hand-edited start of 1e9 s would size the fit's tables by it)
        if not exact or abs((a.t1 - a.t0) - (c.end - c.start)) > 0.5 / fps or sf < 0 or ef > _MAX_FRAME:
            break
        spans.append((sf, ef, i))
    spans.sort()
    placed = (
        bool(anims)
        and len(spans) == len(anims)
        and all(spans[k][0] >= spans[k - 1][1] for k in range(1, len(spans)))
    )
    if anims and not placed:
        choose(
            f"timeline: clips end to end from frame 0 at {fps:g} fps, one stationary frame between"
            + (" (the recorded start and end times do not fit the glTF's clips)" if by_name else "")
        )
    order = [s[2] for s in spans] if placed else list(range(len(anims)))
    clips: list[ClipSpan] = []
    at = 0
    for k, i in enumerate(order):
        a, cname = anims[i], names[i]
        dur = max(0.0, a.t1 - a.t0)
        if placed:
            start, end = spans[k][0], spans[k][1]
        else:
            nf = max(1, int(round(dur * fps)))
            if abs(dur * fps - round(dur * fps)) > 1e-3 and dur > 0:
                say(
                    f"animation {cname!r}: {dur:g} s is not a whole number of frames at {fps:g} fps; "
                    f"it lasts {nf} frames (its end is sampled at the last frame)"
                )
            start, end = at, at + nf
            at = end + 1
        c = by_name.get(a.name)
        flags = c.flags if c is not None else 1 if _homeworld(a.extras).get("loop") else 0
        clips.append(ClipSpan(cname, start, end, flags))
    return clips, order, placed


def _recorded_keys(
    rec: gltfrecord.ShipRecord | None,
    targets: list[TrackTarget],
    clips: list[ClipSpan],
    renamed: dict[str, str],
    placed: bool,
    fps: float,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray] | None]:
    """Per target, the keys the record holds for its track, as (frames, values, tcb), where they can
    stand: the clips sit at their recorded frames, the track takes part in the same clips, and every
    key is on a whole frame."""
    from madview.formats import mad as mad_fmt

    out: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = [None] * len(targets)
    if rec is None or not rec.tracks or not placed:
        return out
    rec_clips = rec.clips or []
    index = {c.name: i for i, c in enumerate(clips)}
    by_name: dict[str, gltfrecord.TrackRecord] = {}
    for tr in rec.tracks:
        by_name.setdefault(tr.name, tr)
    for ti, tg in enumerate(targets):
        got = by_name.get(tg.name)
        if got is None:
            continue
        want = sorted(index.get(renamed.get(rec_clips[c].name.casefold(), ""), -1) for c in got.clips)
        if want != sorted(tg.clips):
            continue
        frames = np.round(got.times.astype(np.float64) * fps).astype(np.int64)
        if frames.size == 0 or not np.array_equal(mad_fmt.frame_time(frames, fps), got.times):
            continue
        out[ti] = (frames, got.values, got.tcb)
    return out


def import_scene(
    src,
    out_dir,
    *,
    name: str | None = None,
    race: str | None = None,
    fps: float | None = None,
    tolerance: tuple[float, float] = DEFAULT_TOLERANCE,
    kinds=None,
    force: bool = False,
    progress=None,
) -> ImportResult:
    """Import ``src`` (.glb/.gltf) into ``out_dir``; see the module docstring. Refuses to overwrite
    any file unless ``force``; writes nothing when anything fails. ``race`` and ``fps`` default to
    what the scene's ship record says, else R1 and 30."""
    from madview.anim.pose import local_matrices
    from madview.formats import geo as geo_fmt
    from madview.formats import lif as lif_fmt
    from madview.formats import mad as mad_fmt

    if fps is not None:
        fps = float(fps)
        if not (math.isfinite(fps) and 0 < fps <= 1000):
            raise UsageError(f"--fps {fps:g}: expected a rate above 0 and at most 1000")
    tol_u, tol_d = tolerance
    if race is not None:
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
    choices: list[str] = []
    choose = choices.append
    madview_frame = _is_madview_root(scene)
    C = np.eye(3) if madview_frame else GLTF_TO_GAME
    C4 = np.eye(4)
    C4[:3, :3] = C
    # ---- the ship record (madview's own export): what the game's files say that glTF cannot
    rec = None
    if madview_frame:
        r0 = _ship_roots(scene)[0]
        rec = gltfrecord.read(scene.nodes[r0].extras, f"nodes[{r0}].extras.{gltfrecord.KEY}", say)
    recorded = rec is not None
    if rec is None:
        choose("no ship record in the glTF (madview's export writes one): groups, levels and rest re-derived")
    top = list(scene.nodes[_ship_roots(scene)[0]].children) if madview_frame else list(scene.roots)
    level_nodes: dict[int, int] = {}  # mesh level -> its "SHIP LODn" root (in a scene of its own)
    if recorded:
        for nd in scene.nodes:
            lv = gltfrecord.level_of_node(nd.extras)
            if lv is None or nd.parent != -1:
                continue
            if abs(abs(float(np.dot(nd.rotation, ROOT_ROTATION))) - 1) > 1e-5 or not np.allclose(
                nd.translation, 0, atol=1e-6
            ):
                say(f"node {nd.name!r}: a level-of-detail root not turned like the ship's root; left out")
                continue
            level_nodes.setdefault(lv, nd.index)
    shown = rec.level if rec is not None else 0
    if fps is None:
        fps = rec.fps if rec is not None and rec.fps is not None else 30.0
    if race is None:
        race = rec.race if rec is not None and rec.race else "R1"
    if name is None:
        name = (
            (rec.ship if rec is not None and rec.ship else None)
            or _homeworld(scene.extras).get("ship")
            or (scene.nodes[_ship_roots(scene)[0]].name if madview_frame else Path(src).stem)
        )
    ship = gltfread.safe_name(str(name), "Ship")
    if ship != name:
        say(f"ship name {name!r} written as {ship!r} (game file names: letters, digits, _)")

    # ---- objects in preorder, level by level
    seen: set[int] = set()
    order, obj_parent = _walk(scene, top, seen, say, recorded)
    if not order:
        raise MadviewError(f"{src}: the scene has no nodes to import")
    walks = {shown: (order, obj_parent)}
    for lv, n in sorted(level_nodes.items()):
        if lv == shown:
            say(f"node {scene.nodes[n].name!r}: a second tree for level {lv}, the one shown; left out")
            continue
        walks[lv] = _walk(scene, list(scene.nodes[n].children), seen, say, recorded)
    for lv, (w, _p) in walks.items():
        if len(w) > 65535:
            raise MadviewError(f"{src}: {len(w)} nodes at level {lv}; a .geo holds far fewer objects")
    animated = {c.node for a in scene.animations for c in a.channels}
    uses = Counter(scene.nodes[n].mesh for w, _p in walks.values() for n in w)
    levels: dict[int, _Level] = {}
    rest_from_record: list[bool] = []
    for lv in sorted(walks, key=lambda x: (x != shown, x)):
        w, par = walks[lv]
        names_l = _names(scene, w, recorded, say)
        rest_l, from_rec = _rests(scene, w, names_l, C4, recorded, animated if lv == shown else set(), choose)
        if lv == shown:
            rest_from_record = from_rec
        levels[lv] = _build_level(scene, lv, w, par, names_l, rest_l, C, uses, src, say)
    main = levels[shown]
    names = main.names
    objects = main.objects
    n_tris = main.triangles
    obj_of_node = {n: i for i, n in enumerate(order)}
    rest = np.stack([np.asarray(ob.local_matrix, np.float64) for ob in objects])

    # ---- animations -> clips on one timeline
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
        _check_timeline(a, max(0.0, a.t1 - a.t0), fps, src)
    clips, order_t, placed = _timeline(raw_names, clip_names, rec, fps, say, choose)
    clip_anim = [raw_names[i] for i in order_t]
    renamed = {a.name.casefold(): c.name for a, c in zip(clip_anim, clips)}

    # ---- targets: per animated object, its samples in every clip it takes part in
    targets = _track_targets(scene, clips, clip_anim, obj_of_node, names, C4, fps, say)
    fits: list[TrackFit] = []
    if targets:
        pre = recorded_fits(
            clips, targets, _recorded_keys(rec, targets, clips, renamed, placed, fps), fps, tol_u, tol_d
        )
        if rec is not None and rec.tracks:
            for tg, got in zip(targets, pre):
                if got is None:
                    choose(f"track {tg.name!r}: keys fitted to the glTF (the recorded keys do not play it)")
        todo = [tg for tg, got in zip(targets, pre) if got is None]
        fitted = iter(Fitter(clips, todo, fps, tol_u, tol_d).fit() if todo else [])
        fits = [got if got is not None else next(fitted) for got in pre]
        for f in fits:
            if not f.within:
                say(
                    f"track {f.name!r}: worst error {f.worst_units:.4g} units / {f.worst_degrees:.4g} degrees "
                    f"exceeds --tolerance {tol_u:g},{tol_d:g} even with a key on every frame"
                )

    # the glTF (its nodes, animations and the samples taken from them) is let go before the files
    # are written, the step that needs the most memory of its own
    del scene, clip_anim, raw_names

    # ---- kinds -> .shp groups: as recorded, else from the clip names (each choice reported)
    if rec is not None and rec.has_shp:
        shp_groups = _recorded_groups(rec, renamed, kind_map, clips, say)
    else:
        shp_groups = _derived_groups(clips, kind_map, say, choose)

    # ---- the .mad; rest = open, for objects whose rest no record gives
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
        done: set[str] = {names[i] for i, r in enumerate(rest_from_record) if r}
        for kind, lists in shp_groups.items():
            if not lists[0] or recorded:
                continue
            ci = next((i for i, c in enumerate(clips) if c.name == lists[0][0]), None)
            if ci is None:
                continue
            c = clips[ci]
            frame = c.start if kind == "door" else c.end
            for f in fits:
                if not (f.bits >> ci) & 1 or f.name in done:
                    continue
                kf = int(np.flatnonzero(f.frames == frame)[0])
                m = local_matrices(f.values[kf]).astype(np.float64)
                o = names.index(f.name)
                old = rest[o]
                du = float(np.linalg.norm(m[:3, 3] - old[:3, 3]))
                r_old = old[:3, :3] / np.maximum(np.linalg.norm(old[:3, :3], axis=0), 1e-30)
                dd = float(rotation_error_deg(m[:3, :3], r_old))
                if du > max(tol_u, 1e-4) or dd > max(tol_d, 1e-3):
                    choose(
                        f"object {f.name!r}: rest matrix taken from the {'start' if kind == 'door' else 'end'} "
                        f"of {c.name!r} (the game's rest pose is the open pose); the glTF rest differed by "
                        f"{du:.4g} units / {dd:.4g} degrees"
                    )
                objects[o].local_matrix = m.astype(np.float32)
                done.add(f.name)

    # ---- files
    lod_levels = _lod_levels(rec, shown, set(levels), say, choose)
    files: dict[str, bytes] = {
        f"{race}/{ship}.shp": _shp_text(ship, shp_groups, bool(clips), rec, renamed, say, choose),
        f"{race}/{ship}.lod": _lod_text(ship, lod_levels, rec),
    }
    for lv in sorted(levels):
        if lv not in {x.level for x in lod_levels if x.type == "Mesh"}:
            continue
        L = levels[lv]
        folder = f"{ship}/Rl0/LOD{lv}"
        files[f"{race}/{folder}/{ship}.geo"] = geo_fmt.write(
            geo_fmt.GeoFile(L.objects, L.materials, name=ship)
        )
        for tname, lif in L.lifs.items():
            files[f"{race}/{folder}/{tname.upper()}.lif"] = lif_fmt.write(lif)
    if mad is not None:
        files[f"{race}/{ship}.mad"] = mad_fmt.write(mad)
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
        sum(len(L.lifs) for L in levels.values()),
        (tol_u, tol_d),
        warnings,
        choices,
        sorted(levels),
    )


def _derived_groups(clips: list[ClipSpan], kind_map, say, choose) -> dict[str, list[list[str]]]:
    """The .shp groups from the clip names (or --kinds), each clip's choice reported."""
    groups: dict[str, dict[str, list[str]]] = {}
    for c in clips:
        km = kind_map.get(c.name.lower())
        how = "--kinds"
        if km is None:
            km = kind_of(c.name)
            how = "its name"
        if km is None or km[0] == "none":
            if km is None:
                say(
                    f"animation {c.name!r}: no kind in its name (like Wings_Open, Gun_Close_Damaged); "
                    "not listed in the .shp (map it with --kinds)"
                )
            continue
        groups.setdefault(km[0], {r: [] for r in ROLES})[km[1]].append(c.name)
        choose(f"animation {c.name!r}: {KIND_KEYS[km[0]]} {km[1]} (from {how})")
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
                    choose(
                        "MadDockAnims: the open and close groups are padded to the same count (the game swaps "
                        "the two counts)"
                    )
        shp_groups[kind] = lists
    return shp_groups


def _recorded_groups(
    rec: gltfrecord.ShipRecord, renamed: dict[str, str], kind_map, clips: list[ClipSpan], say
) -> dict[str, list[list[str]]]:
    """The .shp groups the record gives, names mapped to the clips imported; a recorded name no
    clip has is dropped (said), ``--kinds`` moves the clips it names."""
    kind_of_key = {v: k for k, v in KIND_KEYS.items()}
    out: dict[str, list[list[str]]] = {}
    moved = {k for k in kind_map}
    for key, groups in rec.groups.items():
        lists = []
        for gi, g in enumerate(groups):
            names = []
            for n in g:
                if n.casefold() in moved:
                    continue
                got = renamed.get(n.casefold())
                if got is None:
                    say(f"{key} group {gi + 1} names {n!r}, which the glTF has no animation for: left out")
                    continue
                names.append(got)
            lists.append(names)
        out[kind_of_key[key]] = lists
    known = {c.name.casefold() for c in rec.clips or []}
    for c in clips:
        km = kind_map.get(c.name.lower())
        if km is None and c.name.casefold() not in known:
            say(
                f"animation {c.name!r} is not in the recorded clips and no --kinds line maps it: "
                "not listed in the .shp"
            )
        if km is None or km[0] == "none":
            continue
        roles = ROLES[:2] if km[0] == "door" else ROLES
        lists = out.setdefault(km[0], [[] for _ in roles])
        lists[roles.index(km[1])].append(c.name)
    return out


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


def _num(v: float) -> str:
    """A float32 value as the shortest decimal that reads back to it (C atof)."""
    f = np.float32(v)
    return str(int(f)) if f == np.trunc(f) and abs(f) < 2**24 else str(f)


def _group_text(g: list[list[str]]) -> str:
    return ", ".join(", ".join([str(len(x)), *x]) if x else "0" for x in g)


def _shp_text(
    ship: str,
    groups: dict[str, list[list[str]]],
    animated: bool,
    rec: gltfrecord.ShipRecord | None,
    renamed: dict[str, str],
    say,
    choose,
) -> bytes:
    lines = [
        f"; {ship}.shp - written by madview import: the keys for the mesh and its animations.",
        "; Add the ship's other stats (maxhealth, mass, ...) from a ship of its class.",
        "",
        f"LODFile {ship}.lod",
    ]
    keys = {k: KIND_KEYS[k] for k in ("gun", "dock", "special", "door")}
    if rec is not None and rec.has_shp:
        body = []
        if rec.bind and not animated:
            say("BindAnimations left out: the glTF has no animations, so no .mad is written")
        if rec.bind and animated:
            body.append("BindAnimations TRUE")
        recorded = [k for k in keys if keys[k] in rec.groups]
        for kind in recorded + [k for k in keys if k in groups and k not in recorded]:
            body.append(f"{keys[kind]} {_group_text(groups[kind])}")
        for key, v in rec.thresholds.items():
            body.append(f"{key} {_num(v)}")
        if rec.start is not None:
            s = rec.start

            def clip(n: str | None) -> str | None:
                return renamed.get(n.casefold(), n) if n is not None else None

            si = gltfrecord.StartInfo(
                s.placed_flag, clip(s.placed_name), s.built_flag, clip(s.built_name), s.fields_read
            )
            body.append(f"MadStartInfo {si.text()}")
        if body:
            lines += ["", *body]
        return _text(lines)
    if animated:
        lines += ["", "BindAnimations TRUE"]
        for kind in keys:
            if kind in groups:
                lines.append(f"{keys[kind]} {_group_text(groups[kind])}")
        for kinds, key, clips in (
            (("gun", "special"), "madGunOpenDamagedHealthThreshold", "MadGunAnims/MadSpecialCaseAnims"),
            (("dock",), "madWingOpenDamagedHealthThreshold", "MadDockAnims"),
        ):
            if any(k in groups and any(groups[k][2:]) for k in kinds):
                lines.append(f"{key} 0.5")
                choose(f"{key} 0.5: {clips} lists damaged clips and no threshold is recorded")
    return _text(lines)


_DEFAULT_LEVEL = gltfrecord.LevelRecord(
    0, "Mesh", {"mOn": 0.0, "mOff": 100000.0, "bOn": 0.0, "bOff": 105000.0}
)


def _lod_levels(
    rec: gltfrecord.ShipRecord | None, shown: int, have: set[int], say, choose
) -> list[gltfrecord.LevelRecord]:
    """The .lod's levels: as recorded (a Mesh level whose mesh the glTF lacks ends the list, as the
    game's reader ends it), else one Mesh level."""
    if rec is None or not rec.levels:
        choose("levels of detail: one Mesh level, bOn0 0 and bOff0 105000 (no levels are recorded)")
        return [_DEFAULT_LEVEL]
    out: list[gltfrecord.LevelRecord] = []
    for lv in rec.levels:
        if lv.type == "Mesh" and lv.level not in have:
            say(f"level {lv.level}: a Mesh level whose mesh the glTF lacks; the .lod ends before it")
            break
        out.append(lv)
    for lv_i in sorted(have - {x.level for x in out if x.type == "Mesh"}):
        say(f"level {lv_i}: its mesh is in the glTF but the recorded .lod has no Mesh level {lv_i}; left out")
    if not any(x.level == shown and x.type == "Mesh" for x in out):
        choose("levels of detail: one Mesh level, bOn0 0 and bOff0 105000 (the recorded levels do not fit)")
        return [gltfrecord.LevelRecord(0, "Mesh", dict(_DEFAULT_LEVEL.values))]
    return out


def _lod_text(ship: str, levels: list[gltfrecord.LevelRecord], rec: gltfrecord.ShipRecord | None) -> bytes:
    lines = [f"; {ship}.lod - written by madview import", ""]
    for lv in levels:
        i = lv.level
        lines.append(f"type{i} {lv.type}")
        if lv.type == "Mesh":
            lines.append(f"pMeshFile{i} {ship}\\Rl0\\LOD{i}\\{ship}.geo")
        for key in ("mOn", "mOff", "bOn", "bOff"):
            if key in lv.values:
                lines.append(f"{key}{i} {_num(lv.values[key])}")
        lines.append("")
    glob: dict[str, str | float] = (
        dict(rec.lod_globals)
        if rec is not None and rec.levels
        else {"pointColor": "200,200,200", "baseScalar": 1.0, "stripeScalar": 1.0}
    )
    for key in ("pointColor", "baseScalar", "stripeScalar"):
        if key in glob:
            g = glob[key]
            lines.append(f"{key} {g if isinstance(g, str) else _num(g)}")
    return _text(lines)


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
