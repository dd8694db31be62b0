"""madview extract ARCHIVE [GLOB] -o DIR [--force]: copy entries of a .big archive to a folder."""

from __future__ import annotations

import argparse
import itertools
import os
import sys
from pathlib import Path

from madview.errors import MadviewError, UsageError

NAME = "extract"
HELP = "extract entries of a .big archive into a folder"
DESCRIPTION = (
    "Write the entries of a Homeworld .big archive (all, or those matching GLOB in any case with "
    "either slash) under DIR, byte for byte, each with its archive time stamp as mtime. Existing "
    "files are kept unless --force. Nothing is ever written outside DIR: entries whose stored names "
    "climb out ('..'), are absolute or name a drive are skipped and reported, and symbolic links "
    "are never written through."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("archive", metavar="ARCHIVE", help="a .big file")
    p.add_argument("glob", nargs="?", metavar="GLOB", help="only entries matching this pattern")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder to extract into (created)")
    p.add_argument("--force", action="store_true", help="overwrite existing files")
    p.add_argument("-v", "--verbose", action="store_true", help="print each file written")


class _Dirs:
    """Directory components matched case-insensitively to what already exists (or was made)."""

    def __init__(self, root: Path):
        self.root = root
        self.known: dict[tuple, str] = {}

    def spell(self, parts: list[str]) -> list[str]:
        out: list[str] = []
        for i, part in enumerate(parts):
            key = tuple(p.lower() for p in parts[: i + 1])
            name = self.known.get(key)
            if name is None:
                name = part
                here = self.root.joinpath(*out)
                try:
                    for existing in sorted(os.listdir(here)):
                        if existing.lower() == part.lower() and (here / existing).is_dir():
                            name = existing
                            break
                except OSError:
                    pass
                self.known[key] = name
            out.append(name)
        return out


def run(args: argparse.Namespace) -> int:
    from madview.formats.big import BigArchive, unsafe_reason
    from madview.safefile import make_folders, refuse_taken

    arc = BigArchive(args.archive)
    entries = arc.glob(args.glob)
    if not entries:
        if args.glob:
            raise UsageError(f"{arc.display}: no entry matches {args.glob!r}")
        print(f"madview: {arc.display} is empty: nothing to extract", file=sys.stderr)
        return 0
    out = Path(args.output)
    if os.path.islink(out) and not out.exists():
        raise UsageError(
            f"-o {out}: is a symbolic link to {os.readlink(out)!r}, which does not exist: name a folder"
        )
    if out.exists() and not out.is_dir():
        raise UsageError(f"-o {out}: exists and is not a folder")
    dirs = _Dirs(out)
    plan = []
    problems = []
    chosen = {e.index for e in entries}
    for idx, win in sorted(arc.shadowed.items()):
        if win.index in chosen:
            problems.append(
                f"skipped {arc.member_display(arc.entries[idx])}: the same name as entry {win.index} "
                f"{win.name!r}, which the game reads (see 'madview check {arc.display}')"
            )
    for e in entries:
        why = unsafe_reason(e.name)
        parts = [p for p in e.name.replace("/", "\\").split("\\") if p not in ("", ".")]
        if why is None and not parts:
            why = "has no file name"
        if why:
            problems.append(f"skipped {arc.member_display(e)}: the stored name {why}")
            continue
        parts = dirs.spell(parts[:-1]) + [parts[-1]]
        plan.append((e, out.joinpath(*parts)))
    refuse_taken([t for _, t in plan], args.force)  # the output policy (madview.safefile)
    out.mkdir(parents=True, exist_ok=True)
    nofollow = getattr(os, "O_NOFOLLOW", 0)
    written = 0
    total = 0
    for e, target in plan:
        # in pieces, whatever the entry expands to: memory is one piece (issue 28: a 16 MiB stream
        # of repeats is 128 MiB of output); the first piece is read before anything is written
        pieces = arc.read_chunks(e)
        try:
            first = next(pieces, b"")
        except MadviewError as err:
            problems.append(str(err))
            continue
        size = 0
        try:
            why = make_folders(out, target.parent)  # no level leads outside OUT (madview.safefile)
            if why:
                problems.append(f"skipped {arc.member_display(e)}: {why}")
                continue
            if os.path.islink(target):
                os.unlink(target)  # only reached with --force: replace the link, never follow it
            fd = os.open(
                target, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | nofollow | getattr(os, "O_BINARY", 0), 0o666
            )
            try:
                with os.fdopen(fd, "wb") as f:
                    for piece in itertools.chain([first], pieces):
                        f.write(piece)
                        size += len(piece)
            except MadviewError as err:  # a stream that breaks after its first piece: no partial file
                os.unlink(target)
                problems.append(str(err))
                continue
            if e.timestamp:
                os.utime(target, (e.timestamp, e.timestamp))
        except OSError as err:
            problems.append(f"{arc.member_display(e)}: cannot write {target}: {err.strerror or err}")
            continue
        written += 1
        total += size
        if args.verbose:
            print(target)
    print(f"extracted {written} file(s), {total} bytes, to {out}")
    for p in problems:
        print(f"madview: {p}", file=sys.stderr)
    return 1 if problems else 0
