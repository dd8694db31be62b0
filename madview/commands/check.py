"""madview check PATH... [--format text|json|sarif|junit] [--min-severity S] [--fail-on S] [--ignore CODE]..."""

from __future__ import annotations

import argparse

from madview.commands._options import add_data_argument

NAME = "check"
HELP = "check ships against what the game will do (exit 1 on any error)"
DESCRIPTION = (
    "Check ships (.shp files, or every .shp under a folder or inside a .big) against what the game "
    "will do. Severities: error = the game crashes, aborts or reads garbage, or a file is corrupt; "
    "warning = the player sees it play wrongly (motion findings: 1 px or more when the ship fills "
    "1000 px); info. Each pack's madview.toml (in the ship's folder or a folder above) can ignore "
    "codes, set thresholds and raise or lower a code's severity. Exit code 1 when any error is found "
    "(with --fail-on warning: any warning or error), else 0; 2 on bad input."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="*", metavar="PATH", help=".shp, folder, .big, or ARCHIVE.big:PATH")
    p.add_argument(
        "--format",
        choices=["text", "json", "sarif", "junit"],
        default=None,
        help="output: text (default), json (a list of findings), sarif (SARIF 2.1.0), junit (JUnit XML)",
    )
    p.add_argument("--json", action="store_true", help="the same as --format json")
    p.add_argument("--output", "-o", metavar="FILE", help="write the report to FILE instead of stdout")
    add_data_argument(p)
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument(
        "--min-severity",
        choices=["info", "warning", "error"],
        default=None,
        help="hide lesser findings (default: info, or the pack's madview.toml); the exit code still counts them",
    )
    p.add_argument(
        "--fail-on",
        choices=["error", "warning", "info"],
        default="error",
        help="exit 1 when a finding is this severe or worse (default: error; warning gates CI on warnings)",
    )
    p.add_argument(
        "--ignore",
        action="append",
        default=[],
        metavar="CODE",
        help="do not report CODE (repeat, or CODE,CODE)",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--config", metavar="FILE", help="use this madview.toml for every ship")
    g.add_argument("--no-config", action="store_true", help="read no madview.toml")
    p.add_argument("--codes", action="store_true", help="list every finding code and exit")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from madview.errors import MadviewError, UsageError
    from madview.findings import REGISTRY, all_codes
    from madview.qa import config, report
    from madview.qa.check import check_report, exit_code

    if args.codes:
        for code, v in all_codes().items():
            print(f"{code:<28} {'/'.join(v.severities):<13} {v.text}")
        return 0
    if not args.paths:
        raise UsageError("madview check: give at least one PATH (a .shp, a folder, or a .big)")
    fmt = args.format or ("json" if args.json else "text")
    if args.json and args.format not in (None, "json"):
        raise UsageError(f"madview check: --json and --format {args.format} disagree; give one")
    ignore = {c.strip() for arg in args.ignore for c in arg.split(",") if c.strip()}
    unknown = sorted(c for c in ignore if c not in REGISTRY)
    if unknown:
        raise UsageError(f"--ignore {unknown[0]}: no such finding code (madview check --codes lists them)")
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs {args.jobs}: expected 1 or more")
    configs = config.Configs(args.config, enabled=not args.no_config)
    results = check_report(args.paths, data=args.data, jobs=args.jobs, configs=configs)
    for c in results:
        c.findings = [f for f in c.findings if f.code not in ignore]
    status = exit_code([f for c in results for f in c.findings], args.fail_on)  # hidden ones count too
    # what is shown: --min-severity, else each pack's madview.toml; the summaries count everything
    for c in results:
        c.min_severity = args.min_severity or configs.for_ship(c.name).min_severity
    text_out = report.render(fmt, results)
    if args.output:
        out = Path(args.output)
        try:
            out.write_text(text_out, encoding="utf-8")
        except OSError as e:
            raise MadviewError(f"{out}: cannot write the report ({e.strerror or e})") from None
        print(f"wrote {out}: {report.summary([f for c in results for f in c.findings])}")
    else:
        print(text_out, end="")
    return status
