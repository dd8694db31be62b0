"""Where madview finds the files a ship needs: folders, ``.big`` archives and search paths.

Every lookup takes a *relative path* the way the game writes it: ``R1\\Defender.shp``,
``R1\\Defender\\Rl0\\LOD0\\Defender.geo``; ``/`` or ``\\``, any case. Paths are relative to a
*data root* (the folder biggie ran in: the one holding ``R1``, ``R2``, ``Resources`` ...).

- :class:`FolderSource` resolves such a path inside a folder case-insensitively, component by
  component (``R1\\Foo\\Rl0\\LOD0\\foo.geo`` finds ``r1/foo/rl0/lod0/FOO.GEO``).
- :class:`BigSource` looks it up in a ``.big`` archive (:mod:`madview.formats.big`).
- :class:`InstallSource` is a Homeworld install folder: the game's own order (BIG.md §7).
- :class:`SearchPath` is an ordered list of sources: the first that has the file wins.

Each hit is a :class:`Resource`: ``display`` names where it came from
(``Homeworld.big:R1\\Defender.shp`` or the loose path), ``read_bytes()`` gives the bytes
(every ``madview.formats`` reader accepts a Resource), ``loose_path`` is set for loose files
only (hot reload watches those), ``mtime`` is the file's or the archive entry's time stamp.

Joining paths for the ship loader: paths written in ``.shp``/``.lod``/mesh files are relative
to the *race directory* (the folder of the ``.shp``), so the loader does::

    race = parent(rel)                    # "R1" for "R1\\Defender.shp"; "" for "Foo.shp"
    mesh = join(race, "Defender\\Rl0\\LOD0\\Defender.geo")   # "R1\\Defender\\Rl0\\LOD0\\Defender.geo"
    res = search.require(mesh, "mesh named by pMeshFile0")

A path that climbs above the data root (``..``), is absolute or names a drive is never
followed: every source answers None for it.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import TYPE_CHECKING

from madview.errors import FormatError, MissingFileError, UsageError

if TYPE_CHECKING:  # the .big reader (and its LZSS) is imported only when an archive is opened
    from madview.formats import big as big_fmt

ARCHIVE_NAMES = ("update.big", "homeworld.big", "homeworlddl.big")  # lower case


# --------------------------------------------------------------------------- relative paths


def norm_rel(rel: str) -> str | None:
    """``rel`` with ``\\`` separators, empty and ``.`` components dropped, ``..`` folded.

    None when it is absolute, names a drive (``C:``), climbs above the root or is empty.
    Case is kept (sources compare case-insensitively).
    """
    s = str(rel).replace("/", "\\")
    if s.startswith("\\") or (len(s) >= 2 and s[1] == ":"):
        return None
    parts: list[str] = []
    for p in s.split("\\"):
        if p in ("", "."):
            continue
        if p == "..":
            if not parts:
                return None
            parts.pop()
            continue
        parts.append(p)
    return "\\".join(parts) or None


def join(base: str, rel: str) -> str:
    """``base\\rel`` normalised (either slash in both); ``base`` may be "" (the data root).

    ``..`` inside ``rel`` folds into ``base``; a result that climbs above the root keeps its
    ``..`` so that every source refuses it.
    """
    joined = f"{base}\\{rel}" if base else str(rel)
    n = norm_rel(joined)
    return n if n is not None else joined.replace("/", "\\")


def parent(rel: str) -> str:
    """The folder part of a relative path: ``parent("R1\\Defender.shp") == "R1"``, "" at the root."""
    s = str(rel).replace("/", "\\").rstrip("\\")
    return s.rsplit("\\", 1)[0] if "\\" in s else ""


race_dir = parent


def _fold(name: str) -> str:
    return name.lower()


# --------------------------------------------------------------------------- resources


class Resource:
    """A file found by a source. ``read_bytes()`` raises :class:`FormatError` naming ``display``."""

    __slots__ = ("display", "rel", "source", "loose_path", "archive", "entry")

    def __init__(
        self, display: str, rel: str, source, loose_path: Path | None = None, archive=None, entry=None
    ):
        self.display = display
        self.rel = rel  # the relative path as stored (archive) or as spelled on disk (folder)
        self.source = source
        self.loose_path = loose_path
        self.archive: big_fmt.BigArchive | None = archive
        self.entry: big_fmt.BigEntry | None = entry

    def read_bytes(self) -> bytes:
        if self.entry is not None:
            assert self.archive is not None  # an archive entry always comes with its archive
            return self.archive.read(self.entry)
        assert self.loose_path is not None  # not from an archive: a loose file
        try:
            return self.loose_path.read_bytes()
        except OSError as e:
            raise FormatError(str(self.loose_path), None, "", f"cannot be read: {e.strerror or e}") from None

    @property
    def mtime(self) -> float | None:
        """Seconds since the epoch: the loose file's mtime now, or the archive entry's timeStamp."""
        if self.entry is not None:
            return float(self.entry.timestamp)
        st = self._stat()
        return st.st_mtime if st is not None else None

    @property
    def size(self) -> int | None:
        if self.entry is not None:
            return self.entry.real_size
        st = self._stat()
        return st.st_size if st is not None else None

    def _stat(self) -> os.stat_result | None:
        """The loose file's stat now (None when it has gone); only for a resource not in an archive."""
        assert self.loose_path is not None  # not from an archive: a loose file
        try:
            return os.stat(self.loose_path)
        except OSError:
            return None

    @property
    def in_archive(self) -> bool:
        return self.entry is not None

    def __str__(self) -> str:
        return self.display

    def __repr__(self) -> str:
        return f"Resource({self.display!r})"


# --------------------------------------------------------------------------- sources


class DataSource:
    """Base: ``find(rel) -> Resource | None``; ``display`` names the source in messages."""

    display: str = "?"

    def find(self, rel: str) -> Resource | None:  # pragma: no cover - interface
        raise NotImplementedError

    def exists(self, rel: str) -> bool:
        return self.find(rel) is not None

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.display!r})"


class FolderSource(DataSource):
    """Loose files under ``root``, found case-insensitively one path component at a time.

    Directory listings are cached and re-read when a directory's mtime changes. Where a
    case-sensitive disk holds several spellings (``R1`` and ``r1``), the exact spelling is
    tried first, then the others in sorted order.
    """

    def __init__(self, root):
        self.root = Path(os.fspath(root))
        if not self.root.is_dir():
            raise MissingFileError(f"{self.root}: no such folder")
        self.display = str(self.root)
        self._cache: dict[str, tuple[int, dict[str, list[tuple[str, bool]]]]] = {}

    def _listing(self, folder: str) -> dict[str, list[tuple[str, bool]]] | None:
        try:
            mt = os.stat(folder).st_mtime_ns
        except OSError:
            return None
        hit = self._cache.get(folder)
        if hit is not None and hit[0] == mt:
            return hit[1]
        names: dict[str, list[tuple[str, bool]]] = {}
        try:
            with os.scandir(folder) as it:
                for de in it:
                    try:
                        is_dir = de.is_dir()
                    except OSError:
                        is_dir = False
                    names.setdefault(_fold(de.name), []).append((de.name, is_dir))
        except OSError:
            return None
        for v in names.values():
            v.sort()
        self._cache[folder] = (mt, names)
        return names

    def _walk(self, folder: str, parts: list[str], spelled: list[str]) -> list[str] | None:
        listing = self._listing(folder)
        if not listing:
            return None
        want = parts[0]
        cands = listing.get(_fold(want), [])
        cands = sorted(cands, key=lambda c: c[0] != want)  # exact spelling first
        last = len(parts) == 1
        for name, is_dir in cands:
            path = os.path.join(folder, name)
            if last:
                try:
                    if stat.S_ISREG(os.stat(path).st_mode):
                        return spelled + [name]
                except OSError:
                    continue
            elif is_dir:
                found = self._walk(path, parts[1:], spelled + [name])
                if found is not None:
                    return found
        return None

    def find(self, rel: str) -> Resource | None:
        n = norm_rel(rel)
        if n is None:
            return None
        found = self._walk(str(self.root), n.split("\\"), [])
        if found is None:
            return None
        path = self.root.joinpath(*found)
        return Resource(str(path), "\\".join(found), self, loose_path=path)


class BigSource(DataSource):
    """The entries of one ``.big`` archive (opened once: TOC and names; data read on demand).

    Entries whose stored names are unsafe (``..``, absolute, drive) are never served.
    """

    def __init__(self, archive):
        from madview.formats import big as big_fmt

        self.archive = archive if isinstance(archive, big_fmt.BigArchive) else big_fmt.BigArchive(archive)
        self.path = self.archive.path
        self.display = str(self.archive.path)

    def find(self, rel: str) -> Resource | None:
        n = norm_rel(rel)
        if n is None:
            return None
        e = self.archive.find(n)
        if e is None or e.unsafe:
            return None
        return Resource(self.archive.member_display(e), e.name, self, archive=self.archive, entry=e)

    @property
    def findings(self):
        return self.archive.findings


def _archives_in(folder: Path) -> dict[str, Path]:
    try:
        names = os.listdir(folder)
    except OSError:
        return {}
    out = {}
    for name in sorted(names):
        low = name.lower()
        if low in ARCHIVE_NAMES and low not in out and (folder / name).is_file():
            out[low] = folder / name
    return out


def is_install_folder(folder) -> bool:
    """A folder holding ``Homeworld.big``, ``HomeworldDL.big`` (the demo) or ``Update.big``."""
    p = Path(os.fspath(folder))
    return p.is_dir() and bool(_archives_in(p))


class InstallSource(DataSource):
    """A Homeworld install folder, resolved in the order of Relic's game (BIG.md §7).

    For a name: Update.big's entry unless a loose copy is newer (loose mtime > the entry's
    timeStamp); else, when Update.big lacks the name, Homeworld.big's entry unless a loose
    copy is newer; otherwise the loose file under ``loose_root`` (default: the folder itself,
    the game's data directory). A name in Update.big with a newer loose copy reads the loose
    file, never Homeworld.big.
    """

    def __init__(self, folder, loose_root=None):
        self.folder = Path(os.fspath(folder))
        if not self.folder.is_dir():
            raise MissingFileError(f"{self.folder}: no such folder")
        found = _archives_in(self.folder)
        self.update = BigSource(found["update.big"]) if "update.big" in found else None
        main = found.get("homeworld.big") or found.get("homeworlddl.big")
        self.main = BigSource(main) if main else None
        self.loose = FolderSource(loose_root if loose_root is not None else self.folder)
        names = [s.archive.path.name for s in (self.update, self.main) if s]
        self.display = f"{self.folder} ({', '.join(names + ['newer loose files'])})"

    @property
    def archives(self) -> list[BigSource]:
        return [s for s in (self.update, self.main) if s]

    def find(self, rel: str) -> Resource | None:
        if norm_rel(rel) is None:
            return None
        loose = self.loose.find(rel)
        loose_mtime = loose.mtime if loose is not None else None

        def newer(res: Resource) -> bool:
            assert res.entry is not None  # found in an archive
            return loose_mtime is not None and res.entry.timestamp < loose_mtime

        u = self.update.find(rel) if self.update else None
        if u is not None and not newer(u):
            return u
        if u is None and self.main is not None:
            h = self.main.find(rel)
            if h is not None and not newer(h):
                return h
        return loose


class PinnedSource(DataSource):
    """Serves one relative path from another source and nothing else (the file a user named)."""

    def __init__(self, source: DataSource, rel: str):
        self.source = source
        self.rel = rel
        self._key = _fold(norm_rel(rel) or rel)
        self.display = source.display

    def find(self, rel: str) -> Resource | None:
        n = norm_rel(rel)
        if n is None or _fold(n) != self._key:
            return None
        return self.source.find(n)


def open_source(spec) -> DataSource:
    """A ``--data`` argument: a ``.big`` file, a Homeworld install folder, or a plain folder."""
    p = Path(os.fspath(spec))
    if p.is_file():
        return BigSource(p)
    if p.is_dir():
        return InstallSource(p) if is_install_folder(p) else FolderSource(p)
    raise MissingFileError(f"--data {spec}: no such folder or archive")


# --------------------------------------------------------------------------- search path


def shown_path(rel: str) -> str:
    """A game path (either slash) as messages print it: with ``/``, as on the user's disk."""
    return str(rel).replace("\\", "/")


def searched_place(source) -> str:
    """Where a source looks, for messages: a folder's absolute path, an archive's path."""
    inner = getattr(source, "source", None)
    if isinstance(source, PinnedSource) and inner is not None:
        return searched_place(inner)
    if isinstance(source, FolderSource):
        return str(source.root.absolute())
    if isinstance(source, InstallSource):
        return source.display.replace(str(source.folder), str(source.folder.absolute()), 1)
    return source.display


class SearchPath:
    """Sources in order; the first that has a file wins."""

    def __init__(self, sources=()):
        self.sources: list[DataSource] = list(sources)

    def find(self, rel: str) -> Resource | None:
        for s in self.sources:
            r = s.find(rel)
            if r is not None:
                return r
        return None

    def require(self, rel: str, what: str = "file") -> Resource:
        """The file, or :class:`MissingFileError` naming what was looked for and every place searched."""
        r = self.find(rel)
        if r is not None:
            return r
        shown = shown_path(rel)
        if norm_rel(rel) is None:
            raise MissingFileError(
                f"{what} {shown}: not looked up (it climbs above the data root or is absolute)"
            )
        raise MissingFileError(f"{what} {shown} not found (looked in {self.describe()})")

    def describe(self) -> str:
        """The places searched, in order, as real paths (folders absolute, never ``.``)."""
        seen = []
        for s in self.sources:
            where = searched_place(s)
            if where not in seen:
                seen.append(where)
        return ", ".join(seen) if seen else "no sources"

    def __iter__(self):
        return iter(self.sources)

    def __len__(self) -> int:
        return len(self.sources)

    def __repr__(self) -> str:
        return f"SearchPath([{self.describe()}])"


# --------------------------------------------------------------------------- command-line arguments

_BIG_COLON = re.compile(r"\.big:", re.IGNORECASE)


def _same_name_files(folder: str, name: str) -> list[str]:
    """Files in ``folder`` whose name equals ``name`` in any letter case: the exact spelling
    first, then the others sorted (as :class:`FolderSource` orders them)."""
    try:
        with os.scandir(folder) as it:
            found = sorted(de.name for de in it if _fold(de.name) == _fold(name) and _is_file(de))
    except OSError:
        return []
    return sorted(found, key=lambda n: n != name)


def _is_file(de) -> bool:
    try:
        return de.is_file()
    except OSError:
        return False


def resolve_archive(path: str) -> str | None:
    """``path`` when it is a file; else the file in its folder whose name matches in any letter
    case (``homeworld.BIG`` finds ``Homeworld.big`` on a case-sensitive disk); else None.

    Only the file name is matched that way: the folder must be spelt as it is on disk.
    """
    path = str(path)
    if os.path.isfile(path):
        return path
    folder, name = os.path.split(path)
    if not name:
        return None
    hits = _same_name_files(folder or ".", name)
    return os.path.join(folder, hits[0]) if hits else None


def _no_archive(archive: str) -> MissingFileError:
    """The error for an ``ARCHIVE.big:PATH`` whose archive is not there, with what is there."""
    folder, name = os.path.split(str(archive))
    shown = folder or "."
    if not os.path.isdir(shown):
        return MissingFileError(f"{archive}: no such archive (no folder {shown})")
    try:
        with os.scandir(shown) as it:
            bigs = sorted(de.name for de in it if de.name.lower().endswith(".big") and _is_file(de))
    except OSError:
        bigs = []
    there = f"; .big files there: {', '.join(bigs[:8])}{' ...' if len(bigs) > 8 else ''}" if bigs else ""
    return MissingFileError(
        f"{archive}: no such archive ({shown} has no file {name!r} in any letter case{there})"
    )


def split_archive_arg(arg: str) -> tuple[str, str] | None:
    """``"X/Homeworld.big:R1/Defender.shp"`` -> ``("X/Homeworld.big", "R1/Defender.shp")``, else None.

    The archive's file name is matched case-insensitively in its folder (:func:`resolve_archive`),
    and the archive part returned is the file as spelt on disk. With several ``.big:`` in the
    string, the first whose left side names an existing file wins; when none does, the first
    split is returned as written.
    """
    arg = str(arg)
    hits = [m.end() for m in _BIG_COLON.finditer(arg)]
    if not hits:
        return None
    for end in hits:
        found = resolve_archive(arg[: end - 1])
        if found is not None:
            return found, arg[end:]
    return arg[: hits[0] - 1], arg[hits[0] :]


def parse_ship_arg(arg: str, data_args=()) -> tuple[SearchPath, str]:
    """Turn a command line's ship argument and ``--data`` options into (search path, relative path).

    - ``ARCHIVE.big:PATH``: ``PATH`` inside that archive.
    - a file on disk, ``X/R1/Foo.shp``: the data root is ``X`` (the race directory's parent) and
      the path is ``R1\\Foo.shp``, so race-relative mesh paths and ``--data`` archives agree
      (``R1\\Foo\\Rl0\\LOD0\\Foo.geo``). When ``X`` is a Homeworld install folder, its archives
      are searched after the loose files.
    - otherwise, with ``--data``: a relative path looked up in the data sources
      (``madview --data ~/Homeworld R1/Defender.shp``).

    ``--data SOURCE`` (repeatable, first wins; a folder, an install folder or a ``.big``) comes
    before the ship's own source, so a mod folder overrides an archive's meshes. The file the
    user named is the exception: it is always read from where it was named.
    """
    data = [open_source(d) for d in (data_args or ())]
    split = None if os.path.isfile(arg) else split_archive_arg(arg)
    if split is not None:
        archive, inner = split
        if not os.path.isfile(archive):
            raise _no_archive(archive)
        own = BigSource(archive)
        rel = norm_rel(inner)
        if rel is None:
            raise UsageError(f"{arg}: name a file inside the archive, e.g. {archive}:R1\\Defender.shp")
        hit = own.find(rel)
        rel = hit.rel if hit is not None else rel  # the stored spelling: "R1\\Vector.shp"
        return SearchPath([PinnedSource(own, rel), *data, own]), rel
    p = Path(arg)
    if p.is_file():
        if p.suffix.lower() == ".big":
            raise UsageError(f"{arg} is an archive: name a file inside it, e.g. {arg}:R1\\Defender.shp")
        folder = p.parent
        if folder.name in ("", ".", ".."):
            folder = p.absolute().parent
        race = folder.name
        root = folder.parent if race else folder
        rel = f"{race}\\{p.name}" if race else p.name
        own_sources: list[DataSource] = [FolderSource(root)]
        if is_install_folder(root):
            own_sources.append(InstallSource(root))
        return SearchPath([PinnedSource(own_sources[0], rel), *data, *own_sources]), rel
    if p.is_dir():
        raise UsageError(f"{arg} is a folder: name a .shp, .geo, .peo or .mad file")
    if data:
        rel = norm_rel(arg)
        if rel is None:
            raise UsageError(f"{arg}: a path inside the data sources must be relative and stay inside them")
        return SearchPath(data), rel
    raise MissingFileError(f"{arg}: no such file (give --data SOURCE to look it up in a folder or archive)")
