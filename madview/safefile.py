"""Writing a file the user named, and nothing else: never over an existing file unless asked,
never through a symbolic link, never into a folder madview made up.

:func:`refuse_existing` checks a target before the work starts (so a refusal costs nothing);
:func:`write_new` writes it at the end: without ``force`` the file is created exclusively
(``O_CREAT | O_EXCL | O_NOFOLLOW``: a file or link that appeared meanwhile is not touched); with
``force`` the bytes go to a temporary file beside the target that then replaces the *name* (a
symbolic link there is replaced, its target left alone).
"""

from __future__ import annotations

import os
from pathlib import Path

from madview.errors import MadviewError


class OutputExists(MadviewError):
    """The target exists and ``force`` was not given."""


def refuse_existing(path, force: bool = False, option: str = "--force") -> Path:
    """The target as a Path; MadviewError when it cannot or must not be written."""
    p = Path(path)
    if p.is_dir() and not p.is_symlink():
        raise MadviewError(f"{p} is a folder: name a file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise MadviewError(
            f"{p}: the folder {str(parent)!r} does not exist (madview creates no folders here)"
        )
    if os.path.lexists(p) and not force:
        what = "a symbolic link" if p.is_symlink() else "a file"
        raise OutputExists(
            f"{p} exists ({what}): not overwritten; give {option} to replace it, or another name"
        )
    return p


def create_beside(path, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new, empty file beside ``path`` to write what then replaces it: ``(fd, its path)``, open
    for writing. Its name is hidden and its own (``.NAME.<12 random hex digits>SUFFIX``); it is
    created exclusively, never through a link, with the mode a plain open() gives (0o666 less
    the umask; mkstemp's 0o600 is for secrets). What ``tempfile.mkstemp`` does, without the
    imports it brings (shutil, random: milliseconds of every render's start-up)."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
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


def write_new(path, data: bytes, force: bool = False, option: str = "--force") -> Path:
    """Write ``data`` to ``path`` as :func:`refuse_existing` allows; returns the Path."""
    p = refuse_existing(path, force, option)
    if not force:
        flags = (
            os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_BINARY", 0)
        )
        try:
            fd = os.open(p, flags, 0o666)
        except FileExistsError:
            raise OutputExists(
                f"{p} appeared while madview ran: not overwritten; give {option} to replace it"
            ) from None
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        return p
    fd, tmp = create_beside(p)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, p)  # replaces the name: a link there is replaced, never followed
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return p


def png_bytes(image) -> bytes:
    """An RGB(A) uint8 image as PNG bytes (Pillow)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    return buf.getvalue()
