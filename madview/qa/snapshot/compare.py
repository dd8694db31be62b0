"""``madview snapshot compare``: render a SPEC again and compare with a baseline folder.

Each image is PASS, FAIL, MISSING (no baseline) or ERROR (the view could not be loaded or
rendered). The comparison is the project's image metric (:mod:`madview.qa.imagecompare`)
or, with ``exact``, the SHA-256 of the pixels against the manifest's ``pixels_sha256``
(``fallback``: a hash mismatch is then judged by the metric where a PNG is stored). An
image recorded with ``--hashes-only`` is always compared by hash. The baseline is the
alternate recorded for the running renderer string where the manifest has one, else the
primary; every row says which it used. ``retries``: a view that fails is rendered again up
to that many times (a flaky driver); a SPEC's ``known_failures`` are reported, not failed.
"""

from __future__ import annotations

import json
import os
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from madview.errors import MadviewError, UsageError
from madview.qa.snapshot.parallel import run_views
from madview.qa.snapshot.record import CONTACT
from madview.qa.snapshot.render import SnapshotRenderer
from madview.qa.snapshot.sheet import sheet
from madview.qa.snapshot.spec import Spec, ViewSpec
from madview.qa.snapshot.store import (
    MANIFEST,
    PRIMARY,
    baseline_for,
    pick_alternate,
    pixels_sha256,
    read_manifest,
    safe_name,
    sha256_file,
    write_json,
)

FAILURE_DIR = "_failures"
FAILURE_INDEX = "failures.json"
PASS, FAIL, MISSING, ERROR = "PASS", "FAIL", "MISSING", "ERROR"
STATUSES = (PASS, FAIL, MISSING, ERROR)


@dataclass
class Row:
    view: str
    time: str  # label
    file: str
    status: str  # PASS / FAIL / MISSING / ERROR (the view could not be loaded or rendered)
    fraction: float | None = None  # share of pixels over the threshold
    max_diff: int | None = None
    differing: int | None = None
    total: int | None = None
    message: str = ""
    actual: Path | None = None
    expected: Path | None = None
    diff: Path | None = None
    baseline: Path | None = None
    mode: str = "metric"  # "metric" | "exact" | "exact+metric" (hash differed, judged by the metric)
    pixels_sha256: str | None = None  # of the new render
    expected_sha256: str | None = None  # the recorded pixel hash compared with (exact modes)
    baseline_renderer: str = PRIMARY  # PRIMARY or the alternate's renderer string
    attempts: int = 1
    known_failure: bool = False
    reason: str = ""  # the known_failures entry's reason
    ship: str = ""
    scenario: str = ""
    seconds: float | None = None
    camera: list[float] | None = None  # azimuth, elevation, distance the image was rendered from
    command: str = ""  # a madview render command that shows the same

    @property
    def ok(self) -> bool:
        return self.status == PASS or self.known_failure

    def json(self) -> dict:
        d = {
            k: getattr(self, k)
            for k in (
                "view",
                "time",
                "file",
                "status",
                "fraction",
                "max_diff",
                "differing",
                "total",
                "message",
                "mode",
                "pixels_sha256",
                "expected_sha256",
                "baseline_renderer",
                "attempts",
                "known_failure",
                "reason",
                "ship",
                "scenario",
                "seconds",
                "camera",
                "command",
            )
        }
        for k in ("actual", "expected", "diff", "baseline"):
            v = getattr(self, k)
            d[k] = str(v) if v is not None else None
        return d

    @classmethod
    def from_json(cls, d: dict) -> Row:
        """A row from :meth:`json` (extra keys are ignored)."""
        from dataclasses import fields

        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in names}
        for k in ("actual", "expected", "diff", "baseline"):
            if kw.get(k) is not None:
                kw[k] = Path(kw[k])
        return cls(**kw)


def _failure_folder(path: Path) -> Path:
    """Make the failure folder; a new one gets a ``.gitignore`` so its files are never committed by accident."""
    if not path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        gi = path / ".gitignore"
        if not gi.exists():
            from madview.qa.snapshot.store import atomic_write

            atomic_write(gi, b"# written by madview snapshot: renders and diffs of failures\n*\n")
    return path


def compare_image(
    actual: np.ndarray,
    baseline: Path | None,
    failure_dir: Path,
    *,
    view: str = "",
    time: str = "",
    stem: str | None = None,
    expected_hash: str | None = None,
    expected_size: tuple[int, int] | None = None,
    exact: bool = False,
    fallback: bool = False,
) -> tuple[Row, np.ndarray | None]:
    """Compare one render with its baseline: the stored PNG ``baseline`` (None: none was stored,
    a hashes-only record) by the project's metric, or, with ``exact`` (or when only a hash is stored), its
    pixel hash with ``expected_hash``. On a failure write ``STEM.actual.png`` and, when a PNG
    is stored, ``STEM.expected.png`` and ``STEM.diff.png`` into ``failure_dir``. Returns the
    row and the stored image (None when there is no PNG)."""
    from madview.qa.imagecompare import DEFAULT_TOLERANCE, compare_images, diff_image, load_image, save_image

    stem = stem or (baseline.stem if baseline is not None else "image")
    name = baseline.name if baseline is not None else f"{stem}.png"
    row = Row(view=view, time=time, file=name, status=PASS, baseline=baseline)
    row.pixels_sha256 = pixels_sha256(actual)
    expected = load_image(baseline) if baseline is not None and baseline.is_file() else None
    h, w = actual.shape[:2]

    def fail_files(with_diff: bool) -> None:
        _failure_folder(failure_dir)
        row.actual = save_image(failure_dir / f"{stem}.actual.png", actual)
        if expected is not None:
            row.expected = save_image(failure_dir / f"{stem}.expected.png", expected)
            if with_diff:
                row.diff = save_image(
                    failure_dir / f"{stem}.diff.png",
                    diff_image(actual, expected, DEFAULT_TOLERANCE.threshold),
                )

    def metric(expected: np.ndarray, prefix: str = "") -> None:
        c = compare_images(actual, expected, DEFAULT_TOLERANCE)
        row.differing, row.total, row.max_diff = c.differing, c.total, c.max_diff
        row.fraction = c.fraction
        if not c.same_size:
            row.message = prefix + (
                f"image size {w}x{h} differs from the baseline's {expected.shape[1]}x{expected.shape[0]}"
            )
            row.fraction = 1.0
        else:
            row.message = prefix + c.summary()
        if not c.ok:
            row.status = FAIL
            fail_files(c.same_size)

    if exact or (baseline is None and expected_hash):  # exact, or recorded with --hashes-only
        row.mode, row.expected_sha256 = "exact", expected_hash
        if expected_hash is None:
            if fallback and expected is not None:
                row.mode = "exact+metric"
                metric(expected, "no recorded pixel hash: by the metric: ")
                return row, expected
            row.status = MISSING
            row.message = (
                f"no recorded pixel hash for {name} (recorded by an older madview: record again"
                + (", or compare with --fallback-metric" if expected is not None else "")
                + ")"
            )
            fail_files(False)
            return row, expected
        if expected_size is not None and tuple(expected_size) != (w, h):
            row.status, row.fraction = FAIL, 1.0
            row.message = (
                f"image size {w}x{h} differs from the recorded {expected_size[0]}x{expected_size[1]}"
            )
            fail_files(False)
            return row, expected
        if row.pixels_sha256 == expected_hash:
            # no metric ran: differing, max_diff and fraction stay None (shown as "-")
            row.total = w * h
            row.message = "pixels identical to the recorded SHA-256"
            return row, expected
        if fallback and expected is not None:
            row.mode = "exact+metric"
            metric(expected, "pixels differ from the recorded SHA-256; by the metric: ")
            return row, expected
        row.status = FAIL
        if expected is not None:
            c = compare_images(actual, expected, DEFAULT_TOLERANCE)
            row.differing, row.total, row.max_diff = c.differing, c.total, c.max_diff
            row.fraction = c.fraction if c.same_size else 1.0
            row.message = "pixels differ from the recorded SHA-256 (" + c.summary() + ")"
            fail_files(c.same_size)
        else:
            row.message = "pixels differ from the recorded SHA-256 (only the hash is stored: no diff)"
            fail_files(False)
        return row, expected
    if expected is None:
        row.status = MISSING
        _failure_folder(failure_dir)
        row.actual = save_image(failure_dir / f"{stem}.actual.png", actual)
        row.message = f"no baseline {baseline}"
        return row, None
    metric(expected)
    return row, expected


@dataclass
class CompareResult:
    rows: list[Row]
    failure_dir: Path
    contact: Path | None = None
    notes: list[str] = field(default_factory=list)
    renderer: str = ""  # the running renderer string
    baseline_renderer: str = PRIMARY  # the alternate compare used (PRIMARY: the primary)
    exact: bool = False
    report: Path | None = None  # the HTML report, when one was written

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows)

    @property
    def failed(self) -> list[Row]:
        return [r for r in self.rows if not r.ok]

    def counts(self) -> dict:
        c = {s: sum(r.status == s and not r.known_failure for r in self.rows) for s in STATUSES}
        c["known_failures"] = sum(r.known_failure and r.status != PASS for r in self.rows)
        c["flaky"] = sum(r.status == PASS and r.attempts > 1 for r in self.rows)
        c["total"] = len(self.rows)
        return c

    def json(self) -> dict:
        from madview.qa.imagecompare import DEFAULT_TOLERANCE

        return {
            "ok": self.ok,
            "tolerance": {
                "threshold": DEFAULT_TOLERANCE.threshold,
                "max_fraction": DEFAULT_TOLERANCE.max_fraction,
            },
            "exact": self.exact,
            "renderer": self.renderer,
            "baseline_renderer": self.baseline_renderer,
            "counts": self.counts(),
            "failure_dir": str(self.failure_dir),
            "contact": str(self.contact) if self.contact else None,
            "notes": self.notes,
            "images": [r.json() for r in self.rows],
        }


def _old_failures(fail_dir: Path) -> list[str] | None:
    """The files a previous compare wrote into ``fail_dir`` (listed in its failures.json), or
    None when there is no such list."""
    idx = fail_dir / FAILURE_INDEX
    if not idx.is_file():
        return None
    try:
        names = json.loads(idx.read_text("utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(names, list):
        return None
    return [n for n in names if isinstance(n, str) and "/" not in n and "\\" not in n and n.endswith(".png")]


def _refuse_others(fail_dir: Path, spec: Spec, force: bool) -> None:
    """The output policy (:mod:`madview.safefile`) for the failure folder: a file compare could
    write there (a view's ``.actual``/``.expected``/``.diff`` PNG, the contact sheet, the index)
    that a previous compare did not write is not overwritten unless ``force``."""
    from madview.safefile import refuse_taken

    old = _old_failures(fail_dir)
    own = set(old or ()) | ({FAILURE_INDEX} if old is not None else set())
    names = [f"{s.stem}{x}.png" for _, s in spec.shots() for x in (".actual", ".expected", ".diff")]
    names += [CONTACT, FAILURE_INDEX]
    refuse_taken([fail_dir / n for n in names if n not in own], force)


def _clear_old_failures(fail_dir: Path) -> None:
    """Remove the files a previous compare wrote (listed in its failures.json), nothing else."""
    for n in _old_failures(fail_dir) or ():
        (fail_dir / n).unlink(missing_ok=True)
    (fail_dir / FAILURE_INDEX).unlink(missing_ok=True)


def stored_framing(record: dict | None, view: ViewSpec):
    """The recorded :class:`~madview.render.headless.Framing` of ``view`` (from the manifest's
    ``views`` or a fixture's ``NAME.camera.json``), or (None, why not) when there is none
    or the SPEC changed what the camera depends on since."""
    from madview.render.headless import Framing

    if not isinstance(record, dict) or "framing" not in record:
        return None, "no camera was recorded for it"
    key = view.framing_key()
    changed = [k for k in key if record.get(k) != key[k]]
    if changed:
        return None, f"its {', '.join(changed)} changed since it was recorded"
    try:
        return Framing.from_json(record["framing"]), None
    except ValueError as e:
        return None, f"its recorded camera is unusable ({e})"


def render_command(
    view: ViewSpec,
    seconds: float | None,
    framing,
    *,
    backend: str = "auto",
    samples: int = 4,
    out: str | None = None,
) -> str:
    """A ``madview render`` command line that shows ``view`` at ``seconds``: with ``framing`` (the
    camera and grid box the image was rendered with) exactly the same picture (``--framing``);
    without one (the view could not be rendered) the view's own settings."""
    sc = view.scenario
    a = ["madview", "render", os.path.normpath(view.ship) if ":" not in view.ship[2:] else view.ship]
    for d in view.data:
        a += ["--data", d]
    if view.lod:
        a += ["--lod", str(view.lod)]
    if view.distance is not None:
        a += ["--distance", repr(float(view.distance))]
    if sc.anim:
        a += ["--anim", sc.anim]
    elif sc.action and sc.kind:
        a += [f"--{sc.action}", sc.kind]
    elif sc.start:
        a += ["--start", sc.start]
    if sc.action and sc.health != 1.0:
        a += ["--health", f"{sc.health:g}"]
    if sc.seed is not None:
        a += ["--seed", str(sc.seed)]
    if seconds is not None:
        a += ["--time", f"{seconds:g}"]
    a += ["--size", f"{view.size[0]}x{view.size[1]}"]
    if framing is not None:
        a += ["--framing", json.dumps(framing.json(), separators=(",", ":"))]
    elif view.camera is not None:
        a += ["--camera=" + ",".join(f"{x:g}" for x in view.camera if x is not None)]
    if view.base is not None and view.stripe is not None:
        a += [
            "--team-colors",
            ",".join("".join(f"{int(x):02x}" for x in c) for c in (view.base, view.stripe)),
        ]
    if view.wireframe:
        a.append("--wireframe")
    if not view.grid:
        a.append("--no-grid")
    if not view.axes:
        a.append("--no-axes")
    if samples != 4:
        a += ["--samples", str(samples)]
    if backend != "auto":
        a += ["--backend", backend]
    a += ["-o", out or f"{view.name}.png"]
    return shlex.join(a)


@dataclass
class _Args:
    stored: Path
    fail_dir: Path
    entries: dict  # file -> manifest image entry
    views_rec: dict  # lower-case view name -> manifest views entry
    have_manifest: bool
    reframe: bool
    exact: bool
    fallback: bool
    retries: int
    alt_key: str
    backend: str
    samples: int
    report_images: Path | None  # where a report's images go (None: no report)


def _compare_once(r: SnapshotRenderer, view: ViewSpec, a: _Args) -> tuple[list[Row], list[str], str | None]:
    """One attempt at one view: its rows, notes, and why it was framed anew (or None)."""
    from madview.qa.imagecompare import save_image

    framing, why = (
        (None, None)
        if a.reframe or not a.have_manifest
        else stored_framing(a.views_rec.get(view.name.lower()), view)
    )
    notes: list[str] = []
    rows: list[Row] = []
    try:
        if framing is None:
            framing = r.frame(view)
        shots = r.render(view, framing)
        times = {s.stem: secs for s, secs, _ in shots}
    except (MadviewError, OSError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        for shot in view.shots:
            b = baseline_for(a.entries.get(f"{shot.stem}.png"), a.alt_key, f"{shot.stem}.png")
            rows.append(
                Row(
                    view=view.name,
                    time=shot.label,
                    file=f"{shot.stem}.png",
                    status=ERROR,
                    message=msg,
                    baseline=a.stored / b.file if b.file else None,
                    baseline_renderer=b.renderer,
                    mode="exact" if a.exact else "metric",
                    command=render_command(
                        view,
                        None if isinstance(shot.time, str) else float(shot.time),
                        None,
                        backend=a.backend,
                        samples=a.samples,
                        out=f"{shot.stem}.png",
                    ),
                )
            )
        return rows, notes, why
    for shot, _secs, img in shots:
        b = baseline_for(a.entries.get(f"{shot.stem}.png"), a.alt_key, f"{shot.stem}.png")
        base = a.stored / b.file if b.file and safe_name(b.file) else None
        entry = a.entries.get(f"{shot.stem}.png")
        if (
            base is not None
            and base.is_file()
            and b.renderer == PRIMARY
            and isinstance(entry, dict)
            and entry.get("sha256")
            and sha256_file(base) != entry["sha256"]
        ):
            notes.append(
                f"{base.name} changed since it was recorded (its sha256 differs from the manifest's)"
            )
        row, _expected = compare_image(
            img,
            base,
            a.fail_dir,
            view=view.name,
            time=shot.label,
            stem=shot.stem,
            expected_hash=b.pixels_sha256,
            expected_size=b.size,
            exact=a.exact,
            fallback=a.fallback,
        )
        row.file = f"{shot.stem}.png"
        row.baseline_renderer = b.renderer
        row.seconds = float(times[shot.stem])
        if a.report_images is not None and row.status == PASS:
            row.actual = save_image(a.report_images / f"{shot.stem}.actual.png", img)
        rows.append(row)
    for row in rows:
        c = framing.camera
        row.camera = [float(c.azimuth), float(c.elevation), float(c.distance)]
        row.command = render_command(
            view, row.seconds, framing, backend=a.backend, samples=a.samples, out=row.file
        )
    return rows, notes, why


def _compare_view(r: SnapshotRenderer, view: ViewSpec, a: _Args) -> dict:
    """Compare one view, rendering it again up to ``a.retries`` times while it fails. Runs in a
    worker with --jobs."""
    attempt = 0
    stale: set[Path] = set()
    while True:
        attempt += 1
        rows, notes, why = _compare_once(r, view, a)
        if all(x.status == PASS for x in rows) or attempt > a.retries:
            break
        stale |= {p for x in rows for p in (x.actual, x.expected, x.diff) if p is not None}
        r.forget_ships()
    keep = {p for x in rows for p in (x.actual, x.expected, x.diff) if p is not None}
    for p in stale - keep:
        p.unlink(missing_ok=True)
    for x in rows:
        x.ship, x.scenario, x.attempts = view.ship_text, view.scenario.label(), attempt
    if attempt > 1 and all(x.status == PASS for x in rows):
        notes.append(f"{view.name} passed on attempt {attempt} of {a.retries + 1} (flaky)")
    return {"rows": rows, "notes": notes, "why": why}


def compare(
    spec: Spec,
    stored_dir: str | os.PathLike,
    failure_dir: str | os.PathLike | None = None,
    *,
    renderer: SnapshotRenderer | None = None,
    backend: str | None = None,
    progress: bool | None = None,
    views=None,
    reframe: bool = False,
    exact: bool = False,
    fallback: bool = False,
    retries: int = 0,
    jobs: int = 1,
    report: str | os.PathLike | None = None,
    force: bool = False,
) -> CompareResult:
    """Render ``spec`` again and compare each image with ``stored_dir``'s; failures (new image,
    stored image, diff; a contact sheet) go to ``failure_dir`` (default ``stored_dir/_failures``).

    Each view is rendered with the camera recorded in the manifest (so an edit that changes
    how far a clip reaches shows only where the ship changed), unless ``reframe``, or the
    view's ship, scenario, size, camera, frame or lod changed in the SPEC since, or the
    manifest has none: then it is framed anew (and a note says so). A view whose ship cannot
    be loaded or rendered gives ERROR rows (the one-line error) and the others are still
    compared. ``views``: name patterns (see :meth:`Spec.select`). ``exact``, ``fallback``,
    ``retries``, ``jobs``: see the module's doc. ``report``: a folder for the HTML report and
    ``report.json`` (:mod:`madview.qa.snapshot.report`). A file in ``failure_dir`` that this
    compare could write and that no earlier compare wrote (its ``failures.json`` lists those) is
    refused (:class:`~madview.safefile.OutputExistsError`) unless ``force``."""
    from madview.qa.imagecompare import load_image, save_image
    from madview.render.capture import progress_bar

    if retries < 0:
        raise UsageError(f"--retries {retries}: expected 0 or more")
    spec = spec.select(views)
    stored = Path(stored_dir)
    if not stored.is_dir():
        raise UsageError(
            f"{stored}: no such folder of recorded images "
            f"(record one with: madview snapshot record {spec.path} -o {stored})"
        )
    fail_dir = Path(failure_dir) if failure_dir is not None else stored / FAILURE_DIR
    if fail_dir.resolve() == stored.resolve():
        raise UsageError(f"--out {fail_dir}: failures must go to another folder than the recorded images")
    if fail_dir.exists() and not fail_dir.is_dir():
        raise UsageError(f"{fail_dir}: exists and is not a folder")
    report_dir = Path(report) if report is not None else None
    _refuse_others(fail_dir, spec, force)
    if report_dir is not None:
        from madview.qa.snapshot.report import prepare

        prepare(report_dir, stored)
    _clear_old_failures(fail_dir)
    notes: list[str] = []
    man = read_manifest(stored)
    entries: dict[str, dict] = {}
    views_rec: dict = {}
    if man is None:
        notes.append(f"{stored / MANIFEST} is missing or unreadable: comparing the PNGs alone")
    else:
        for e in man.get("images", []):
            if isinstance(e, dict) and isinstance(e.get("file"), str):
                entries[e["file"]] = e
        if isinstance(man.get("views"), dict):
            views_rec = {str(k).lower(): v for k, v in man["views"].items()}
    own = renderer is None
    bk = backend or spec.backend
    r = renderer or SnapshotRenderer(bk, spec.samples)
    try:
        bname = r.backend_name()
        rstring = r.renderer_string()
        alt_key, alt_why = pick_alternate(man, rstring)
        if man is not None and man.get("backend") not in (None, bname):
            notes.append(f"recorded with the {man.get('backend')} backend, comparing on {bname}")
        if man is not None and (alt_key != PRIMARY or man.get("alternates")):
            notes.append(f"baselines: {alt_why}")
        args = _Args(
            stored,
            fail_dir,
            entries,
            views_rec,
            man is not None,
            reframe,
            exact,
            fallback,
            retries,
            alt_key,
            bk,
            spec.samples,
            (report_dir / "images") if report_dir is not None else None,
        )
        with progress_bar(sum(len(v.shots) for v in spec.views), desc="compare", enabled=progress) as bar:
            done = run_views(
                spec, _compare_view, args, jobs=jobs, renderer=r, backend=bk, samples=spec.samples, bar=bar
            )
    finally:
        if own:
            r.close()
    rows: list[Row] = []
    reframed: list[str] = []
    for v in spec.views:
        d = done[v.name]
        for row in d["rows"]:
            k = spec.known(v.name, Path(row.file).stem)
            if k is not None:
                row.known_failure, row.reason = True, k.reason
        rows += d["rows"]
        notes += d["notes"]
        if d["why"]:
            reframed.append(f"{v.name} ({d['why']})")
        k_rows = [x for x in d["rows"] if x.known_failure]
        if k_rows and all(x.status == PASS for x in k_rows):
            notes.append(f"known failure {v.name} passes now: take it off the SPEC's known_failures")
    by_hash = sum(r.mode == "exact" for r in rows) if not exact else 0
    if by_hash:
        notes.append(
            f"{by_hash} image(s) recorded with --hashes-only were compared by the SHA-256 of their pixels"
        )
    if reframed:
        notes.append(
            f"framed anew, not with the recorded camera: {'; '.join(reframed[:5])}"
            + (f" (and {len(reframed) - 5} more)" if len(reframed) > 5 else "")
        )
    if man is not None:
        made = {row.file for row in rows}
        chosen = {v.name.lower() for v in spec.views}
        extra = sorted(
            f
            for f in entries
            if f not in made and (not spec.selected or str(entries[f].get("view", "")).lower() in chosen)
        )
        if extra:
            notes.append(
                f"{len(extra)} recorded image(s) no view of the SPEC makes: {', '.join(extra[:5])}"
                + (" ..." if len(extra) > 5 else "")
            )
    res = CompareResult(rows, fail_dir, notes=notes, renderer=rstring, baseline_renderer=alt_key, exact=exact)
    tiles: list[tuple[str, np.ndarray | None]] = []
    for row in rows:
        if row.status == PASS:
            continue
        stem = Path(row.file).stem
        exp = (
            load_image(row.expected)
            if row.expected is not None
            else (load_image(row.baseline) if row.baseline is not None and row.baseline.is_file() else None)
        )
        if row.status == ERROR:
            tiles += [(f"{stem}: stored", exp), (f"{stem}: ERROR", None), (row.message[:60], None)]
            continue
        tiles.append((f"{stem}: stored", exp))
        tiles.append((f"{stem}: new", load_image(row.actual) if row.actual is not None else None))
        if row.diff is not None:
            tiles.append((f"diff: {row.fraction:.2%} over, worst {row.max_diff}", load_image(row.diff)))
        else:
            tiles.append(
                ("diff: no baseline image" if row.status == MISSING or row.expected is None else "diff", None)
            )
    if tiles:
        _failure_folder(fail_dir)
        res.contact = save_image(fail_dir / CONTACT, sheet(tiles, columns=3))
        written = [CONTACT] + [
            p.name
            for row in rows
            if row.status != PASS
            for p in (row.actual, row.expected, row.diff)
            if p and p.parent == fail_dir
        ]
        write_json(fail_dir / FAILURE_INDEX, {"files": written})
    if report_dir is not None:
        from madview.qa.snapshot.report import write_report

        res.report = write_report(
            report_dir,
            rows,
            title=f"madview snapshot compare {spec.path.name}",
            renderer=rstring,
            baseline_renderer=alt_key,
            exact=exact,
            notes=notes,
            source=str(spec.path),
            baselines=str(stored),
        )
    return res


def format_table(res: CompareResult) -> str:
    """The comparison as a table a person reads (one row per image), then a summary line."""
    from madview.qa.imagecompare import DEFAULT_TOLERANCE

    head = ("VIEW", "TIME", "DIFFERING", "MAX", "RESULT")
    body = []
    for r in res.rows:
        frac = "-" if r.fraction is None else f"{r.fraction:.3%}"
        mx = "-" if r.max_diff is None else str(r.max_diff)
        status = r.status
        if r.known_failure and r.status != PASS:
            status += " (known failure" + (f": {r.reason}" if r.reason else "") + ")"
        if r.status == FAIL and r.diff is not None:
            status += f"  diff {r.diff}"
        elif r.status in (FAIL, ERROR):
            status += f"  {r.message}"
        elif r.status == MISSING:
            status += f"  {r.message} (render saved as {r.actual})"
        if r.status == PASS and r.attempts > 1:
            status += f"  (attempt {r.attempts})"
        body.append((r.view, r.time, frac, mx, status))
    widths = [max(len(head[i]), *(len(b[i]) for b in body)) if body else len(head[i]) for i in range(4)]
    lines = []
    for row in [head, *body]:
        lines.append(
            "  ".join(
                [
                    row[0].ljust(widths[0]),
                    row[1].rjust(widths[1]),
                    row[2].rjust(widths[2]),
                    row[3].rjust(widths[3]),
                    row[4],
                ]
            ).rstrip()
        )
    real = [r for r in res.rows if not r.known_failure]
    n_fail = sum(r.status == FAIL for r in real)
    n_miss = sum(r.status == MISSING for r in real)
    n_err = sum(r.status == ERROR for r in real)
    n_known = sum(r.known_failure and r.status != PASS for r in res.rows)
    tol = DEFAULT_TOLERANCE
    if res.exact:
        crit = "exact: the SHA-256 of the pixels must equal the recorded one"
    else:
        crit = (
            f"a pixel differs when a channel moved by more than {tol.threshold}/255; "
            f"an image fails when more than {tol.max_fraction:.3%} of its pixels differ"
        )
    known = f"; {n_known} known failure(s) reported, not failed" if n_known else ""
    if res.ok:
        lines.append(f"all {len(res.rows) - n_known} image(s) match ({crit}){known}")
    else:
        what = []
        if n_fail:
            what.append(f"{n_fail} differ")
        if n_miss:
            what.append(f"{n_miss} have no baseline")
        if n_err:
            what.append(f"{n_err} could not be rendered")
        lines.append(f"FAILED: {' and '.join(what)} of {len(res.rows)} image(s) ({crit}){known}")
        if res.contact:
            lines.append(f"new images and diffs in {res.failure_dir}; side by side: {res.contact}")
    if res.report is not None:
        lines.append(f"report: {res.report}")
    for n in res.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)
