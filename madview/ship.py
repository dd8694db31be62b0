"""A ship as madview shows it: mesh hierarchy, textures, animations bound to objects.

``load_ship(arg)`` takes a ``.shp`` (the normal case), a bare ``.geo``/``.peo``
(no animation) or a bare ``.mad`` (no mesh: each track becomes a marker
object). ``arg`` may also be ``ARCHIVE.big:PATH``; ``data`` adds sources to
search (folders or archives, first wins). Every file is found through one
:class:`madview.datasource.SearchPath`, case-insensitively, with either slash.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import PurePosixPath
from typing import TYPE_CHECKING

import numpy as np

from madview import datasource, formats
from madview import lod as lod_model
from madview.errors import MadviewError, MissingFileError
from madview.findings import ERROR, INFO, WARNING, Finding
from madview.formats import shp as shp_fmt

if TYPE_CHECKING:  # the readers are reached through formats.FORMATS (formats.for_role)
    from madview.formats import geo as geo_fmt
    from madview.formats import lif as lif_fmt
    from madview.formats import lod as lod_fmt
    from madview.formats import mad as mad_fmt

MESH_EXTS = formats.extensions(formats.MESH)


@dataclass
class Ship:
    name: str
    shp: shp_fmt.ShpFile | None = None
    lod: lod_fmt.LodFile | None = None
    geo: geo_fmt.GeoFile | None = None  # the level of detail shown
    lods: list[geo_fmt.GeoFile] = field(default_factory=list)  # the mesh levels loaded, in level order
    lod_levels: list[int] = field(default_factory=list)  # the .lod level index of each of ``lods``
    lod_index: int = 0  # the .lod level shown (an index into ``lod_levels``' values, not ``lods``)
    mad: mad_fmt.MadFile | None = None
    textures: dict[str, lif_fmt.LifFile | None] = field(default_factory=dict)  # of the LOD shown
    texture_files: dict[str, str] = field(default_factory=dict)  # texture name -> display path / looked-for
    lod_textures: list[tuple[dict, dict]] = field(default_factory=list)  # per LOD: (textures, texture_files)
    files: dict[str, str] = field(default_factory=dict)  # role -> display path
    watch: list = field(default_factory=list)  # loose Paths to watch for hot reload
    objects: list[str] = field(default_factory=list)  # preorder
    parents: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    rest: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4), np.float32))
    geo_index: np.ndarray = field(
        default_factory=lambda: np.zeros(0, np.int64)
    )  # preorder -> geo object index
    track_object: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    markers_only: bool = False  # a bare .mad: objects are track markers
    findings: list[Finding] = field(default_factory=list)
    source: str = ""  # what the user asked for
    race: str = ""  # the folder the .shp is in ("R1"): with ``name``, the ship type the game knows

    @property
    def base_scalar(self) -> float:
        return self.lod.base_scalar if self.lod else 1.0

    @property
    def stripe_scalar(self) -> float:
        return self.lod.stripe_scalar if self.lod else 1.0

    def object_index(self, name: str) -> int:
        try:
            return self.objects.index(name)
        except ValueError:
            raise MadviewError(f"{self.name}: no object named {name!r}") from None


def _join(base: str, rel: str) -> str:
    """Join a Windows-style relative path onto a data-relative folder (both slashes accepted)."""
    rel = rel.replace("/", "\\").strip("\\")
    base = base.replace("/", "\\").strip("\\")
    return f"{base}\\{rel}" if base else rel


def _find_beside_race(
    ship: Ship, search, race: str, path: str, what: str, file: str | None, line: int | None
):
    """Find ``path`` (from a .shp or .lod) relative to the race directory, as the game does;
    failing that, relative to the data root (some hand-made files repeat the race folder),
    with a warning that the game will not find it there. Returns (rel, resource or None)."""
    rel = _join(race, path)
    res = search.find(rel)
    if res is not None or not race:
        return rel, res
    alt = _join("", path)
    res = search.find(alt)
    if res is None:
        return rel, None
    ship.findings.append(
        Finding(
            "PATH_NOT_RACE_RELATIVE",
            WARNING,
            f"{what} {_q(path)} is found only as {_shown(alt)} from the data root, but the game resolves it "
            f"relative to the race directory {race!r} (as {_shown(rel)}); write it relative to {race}",
            file=file,
            line=line,
        )
    )
    return alt, res


def _check_lod(ship: Ship, lod: int) -> None:
    if lod not in ship.lod_levels:
        from madview.errors import UsageError

        have = ship.lod_levels
        if have == [0]:
            shown = "only LOD 0"
        elif have == list(range(len(have))):
            shown = f"LODs 0..{len(have) - 1}"
        else:
            shown = "mesh levels " + ", ".join(map(str, have))
        raise UsageError(f"--lod {lod}: {ship.name} has {shown}")


def lod_table(ship: Ship) -> lod_model.Table:
    """The ship's levels and switch values as the game uses them (a bare mesh: one level)."""
    return lod_model.Table.of(ship.lod)


def level_geo(ship: Ship, level: int) -> geo_fmt.GeoFile | None:
    """The mesh of .lod level ``level``, or None (not a mesh level, or its file did not load)."""
    for lv, g in zip(ship.lod_levels, ship.lods, strict=True):
        if lv == level:
            return g
    return None


def level_objects(ship: Ship) -> dict[int, list[str]]:
    """The object names of each mesh level loaded, in pre-order."""
    return {lv: _hierarchy(g)[0] for lv, g in zip(ship.lod_levels, ship.lods, strict=True)}


def use_level(ship: Ship, level: int) -> bool:
    """Show mesh level ``level``: its own hierarchy, rest matrices and textures; the animation
    then binds to that level's objects by name (``Rig.from_ship``). False (nothing changed) when
    the level has no mesh loaded."""
    g = level_geo(ship, level)
    if g is None:
        return False
    if g is not ship.geo:
        _use_geo(ship, g)
        ship.track_object = _track_binding(ship)
    ship.lod_index = level
    return True


def _dirname(rel: str) -> str:
    rel = rel.replace("/", "\\")
    return rel.rsplit("\\", 1)[0] if "\\" in rel else ""


def _describe(search) -> str:
    """The real folders and archives searched (absolute, never ``.``)."""
    d = getattr(search, "describe", None)
    return d() if callable(d) else str(search)


def _shown(rel: str) -> str:
    """A game path as messages print it: ``/`` between folders, as on the user's disk."""
    return datasource.shown_path(rel)


def _q(path: str) -> str:
    """A path written in a ship file, quoted, with ``/`` (repr would double its backslashes)."""
    return f'"{_shown(path)}"'


def _hierarchy(geo: geo_fmt.GeoFile) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    order = geo.preorder()
    pos = {g: i for i, g in enumerate(order)}
    names = [geo.objects[g].name for g in order]
    parents = np.array(
        [pos.get(geo.objects[g].parent, -1) if geo.objects[g].parent >= 0 else -1 for g in order], np.int64
    )
    rest = (
        np.stack([np.asarray(geo.objects[g].local_matrix, np.float32) for g in order])
        if order
        else np.zeros((0, 4, 4), np.float32)
    )
    return names, parents, rest, np.array(order, np.int64)


def _track_binding(ship: Ship) -> np.ndarray:
    """For each track, the first object with its exact name, else -1."""
    index: dict[str, int] = {}
    for i, n in enumerate(ship.objects):
        index.setdefault(n, i)
    return np.array([index.get(t.name, -1) for t in (ship.mad.tracks if ship.mad else [])], np.int64)


def _bind(ship: Ship) -> None:
    """Bind tracks to objects by exact, case-sensitive name; report both ways."""
    mad = ship.mad
    if mad is None:
        ship.track_object = np.zeros(0, np.int64)
        return
    binding = ship.track_object = _track_binding(ship)
    if ship.markers_only:
        return
    for ti, t in enumerate(mad.tracks):
        if binding[ti] >= 0:
            continue
        near = lod_model.near_name(t.name, ship.objects)
        hint = (
            f" (the mesh has {near!r}: names are exact and case-sensitive, the (n) suffix counts)"
            if near
            else ""
        )
        used = [a.name for i, a in enumerate(mad.animations) if t.animation_bits >> i & 1]
        ship.findings.append(
            Finding(
                "TRACK_UNBOUND",
                WARNING if used else INFO,
                f"track {ti} {t.name!r} binds to no mesh object{hint}; it moves nothing in "
                f"{', '.join(used) or 'any animation'}",
                file=ship.files.get("mad"),
                offset=None if mad.track_table is None else mad.track_table + 48 * ti,  # its record
                objects=[t.name],
            )
        )
    # objects without a track (the hull, usually) are not news: the game keeps their rest matrix


def _load_textures(ship: Ship, search: datasource.SearchPath, mesh_rel: str, geo: geo_fmt.GeoFile) -> None:
    """Textures of one mesh, found beside it (each LOD has its own folder, so its own textures)."""
    mesh_dir = _dirname(mesh_rel)
    textures: dict[str, lif_fmt.LifFile | None] = {}
    files: dict[str, str] = {}
    for m in geo.materials:
        if not m.texture or m.texture in textures:
            continue
        rel = _join(mesh_dir, m.texture.upper() + ".lif")
        res = search.find(rel)
        if res is None:
            textures[m.texture] = None
            files[m.texture] = rel
            ship.findings.append(
                Finding(
                    "TEXTURE_MISSING",
                    WARNING,
                    f"texture {m.texture!r} not found: looked for {_shown(rel)} in {_describe(search)}; "
                    "drawn with the material colour",
                    file=geo.path,
                )
            )
            continue
        textures[m.texture] = formats.for_role(formats.TEXTURE, rel).read(res)
        files[m.texture] = res.display
        if res.loose_path is not None:
            ship.watch.append(res.loose_path)
    ship.lod_textures.append((textures, files))


def _use_geo(ship: Ship, geo: geo_fmt.GeoFile) -> None:
    ship.geo = geo
    ship.objects, ship.parents, ship.rest, ship.geo_index = _hierarchy(geo)
    i = next((k for k, g in enumerate(ship.lods) if g is geo), None)
    if i is not None and i < len(ship.lod_textures):
        ship.textures, ship.texture_files = ship.lod_textures[i]


def _markers_from_mad(ship: Ship) -> None:
    names = [t.name for t in ship.mad.tracks] if ship.mad else []
    ship.objects = names
    ship.parents = np.full(len(names), -1, np.int64)
    ship.rest = np.tile(np.eye(4, dtype=np.float32), (len(names), 1, 1))
    ship.geo_index = np.full(len(names), -1, np.int64)
    ship.markers_only = True


def _note(ship: Ship, role: str, res) -> None:
    ship.files[role] = res.display
    if res.loose_path is not None:
        ship.watch.append(res.loose_path)


def finding_of(e: MadviewError, shown: str | None = None) -> Finding:
    """The finding a load error stands for: the one the loader attached (MESH_MISSING at the
    .lod line ...), a reader's FormatError (its code, file and offset), else FILE_MISSING."""
    from madview.errors import FormatError

    given = e.finding if isinstance(e, MissingFileError) else None
    if given is not None:
        return given
    if isinstance(e, FormatError):
        return Finding(
            e.code or "FILE_UNREADABLE",
            ERROR,
            str(e),
            file=str(e.path or shown),
            line=e.line,
            offset=e.offset,
        )
    return Finding("FILE_MISSING", ERROR, str(e), file=shown)


class _Soft:
    """``tolerant`` loading (madview check): a file that is missing or cannot be read becomes a
    finding on the ship and loading goes on with the rest; otherwise the error is raised."""

    def __init__(self, ship: Ship, tolerant: bool):
        self.ship, self.tolerant = ship, tolerant

    def __call__(self, fn, *args):
        """``fn(*args)``, or None (and a finding) when it fails and loading is tolerant."""
        try:
            return fn(*args)
        except MadviewError as e:
            if not self.tolerant:
                raise
            self.ship.findings.append(finding_of(e, self.ship.source))
            return None


def load_ship(arg, data=None, lod: int | None = None, tolerant: bool = False) -> Ship:
    """Load a ship from a ``.shp``, ``.geo``/``.peo`` or ``.mad`` (path or ``ARCHIVE.big:PATH``).

    ``lod``: the .lod level to show (None: level 0, or the first mesh level where level 0 is
    not a mesh, as a TinySprite level 0 is).

    ``tolerant`` (what ``madview check`` uses): a missing or unreadable LOD file, mesh, texture
    or .mad named by a .shp is a finding on the ship, not an error, and the rest still loads (a
    ship with no mesh left shows its tracks as markers, or nothing). The .shp itself must be there."""
    search, rel = datasource.parse_ship_arg(str(arg), list(data or []))
    fmt = formats.format_of(rel)
    stem = PurePosixPath(rel.replace("\\", "/")).stem
    ship = Ship(name=stem, source=str(arg))
    role = fmt.role if fmt is not None else None
    if role == formats.SHIP:
        _load_from_shp(ship, search, rel, lod, _Soft(ship, tolerant))
    elif role == formats.MESH:
        assert fmt is not None  # a role comes from a registered format
        res = search.require(rel, "mesh")
        _note(ship, "geo", res)
        geo = fmt.read(res)
        ship.lods, ship.lod_levels = [geo], [0]
        _check_lod(ship, 0 if lod is None else lod)
        ship.findings.extend(geo.findings)
        _load_textures(ship, search, rel, geo)
        _use_geo(ship, geo)
    elif role == formats.ANIMATION:
        assert fmt is not None  # a role comes from a registered format
        res = search.require(rel, "animation")
        _note(ship, "mad", res)
        ship.mad = fmt.read(res)
        ship.findings.extend(ship.mad.findings)
        _markers_from_mad(ship)
    else:
        ext = formats.extension(rel)
        exts = formats.extensions(formats.SHIP, formats.MESH, formats.ANIMATION)
        loadable = ", ".join(exts[:-1]) + " or " + exts[-1]
        raise MadviewError(f"{arg}: expected a {loadable} file (got {ext or 'no extension'!r})")
    _bind(ship)
    return ship


def mesh_missing(
    lod: lod_fmt.LodFile, level: lod_fmt.LodLevel, mesh_rel: str, search, lod_display: str
) -> Finding:
    """MESH_MISSING for a level whose mesh is not found, at the line of its ``pMeshFileN``."""
    entry = lod.script.get(f"pMeshFile{level.index}") if lod.script is not None else None
    return Finding(
        "MESH_MISSING",
        ERROR,
        f"pMeshFile{level.index} {_q(level.mesh_file or '')}: mesh not found (looked for {_shown(mesh_rel)} in "
        f"{_describe(search)}); add the mesh or fix the path (relative to the race folder)",
        file=lod_display,
        line=entry.line if entry is not None else level.line,
    )


def _mad_not_bound(shp: shp_fmt.ShpFile, mad_display: str, shp_display: str) -> Finding:
    """MAD_NOT_BOUND, at a mis-spelt BindAnimations line or the first Mad* key when there is one."""
    entries = shp.script.entries
    line = next((e.line for e in entries if e.key.lower() == shp_fmt.KEY_BIND.lower()), None)
    if line is None:
        line = next((e.line for e in entries if e.key in shp_fmt.MAD_KEYS), None)
    return Finding(
        "MAD_NOT_BOUND",
        WARNING,
        f"{mad_display} exists but {shp_display} has no BindAnimations line: "
        "the game will not load it (add 'BindAnimations TRUE')",
        file=shp_display,
        line=line,
    )


def _load_from_shp(ship: Ship, search, rel: str, lod: int | None, soft: _Soft | None = None) -> None:
    soft = soft or _Soft(ship, False)
    race = _dirname(rel)
    ship.race = race.rsplit("\\", 1)[-1]
    res = search.require(rel, "ship script")
    _note(ship, "shp", res)
    shp: shp_fmt.ShpFile = formats.for_role(formats.SHIP, rel).read(res)
    ship.shp = shp
    ship.findings.extend(shp.findings)
    if shp.lod_file:
        lod_entry = shp.script.get(shp_fmt.KEY_LODFILE)
        lod_line = lod_entry.line if lod_entry is not None else None  # set whenever lod_file is
        lod_rel, lres = _find_beside_race(
            ship, search, race, shp.lod_file, "LODFile", ship.files["shp"], lod_line
        )

        def require_lod(found=lres):
            try:
                return (
                    found
                    if found is not None
                    else search.require(lod_rel, f"LOD file named by LODFile (line {lod_line})")
                )
            except MissingFileError as e:
                e.finding = Finding("FILE_MISSING", ERROR, str(e), file=ship.files["shp"], line=lod_line)
                raise

        lres = soft(require_lod)
        if lres is not None:
            _note(ship, "lod", lres)
            ship.lod = soft(formats.for_role(formats.LOD, lod_rel).read, lres)
            if ship.lod is not None:
                ship.findings.extend(ship.lod.findings)
        lod_file = ship.lod
        for level in lod_file.levels if lod_file is not None else []:
            if not level.mesh_file:
                continue
            mesh_rel, mres = _find_beside_race(
                ship,
                search,
                race,
                level.mesh_file,
                f"pMeshFile{level.index}",
                ship.files["lod"],
                level.line,
            )
            if mres is None:
                assert lod_file is not None  # its levels are being walked
                missing = mesh_missing(lod_file, level, mesh_rel, search, ship.files["lod"])
                if (level.index == lod or not ship.lods) and not soft.tolerant:
                    where = f"{missing.file}" + (f" line {missing.line}" if missing.line else "")
                    err = MissingFileError(f"{where}: {missing.message}")
                    err.finding = missing  # what madview check reports (code, file, line)
                    raise err
                ship.findings.append(missing)
                continue
            role = "geo" if not ship.lods else f"geo{level.index}"
            _note(ship, role, mres)
            g = soft(formats.for_role(formats.MESH, mesh_rel).read, mres)
            if g is None:
                continue
            ship.lods.append(g)
            ship.lod_levels.append(level.index)
            ship.findings.extend(g.findings)
            soft(_load_textures, ship, search, mesh_rel, g)
    if ship.lods:
        if lod is None or (soft.tolerant and lod not in ship.lod_levels):
            lod = ship.lod_levels[0]  # level 0, or the first mesh level that loaded
        _check_lod(ship, lod)
        ship.lod_index = lod
        g = level_geo(ship, lod)
        assert g is not None  # _check_lod passed
        _use_geo(ship, g)
    mad_rel = _join(race, ship.name + ".mad")
    mres = search.find(mad_rel)
    if mres is not None:
        _note(ship, "mad", mres)
        ship.mad = soft(formats.for_role(formats.ANIMATION, mad_rel).read, mres)
        ship.findings.extend(ship.mad.findings if ship.mad is not None else [])
        if not shp.bind_animations:
            ship.findings.append(_mad_not_bound(shp, mres.display, ship.files["shp"]))
    elif shp.bind_animations:
        bind_entry = shp.script.get("BindAnimations")
        ship.findings.append(
            Finding(
                "MAD_MISSING",
                ERROR,
                f"BindAnimations is set but {_shown(mad_rel)} was not found in {_describe(search)}",
                file=ship.files["shp"],
                line=bind_entry.line if bind_entry is not None else None,
            )
        )
    if ship.geo is None:
        if ship.mad is not None:
            _markers_from_mad(ship)
        elif not soft.tolerant:
            raise MissingFileError(f"{ship.files['shp']}: no mesh to show (no LODFile with a Mesh level)")
