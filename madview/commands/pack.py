"""madview pack DIR -o MOD.big [--compress auto|none|all] [--crc shipped|sdl] [--force] [--json]"""

from __future__ import annotations

import argparse
import json

NAME = "pack"
HELP = "pack a data folder into a classic RBF1.23 .big archive the game reads"
DESCRIPTION = (
    "Write every file under DIR (the data root: R1\\..., Resources\\...) into a classic Homeworld .big: "
    "names relative to DIR with their case kept and '\\' separators, the TOC sorted by the names' CRCs as "
    "the game's binary search needs, blobs in name order, each file's mtime as its time stamp, LZSS where it "
    "makes the entry smaller (--compress auto), on every non-empty file (all) or never (none). "
    "'madview ls' and 'madview extract' read it back byte for byte. An existing MOD.big is never "
    "overwritten without --force."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="DIR", help="the data folder to pack")
    p.add_argument("-o", "--output", required=True, metavar="MOD.big", help="the archive to write")
    p.add_argument(
        "--compress",
        choices=("auto", "none", "all"),
        default="auto",
        help="LZSS: where it makes the entry smaller (auto, default), never (none), always (all)",
    )
    p.add_argument(
        "--crc",
        choices=("shipped", "sdl"),
        default="shipped",
        help="name CRC variant: the shipped game's (default; HomeworldSDL finds both) or "
        "HomeworldSDL's biggie's",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--force", action="store_true", help="overwrite MOD.big")


def run(args: argparse.Namespace) -> int:
    from madview.formats.bigpack import pack

    res = pack(args.folder, args.output, compress=args.compress, crc_variant=args.crc, force=args.force)
    if args.json:
        print(json.dumps(res.to_dict(), indent=1))
        return 0
    d = res.to_dict()
    mb = res.real_bytes / 1e6
    print(
        f"wrote {res.path}: {d['files']} files, {res.size} bytes ({d['compressed']} LZSS, "
        f"stored/real {d['ratio']:.3f}) in {res.seconds:.2f} s ({mb / max(res.seconds, 1e-9):.2f} MB/s)"
    )
    return 0
