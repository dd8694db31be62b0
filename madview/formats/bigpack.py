"""Writing classic ``RBF1.23`` archives from a folder: ``madview pack`` (BIG.md).

The layout is what Relic's archive tool makes when run inside the data directory
(``biggie -f MOD.big @list``; BIG.md §1-5), reproduced from the facts only:

* 15-byte header, flags = 1 (TOC sorted), then the 32-byte classic TOC entries sorted ascending
  by (nameCRC1, nameCRC2) as unsigned 32-bit numbers (the game binary-searches that pair);
* then, in file-list order (the names sorted byte by byte, as the tool's list is, so
  ``Misc\\Shell.txt`` comes before ``Misc\\mixed.bin``), each file's encrypted name, one 0 byte
  and its data; the first blob right after the TOC;
* names relative to the folder packed, with their case kept and ``\\`` separators
  (``R1\\Defender.shp``); the CRCs are those of the lookup key (lower case, ``\\``) in the
  shipped game's variant by default (CRC2 over ``key[h:2h]``), or HomeworldSDL's (``crc_variant``);
* timeStamp = the file's mtime (Unix seconds), which the game compares with loose files;
* compression: ``auto`` stores LZSS (BIG.md §6, the package's encoder) where it makes the entry
  smaller, ``all`` wherever the file is not empty, ``none`` never; padding bytes are 0.

Refused: names that are not latin-1, longer than 255 bytes, or whose lookup keys (or CRC pairs,
which the game's lookup cannot tell apart) collide; files over 4 GiB; an archive bigger than
4 GiB (offsets are 32-bit).
"""

from __future__ import annotations

import os
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import MadviewError
from madview.formats import lzss
from madview.formats.big import (
    CLASSIC_DTYPE,
    CRC_SHIPPED,
    CRC_VARIANTS,
    FLAG_SORTED,
    HEADER_SIZE,
    MAGIC,
    MAX_NAME_LENGTH,
    encrypt_name,
    lookup_key,
    name_crcs,
)

COMPRESS_MODES = ("auto", "none", "all")
#: LZSS search depth: 256 candidates reach within a few bytes of Relic's tool on text and meshes
LZSS_CHAIN = 256


@dataclass
class PackEntry:
    name: str  # stored name, backslashes, case kept
    source: Path | None
    real_size: int
    stored_size: int
    compressed: bool
    timestamp: int
    crc1: int
    crc2: int


@dataclass
class PackResult:
    path: Path | None
    entries: list[PackEntry]
    size: int
    seconds: float
    crc_variant: str = CRC_SHIPPED
    warnings: list[str] = field(default_factory=list)

    @property
    def real_bytes(self) -> int:
        return sum(e.real_size for e in self.entries)

    @property
    def stored_bytes(self) -> int:
        return sum(e.stored_size for e in self.entries)

    def to_dict(self) -> dict:
        return {
            "archive": str(self.path) if self.path else None,
            "files": len(self.entries),
            "size": self.size,
            "real_bytes": self.real_bytes,
            "stored_bytes": self.stored_bytes,
            "ratio": (self.stored_bytes / self.real_bytes) if self.real_bytes else 1.0,
            "compressed": sum(e.compressed for e in self.entries),
            "crc_variant": self.crc_variant,
            "seconds": self.seconds,
            "entries": [
                {
                    "name": e.name,
                    "real_size": e.real_size,
                    "stored_size": e.stored_size,
                    "compressed": e.compressed,
                    "timestamp": e.timestamp,
                }
                for e in self.entries
            ],
        }


def stored_name(rel: str) -> str:
    """A relative path as the archive stores it: ``\\`` separators, case kept, no leading separator."""
    parts = [p for p in rel.replace("\\", "/").split("/") if p not in ("", ".")]
    if any(p == ".." for p in parts):
        raise MadviewError(f"{rel!r}: '..' cannot be stored in an archive")
    return "\\".join(parts)


def collect(folder) -> list[tuple[str, Path]]:
    """Every regular file under ``folder`` (links followed to files inside ``folder``, not to
    folders; hidden files and names ending in ``.tmp`` skipped) as ``(stored name, path)``, in
    file-list order. A link to a file outside ``folder`` is refused (a MadviewError naming it):
    pack stores only what lies in the folder it was given, as extract writes only there."""
    from madview.safefile import inside

    root = Path(folder)
    if not root.is_dir():
        raise MadviewError(
            f"{root}: not a folder (pack takes the data folder that holds R1\\..., Resources\\..., and so on)"
        )
    out = []
    outside: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if f.startswith(".") or f.endswith(".tmp"):
                continue
            p = Path(dirpath) / f
            if not p.is_file():
                continue
            if p.is_symlink() and not inside(p, root):
                outside.append(p)
                continue
            rel = p.relative_to(root).as_posix()
            out.append((stored_name(rel), p))
    if outside:
        more = f" (and {len(outside) - 1} more)" if len(outside) > 1 else ""
        raise MadviewError(
            f"{outside[0]}: a symbolic link to {os.path.realpath(outside[0])!r}, outside {root}{more}: "
            "pack stores only files inside the folder (copy the file in, or remove the link)"
        )
    return order(out)


def order(items):
    """File-list order: stored names sorted byte by byte (latin-1), as biggie's list is."""
    return sorted(items, key=lambda it: _name_bytes(it[0]))


def _name_bytes(name: str) -> bytes:
    try:
        return name.encode("latin-1")
    except UnicodeEncodeError:
        raise MadviewError(
            f"{name!r}: the game's archive names are latin-1 (8-bit) text; rename the file"
        ) from None


def build(
    files, *, compress: str = "auto", crc_variant: str = CRC_SHIPPED, sort: bool = True, progress=None
) -> tuple[bytes, list[PackEntry]]:
    """The archive bytes for ``files``: ``(stored name, data bytes | Path[, timestamp])`` in blob order."""
    if compress not in COMPRESS_MODES:
        raise MadviewError(f"--compress {compress!r}: expected one of {', '.join(COMPRESS_MODES)}")
    if crc_variant not in CRC_VARIANTS:
        raise MadviewError(f"crc variant {crc_variant!r}: expected one of {', '.join(CRC_VARIANTS)}")
    items = list(files)
    n = len(items)
    seen_key: dict[bytes, str] = {}
    seen_crc: dict[tuple[int, int], str] = {}
    entries: list[PackEntry] = []
    blobs: list[bytes] = []
    pos = HEADER_SIZE + n * CLASSIC_DTYPE.itemsize
    for k, it in enumerate(items):
        name, src = it[0], it[1]
        stamp = it[2] if len(it) > 2 else None
        nb = _name_bytes(name)
        if not 0 < len(nb) <= MAX_NAME_LENGTH:
            raise MadviewError(f"{name!r}: a stored name is 1..{MAX_NAME_LENGTH} bytes, this is {len(nb)}")
        key = lookup_key(nb)
        if key in seen_key:
            raise MadviewError(
                f"{name!r} and {seen_key[key]!r} are the same name to the game (case and separators "
                "do not count); keep one"
            )
        seen_key[key] = name
        crc = name_crcs(key, crc_variant)
        if crc in seen_crc:
            raise MadviewError(
                f"{name!r} and {seen_crc[crc]!r} have the same name CRCs: the game cannot tell them "
                "apart; rename one"
            )
        seen_crc[crc] = name
        if isinstance(src, (str, os.PathLike)):
            path = Path(src)
            try:
                data = path.read_bytes()
                st = path.stat()
            except OSError as exc:
                raise MadviewError(f"{path}: cannot read ({exc.strerror or exc})") from None
            if stamp is None:
                stamp = int(st.st_mtime)
        else:
            path = None
            data = bytes(src)
        stamp = int(stamp or 0) & 0xFFFFFFFF
        if len(data) >= 1 << 32:
            raise MadviewError(f"{name!r}: {len(data)} bytes; an archive entry holds under 4 GiB")
        stored, comp = data, False
        if compress != "none" and data:
            enc = lzss.encode(data, max_chain=LZSS_CHAIN)
            if compress == "all" or len(enc) < len(data):
                stored, comp = enc, True
        entries.append(PackEntry(name, path, len(data), len(stored), comp, stamp, crc[0], crc[1]))
        blobs += [encrypt_name(nb), b"\0", stored]
        pos += len(nb) + 1 + len(stored)
        if pos >= 1 << 32:
            raise MadviewError(f"the archive passes 4 GiB at {name!r}: split it (offsets are 32-bit)")
        if progress is not None:
            progress(k + 1, n)
    toc = np.zeros(n, CLASSIC_DTYPE)
    off = HEADER_SIZE + n * CLASSIC_DTYPE.itemsize
    for i, e in enumerate(entries):
        toc[i] = (
            e.crc1,
            e.crc2,
            len(_name_bytes(e.name)),
            b"\0\0",
            e.stored_size,
            e.real_size,
            off,
            e.timestamp,
            1 if e.compressed else 0,
            b"\0\0\0",
        )
        off += len(_name_bytes(e.name)) + 1 + e.stored_size
    if sort:
        toc = toc[np.lexsort((toc["crc2"], toc["crc1"]))]
    header = MAGIC + struct.pack("<ii", n, FLAG_SORTED if sort else 0)
    return header + toc.tobytes() + b"".join(blobs), entries


def pack(
    folder, out, *, compress: str = "auto", crc_variant: str = CRC_SHIPPED, force: bool = False, progress=None
) -> PackResult:
    """Pack every file under ``folder`` into ``out``; refuses to overwrite ``out`` unless ``force``
    and never packs ``out`` itself when it lies inside ``folder``."""
    from madview.safefile import refuse_existing, write_files

    out = refuse_existing(out, force)
    t0 = time.perf_counter()
    files = collect(folder)
    out_res = out.resolve()
    files = [(n, p) for n, p in files if p.resolve() != out_res]
    if not files:
        raise MadviewError(f"{folder}: no files to pack")
    data, entries = build(files, compress=compress, crc_variant=crc_variant, progress=progress)
    try:
        write_files({out: data}, force)
    except OSError as e:
        raise MadviewError(f"{out}: cannot write ({e.strerror or e})") from None
    return PackResult(out, entries, len(data), time.perf_counter() - t0, crc_variant)
