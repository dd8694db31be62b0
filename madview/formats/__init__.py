"""Pure readers and writers, one module per format. No GL here.

:data:`FORMATS` is the one table of the file kinds madview reads, keyed by extension (like
trimesh's ``exchange`` loaders). Ship loading (:mod:`madview.ship`), ``madview info`` and
``madview check`` dispatch through it, so a new format — a Homeworld Remastered ``.hod``, say —
is one module in this package with ``read(source)`` (and ``write(obj)`` where it is written)
plus one :func:`register` line below. Ship loading reads each file a ``.shp`` leads to (LOD,
meshes, textures, ``.mad``) through :func:`for_role`. A module may also define ``summary(obj) -> dict`` for
``madview info``; otherwise info shows what it knows of the kind.

Importing this package imports no format module: :meth:`FileFormat.module` loads one on first use.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import PurePosixPath
from types import ModuleType

__all__ = ["FORMATS", "FileFormat", "by_extension", "extensions", "for_role", "format_of", "register"]

#: what a file is for, as ship loading sees it
SHIP, MESH, ANIMATION, TEXTURE, LOD, ARCHIVE = "ship", "mesh", "animation", "texture", "lod", "archive"


@dataclass(frozen=True)
class FileFormat:
    """One file kind: its extension, short kind name, module and role."""

    ext: str  #: ".mad" (lower case, with the dot)
    kind: str  #: "mad": the name ``info --json`` and findings use
    module_name: str  #: "madview.formats.mad"
    role: str  #: SHIP, MESH, ANIMATION, TEXTURE, LOD or ARCHIVE
    description: str

    def module(self) -> ModuleType:
        return importlib.import_module(self.module_name)

    def read(self, source):
        """``module.read(source)``: a path, bytes or a resolved resource."""
        return self.module().read(source)


FORMATS: dict[str, FileFormat] = {}


def register(fmt: FileFormat) -> FileFormat:
    FORMATS[fmt.ext.lower()] = fmt
    return fmt


def extension(name: str) -> str:
    """The lower-case extension of a path or game path (``\\`` or ``/`` separated)."""
    return PurePosixPath(str(name).replace("\\", "/")).suffix.lower()


def format_of(name: str) -> FileFormat | None:
    """The registered format of a file name, or None."""
    return FORMATS.get(extension(name))


def by_extension(ext: str) -> FileFormat | None:
    return FORMATS.get(ext.lower())


def for_role(role: str, name: str = "") -> FileFormat:
    """The format that reads a file of ``role`` named ``name``: the one registered for its
    extension when that has the role, else the role's first (ship loading reads what a
    ``LODFile`` line names as a LOD, whatever its extension, as the game does)."""
    fmt = format_of(name)
    if fmt is not None and fmt.role == role:
        return fmt
    for fmt in FORMATS.values():
        if fmt.role == role:
            return fmt
    raise KeyError(f"no format registered for the role {role!r}")


def extensions(*roles: str) -> tuple[str, ...]:
    """The registered extensions (of the given roles), in registration order."""
    return tuple(e for e, f in FORMATS.items() if not roles or f.role in roles)


register(
    FileFormat(
        ".shp", "shp", "madview.formats.shp", SHIP, "ship script: LOD file, animation groups, thresholds"
    )
)
register(FileFormat(".lod", "lod", "madview.formats.lod", LOD, "levels of detail: one mesh per level"))
register(
    FileFormat(".geo", "geo", "madview.formats.geo", MESH, "mesh: object hierarchy, polygons, materials")
)
register(FileFormat(".peo", "geo", "madview.formats.geo", MESH, "mesh (the .geo layout under another name)"))
register(FileFormat(".mad", "mad", "madview.formats.mad", ANIMATION, "mesh animation: clips and TCB tracks"))
register(FileFormat(".lif", "lif", "madview.formats.lif", TEXTURE, "texture, with team-colour flags"))
register(FileFormat(".big", "big", "madview.formats.big", ARCHIVE, "archive of game files (RBF1.23)"))
