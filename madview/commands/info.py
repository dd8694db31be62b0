"""madview info PATH [--json]"""

from __future__ import annotations

import argparse
import json

from madview.commands._options import add_data_argument

NAME = "info"
HELP = "summarise a .shp, .lod, .mad, .geo/.peo or .lif file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="+", metavar="PATH", help="a file, or ARCHIVE.big:PATH")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    add_data_argument(p)


def run(args: argparse.Namespace) -> int:
    from madview.info import format_text, info

    docs = [info(p, args.data) for p in args.paths]
    if args.json:
        print(json.dumps(docs[0] if len(docs) == 1 else docs, indent=1))
    else:
        print("\n\n".join(format_text(d) for d in docs))
    return 0
