"""``--watch`` for render and ``snapshot compare``: do it again each time a file it read changes.

The first run is the command as usual (an error ends it, exit 2). After it, the command waits
on :class:`madview.watch.Watch` (the system's file events, a half-written file never read) and
runs again on each change; the outputs it wrote are its own from then on, so they are replaced.
An error in a later run (a file saved mid-edit) is printed and the watch goes on. Ctrl-C ends
it with the last run's exit status.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from madview.errors import MadviewError, escape_controls, os_error_message


def add_watch_argument(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--watch",
        action="store_true",
        help=f"after {what}, watch the ship's files and do it again each time one is saved (Ctrl-C ends)",
    )


def ship_files(ship: str, data: Iterable[str] | None) -> list[Path]:
    """The loose files a ship is read from (its .shp, .lod, meshes, textures, .mad)."""
    from madview.ship import load_ship

    s = load_ship(ship, data=list(data or []), tolerant=True)
    return [Path(p) for p in s.watch]


def rerun(
    args: argparse.Namespace,
    once: Callable[[argparse.Namespace], int],
    files_of: Callable[[argparse.Namespace], list[Path]],
) -> int:
    rc = once(args)
    files = files_of(args)
    if not files:
        raise MadviewError("--watch: nothing to watch (the ship is read from an archive, not loose files)")
    from madview.watch import Watch

    if hasattr(args, "force"):
        args.force = True  # from here on the outputs are the ones this command wrote
    watch = Watch(files)
    print(f"madview: watching {len(files)} file(s) for changes; Ctrl-C ends", file=sys.stderr)
    try:
        while True:
            changed = watch.wait()
            if not changed:
                continue
            t0 = time.perf_counter()
            try:
                rc = once(args)
            except MadviewError as e:
                print(f"madview: {escape_controls(str(e))}", file=sys.stderr)
                rc = 2
            except OSError as e:
                print(f"madview: {os_error_message(e)}", file=sys.stderr)
                rc = 2
            names = ", ".join(escape_controls(p.name) for p in changed)
            print(
                f"madview: {names} changed: done again in {time.perf_counter() - t0:.2f} s", file=sys.stderr
            )
            try:
                watch.set_files([*files_of(args), *files], keep_baseline=True)
            except MadviewError:
                pass  # the ship does not load now: keep the list it had
    except KeyboardInterrupt:
        return rc
    finally:
        watch.close()
