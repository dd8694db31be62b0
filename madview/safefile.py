"""Writing the files a user named, and nothing else: the one output-safety policy every writer
(render, export, import, pack, extract, snapshot, the viewer's screenshot) follows.

* A name that is taken — a file, or a symbolic link, even one whose target is gone — is not
  overwritten unless asked (``--force``): :class:`OutputExistsError`, one message for every
  command.
* A target that is a folder, or that lies in a folder that does not exist, is refused
  (:class:`UsageError`): madview creates no folder the user did not ask for.
* Nothing is written through a symbolic link: with ``force`` the bytes go to a temporary file
  beside the target that then replaces the *name* (the link is replaced, its target left alone).
* Under an output folder (extract, import), every folder level is checked before anything is
  made below it: a level that is a symbolic link leading outside the output folder, or a file,
  stops the write (:func:`folder_problem`, :func:`make_folders`). Nothing is written outside the
  folder the user named.

:func:`check_targets` (or :func:`refuse_existing` for one file) checks before the work starts, so a
refusal costs nothing (:func:`refuse_taken` alone where the folders are made later); :func:`write_files` writes several files all or nothing, :func:`write_new`
one file, created exclusively (``O_CREAT | O_EXCL | O_NOFOLLOW``: a file or link that appeared
meanwhile is not touched). No GL and nothing heavy is imported here.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from madview.errors import MadviewError, UsageError

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "OutputExistsError",
    "check_targets",
    "create_beside",
    "folder_problem",
    "inside",
    "make_folders",
    "png_bytes",
    "refuse_existing",
    "refuse_taken",
    "temp_beside",
    "write_files",
    "write_new",
]

StrPath = str | os.PathLike[str]


class OutputExistsError(MadviewError):
    """An output's name is taken (a file or a link) and ``force`` was not given."""


def _folder(p: Path) -> Path:
    return p.parent if str(p.parent) else Path(".")


def inside(path: StrPath, root: StrPath) -> bool:
    """Whether ``path`` lies in the folder ``root``, both with every link resolved."""
    p, r = os.path.realpath(path), os.path.realpath(root)
    try:
        return os.path.commonpath([p, r]) == r
    except ValueError:  # another drive (Windows)
        return False


def folder_problem(root: StrPath, folder: StrPath) -> str | None:
    """Why ``folder`` (``root`` or a folder below it, named through it) cannot hold output: the
    first level below ``root`` that exists and leads outside ``root`` (a symbolic link), or is not
    a folder. None when every existing level is a folder inside ``root`` (the missing ones
    :func:`make_folders` makes)."""
    root, folder = Path(root), Path(folder)
    here = root
    for part in folder.relative_to(root).parts:
        here = here / part
        if not os.path.lexists(here):
            return None  # nothing exists below a missing level
        if not inside(here, root):
            return f"{here} leads outside {root} (a symbolic link): nothing is written there"
        if not here.is_dir():
            return f"{here} exists and is not a folder"
    return None


def make_folders(root: StrPath, folder: StrPath) -> str | None:
    """Make ``folder`` below ``root`` one level at a time, each level checked
    (:func:`folder_problem`) before anything is made below it. Returns why it stopped, or None."""
    root, folder = Path(root), Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    here = root
    for part in folder.relative_to(root).parts:
        here = here / part
        if os.path.lexists(here):
            why = folder_problem(root, here)
            if why:
                return why
            continue
        here.mkdir()
    return None


def refuse_taken(paths: Iterable[StrPath], force: bool = False, option: str = "--force") -> None:
    """The policy's one rule and message: unless ``force``, :class:`OutputExistsError` naming the
    first of ``paths`` whose name is taken (by a file, folder or link, even a dangling one) and
    how many more are."""
    taken = [] if force else [Path(p) for p in paths if os.path.lexists(p)]
    if taken:
        link = " (a symbolic link)" if taken[0].is_symlink() else ""
        more = f" (and {len(taken) - 1} more)" if len(taken) > 1 else ""
        raise OutputExistsError(f"{taken[0]}{link} already exists{more}; use {option} to overwrite")


def check_targets(paths: Iterable[StrPath], force: bool = False, option: str = "--force") -> list[Path]:
    """The targets as Paths, after the policy's checks: UsageError for a folder or a missing
    folder, then :func:`refuse_taken`."""
    out = [Path(p) for p in paths]
    for p in out:
        if p.is_dir() and not p.is_symlink():
            raise UsageError(f"{p} is a folder; cannot write a file there")
        if not _folder(p).is_dir():
            raise UsageError(
                f"{p}: the folder {str(_folder(p))!r} does not exist (madview creates no folders here)"
            )
    refuse_taken(out, force, option)
    return out


def refuse_existing(path: StrPath, force: bool = False, option: str = "--force") -> Path:
    """:func:`check_targets` of one file: the target as a Path."""
    return check_targets([path], force, option)[0]


def create_beside(path: StrPath, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new, empty file beside ``path`` to write what then replaces it: ``(fd, its path)``, open
    for writing. Its name is hidden and its own (``.NAME.<12 random hex digits>SUFFIX``); it is
    created exclusively, never through a link, with the mode a plain open() gives (0o666 less
    the umask; mkstemp's 0o600 is for secrets). What ``tempfile.mkstemp`` does, without the
    imports it brings (shutil, random: milliseconds of every render's start-up)."""
    p = Path(path)
    parent = _folder(p)
    flags = os.O_RDWR | os.O_CREAT | os.O_EXCL
    for extra in ("O_NOFOLLOW", "O_CLOEXEC", "O_BINARY"):
        flags |= getattr(os, extra, 0)
    for _ in range(100):
        tmp = parent / f".{p.name[:100]}.{os.urandom(6).hex()}{suffix}"
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"{parent}: no unused temporary name beside {p.name} after 100 tries")


def temp_beside(path: StrPath, suffix: str = ".tmp") -> Path:
    """:func:`create_beside`, closed: the name of a new empty file to write and then move onto ``path``."""
    fd, name = create_beside(path, suffix)
    os.close(fd)
    return name


def write_files(contents: dict[Path, bytes], force: bool = False, option: str = "--force") -> list[Path]:
    """Write every file through a temporary name beside it, then rename each into place (all or
    nothing: a failure leaves no temporary file and no target written). Checks the targets
    (:func:`check_targets`) before writing anything. Returns the paths."""
    paths = check_targets(contents, force, option)
    tmps: list[tuple[Path, Path]] = []
    try:
        for p, data in zip(paths, contents.values()):
            fd, tmp = create_beside(p)
            tmps.append((tmp, p))
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        for tmp, p in tmps:
            os.replace(tmp, p)  # replaces the name: a link there is replaced, never followed
    except BaseException:
        for tmp, _p in tmps:
            tmp.unlink(missing_ok=True)
        raise
    return paths


def write_new(path: StrPath, data: bytes, force: bool = False, option: str = "--force") -> Path:
    """Write ``data`` to ``path`` as :func:`refuse_existing` allows; returns the Path. Without
    ``force`` the file is created exclusively, so one that appeared since the check is kept."""
    p = refuse_existing(path, force, option)
    if force:
        return write_files({p: data}, True, option)[0]
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(p, flags, 0o666)
    except FileExistsError:
        raise OutputExistsError(
            f"{p} appeared while madview ran: not overwritten; use {option} to overwrite"
        ) from None
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    return p


def png_bytes(image: np.ndarray) -> bytes:
    """An RGB(A) uint8 image as PNG bytes (Pillow)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()
