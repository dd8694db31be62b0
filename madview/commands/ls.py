"""madview ls ARCHIVE [GLOB] [--json]: list a .big archive's entries."""

from __future__ import annotations

import argparse
import json
import sys
import time

NAME = "ls"
HELP = "list the entries of a .big archive"
DESCRIPTION = (
    "List a Homeworld .big archive: stored and real size, stored or LZSS, and the name. "
    "GLOB is a shell pattern matched in any case with either slash (e.g. 'R1/*.shp')."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("archive", metavar="ARCHIVE", help="a .big file")
    p.add_argument("glob", nargs="?", metavar="GLOB", help="only entries matching this pattern")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("-l", "--long", action="store_true", help="also show each entry's time stamp (UTC)")


def _stamp(ts: int) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ts))


def run(args: argparse.Namespace) -> int:
    from madview.formats.big import BigArchive

    arc = BigArchive(args.archive)
    entries = arc.glob(args.glob)
    if args.json:
        doc = {
            "archive": str(arc.path),
            "layout": arc.layout,
            "sorted": arc.sorted,
            "crc_variant": arc.crc_variant,
            "count": len(arc),
            "entries": [e.to_dict() for e in entries],
            "findings": [f.to_dict() for f in arc.findings],
        }
        print(json.dumps(doc, indent=1))
        return 0 if entries or not args.glob else 1
    if args.glob and not entries:
        print(f"madview: {arc.display}: no entry matches {args.glob!r}", file=sys.stderr)
        return 1
    head = f"{'stored':>10} {'real':>10}  {'type':<6}  "
    if args.long:
        head += f"{'time stamp (UTC)':<19}  "
    print(head + "name")
    for e in entries:
        line = f"{e.stored_size:>10} {e.real_size:>10}  {'lzss' if e.compressed else 'stored':<6}  "
        if args.long:
            line += f"{_stamp(e.timestamp):<19}  "
        print(line + e.name)
    stored = sum(e.stored_size for e in entries)
    real = sum(e.real_size for e in entries)
    shown = f"{len(entries)} of {len(arc)} entries" if args.glob else f"{len(arc)} entries"
    print(
        f"{shown}: {stored} bytes stored, {real} real ({arc.layout} TOC, "
        f"{'sorted' if arc.sorted else 'unsorted'}, name CRCs: {arc.crc_variant})"
    )
    for f in arc.findings:
        print(f"madview: {f}", file=sys.stderr)
    return 0
