"""The baseline folder on disk: the manifest, pixel hashes, per-backend alternates, safe writes.

Writes are atomic (a temporary file in the same folder, then ``os.replace``), so a reader
(another pytest-xdist worker, a second ``madview snapshot`` run) sees the old file or the
new one, never half of one. Read-modify-write of a manifest happens under :func:`locked`,
an exclusive lock on the folder, so two writers merge instead of
clobbering each other's entries (an flock on the folder itself).

Pixel hashes: ``pixels_sha256`` is the SHA-256 of the image's RGBA8 pixels, rows top to
bottom, no header (an RGB image counts as opaque); it does not depend on how a PNG is
compressed. ``sha256`` is the hash of the PNG file as stored.

Alternates: an image entry may carry ``alternates``, keyed by renderer string (the GL
driver's ``GL_RENDERER``, see :meth:`SnapshotRenderer.renderer_string`), each with its own
``pixels_sha256`` and ``file`` (a PNG under ``_alternates/``, the primary's own file when
the pixels are the same, or null when recorded with ``--hashes-only``).
"""

from __future__ import annotations

import contextlib
import fnmatch
import hashlib
import importlib
import json
import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeGuard

from madview.safefile import create_beside

MANIFEST = "manifest.json"
LOCK = ".madview.lock"
ALTERNATES_DIR = "_alternates"
PRIMARY = "primary"


def sha256_file(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def pixels_sha256(img) -> str:
    """SHA-256 of an image's RGBA8 pixels (rows top to bottom, no header)."""
    import numpy as np

    from madview.qa.imagecompare import _rgba

    return hashlib.sha256(np.ascontiguousarray(_rgba(img)).tobytes()).hexdigest()


def atomic_write(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and os.replace
    (with the permissions a plain open() would give, not mkstemp's 0600)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = create_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def write_json(path: Path, doc) -> Path:
    return atomic_write(path, (json.dumps(doc, indent=2) + "\n").encode("utf-8"))


def read_json(path: Path):
    """A JSON file's value, or None when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text("utf-8"))
    except (OSError, ValueError):
        return None


def _flock(system: str | None = None):
    """The POSIX ``fcntl`` module where the system (``os.name`` unless given) has one: it locks
    the folder itself. Else None: Windows has no flock and cannot open a folder as a file, so
    it takes the lock file."""
    if (os.name if system is None else system) != "posix":
        return None
    try:
        return importlib.import_module("fcntl")
    except ImportError:
        return None


@contextlib.contextmanager
def locked(folder: Path, timeout: float = 120.0) -> Iterator[None]:
    """An exclusive lock on ``folder``: on POSIX an flock on the directory itself (no lock file
    is left in a baseline folder, and a killed process lets go of it); elsewhere an O_EXCL
    ``.madview.lock`` file in it, waited for up to ``timeout`` seconds."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fcntl = _flock()
    if fcntl is None:
        with _lock_file(folder, timeout):
            yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


@contextlib.contextmanager
def _lock_file(folder: Path, timeout: float) -> Iterator[None]:
    """Where flock is missing (Windows): an O_EXCL ``.madview.lock`` file in ``folder``, waited for."""
    end = time.monotonic() + timeout
    excl = folder / LOCK
    while True:
        try:
            fd = os.open(excl, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            break
        except FileExistsError:
            if time.monotonic() > end:
                raise TimeoutError(
                    f"{excl}: held for over {timeout:.0f} s (remove it if no madview runs)"
                ) from None
            time.sleep(0.05)
    try:
        yield
    finally:
        os.close(fd)
        os.unlink(excl)


def dict_at(doc: dict, key: str) -> dict:
    """``doc[key]`` when it is a JSON object, else a new empty one (a manifest is read as found)."""
    value = doc.get(key)
    return value if isinstance(value, dict) else {}


def read_manifest(folder: Path) -> dict | None:
    doc = read_json(Path(folder) / MANIFEST)
    return doc if isinstance(doc, dict) else None


def alternate_folder(renderer: str) -> str:
    """``_alternates/SLUG``: a file-name-safe, unique folder for one renderer string."""
    slug = re.sub(r"[^A-Za-z0-9]+", "-", renderer).strip("-").lower()[:40] or "renderer"
    return f"{ALTERNATES_DIR}/{slug}-{hashlib.sha256(renderer.encode('utf-8')).hexdigest()[:8]}"


@dataclass(frozen=True)
class Baseline:
    """What one image is compared with: a PNG (or none) and a pixel hash (or none), and whose."""

    file: str | None  # relative to the baseline folder
    pixels_sha256: str | None
    renderer: str  # PRIMARY or the alternate's renderer string
    size: tuple[int, int] | None = None


def pick_alternate(manifest: dict | None, renderer: str) -> tuple[str, str]:
    """(the key compare uses for ``renderer``, why): the manifest's primary when it was recorded
    on ``renderer`` or no alternate matches; else the alternate whose key equals ``renderer``,
    else the first whose key is a glob matching it (``llvmpipe*``)."""
    if not isinstance(manifest, dict):
        return PRIMARY, "no manifest"
    primary = str(manifest.get("gl_renderer") or "")
    keys = dict_at(manifest, "alternates")
    if renderer == primary:
        return PRIMARY, f"recorded on this renderer ({renderer})"
    if renderer in keys:
        return renderer, f"alternate for {renderer}"
    for k in keys:
        if fnmatch.fnmatchcase(renderer, str(k)):
            return str(k), f"alternate {k} (matches {renderer})"
    return (
        PRIMARY,
        f"no alternate for {renderer}: the primary, recorded on {primary or 'an unknown renderer'}",
    )


def baseline_for(entry: dict | None, key: str, stem_file: str) -> Baseline:
    """The :class:`Baseline` of one manifest image entry for alternate ``key`` (PRIMARY: the
    entry itself). A view's alternate missing for this image falls back to the primary."""
    if not isinstance(entry, dict):
        return Baseline(stem_file, None, PRIMARY)
    size = entry.get("size")
    size = tuple(size) if isinstance(size, list) and len(size) == 2 else None
    alts = dict_at(entry, "alternates")
    if key != PRIMARY and isinstance(alts.get(key), dict):
        a = alts[key]
        return Baseline(
            a.get("file") if isinstance(a.get("file"), str) else None,
            a.get("pixels_sha256") if isinstance(a.get("pixels_sha256"), str) else None,
            key,
            size,
        )
    f = entry.get("file") if isinstance(entry.get("file"), str) else stem_file
    if entry.get("sha256") is None and entry.get("pixels_sha256"):
        f = None  # recorded with --hashes-only: no PNG
    return Baseline(
        f, entry.get("pixels_sha256") if isinstance(entry.get("pixels_sha256"), str) else None, PRIMARY, size
    )


def safe_name(name: object) -> TypeGuard[str]:
    """A manifest's file name that stays inside the folder (one level of _alternates/ allowed)."""
    if not isinstance(name, str) or not name.endswith(".png") or "\\" in name or name.startswith("/"):
        return False
    parts = name.split("/")
    if len(parts) == 1:
        return parts[0] not in ("", ".", "..")
    return len(parts) == 3 and parts[0] == ALTERNATES_DIR and all(p not in ("", ".", "..") for p in parts)
