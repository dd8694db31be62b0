"""madview snapshot record SPEC -o DIR [--force] [--view NAME]... [--hashes-only] [--alternate] [--jobs N]  |
madview snapshot compare SPEC DIR [--out FAILDIR] [--view NAME]... [--reframe] [--json] [--exact
[--fallback-metric]] [--report REPORTDIR] [--jobs N] [--retries N]"""

from __future__ import annotations

import argparse

from madview.commands._watch import add_watch_argument
from madview.render.context import HEADLESS_BACKENDS

NAME = "snapshot"
HELP = "screenshot regression tests: record baseline images from a SPEC, compare new renders with them"
DESCRIPTION = (
    "SPEC is a TOML file of views (ship, animation or open/close request, times, size, camera, health, team "
    "colours; see examples/snapshot.toml). 'record' renders each view headless into DIR with manifest.json "
    "(including each image's SHA-256 of pixels) and contact.png; 'compare' renders again and compares with DIR's "
    "images (a pixel differs when a channel moved by more than 16/255, an image fails when more than 0.05 % of "
    "its pixels differ, as in madview's own render tests; --exact: the pixels' SHA-256 must equal the recorded "
    "one), writes the new image and a diff for each failure, prints a table and exits 1 on any failure, "
    "missing baseline or view that cannot be rendered (an ERROR row); the SPEC's known_failures are reported "
    "without failing. Compare renders each view with the camera recorded in DIR's manifest, so a diff marks only "
    "what moved, and uses the alternate baselines recorded for the running renderer when DIR has them."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="snapshot_action", metavar="ACTION", required=True)
    rec = sub.add_parser(
        "record",
        help="render every view of SPEC into DIR (baselines)",
        description="Render every view of SPEC headless into DIR: one PNG per view and time, "
        "manifest.json and contact.png. Existing files are refused without --force.",
    )
    rec.add_argument("spec", metavar="SPEC", help="the snapshot SPEC (.toml)")
    rec.add_argument(
        "-o", "--output", required=True, metavar="DIR", help="folder for the images (made if missing)"
    )
    rec.add_argument(
        "--force",
        action="store_true",
        help="overwrite existing images (and drop ones the SPEC no longer makes)",
    )
    rec.add_argument(
        "--hashes-only",
        action="store_true",
        help="store only manifest.json with each image's SHA-256 of pixels (no PNGs, no contact "
        "sheet): compare then checks the hashes (exact mode)",
    )
    rec.add_argument(
        "--alternate",
        action="store_true",
        help="add this renderer's images to DIR's record as an alternate keyed by its renderer "
        "string (GL_RENDERER, or $MADVIEW_RENDERER_STRING); compare on that renderer uses them",
    )
    cmp = sub.add_parser(
        "compare",
        help="render SPEC again and compare with DIR's images",
        description="Render every view of SPEC again and compare with the images in DIR. For "
        "each failure the new image, the stored one and a diff (changed pixels in "
        "magenta) go to FAILDIR with a contact sheet. Exit 1 on any failure that is "
        "not in the SPEC's known_failures.",
    )
    cmp.add_argument("spec", metavar="SPEC", help="the snapshot SPEC (.toml)")
    cmp.add_argument("dir", metavar="DIR", help="the folder 'record' wrote")
    cmp.add_argument("--out", metavar="FAILDIR", help="where failures go (default DIR/_failures)")
    cmp.add_argument("--json", action="store_true", help="print the result as JSON instead of a table")
    cmp.add_argument(
        "--force",
        action="store_true",
        help="overwrite files in FAILDIR that an earlier compare did not write (its own are always replaced)",
    )
    cmp.add_argument(
        "--reframe",
        action="store_true",
        help="frame every view anew instead of using the camera recorded in DIR's manifest",
    )
    cmp.add_argument(
        "--exact",
        action="store_true",
        help="pass an image only when the SHA-256 of its pixels equals the one in DIR's manifest "
        "(madview's renders are identical run after run on one driver)",
    )
    cmp.add_argument(
        "--fallback-metric",
        action="store_true",
        help="with --exact: judge an image whose hash differs by the image metric (where DIR holds "
        "its PNG) instead of failing it",
    )
    cmp.add_argument(
        "--report",
        metavar="REPORTDIR",
        help="write a review page (REPORTDIR/index.html: expected, actual, diff, A/B slider, "
        "filters; opens from disk) and REPORTDIR/report.json",
    )
    add_watch_argument(cmp, "comparing")
    cmp.add_argument(
        "--retries",
        type=int,
        default=0,
        metavar="N",
        help="render a failing view again up to N times before it fails (a flaky driver)",
    )
    for q in (rec, cmp):
        q.add_argument(
            "--view",
            action="append",
            metavar="NAME",
            dest="views",
            help="only the views whose name matches NAME (a glob such as 'kestrel-*', any case); "
            "repeatable. 'record --view' leaves the other views' images and manifest entries "
            "as they are",
        )
        q.add_argument(
            "--backend",
            choices=HEADLESS_BACKENDS,
            help="headless GL backend (default: the SPEC's, else auto)",
        )
        q.add_argument(
            "--jobs",
            "-j",
            type=int,
            default=1,
            metavar="N",
            help="render in N processes on this machine (0: one per CPU; default 1)",
        )
        q.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    from madview.errors import UsageError
    from madview.qa import snapshot
    from madview.qa.snapshot.parallel import default_jobs

    if args.jobs < 0:
        raise UsageError(f"--jobs {args.jobs}: expected 0 (one per CPU) or more")
    if getattr(args, "retries", 0) < 0:
        raise UsageError(f"--retries {args.retries}: expected 0 or more")
    spec = snapshot.load_spec(args.spec)
    jobs = args.jobs or default_jobs()
    if args.snapshot_action == "record":
        res = snapshot.record(
            spec,
            args.output,
            force=args.force,
            backend=args.backend,
            views=args.views,
            hashes_only=args.hashes_only,
            alternate=args.alternate,
            jobs=jobs,
        )
        if res.alternate is not None:
            print(
                f"recorded an alternate for {res.alternate!r}: {res.hashes} image(s) "
                f"({len(res.images)} PNG(s) that differ from the primary's) in {res.manifest}"
            )
        elif args.hashes_only:
            print(f"wrote the pixel hashes of {res.hashes} image(s) to {res.manifest} (no PNGs)")
        else:
            contact = f", {res.contact.name}" if res.contact is not None else ""
            print(f"wrote {len(res.images)} image(s) to {res.out_dir}, {res.manifest.name}{contact}")
        for p in res.removed:
            print(f"removed {p} (no view of the SPEC makes it any more)")
        return 0
    if args.fallback_metric and not args.exact:
        raise UsageError("--fallback-metric goes with --exact (the metric is the default comparison)")
    if args.watch:
        from madview.commands._watch import rerun

        return rerun(args, lambda a: _compare(a, snapshot.load_spec(a.spec), jobs), _spec_files)
    return _compare(args, spec, jobs)


def _spec_files(args: argparse.Namespace) -> list:
    """The SPEC and the loose files of every ship its views show."""
    from pathlib import Path

    from madview.commands._watch import ship_files
    from madview.qa import snapshot

    files = [Path(args.spec)]
    seen: set[tuple[str, tuple[str, ...]]] = set()
    for v in snapshot.load_spec(args.spec).views:
        key = (v.ship, tuple(v.data))
        if key not in seen:
            seen.add(key)
            files += ship_files(v.ship, v.data)
    return files


def _compare(args: argparse.Namespace, spec, jobs: int) -> int:
    from madview.qa import snapshot

    cres = snapshot.compare(
        spec,
        args.dir,
        args.out,
        backend=args.backend,
        views=args.views,
        reframe=args.reframe,
        exact=args.exact,
        fallback=args.fallback_metric,
        retries=args.retries,
        jobs=jobs,
        report=args.report,
        force=args.force,
    )
    if args.json:
        import json

        print(json.dumps(cres.json(), indent=2))
    else:
        print(snapshot.format_table(cres))
    return 0 if cres.ok else 1
