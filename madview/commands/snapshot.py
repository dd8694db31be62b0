"""madview snapshot record SPEC -o DIR [--force] [--view NAME]...  |
madview snapshot compare SPEC DIR [--out FAILDIR] [--view NAME]... [--reframe] [--json]"""

from __future__ import annotations

import argparse

NAME = "snapshot"
HELP = "screenshot regression tests: record baseline images from a SPEC, compare new renders with them"
DESCRIPTION = (
    "SPEC is a TOML file of views (ship, animation or open/close request, times, size, camera, health, team "
    "colours; see examples/snapshot.toml). 'record' renders each view headless into DIR with manifest.json and "
    "contact.png; 'compare' renders again and compares with DIR's images (a pixel differs when a channel moved "
    "by more than 16/255, an image fails when more than 0.05 % of its pixels differ, as in madview's own render "
    "tests), writes the new image and a diff for each failure, prints a table and exits 1 on any failure, "
    "missing baseline or view that cannot be rendered (an ERROR row). Compare renders each view with the camera "
    "recorded in DIR's manifest, so a diff marks only what moved."
)


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="snapshot_action", metavar="ACTION", required=True)
    rec = sub.add_parser("record", help="render every view of SPEC into DIR (baselines)",
                         description="Render every view of SPEC headless into DIR: one PNG per view and time, "
                                     "manifest.json and contact.png. Existing files are refused without --force.")
    rec.add_argument("spec", metavar="SPEC", help="the snapshot SPEC (.toml)")
    rec.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the images (made if missing)")
    rec.add_argument("--force", action="store_true", help="overwrite existing images (and drop ones the SPEC no "
                                                          "longer makes)")
    cmp = sub.add_parser("compare", help="render SPEC again and compare with DIR's images",
                         description="Render every view of SPEC again and compare with the images in DIR. For "
                                     "each failure the new image, the stored one and a diff (changed pixels in "
                                     "magenta) go to FAILDIR with a contact sheet. Exit 1 on any failure.")
    cmp.add_argument("spec", metavar="SPEC", help="the snapshot SPEC (.toml)")
    cmp.add_argument("dir", metavar="DIR", help="the folder 'record' wrote")
    cmp.add_argument("--out", metavar="FAILDIR", help="where failures go (default DIR/_failures)")
    cmp.add_argument("--json", action="store_true", help="print the result as JSON instead of a table")
    cmp.add_argument("--reframe", action="store_true",
                     help="frame every view anew instead of using the camera recorded in DIR's manifest")
    for q in (rec, cmp):
        q.add_argument("--view", action="append", metavar="NAME", dest="views",
                       help="only the views whose name matches NAME (a glob such as 'kestrel-*', any case); "
                            "repeatable. 'record --view' leaves the other views' images and manifest entries "
                            "as they are")
        q.add_argument("--backend", choices=["auto", "egl", "osmesa"], help="headless GL backend (default: the "
                                                                            "SPEC's, else auto)")
        q.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)


def run(args) -> int:
    from madview import snapshot

    spec = snapshot.load_spec(args.spec)
    if args.snapshot_action == "record":
        res = snapshot.record(spec, args.output, force=args.force, backend=args.backend, views=args.views)
        print(f"wrote {len(res.images)} image(s) to {res.out_dir}, {res.manifest.name}, {res.contact.name}")
        for p in res.removed:
            print(f"removed {p} (no view of the SPEC makes it any more)")
        return 0
    res = snapshot.compare(spec, args.dir, args.out, backend=args.backend, views=args.views,
                           reframe=args.reframe)
    if args.json:
        import json

        print(json.dumps(res.json(), indent=2))
    else:
        print(snapshot.format_table(res))
    return 0 if res.ok else 1
