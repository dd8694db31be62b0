"""madview check PATH... [--json]"""

from __future__ import annotations

import json

NAME = "check"
HELP = "check ships against what the game will do (exit 1 on any error)"
DESCRIPTION = (
    "Check ships (.shp files, or every .shp under a folder or inside a .big) against what the game "
    "will do. Severities: error = the game crashes, aborts or reads garbage; warning = it plays "
    "wrongly; info. Exit code 1 when any error is found, else 0."
)


def add_arguments(p) -> None:
    p.add_argument("paths", nargs="*", metavar="PATH", help=".shp, folder, .big, or ARCHIVE.big:PATH")
    p.add_argument("--json", action="store_true", help="print the findings as one JSON list")
    p.add_argument("--data", action="append", default=[], metavar="SOURCE", help="extra folder or .big to search")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--min-severity", choices=["info", "warning", "error"], default="info", help="hide lesser findings")
    p.add_argument("--codes", action="store_true", help="list every finding code and exit")


def run(args) -> int:
    from madview.check import all_codes, check_paths, exit_code
    from madview.errors import UsageError

    if args.codes:
        for code, (sev, text) in all_codes().items():
            print(f"{code:<28} {sev:<8} {text}")
        return 0
    if not args.paths:
        raise UsageError("madview check: give at least one PATH (a .shp, a folder, or a .big)")
    findings = check_paths(args.paths, data=args.data, jobs=args.jobs)
    rank = {"info": 0, "warning": 1, "error": 2}
    shown = [f for f in findings if rank[f.severity] >= rank[args.min_severity]]
    if args.json:
        print(json.dumps([f.to_dict() for f in shown], indent=1))
    else:
        for f in shown:
            print(f)
        n_err = sum(f.severity == "error" for f in findings)
        n_warn = sum(f.severity == "warning" for f in findings)
        n_info = sum(f.severity == "info" for f in findings)
        print(f"{n_err} error(s), {n_warn} warning(s), {n_info} info")
    return exit_code(findings)
